"""A policy.onnx on 1000 validation episodes of each world it was trained on (its metadata's),
deciding with the rule its metadata records: success, steps and return per world, and their mean
return (the criterion the trainer keeps a mixture's check by), to choose between files on more
validation episodes than a training check plays. Never test episodes.

    python research/probes/validation_rows.py models/size_free/policy.onnx --json rows.json
"""

from __future__ import annotations

import argparse
import json

from plumeseek.evaluation import evaluate
from plumeseek.revisit_rule import training_worlds
from plumeseek_runtime import OnnxPolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy", help="a policy.onnx")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--json", help="also write the rows, with every episode's steps, to this file")
    args = parser.parse_args()
    rows = {}
    for world, config in training_worlds(OnnxPolicy(args.policy)).items():
        result = evaluate(args.policy, config, episodes=args.episodes, seed=0, stream="validation", other_world=True)
        rows[world] = {
            "success": result.success_rate,
            "steps": result.steps_mean,
            "return": result.reward_mean,
            "episode_steps": result.steps.astype(int).tolist(),
        }
        print(
            f"{world}: {100 * result.success_rate:.1f} % / {result.steps_mean:.2f} steps, return {result.reward_mean:.2f}",
            flush=True,
        )
    print(f"mean return over the worlds: {sum(row['return'] for row in rows.values()) / len(rows):.2f}")
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"policy": args.policy, "episodes": args.episodes, "worlds": rows}, out)


if __name__ == "__main__":
    main()
