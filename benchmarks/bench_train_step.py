"""Updates per second of one DRQN training step for both convolution modes, on the CPU (one and
two torch threads) and on CUDA when present: the paper's minibatch shape (32 sequences x 20
steps, zero initial state) and the fast preset's (32 x 6 steps after a 3-step burn-in from the
stored state); both with 3-step returns. Then, on all_random with the belief channel, the fast
preset's sampled 3-step target against the expected one-step target (--td-target expected: the
expectation over the readings the belief predicts, plumeseek.expected_target) and against the
network that sees the planes centred on the robot (--centred), measured in turns in the same run
so their ratios hold on a busy machine."""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import plumeseek
from plumeseek.expected_target import ExpectedTargetInputs
from plumeseek.replay import EpisodeReplay
from plumeseek.train import TrainConfig, recipe_config, q_loss
from plumeseek.model import DRQN
from plumeseek_runtime.belief import MOVES


SHAPES = {
    "32 x 20": dict(trace=20, burn_in=0, sequence_state="zeros"),
    "32 x (3+6)": dict(trace=6, burn_in=3, sequence_state="stored"),
}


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
            obs.append(env.obs.copy())
            actions.append(a)
            rewards.append(r)
            if terminated or truncated:
                break
        states = np.zeros((len(obs), *state_shape), np.float32) if state_shape else None
        replay.add(np.array(obs), np.array(actions), np.array(rewards, np.float32), terminated, states)
    return replay


def expected_target_replay(cfg: TrainConfig, env_config, rng, capacity: int = 20_000, episodes: int = 400) -> EpisodeReplay:
    """As filled_replay, with what the expected target needs recorded for every move."""
    replay = EpisodeReplay(capacity, env_config.obs_shape, cfg.gamma, cfg.n_step, (2, 2, 128), rng, target_inputs=True)
    envs = plumeseek.VecEnv(env_config, 1, seed=1, stream="train")
    envs.reset()
    target_inputs = ExpectedTargetInputs(envs, env_config, cfg.gamma, cfg.shaping)
    env = envs.env(0)
    for _ in range(episodes):
        target_inputs.start([0])
        obs, actions, rewards, recorded = [np.array(envs.obs[0])], [], [], []
        while True:
            legal = [
                a
                for a, (dr, dc) in enumerate(MOVES)
                if 0 <= env.position[0] + dr < env_config.height
                and 0 <= env.position[1] + dc < env_config.width
                and not env.walls[env.position[0] + dr, env.position[1] + dc]
            ]
            a = np.array([rng.choice(legal)])
            recorded.append(target_inputs.record(np.array(envs.obs), a))
            envs.step(a)
            ended = bool(envs.terminated[0] or envs.truncated[0])
            obs.append(np.array(envs.final_obs[0] if ended else envs.obs[0]))
            actions.append(int(a[0]))
            rewards.append(float(envs.rewards[0]))
            if ended:
                break
        target_input_arrays = {name: np.concatenate([r[name] for r in recorded]) for name in recorded[0]}
        replay.add(
            np.array(obs),
            np.array(actions),
            np.array(rewards, np.float32),
            bool(envs.terminated[0]),
            np.zeros((len(obs), 2, 2, 128), np.float32),
            None,
            target_input_arrays,
        )
    return replay


def update_function(cfg: TrainConfig, env_config, replay: EpisodeReplay, device: str):
    online = DRQN(cfg.network(env_config)).to(device)
    target = DRQN(cfg.network(env_config)).to(device)
    optimizer = torch.optim.Adam(online.parameters(), lr=cfg.lr)

    def update():
        loss = q_loss(
            online, target, replay.sample(cfg.batch_size, cfg.trace, cfg.burn_in), cfg, torch.device(device), cfg.teacher_weight
        )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    return update


def time_updates(conv: str, shape: str, device: str, threads: int, seconds: float) -> float:
    torch.set_num_threads(threads)
    cfg = recipe_config("fast", conv=conv, device=device, **SHAPES[shape])
    env_config = plumeseek.EnvConfig.preset("no_walls")
    update = update_function(cfg, env_config, filled_replay(cfg, env_config, np.random.default_rng(0)), device)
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
                for threads in (1, 2) if device == "cpu" else (1,):
                    rate = time_updates(conv, shape, device, threads, args.seconds)
                    print(f"{conv:8} {shape:11} {device:6} {threads:>7} {rate:>10.1f}", flush=True)
    compare_targets(args.seconds)


def compare_targets(seconds: float, rounds: int = 4) -> None:
    """Updates per second of the sampled and the expected target, and of the centred network, on
    all_random's belief observation, one thread, in alternating rounds of seconds / rounds each."""
    torch.set_num_threads(1)
    env_config = plumeseek.EnvConfig.preset("all_random").replace(observation="belief")
    recipes = {
        "sampled, 3-step": recipe_config("fast", observation="belief", device="cpu"),
        "expected, 1-step": recipe_config("fast", observation="belief", td_target="expected", n_step=1, device="cpu"),
        "sampled, centred": recipe_config("fast", observation="belief", centred=True, device="cpu"),
    }
    updates = {
        name: update_function(cfg, env_config, expected_target_replay(cfg, env_config, np.random.default_rng(0)), "cpu")
        for name, cfg in recipes.items()
    }
    counts, spent = dict.fromkeys(recipes, 0), dict.fromkeys(recipes, 0.0)
    for name in recipes:
        for _ in range(5):
            updates[name]()
    for _ in range(rounds):
        for name, update in updates.items():
            start = time.perf_counter()
            while time.perf_counter() - start < seconds / rounds:
                update()
                counts[name] += 1
            spent[name] += time.perf_counter() - start
    print("\nall_random, belief channel, padded, 32 x (3+6), cpu, 1 thread: TD target  updates/s")
    rates = {name: counts[name] / spent[name] for name in recipes}
    for name, rate in rates.items():
        print(f"{name:18} {rate:>10.1f}")
    print(f"the expected target costs {rates['sampled, 3-step'] / rates['expected, 1-step']:.2f} x the sampled one per update")
    print(f"the centred network costs {rates['sampled, 3-step'] / rates['sampled, centred']:.2f} x the grid's per update")


if __name__ == "__main__":
    main()
