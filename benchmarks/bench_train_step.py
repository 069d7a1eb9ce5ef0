"""Updates per second of one DRQN training step for both convolution modes, on the CPU (one and
two torch threads) and on CUDA when present: the paper's minibatch shape (32 sequences x 20
steps, zero initial state) and the fast preset's (32 x 6 steps after a 3-step burn-in from the
stored state); both with 3-step returns."""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import plumeseek
from plumeseek.replay import EpisodeReplay
from plumeseek.train import TrainConfig, preset_config, q_loss
from plumeseek.model import DRQN


SHAPES = {"32 x 20": dict(trace=20, burn_in=0, sequence_state="zeros"),
          "32 x (3+6)": dict(trace=6, burn_in=3, sequence_state="stored")}


def filled_replay(cfg: TrainConfig, env_config, rng, capacity: int = 20_000, episodes: int = 400) -> EpisodeReplay:
    """A replay of `capacity` slots given `episodes` random-walk episodes of the configuration
    (zero stored states); once full it keeps the latest."""
    state_shape = (2, 2, 128) if cfg.sequence_state == "stored" else None
    replay = EpisodeReplay(capacity, env_config.obs_shape, cfg.gamma, cfg.n_step, state_shape, rng)
    env = plumeseek.Env(env_config)
    for k in range(episodes):
        env.reset(plumeseek.train_episode_seed(1, 0, k))
        obs, actions, rewards = [env.obs.copy()], [], []
        while True:
            a = int(rng.integers(4))
            r, terminated, truncated, _ = env.step(a)
            obs.append(env.obs.copy()); actions.append(a); rewards.append(r)
            if terminated or truncated:
                break
        states = np.zeros((len(obs), *state_shape), np.float32) if state_shape else None
        replay.add(np.array(obs), np.array(actions), np.array(rewards, np.float32), terminated, states)
    return replay


def time_updates(conv: str, shape: str, device: str, threads: int, seconds: float) -> float:
    torch.set_num_threads(threads)
    cfg = preset_config("fast", conv=conv, device=device, **SHAPES[shape])
    env_config = plumeseek.EnvConfig.preset("no_walls")
    rng = np.random.default_rng(0)
    replay = filled_replay(cfg, env_config, rng)
    online = DRQN(cfg.network(env_config)).to(device)
    target = DRQN(cfg.network(env_config)).to(device)
    optimizer = torch.optim.Adam(online.parameters(), lr=cfg.lr)

    def update():
        loss = q_loss(online, target, replay.sample(cfg.batch_size, cfg.trace, cfg.burn_in), cfg, torch.device(device), cfg.teacher_weight)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    for _ in range(5):
        update()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        update()
        count += 1
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return count / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    print(f"torch {torch.__version__}; Double-DQN updates per second (3-step returns, +3 bootstrap steps per sequence)")
    print(f"{'conv':8} {'minibatch':11} {'device':6} {'threads':>7} {'updates/s':>10}")
    for conv in ("valid", "padded"):
        for shape in SHAPES:
            for device in devices:
                for threads in ((1, 2) if device == "cpu" else (1,)):
                    rate = time_updates(conv, shape, device, threads, args.seconds)
                    print(f"{conv:8} {shape:11} {device:6} {threads:>7} {rate:>10.1f}", flush=True)


if __name__ == "__main__":
    main()
