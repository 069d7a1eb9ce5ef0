"""How fast can a network learn the teacher's moves by supervised learning alone?

A diagnostic behind the `fast` preset's choices (research/learner-log.md): it separates what the network
can represent, and how fast, from everything Q-learning adds (targets, sequences, exploration).
Space-aware infotaxis plays training episodes (with a share of random legal moves, so that states
off its path are labelled too) and labels every observation with its move; each variant then
trains on single observations for a fixed wall-clock budget, one torch thread, and is scored by
its label accuracy on held-out episodes and by its success when it acts alone (greedy) on
validation episodes.

Variants NAME:LOSS, LOSS one of ce (cross-entropy) or margin (DQfD's large margin, 0.8):
  valid16, valid64: the DRQN's `valid` convolutions with 16 or 64 channels, then a 2-layer MLP
  padded16, padded32, padded64: the `padded` convolutions (16, 32 or 64 channels) and the
    projection to 100 features, then the same MLP
  drqn, drqn_padded: the DRQN itself (valid or padded, LSTMs included), one step from the zero
    state
  centred16, drqn_centred: padded16 and drqn_padded on planes centred on the robot
    (NetworkConfig.centred); drqn_centred8: drqn_centred with 8 channels; drqn_centred_pooled,
    drqn_centred8_pooled: those with the first convolution's map max-pooled by 2 (NetworkConfig.pool);
    drqn_centred_crop5, drqn_centred_crop6, drqn_centred8_crop6: drqn_centred (8 channels) on the
    11 x 11 or 13 x 13 cells around the robot (NetworkConfig.crop)

The budget is --seconds of training per variant, or with --updates a number of updates.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from plumeseek._core import OBSERVATIONS, EnvConfig, VecEnv
from plumeseek.model import DRQN, NetworkConfig
from plumeseek.rollouts import Teacher
from plumeseek.train import large_margin

TEACHER = "space_aware_infotaxis"
NETWORKS = {  # name: (conv, channels, centred, pool, crop)
    "valid16": ("valid", 16, False, 1, 0),
    "valid64": ("valid", 64, False, 1, 0),
    "padded16": ("padded", 16, False, 1, 0),
    "padded32": ("padded", 32, False, 1, 0),
    "padded64": ("padded", 64, False, 1, 0),
    "centred16": ("padded", 16, True, 1, 0),
    "drqn": ("valid", 16, False, 1, 0),
    "drqn_padded": ("padded", 16, False, 1, 0),
    "drqn_centred": ("padded", 16, True, 1, 0),
    "drqn_centred8": ("padded", 8, True, 1, 0),
    "drqn_centred_pooled": ("padded", 16, True, 2, 0),
    "drqn_centred8_pooled": ("padded", 8, True, 2, 0),
    "drqn_centred_crop5": ("padded", 16, True, 1, 5),
    "drqn_centred_crop6": ("padded", 16, True, 1, 6),
    "drqn_centred8_crop6": ("padded", 8, True, 1, 6),
}
ILLEGAL = -1e9  # score of a move into a wall or off the grid (finite, so cross-entropy stays finite)


def collect(config: EnvConfig, frames: int, seed: int, teacher_share: float, rng: np.random.Generator):
    """(frames, C, H, W) observations and the teacher's move at each."""
    n = 64
    envs = VecEnv(config, n, seed=seed, stream="train")
    envs.reset()
    teacher = Teacher(TEACHER, envs)
    teacher.start(range(n))
    mask_of = DRQN(NetworkConfig(height=config.height, width=config.width, edge_walls=False, observation=config.observation))
    observations, labels = [], []
    while len(observations) * n < frames:
        obs = envs.obs.copy()
        moves = teacher.moves().copy()
        legal = mask_of.legal_actions(torch.tensor(obs)).numpy()
        random_moves = np.array([rng.choice(np.flatnonzero(row)) for row in legal])
        observations.append(obs)
        labels.append(moves)
        envs.step(np.where(rng.random(n) < teacher_share, moves, random_moves))
        teacher.start(np.flatnonzero(envs.terminated | envs.truncated))
    return torch.tensor(np.concatenate(observations)), torch.tensor(np.concatenate(labels))


class Classifier(nn.Module):
    def __init__(self, name: str, config: EnvConfig):
        super().__init__()
        conv, channels, centred, pool, crop = NETWORKS[name]
        self.recurrent = name.startswith("drqn")
        self.net = DRQN(
            NetworkConfig(
                height=config.height,
                width=config.width,
                conv=conv,
                channels=channels,
                pool=pool,
                edge_walls=False,
                centred=centred,
                crop=crop,
                observation=config.observation,
            )
        )
        width = self.net.lstm.input_size
        self.mlp = (
            None
            if self.recurrent
            else nn.Sequential(nn.Linear(width, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU(), nn.Linear(128, 4))
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if self.recurrent:
            h, c = self.net.initial_state(obs.shape[0])
            scores = self.net.step(obs, h, c)[0]
        else:
            scores = self.mlp(self.net.features(self.net.encode(obs)))
        return scores.masked_fill(~self.net.legal_actions(obs), ILLEGAL)


def loss_of(scores: torch.Tensor, labels: torch.Tensor, loss: str) -> torch.Tensor:
    if loss == "ce":
        return F.cross_entropy(scores, labels)
    return large_margin(scores, labels, 0.8, scores > ILLEGAL).mean()


@torch.no_grad()
def closed_loop(model: Classifier, config: EnvConfig, episodes: int) -> tuple[float, float]:
    """Success rate and mean steps when the model acts alone on validation episodes."""
    envs = VecEnv(config, episodes, seed=0, stream="validation")
    envs.reset()
    alive = np.ones(episodes, bool)
    success = np.zeros(episodes, bool)
    steps = np.zeros(episodes)
    while alive.any():
        envs.step(model(torch.tensor(envs.obs)).argmax(1).numpy())
        ended = (envs.terminated | envs.truncated) & alive
        success[ended] = envs.success[ended]
        steps[ended] = envs.episode_steps[ended]
        alive &= ~ended
    return float(success.mean()), float(steps.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="no_walls", choices=EnvConfig.preset_names())
    parser.add_argument(
        "--observation", default="paper", choices=OBSERVATIONS, help="what the network sees (EnvConfig.observation)"
    )
    parser.add_argument("--seconds", type=float, default=120.0, help="training budget per variant")
    parser.add_argument("--updates", type=int, default=0, help="training budget per variant in updates, instead of --seconds")
    parser.add_argument("--variants", default="valid16:ce,valid16:margin,valid64:ce,padded16:ce,drqn:ce,drqn:margin")
    parser.add_argument("--frames", type=int, default=150_000)
    parser.add_argument("--episodes", type=int, default=200, help="validation episodes of the closed-loop test")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    config = EnvConfig.preset(args.config).replace(observation=args.observation)
    rng = np.random.default_rng(0)
    x_train, y_train = collect(config, args.frames, seed=1, teacher_share=0.7, rng=rng)
    x_test, y_test = collect(config, 20_000, seed=2, teacher_share=0.7, rng=rng)
    budget = f"{args.updates:,} updates" if args.updates else f"{args.seconds:g} s"
    print(
        f"{args.config} ({args.observation} observation): {len(x_train):,} labelled training observations, {len(x_test):,} held out; "
        f"{budget} of Adam (lr 1e-3, batch 256) per variant, one thread"
    )
    print(f"{'variant':<16} {'updates':>8} {'seconds':>8} {'held-out accuracy':>18} {'success %':>10} {'steps':>6}")
    for variant in args.variants.split(","):
        name, loss = variant.split(":")
        model = Classifier(name, config)
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
        updates, start = 0, time.perf_counter()
        while (updates < args.updates) if args.updates else (time.perf_counter() - start < args.seconds):
            batch = torch.randint(0, len(x_train), (256,))
            value = loss_of(model(x_train[batch]), y_train[batch], loss)
            optimizer.zero_grad()
            value.backward()
            optimizer.step()
            updates += 1
        seconds = time.perf_counter() - start
        with torch.no_grad():
            accuracy = (model(x_test).argmax(1) == y_test).float().mean().item()
        success, steps = closed_loop(model, config, args.episodes)
        print(
            f"{variant:<16} {updates:>8,} {seconds:>8.0f} {100 * accuracy:>17.1f}% {100 * success:>10.1f} {steps:>6.1f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
