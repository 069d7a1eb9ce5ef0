"""plumeseek: robotic gas source localization on a grid with walls and wind.

The simulator is C++ (``plumeseek._core``); this package re-exports it and adds the
gymnasium environment, the baselines and the trainer.
"""

from plumeseek._core import (
    ACTIONS,
    CHANNELS,
    MAX_GRID_SIZE,
    MAX_STREAM_SEED,
    MIN_GRID_SIZE,
    NUM_ACTIONS,
    OBSERVATIONS,
    PRESETS,
    SITE_PRESETS,
    ReadingSearcher,
    TRAJECTORY_CURRENT,
    TRAJECTORY_VISITED,
    Env,
    EnvConfig,
    VecEnv,
    bfs_distances,
    seed_stream_of,
    segment_blocked,
    stream_episode_seed,
    train_episode_seed,
)

from plumeseek.gym_env import GasSourceEnv  # noqa: E402

import gymnasium as _gym  # noqa: E402
from importlib import metadata as _metadata  # noqa: E402

# gymnasium.make("plumeseek/GasSource-v0", config="no_walls")
_gym.register(id="plumeseek/GasSource-v0", entry_point="plumeseek.gym_env:GasSourceEnv")

__version__ = _metadata.version("plumeseek")  # pyproject.toml's, as the C++ library's

__all__ = [
    "ACTIONS",
    "CHANNELS",
    "MAX_GRID_SIZE",
    "MAX_STREAM_SEED",
    "MIN_GRID_SIZE",
    "NUM_ACTIONS",
    "OBSERVATIONS",
    "PRESETS",
    "SITE_PRESETS",
    "ReadingSearcher",
    "TRAJECTORY_CURRENT",
    "TRAJECTORY_VISITED",
    "Env",
    "EnvConfig",
    "GasSourceEnv",
    "VecEnv",
    "bfs_distances",
    "seed_stream_of",
    "segment_blocked",
    "stream_episode_seed",
    "train_episode_seed",
]
