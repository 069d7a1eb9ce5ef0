"""What running a training through `plumeseek sweep` costs beside running it bare: a one-trial
sweep (a local Ray started and stopped, the trial run by Tune, then its test episodes) against
the same training and test episodes without Ray, each in a fresh Python process so both pay the
same imports. Prints both wall-clock times, the seconds the training itself took in each, and the
sweep's overhead ratio.

    python benchmarks/bench_sweep.py                      # 2000 updates of the fast preset, 2 threads
    python benchmarks/bench_sweep.py --updates 50 --episodes 50   # a quick check that it runs
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import plumeseek

# The bare run: what `plumeseek train` then `plumeseek evaluate` do, without Ray.
BARE = """
import json, sys
from plumeseek.evaluation import evaluate
from plumeseek.train import recipe_config, train
a = json.loads(sys.argv[1])
cfg = recipe_config("fast", config=a["config"], seed=0, updates=a["updates"], threads=a["threads"])
run = train(cfg, a["out"], progress=False)
evaluate(run / "policy.pt", cfg.env_config(), episodes=a["episodes"], seed=0)
"""

SWEEP = """
import json, sys
from plumeseek.sweep import sweep
a = json.loads(sys.argv[1])
summary = sweep([a["config"]], [0], {}, a["updates"], a["out"], cpus_per_trial=a["threads"], episodes=a["episodes"])
sys.exit(summary["trials"][0]["error"])  # None: success
"""


def timed(program: str, arguments: dict) -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", program, json.dumps(arguments)], check=True)
    return time.perf_counter() - started


def training_seconds(run_dir: Path) -> float:
    return json.loads((run_dir / "summary.json").read_text())["counters"]["wall_seconds"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="no_walls", choices=plumeseek.EnvConfig.preset_names())
    parser.add_argument("--updates", type=int, default=2000)
    parser.add_argument("--threads", type=int, default=2, help="torch threads of the bare run, CPUs (and threads) of the trial")
    parser.add_argument("--episodes", type=int, default=1000, help="test episodes, in both")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        shared = {"config": args.config, "updates": args.updates, "threads": args.threads, "episodes": args.episodes}
        bare = timed(BARE, {**shared, "out": str(folder / "bare")})
        swept = timed(SWEEP, {**shared, "out": str(folder / "sweep")})
        bare_training = training_seconds(folder / "bare")
        (trial,) = json.loads((folder / "sweep" / "summary.json").read_text())["trials"]
        sweep_training = training_seconds(Path(trial["run_dir"]))
    print(f"{args.config}, fast preset, {args.updates} updates, {args.threads} threads, {args.episodes} test episodes")
    print(f"bare train + test : {bare:7.1f} s  (training {bare_training:.1f} s)")
    print(f"one-trial sweep   : {swept:7.1f} s  (training {sweep_training:.1f} s)")
    print(f"overhead          : {swept - bare:7.1f} s, ratio {swept / bare:.2f}")


if __name__ == "__main__":
    main()
