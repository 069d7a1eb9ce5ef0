"""What one decision costs on a robot, per policy and runtime: the time from a reading to the
next move, on the decisions of the same seeded test episodes of all_random.

    python benchmarks/bench_decision.py --episodes 100

- space-aware infotaxis and infotaxis: plumeseek.ReadingSearcher (C++, through the binding; the
  same code a C++ robot links from the installed package);
- the learned policy: plumeseek_runtime.OnnxPolicy (numpy + ONNX Runtime, one thread) and
  TorchPolicy (PyTorch, one thread), on models/all_random/policy.onnx and the policy.pt it needs
  for PyTorch (--policy-pt; skipped without one).
Prints a markdown table (docs/deploy.md records it).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

import plumeseek
from plumeseek._core import make_policy, policy_seed
from plumeseek_runtime import OnnxPolicy

ROOT = Path(__file__).resolve().parents[1]


def recorded_episodes(episodes: int) -> list[dict]:
    """The simulator's space-aware infotaxis on test episodes: each step's observation, cell and reading."""
    config = plumeseek.EnvConfig.preset("all_random")
    env, out = plumeseek.Env(config), []
    for k in range(episodes):
        env.reset(plumeseek.stream_episode_seed("test", 0, k))
        policy = make_policy("space_aware_infotaxis")
        policy.begin_episode(env, policy_seed(env.episode_seed))
        episode = {"walls": env.walls.copy(), "start": env.position, "wind": env.wind_angle, "steps": []}
        while not env.done:
            episode["steps"].append((np.array(env.obs), env.position, env.last_reading))
            env.step(policy.act(env))
        out.append(episode)
    return out


def time_searcher(name: str, episodes: list[dict]) -> tuple[float, int]:
    config = plumeseek.EnvConfig.preset("all_random")
    searcher, decisions, elapsed = plumeseek.ReadingSearcher(name), 0, 0.0
    for episode in episodes:
        searcher.begin(config, episode["walls"], episode["start"], episode["wind"])
        started = time.perf_counter()
        for _, cell, reading in episode["steps"]:
            searcher.next_move(cell, reading)
        elapsed += time.perf_counter() - started
        decisions += len(episode["steps"])
    return elapsed, decisions


def time_recurrent(policy, episodes: list[dict]) -> tuple[float, int]:
    decisions, elapsed = 0, 0.0
    for episode in episodes:
        policy.reset(1)
        started = time.perf_counter()
        for obs, _, _ in episode["steps"]:
            policy.act(obs[None] if obs.ndim == 3 and not isinstance(policy, OnnxPolicy) else obs)
        elapsed += time.perf_counter() - started
        decisions += len(episode["steps"])
    return elapsed, decisions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--onnx", default=str(ROOT / "models" / "all_random" / "policy.onnx"))
    parser.add_argument("--policy-pt", default=None, help="a policy.pt for the PyTorch row")
    args = parser.parse_args()
    episodes = recorded_episodes(args.episodes)
    rows = [("space-aware infotaxis", "C++ (ReadingSearcher, via the binding)", *time_searcher("space_aware_infotaxis", episodes)),
            ("infotaxis", "C++ (ReadingSearcher, via the binding)", *time_searcher("infotaxis", episodes)),
            ("DRQN", "ONNX Runtime, numpy (plumeseek_runtime, 1 thread)", *time_recurrent(OnnxPolicy(args.onnx), episodes))]
    if args.policy_pt:
        from plumeseek.policy_files import TorchPolicy, load_policy_file

        model, _ = load_policy_file(args.policy_pt)
        rows.append(("DRQN", "PyTorch (TorchPolicy, 1 thread)", *time_recurrent(TorchPolicy(model), episodes)))
    print(f"{args.episodes} all_random test episodes (space-aware infotaxis's decisions), {platform.processor() or platform.machine()}\n")
    print("| policy | runtime | decisions | per decision (ms) |\n|---|---|---|---|")
    for policy, runtime, elapsed, decisions in rows:
        print(f"| {policy} | {runtime} | {decisions} | {1000 * elapsed / decisions:.3f} |")


if __name__ == "__main__":
    main()
