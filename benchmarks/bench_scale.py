"""The searchers at a site's size: grids of 10, 20, 40 and 80 cells a side (1 m cells), without
walls and with the paper's random walls scaled to the area (EnvConfig.at_size), and the room
preset (all_random at 0.5 m cells).

    python benchmarks/bench_scale.py --out docs/scale.png

Per world, on the seeded test episodes (seed 0):
- every baseline's success (95 % interval) and mean steps, the oracle's walk for reference;
- the infotaxis searchers' decision cost p50/p99 on one core: the plumeseek.Policy's act(),
  which is ReadingSearcher.next_move (the belief's update from the reading, the walking
  distances around the walls and the four moves' scores);
- why the space-aware searches that fail do (timeouts or crashes, and how much of a timed-out
  search walks over cells it has already visited);
- VecEnv steps per second per environment (N = 64, random actions, resets included) and the
  cost of one belief update, SourceBelief.observe (C++) and BeliefTracker.observe (numpy).
Prints markdown tables (docs/benchmarks.md records them) and plots success and steps against
the grid's side. Timings are of one process; run it with nothing else busy.
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from pathlib import Path

import numpy as np

import plumeseek
from plumeseek import EnvConfig
from plumeseek._core import SourceBelief, make_policy, policy_seed
from plumeseek.evaluation import evaluate, episode_seeds
from plumeseek.stats import wilson_interval
from plumeseek_runtime import BeliefTracker

SIDES = (10, 20, 40, 80)
SEARCHERS = ("infotaxis", "space_aware_infotaxis")
FAST_BASELINES = ("random", "greedy", "oracle")
SHORT = {
    "random": "random",
    "greedy": "greedy",
    "oracle": "oracle",
    "infotaxis": "infotaxis",
    "space_aware_infotaxis": "space-aware infotaxis",
}


def worlds() -> list[tuple[str, str, int, EnvConfig]]:
    """(family, label, side, config) in table order."""
    out = []
    for family, preset in (("no walls", "no_walls"), ("walls", "all_random")):
        for side in SIDES:
            out.append((family, f"{side} x {side}", side, EnvConfig.preset(preset).at_size(side, side, 1.0)))
    out.append(("room", "room: 20 x 20 at 0.5 m", 20, EnvConfig.preset("room")))
    return out


def searches(name: str, config: EnvConfig, seeds: np.ndarray) -> dict:
    """Plays a searcher on every seed in Python, timing each decision and keeping what a failure
    needs to be explained."""
    env = plumeseek.Env(config)
    times, steps, successes, crashes, revisit_share = [], [], [], [], []
    for seed in seeds:
        env.reset(int(seed))
        policy = make_policy(name)
        policy.begin_episode(env, policy_seed(env.episode_seed))
        visited = {env.position}
        revisits = 0
        while not env.done:
            started = time.perf_counter()
            action = policy.act(env)
            times.append(time.perf_counter() - started)
            _, terminated, _, success = env.step(action)
            revisits += env.position in visited
            visited.add(env.position)
        steps.append(env.steps)
        successes.append(bool(success))
        crashes.append(bool(terminated and not success))
        revisit_share.append(revisits / max(env.steps, 1))
    return {
        "times": np.array(times),
        "steps": np.array(steps),
        "successes": np.array(successes),
        "crashes": np.array(crashes),
        "revisit_share": np.array(revisit_share),
    }


def vec_env_rate(config: EnvConfig, seconds: float, num_envs: int = 64) -> float:
    """Steps per second per environment."""
    envs = plumeseek.VecEnv(config, num_envs, seed=0)
    envs.reset()
    actions = np.random.default_rng(0).integers(0, 4, size=(256, num_envs), dtype=np.int64)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for row in actions:
            envs.step(row)
        steps += actions.size
    return steps / (time.perf_counter() - start) / num_envs


def belief_update_costs(config: EnvConfig, episodes: int = 5) -> tuple[float, float]:
    """Median seconds of one SourceBelief.observe and one BeliefTracker.observe, on the readings of
    space-aware searches (each update of the pair on the same reading)."""
    env, cpp, tracker_times, cpp_times = plumeseek.Env(config), SourceBelief(), [], []
    for seed in episode_seeds(1, episodes):
        env.reset(int(seed))
        cpp.reset(env)
        tracker = BeliefTracker(config.to_dict(), env.walls, env.position, env.measured_wind_angle)
        policy = make_policy("space_aware_infotaxis")
        policy.begin_episode(env, policy_seed(env.episode_seed))
        while not env.done:
            cell, reading = env.position, env.last_reading
            started = time.perf_counter()
            cpp.observe(*cell, reading)
            cpp_times.append(time.perf_counter() - started)
            started = time.perf_counter()
            tracker.observe(cell, reading)
            tracker_times.append(time.perf_counter() - started)
            env.step(policy.act(env))
    return float(np.median(cpp_times)), float(np.median(tracker_times))


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for family, style in (("no walls", "-"), ("walls", "--")):
        chosen = [r for r in rows if r["family"] == family]
        sides = [r["side"] for r in chosen]
        for i, name in enumerate(FAST_BASELINES[:2] + SEARCHERS):
            axes[0].plot(
                sides,
                [100 * r[name]["success"] for r in chosen],
                style,
                marker="o",
                color=f"C{i}",
                label=f"{SHORT[name]}, {family}",
            )
            axes[1].plot(
                sides, [r[name]["steps"] for r in chosen], style, marker="o", color=f"C{i}", label=f"{SHORT[name]}, {family}"
            )
        axes[1].plot(sides, [r["oracle"]["steps"] for r in chosen], style, marker="s", color="k", label=f"oracle, {family}")
    axes[0].set_ylabel("success (%)")
    axes[1].set_ylabel("mean steps")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.set_xscale("log", base=2)
        ax.set_xticks(SIDES, [str(s) for s in SIDES])
        ax.set_xlabel("cells a side (1 m cells)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, ncol=2)
    fig.suptitle("The baselines against the grid's size (1000 test episodes; 200 at 80 a side)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"\nwrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=1000, help="test episodes per world and baseline")
    parser.add_argument("--episodes-at-80", type=int, default=200, help="... on the 80 x 80 grids, where a search takes seconds")
    parser.add_argument("--seconds", type=float, default=2.0, help="per VecEnv measurement")
    parser.add_argument("--out", type=Path, default=None, help="where to write the plot (PNG)")
    args = parser.parse_args()
    print(f"plumeseek {plumeseek.__version__}, Python {platform.python_version()}, {platform.machine()}, one process\n")
    rows = []
    for family, label, side, config in worlds():
        n = args.episodes_at_80 if side == 80 else args.episodes
        seeds = episode_seeds(0, n)
        row = {"family": family, "label": label, "side": side, "episodes": n, "episode_length": config.episode_length}
        for name in FAST_BASELINES:
            result = evaluate(name, config, episodes=n, seed=0)
            row[name] = {"success": result.success_rate, "successes": int(result.successes.sum()), "steps": result.steps_mean}
        for name in SEARCHERS:
            played = searches(name, config, seeds)
            ms = 1000 * played["times"]
            timeouts = ~played["successes"] & ~played["crashes"]
            row[name] = {
                "success": float(played["successes"].mean()),
                "successes": int(played["successes"].sum()),
                "steps": float(played["steps"].mean()),
                "p50": float(np.median(ms)),
                "p99": float(np.percentile(ms, 99)),
                "timeouts": int(timeouts.sum()),
                "crashes": int(played["crashes"].sum()),
                "timeout_revisits": float(played["revisit_share"][timeouts].mean()) if timeouts.any() else math.nan,
                "revisits": float(played["revisit_share"][played["successes"]].mean()),
            }
        row["vec_env"] = vec_env_rate(config, args.seconds)
        row["observe_cpp"], row["observe_numpy"] = belief_update_costs(config)
        rows.append(row)
        sai = row["space_aware_infotaxis"]
        print(
            f"{family:8} {label:24} SAI {100 * sai['success']:.1f} % / {sai['steps']:.1f} steps, p50 {sai['p50']:.3f} ms",
            flush=True,
        )

    print("\n| world | episodes (length) | oracle steps | random | greedy | infotaxis | space-aware infotaxis |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        cells = []
        for name in FAST_BASELINES[:2] + SEARCHERS:
            low, high = wilson_interval(r[name]["successes"], r["episodes"])
            cells.append(f"{100 * r[name]['success']:.1f} [{100 * low:.1f}, {100 * high:.1f}] / {r[name]['steps']:.1f}")
        print(
            f"| {r['family']}, {r['label']} | {r['episodes']} ({r['episode_length']}) | {r['oracle']['steps']:.1f} | "
            + " | ".join(cells)
            + " |"
        )

    print(
        "\n| world | infotaxis p50 / p99 (ms) | space-aware p50 / p99 (ms) | space-aware failures: timeouts, crashes | revisited steps: timed-out / successful searches | VecEnv steps/s per env | SourceBelief.observe (ms) | BeliefTracker.observe (ms) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        info, sai = r["infotaxis"], r["space_aware_infotaxis"]
        timed_out = "-" if math.isnan(sai["timeout_revisits"]) else f"{100 * sai['timeout_revisits']:.0f} %"
        print(
            f"| {r['family']}, {r['label']} | {info['p50']:.3f} / {info['p99']:.3f} | {sai['p50']:.3f} / {sai['p99']:.3f} | "
            f"{sai['timeouts']}, {sai['crashes']} | {timed_out} / {100 * sai['revisits']:.0f} % | {r['vec_env']:,.0f} | "
            f"{1000 * r['observe_cpp']:.4f} | {1000 * r['observe_numpy']:.3f} |"
        )
    base = {r["family"]: r["vec_env"] for r in rows if r["side"] == 10}
    for r in rows:
        if r["family"] in base and r["side"] > 10:
            print(
                f"VecEnv per env, {r['family']} {r['label']}: 1/{base[r['family']] / r['vec_env']:.1f} of 10 x 10's "
                f"({r['side'] ** 2 // 100} x the cells)"
            )
    if args.out is not None:
        plot(rows, args.out)


if __name__ == "__main__":
    main()
