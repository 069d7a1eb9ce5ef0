"""Calibration of the plume parameters against the paper's baseline rows (Tables II-IV).

Grid-searches (A_w, A_d, A_c, A_r, A_s) for the greedy baseline on validation episodes (the test
episodes stay unseen), scoring each candidate by its worst deviation from the paper in units of
the tolerance (5 percentage points of success, 8 mean steps) over the three configurations. The
current defaults are kept unless they miss a tolerance or a candidate beats them by more than the
sampling noise (two standard errors of a success rate, in tolerance units); then the script prints
the paper-vs-ours table for the chosen parameters on 2000 test episodes per configuration.
The random baseline does not depend on the plume: its rows check the termination rules.

    python benchmarks/calibrate.py            # writes the markdown tables to stdout
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.tables import paper_tables

CONFIGS = plumeseek.PRESETS  # the paper's three configurations
GRID = {
    "a_w": (0.5, 1.0, 1.5),
    "a_d": (0.2, 0.4, 0.6),
    "a_c": (0.005, 0.01, 0.02),
    "a_r": (1.0, 1.5, 2.0, 3.0),
    "a_s": (0.5, 0.75, 1.0, 1.5, 2.0),
}
SUCCESS_TOLERANCE, STEPS_TOLERANCE = 5.0, 8.0


def paper_row(policy: str, config: str) -> tuple[float, float, float]:
    t = paper_tables()
    return (
        t["table_IV_success_percent"][policy][config],
        t["table_III_steps_mean_std"][policy][config][0],
        t["table_II_reward_mean_std"][policy][config][0],
    )


def run(policy: str, params: dict, config: str, episodes: int, stream: str):
    env = plumeseek.EnvConfig.preset(config).replace(**params)
    return evaluate(policy, env, episodes=episodes, seed=0, stream=stream)


def score(params: dict, episodes: int) -> float:
    worst = 0.0
    for config in CONFIGS:
        result = run("greedy", params, config, episodes, "validation")
        success, steps, _ = paper_row("greedy", config)
        worst = max(
            worst, abs(100 * result.success_rate - success) / SUCCESS_TOLERANCE, abs(result.steps_mean - steps) / STEPS_TOLERANCE
        )
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=2000)
    args = parser.parse_args()
    defaults = {k: getattr(plumeseek.EnvConfig(), k) for k in GRID}
    started = time.perf_counter()
    candidates = [dict(zip(GRID, values)) for values in itertools.product(*GRID.values())]
    scored = sorted(((score(p, args.episodes), sum(p[k] != defaults[k] for k in GRID), i, p) for i, p in enumerate(candidates)))
    best_score, _, _, best = scored[0]
    default_score = score(defaults, args.episodes)
    noise = 2 * 100 * np.sqrt(0.25 / args.episodes) / SUCCESS_TOLERANCE
    chosen = defaults if default_score <= 1.0 and default_score - best_score <= noise else best
    print(
        f"## Grid search results\n\n{len(candidates)} candidates x 3 configurations x {args.episodes} validation episodes of greedy "
        f"({time.perf_counter() - started:.0f} s). Score: worst deviation from the paper in tolerance units "
        f"(1.0 = 5 points of success or 8 steps); ties go to fewer changes from the current defaults.\n"
    )
    print("| rank | A_w | A_d | A_c | A_r | A_s | score |\n|---|---|---|---|---|---|---|")
    for rank, (s, _, _, p) in enumerate(scored[:10], start=1):
        print(f"| {rank} | {p['a_w']} | {p['a_d']} | {p['a_c']} | {p['a_r']} | {p['a_s']} | {s:.3f} |")
    print(
        f"\nCurrent defaults {defaults}: score {default_score:.3f}; best candidate {best_score:.3f}; "
        f"sampling noise {noise:.3f}. Chosen: {'the current defaults' if chosen is defaults else chosen}.\n"
    )
    print(
        f"## Calibrated plume parameters against the paper\n\n{args.episodes} test episodes per configuration with\n\n"
        f"```\n{chosen}\n```\n"
    )
    print("| config | policy | success % paper | ours | steps paper | ours | reward paper | ours | within tolerance |")
    print("|---|---|---|---|---|---|---|---|---|")
    for config in CONFIGS:
        for policy in ("random", "greedy"):
            result = run(policy, chosen, config, args.episodes, "test")
            success, steps, reward = paper_row(policy, config)
            ok = (
                abs(100 * result.success_rate - success) <= SUCCESS_TOLERANCE
                and abs(result.steps_mean - steps) <= STEPS_TOLERANCE
            )
            print(
                f"| {config} | {policy} | {success:g} | {100 * result.success_rate:.1f} | {steps:g} | {result.steps_mean:.1f} | "
                f"{reward:g} | {result.reward_mean:.1f} | {'yes' if ok else 'NO'} |"
            )


if __name__ == "__main__":
    main()
