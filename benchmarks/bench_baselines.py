"""Wall time of 1000 seeded test episodes per C++ baseline and configuration (one core).

python benchmarks/bench_baselines.py                                       # the paper's three presets
python benchmarks/bench_baselines.py --configs warehouse hall@80 --episodes 100 --policies space_aware_infotaxis sweep_infotaxis
"""

from __future__ import annotations

import argparse

import plumeseek
from plumeseek.evaluation import BASELINES, evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--configs", nargs="+", default=list(plumeseek.PRESETS), help="presets, or PRESET@N")
    parser.add_argument("--policies", nargs="+", default=list(BASELINES), choices=BASELINES)
    args = parser.parse_args()
    print(f"plumeseek {plumeseek.__version__}: {args.episodes} test episodes (seed 0) per row")
    print(f"{'config':12} {'policy':22} {'seconds':>8} {'ms/decision':>12} {'success %':>10} {'steps':>6}")
    for config in args.configs:
        for policy in args.policies:
            result = evaluate(policy, config, episodes=args.episodes, seed=0)
            per_decision = 1000 * result.wall_seconds / result.steps.sum()
            print(
                f"{config:12} {policy:22} {result.wall_seconds:>8.3f} {per_decision:>12.4f} "
                f"{100 * result.success_rate:>10.1f} {result.steps_mean:>6.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
