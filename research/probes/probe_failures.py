"""Where does a policy file fail a search that space-aware infotaxis finds, and how?

A diagnostic behind research/size-free.md ("Why the hall's searches fail"). The file (with the
decision rule its metadata records, as a robot runs it) and space-aware infotaxis (SAI) play the
validation episodes; every episode the file fails is played again alone, by the file and by SAI
(a ReadingSearcher fed every reading, move for move the baseline), and each walk is described:
its steps, the step of its first reading above 0, how many readings above 0 it had, the nearest
it came to the source (walking distance) and when, and how many distinct cells it saw.

    python research/probes/probe_failures.py --config hall --episodes 500 --policy models/size_free/policy.onnx
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import plumeseek
from plumeseek.evaluation import episode_seeds, evaluate
from plumeseek.policy_files import observed_by
from plumeseek.worlds import preset_world
from plumeseek_runtime import OnnxPolicy


def walk_facts(env: plumeseek.Env, next_move) -> dict:
    """Plays env's episode to its end with next_move(env, reading) -> move; what the walk did."""
    readings, distances, cells = [], [], {env.position}
    reading = 0.0
    while not env.done:
        env.step(int(next_move(env, reading)))
        reading = float(env.last_reading)
        readings.append(reading)
        distances.append(env.source_distance())
        cells.add(env.position)
    readings, distances = np.asarray(readings), np.asarray(distances)
    return {
        "steps": len(readings),
        "first_reading": int(np.argmax(readings > 0)) + 1 if (readings > 0).any() else None,
        "readings_above_0": int((readings > 0).sum()),
        "nearest": int(distances.min()),
        "nearest_at": int(distances.argmin()) + 1,
        "cells_seen": len(cells),
    }


def file_walk(policy: OnnxPolicy, config: plumeseek.EnvConfig, seed: int) -> dict:
    env = plumeseek.Env(config)
    env.reset(seed)
    policy.reset(1)
    return walk_facts(env, lambda env, _: np.asarray(policy.act(env.obs[None]))[0])


def sai_walk(config: plumeseek.EnvConfig, seed: int) -> dict:
    env = plumeseek.Env(config)
    env.reset(seed)
    searcher = plumeseek.ReadingSearcher("space_aware_infotaxis")
    searcher.begin(config, env.walls.astype(np.uint8), env.position, env.measured_wind_angle)
    return walk_facts(env, lambda env, reading: searcher.next_move(env.position, reading))


def describe(facts: dict) -> str:
    first = facts["first_reading"] if facts["first_reading"] is not None else "none"
    return (
        f"{facts['steps']} steps, first reading {first}, {facts['readings_above_0']} above 0, "
        f"nearest {facts['nearest']} at step {facts['nearest_at']}, {facts['cells_seen']} cells"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="hall", help="a preset, or PRESET@N")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stream", choices=("test", "validation"), default="validation")
    parser.add_argument("--policy", required=True, help="a policy file (.onnx)")
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args()
    config = preset_world(args.config).env_config()
    policy = OnnxPolicy(args.policy)
    played = observed_by(policy, config)
    outcome = evaluate(policy, played, episodes=args.episodes, seed=args.seed, stream=args.stream)
    reference = evaluate("space_aware_infotaxis", config, episodes=args.episodes, seed=args.seed, stream=args.stream)
    print(
        f"{args.config}, {args.episodes} {args.stream} episodes (seed {args.seed}): {args.policy} "
        f"{100 * outcome.success_rate:.1f} %, SAI {100 * reference.success_rate:.1f} %",
        flush=True,
    )
    seeds = episode_seeds(args.seed, args.episodes, args.stream)
    failed = []
    for i in np.flatnonzero(~np.asarray(outcome.successes, bool)):
        walks = {"file": file_walk(policy, played, int(seeds[i])), "sai": sai_walk(config, int(seeds[i]))}
        if walks["file"]["steps"] != outcome.steps[i] or walks["sai"]["steps"] != reference.steps[i]:
            raise SystemExit(f"episode {i}: the replay took other steps than evaluate()")
        failed.append({"episode": int(i), "sai_found": bool(reference.successes[i]), **walks})
        print(
            f"  episode {i}: file {describe(walks['file'])}\n  {'':>{len(str(i)) + 9}}SAI  {describe(walks['sai'])}", flush=True
        )
    if failed:
        files, sais = [f["file"] for f in failed], [f["sai"] for f in failed]
        print(
            f"{len(failed)} failed: {sum(f['first_reading'] is None for f in files)} without a reading above 0 "
            f"(SAI on the same: {sum(s['first_reading'] is None for s in sais)}); readings above 0, median "
            f"{np.median([f['readings_above_0'] for f in files]):.0f} (SAI {np.median([s['readings_above_0'] for s in sais]):.0f}); "
            f"nearest to the source, median {np.median([f['nearest'] for f in files]):.0f} cells; "
            f"SAI found {sum(f['sai_found'] for f in failed)} of them, in {np.median([s['steps'] for s in sais]):.0f} steps (median)",
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as out:
            json.dump(
                {"args": vars(args), "success": outcome.success_rate, "sai_success": reference.success_rate, "failed": failed},
                out,
                indent=1,
            )


if __name__ == "__main__":
    main()
