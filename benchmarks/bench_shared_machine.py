"""Training's update rate on a machine it shares: `plumeseek train` (the fast recipe on
all_random) alone, and beside one CPU-bound process (a busy loop), for each thread setting:
--threads 1 and 2, OpenMP's passive wait policy (OMP_WAIT_POLICY=PASSIVE), and one inter-op
thread, and libgomp's spin count before a waiting thread sleeps (GOMP_SPINCOUNT). The rate is read from the run's metrics (updates over the seconds between the first and
the last update), so start-up and the final check do not count. Each setting runs alone and
busy one after the other, so the ratio of the two holds on a noisy machine.

    python benchmarks/bench_shared_machine.py --updates 400
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# name: (threads, extra environment, Python run before the trainer starts); the busy process
# starts before the trainer, so the default sees it when it counts the free cores.
SETTINGS = {
    "the default (--threads 0: the free cores)": (0, {}, ""),
    "--threads 1": (1, {}, ""),
    "--threads 2": (2, {}, ""),
    "--threads 2, OMP_WAIT_POLICY=PASSIVE": (2, {"OMP_WAIT_POLICY": "PASSIVE"}, ""),
    "--threads 2, one inter-op thread": (2, {}, "import torch; torch.set_num_interop_threads(1)"),
    "--threads 2, GOMP_SPINCOUNT=10000": (2, {"GOMP_SPINCOUNT": "10000"}, ""),
    "--threads 2, GOMP_SPINCOUNT=1000": (2, {"GOMP_SPINCOUNT": "1000"}, ""),
}


def rate(run: Path) -> float:
    with open(run / "metrics.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["updates"]) > 0]
    first, last = rows[0], rows[-1]
    return (int(last["updates"]) - int(first["updates"])) / (float(last["wall_seconds"]) - float(first["wall_seconds"]))


def train_rate(threads: int, env: dict, prelude: str, updates: int, busy: bool) -> float:
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
    try:
        with tempfile.TemporaryDirectory() as folder:
            argv = [
                "train",
                "--config",
                "all_random",
                "--updates",
                str(updates),
                "--eval-updates",
                str(10 * updates),
                "--checkpoint-updates",
                str(10 * updates),
                "--eval-episodes",
                "20",
                "--threads",
                str(threads),
                "--quiet",
                "--out",
                f"{folder}/run",
            ]
            code = f"{prelude}\nfrom plumeseek.cli import main\nmain({argv!r})"
            subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, check=True, stdout=subprocess.DEVNULL)
            return rate(Path(folder) / "run")
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--updates", type=int, default=400)
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    args = parser.parse_args()
    print(f"{'setting':<40} {'alone upd/s':>12} {'busy upd/s':>11} {'slowdown':>9}")
    rows = []
    for name in args.settings:
        threads, env, prelude = SETTINGS[name]
        alone = train_rate(threads, env, prelude, args.updates, busy=False)
        busy = train_rate(threads, env, prelude, args.updates, busy=True)
        rows.append({"setting": name, "alone": round(alone, 2), "busy": round(busy, 2), "slowdown": round(alone / busy, 2)})
        print(f"{name:<40} {alone:>12.1f} {busy:>11.1f} {alone / busy:>8.2f}x", flush=True)
    print(json.dumps({"updates": args.updates, "cores": os.cpu_count(), "rows": rows}))


if __name__ == "__main__":
    main()
