"""A training run killed with SIGKILL at random moments, again and again, always resumes, never
leaves a partial policy.pt, checkpoint.pt or CSV file, and ends with the weights of the run that
was never killed.

    python benchmarks/kill_loop.py --kills 24 --seed 0

Each round starts (or resumes) `plumeseek train` in a subprocess and kills it after a random delay
drawn from --seed, so kills land before the first checkpoint, during checkpoint and policy writes,
during validation and between steps. Prints one JSON object (docs/reliability.md records it).
"""

from __future__ import annotations

import argparse
import csv
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from plumeseek import torch_files
from plumeseek.policy_files import load_policy_file

SETTINGS = [
    "--config",
    "no_walls",
    "--height",
    "6",
    "--width",
    "6",
    "--num-envs",
    "8",
    "--batch-size",
    "8",
    "--learning-starts",
    "200",
    "--replay-ratio",
    "0.5",
    "--warmup-episodes",
    "20",
    "--eval-episodes",
    "30",
    "--replay-size",
    "5000",
    "--threads",
    "1",
    "--updates",
    "2000",
    "--eval-updates",
    "150",
    "--checkpoint-updates",
    "100",
    "--quiet",
]


def plumeseek(*args: str) -> list[str]:
    return [sys.executable, "-m", "plumeseek", *args]


def check_whole(run: Path) -> None:
    """Raises if the run directory holds a partial policy.pt, checkpoint.pt or CSV file."""
    if (run / "policy.pt").exists():
        load_policy_file(run / "policy.pt")
    if (run / "checkpoint.pt").exists():
        torch_files.load(run / "checkpoint.pt", "checkpoint")["online"]
    for name in ("metrics.csv", "validation.csv"):
        with open(run / name, newline="") as f:
            for row in csv.DictReader(f):
                if None in row or None in row.values():
                    raise AssertionError(f"{name}: a cut row {row}")
                [float(v) for v in row.values() if v != ""]


def same_weights(a: Path, b: Path) -> bool:
    pa, pb = (torch_files.load(r / "policy.pt", "checkpoint")["state_dict"] for r in (a, b))
    ca, cb = (torch_files.load(r / "checkpoint.pt", "checkpoint")["online"] for r in (a, b))
    return all(torch.equal(pa[k], pb[k]) for k in pa) and all(torch.equal(ca[k], cb[k]) for k in ca)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=24)
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill delays")
    parser.add_argument("--max-delay", type=float, default=6.0, help="seconds: each kill comes after a delay in 0..max-delay")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        reference, run = Path(tmp) / "uninterrupted", Path(tmp) / "killed"
        subprocess.run(plumeseek("train", *SETTINGS, "--out", str(reference)), check=True, capture_output=True)
        kills, before_first_checkpoint, before_config, finished_early = 0, 0, 0, 0
        while kills < args.kills:
            if run.exists() and not (run / "config.json").exists():
                before_config += 1  # killed before it wrote its settings: it never started, start it
                subprocess.run(["rm", "-rf", str(run)], check=True)
            argv = (
                plumeseek("train", "--resume", str(run), "--quiet")
                if run.exists()
                else plumeseek("train", *SETTINGS, "--out", str(run))
            )
            process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            try:
                process.wait(timeout=rng.uniform(0.0, args.max_delay))
            except subprocess.TimeoutExpired:
                before_first_checkpoint += not (run / "checkpoint.pt").exists()
                process.send_signal(signal.SIGKILL)
                process.wait()
                kills += 1
                check_whole(run)
                continue
            if process.returncode != 0:
                raise AssertionError(f"the run failed instead of resuming: {process.stderr.read()[-2000:]}")
            finished_early += 1  # it finished before the kill came: start the killed run over
            subprocess.run(["rm", "-rf", str(run)], check=True)
        final = subprocess.run(plumeseek("train", "--resume", str(run), "--quiet"), capture_output=True, text=True)
        if final.returncode != 0:
            raise AssertionError(final.stderr[-2000:])
        check_whole(run)
        resumes = json.loads((run / "summary.json").read_text())["counters"]["resumes"]
        result = {
            "kills": kills,
            "killed_before_writing_config_json": before_config,
            "killed_before_first_checkpoint": before_first_checkpoint,
            "runs_finished_before_their_kill": finished_early,
            "resumes_of_the_final_run": resumes,
            "same_weights_as_uninterrupted": same_weights(reference, run),
            "wall_seconds": round(time.perf_counter() - started, 1),
        }
    print(json.dumps(result))
    return 0 if result["same_weights_as_uninterrupted"] else 1


if __name__ == "__main__":
    sys.exit(main())
