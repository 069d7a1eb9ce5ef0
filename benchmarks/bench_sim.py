"""Simulator throughput in env-steps per second under random actions (resets included):
plumeseek.VecEnv at N = 1, 64, 1024, the gymnasium GasSourceEnv loop, and the numpy reference
of tests/python/numpy_reference.py, all in one run and one process (one core)."""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

import plumeseek

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
from numpy_reference import NumpyEnv  # noqa: E402


def vec_env_rate(config: str, num_envs: int, seconds: float) -> float:
    envs = plumeseek.VecEnv(plumeseek.EnvConfig.preset(config), num_envs, seed=0)
    envs.reset()
    rng = np.random.default_rng(0)
    # Actions drawn up front, so the number measures the simulator, not numpy's generator.
    actions = rng.integers(0, 4, size=(256, num_envs), dtype=np.int64)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for row in actions:
            envs.step(row)
        steps += actions.size
    return steps / (time.perf_counter() - start)


def loop_rate(make_env, reset, step, seconds: float) -> float:
    env = make_env()
    rng = np.random.default_rng(0)
    reset(env, 0)
    steps, episodes, start = 0, 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in rng.integers(0, 4, size=1024):
            steps += 1
            if step(env, int(action)):
                episodes += 1
                reset(env, episodes)
    return steps / (time.perf_counter() - start)


def gym_rate(config: str, seconds: float) -> float:
    def step(env, a):
        _, _, terminated, truncated, _ = env.step(a)
        return terminated or truncated

    return loop_rate(lambda: plumeseek.GasSourceEnv(config), lambda env, k: env.reset(seed=k), step, seconds)


def numpy_rate(config: str, seconds: float) -> float:
    def step(env, a):
        _, _, terminated, truncated, _ = env.step(a)
        return terminated or truncated

    return loop_rate(lambda: NumpyEnv(config, seed=0), lambda env, k: env.reset(seed=k), step, seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=3.0, help="per measurement")
    args = parser.parse_args()
    print(f"plumeseek {plumeseek.__version__}, Python {platform.python_version()}, {platform.processor() or platform.machine()}")
    print("env-steps/s with random actions (resets included), one process")
    print(f"{'config':12} {'runner':22} {'steps/s':>12} {'x numpy':>9}")
    for config in ("no_walls", "all_random"):
        reference = numpy_rate(config, args.seconds)
        rows = [(f"VecEnv N={n}", vec_env_rate(config, n, args.seconds)) for n in (1, 64, 1024)]
        rows += [("GasSourceEnv (gym)", gym_rate(config, args.seconds)), ("numpy reference", reference)]
        for name, rate in rows:
            print(f"{config:12} {name:22} {rate:>12,.0f} {rate / reference:>9.1f}", flush=True)


if __name__ == "__main__":
    main()
