"""A finished run's last check as a run directory of its own, so that a probe can play the
network the run ended with beside the one its validation kept.

The trainer keeps one policy.pt, the check of the best mean validation return over the
mixture's worlds. Over worlds whose returns differ in scale (-10 at 10 x 10, -200 at 80 x 80) that
mean is decided by the largest worlds, and another criterion may prefer another check. The run's
checkpoint.pt holds the network at its last update; this writes it to OUT/seedS/policy.pt with
the run's config.json and a summary.json whose kept check is that last one (its validation row
from validation.csv), the layout `research/size_free.py play --runs OUT --seed S` reads.

    python research/probes/last_check.py ~/plumeseek-runs/probe-mix80/seed0 --out ~/plumeseek-runs/probe-mix80-last
    python research/size_free.py play --runs ~/plumeseek-runs/probe-mix80-last --seed 0
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

from plumeseek import torch_files
from plumeseek.model import DRQN, NetworkConfig
from plumeseek.policy_files import save_policy
from plumeseek._core import EnvConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="a finished run directory, RUNS/seedS (its summary.json, checkpoint.pt)")
    parser.add_argument("--out", type=Path, required=True, help="the runs directory to write seedS into")
    args = parser.parse_args()
    summary = json.loads((args.run / "summary.json").read_text())
    checkpoint = torch_files.load(args.run / "checkpoint.pt", "plumeseek checkpoint")
    updates = checkpoint["counters"]["updates"]
    with (args.run / "validation.csv").open() as rows:
        last = [row for row in csv.DictReader(rows) if int(row["updates"]) == updates]
    if not last:
        raise SystemExit(f"{args.run}: no validation check at the checkpoint's update {updates:,}")
    check = {key: (int if key in ("episode", "env_steps", "updates") else float)(value) for key, value in last[0].items()}
    model = DRQN(NetworkConfig.from_dict(checkpoint["network_config"]))
    model.load_state_dict(checkpoint["online"])
    config = json.loads((args.run / "config.json").read_text())
    out = args.out / args.run.name
    out.mkdir(parents=True, exist_ok=True)
    save_policy(out / "policy.pt", model, EnvConfig.from_dict(config["env"]), config["train"], check)
    shutil.copyfile(args.run / "config.json", out / "config.json")
    summary["counters"]["best"] = check
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(
        f"wrote {out}: the network at update {updates:,} (kept by the run: update {checkpoint['counters']['best']['updates']:,})"
    )


if __name__ == "__main__":
    main()
