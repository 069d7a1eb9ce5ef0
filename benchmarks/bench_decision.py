"""What one decision costs on a robot, per policy and runtime: the time from a reading to the
next move, on the decisions of the same seeded test episodes of a world (default all_random).

    python benchmarks/bench_decision.py --episodes 100
    python benchmarks/bench_decision.py --config hall --onnx SIZE_FREE.onnx   # 40 x 40

- space-aware infotaxis and infotaxis: plumeseek.ReadingSearcher (C++, through the binding; the
  same code a C++ robot links from the installed package);
- the learned policies (--onnx, default models/all_random/policy.onnx): plumeseek_runtime.OnnxPolicy
  (numpy + ONNX Runtime, one thread), with the file's revisit rule (and greedy beside it when
  it has one); for a belief policy, with BeliefTracker's update from the reading before it (its
  start, the map's lines of sight and, for belief_distance, its walking distances, counted in
  the first decision of each episode), and that update alone. The belief policies' rows take
  turns decision by decision on the same readings, so they compare within a run. A size-free
  policy (view egocentric) runs on any world; a file of another grid is left out, with a note;
- TorchPolicy (PyTorch, one thread) on a policy.pt (--policy-pt; skipped without one).
Prints a markdown table of the median (p50) and mean decision (docs/deploy.md records it).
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


def recorded_episodes(config: plumeseek.EnvConfig, episodes: int) -> list[dict]:
    """The simulator's space-aware infotaxis on test episodes: each step's observation, cell and reading."""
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


def time_searcher(name: str, config: plumeseek.EnvConfig, episodes: list[dict]) -> np.ndarray:
    """Seconds per decision."""
    searcher, times = plumeseek.ReadingSearcher(name), []
    for episode in episodes:
        searcher.begin(config, episode["walls"], episode["start"], episode["wind"])
        for _, cell, reading in episode["steps"]:
            started = time.perf_counter()
            searcher.next_move(cell, reading)
            times.append(time.perf_counter() - started)
    return np.array(times)


def time_recurrent(policy, episodes: list[dict]) -> np.ndarray:
    times = []
    for episode in episodes:
        policy.reset(1)
        for obs, _, _ in episode["steps"]:
            started = time.perf_counter()
            policy.act(obs[None] if obs.ndim == 3 and not isinstance(policy, OnnxPolicy) else obs)
            times.append(time.perf_counter() - started)
    return np.array(times)


def time_belief_policies(policies: list[OnnxPolicy], episodes: list[dict]) -> list[np.ndarray]:
    """Each policy's whole decision on the robot: the tracker (started at the episode's first
    reading), the observation with its belief channels, the network and the decision rule. The
    policies take turns decision by decision on the same readings, so that the machine's drift
    reaches every row alike and the rows compare within a run."""
    times = [[] for _ in policies]
    for episode in episodes:
        robots = []
        for policy in policies:
            policy.reset(1)
            robots.append({"obs": np.zeros((policy.channels, *episode["walls"].shape), np.float32)})
        for k, (paper_obs, cell, reading) in enumerate(episode["steps"]):
            for policy, robot, out in zip(policies, robots, times):
                started = time.perf_counter()
                if k == 0:
                    robot["tracker"] = policy.belief_tracker(episode["walls"], episode["start"], episode["wind"])
                obs = robot["obs"]
                obs[:4] = paper_obs
                obs[4] = robot["tracker"].observe(cell, reading)
                if policy.observation == "belief_distance":
                    obs[5] = robot["tracker"].expected_distances()
                policy.act(obs)
                out.append(time.perf_counter() - started)
    return [np.array(t) for t in times]


def time_tracker(policy: OnnxPolicy, episodes: list[dict]) -> np.ndarray:
    """Seconds per BeliefTracker update alone (its start not counted)."""
    times = []
    for episode in episodes:
        tracker = policy.belief_tracker(episode["walls"], episode["start"], episode["wind"])
        for _, cell, reading in episode["steps"]:
            started = time.perf_counter()
            tracker.observe(cell, reading)
            times.append(time.perf_counter() - started)
    return np.array(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument(
        "--config", default="all_random", help="the world's preset (default all_random; hall and warehouse: 40 x 40)"
    )
    parser.add_argument("--onnx", nargs="+", default=[str(ROOT / "models" / "all_random" / "policy.onnx")])
    parser.add_argument("--policy-pt", default=None, help="a model-free policy.pt for the PyTorch row")
    args = parser.parse_args()
    config = plumeseek.EnvConfig.preset(args.config)
    episodes = recorded_episodes(config, args.episodes)
    rows = [
        (
            "space-aware infotaxis",
            "C++ (ReadingSearcher, via the binding)",
            time_searcher("space_aware_infotaxis", config, episodes),
        ),
        ("infotaxis", "C++ (ReadingSearcher, via the binding)", time_searcher("infotaxis", config, episodes)),
    ]
    believers = []  # (row index, policy): timed together, taking turns
    for path in args.onnx:
        # The file's own decision rule, and greedy beside it when the file has a revisit rule.
        own = OnnxPolicy(path)
        if not own.size_free and (own.height, own.width) != (config.height, config.width):
            print(
                f"left out: {path} runs on {own.height} x {own.width} grids, not {args.config}'s {config.height} x {config.width}"
            )
            continue
        if own.observation != "paper":
            rows.append((f"its belief update alone (`{path}`)", "BeliefTracker (numpy)", time_tracker(own, episodes)))
        greedy = (
            [OnnxPolicy(path, revisit_penalty=0.0, escape_visits=0)] if own.revisits.penalty or own.revisits.escape_visits else []
        )
        for policy in greedy + [own]:
            rule = f"revisit penalty {policy.revisits.penalty:g}" + (
                f", escape {policy.revisits.escape_visits}" if policy.revisits.escape_visits else ""
            )
            if policy.observation != "paper":
                believers.append((len(rows), policy))
                rows.append(
                    (
                        f"DRQN `{path}`, {policy.observation} observation, {rule}",
                        "BeliefTracker (numpy) + ONNX Runtime (1 thread)",
                        None,
                    )
                )
            else:
                rows.append(
                    (
                        f"DRQN `{path}`, {rule}",
                        "ONNX Runtime, numpy (plumeseek_runtime, 1 thread)",
                        time_recurrent(policy, episodes),
                    )
                )
    if believers:
        for (row, _), times in zip(believers, time_belief_policies([policy for _, policy in believers], episodes)):
            rows[row] = rows[row][:2] + (times,)
    if args.policy_pt:
        from plumeseek.policy_files import TorchPolicy, load_policy_file

        model, _ = load_policy_file(args.policy_pt)
        rows.append(("DRQN", "PyTorch (TorchPolicy, 1 thread)", time_recurrent(TorchPolicy(model), episodes)))
    print(
        f"{args.episodes} {args.config} test episodes ({config.height} x {config.width}; space-aware infotaxis's decisions), "
        f"{platform.processor() or platform.machine()}\n"
    )
    print("| policy | runtime | decisions | p50 (ms) | mean (ms) |\n|---|---|---|---|---|")
    for policy, runtime, times in rows:
        print(f"| {policy} | {runtime} | {len(times)} | {1000 * np.median(times):.3f} | {1000 * times.mean():.3f} |")


if __name__ == "__main__":
    main()
