"""The paper's recipe run to the paper's budget (Table I: no_walls, 30,000 episodes, one update
per step, rewards alone), one seed at one thread, resumed across sessions.

    python research/paper_budget.py run      # starts the run, or resumes it from its checkpoint
    python research/paper_budget.py record   # copies its curve into research/paper-budget/

The run directory lives outside the work tree (--out, default ~/plumeseek-runs/paper-no_walls-seed0)
so that a fresh checkout of the repository leaves it alone; what `record` writes is committed.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent / "paper-budget"
DEFAULT_RUN = Path.home() / "plumeseek-runs" / "paper-no_walls-seed0"
# The command; checkpoints every 2,000 updates (about 4 minutes here) instead of the
# preset's 20,000, since a session's processes end when it stops.
TRAIN = [
    "train",
    "--config",
    "no_walls",
    "--recipe",
    "paper",
    "--teacher",
    "none",
    "--threads",
    "1",
    "--seed",
    "0",
    "--checkpoint-updates",
    "2000",
]
WINDOW = 500  # training episodes per row of progress.csv


def run(out: Path) -> int:
    from plumeseek.cli import main

    if (out / "summary.json").exists():
        print(f"{out} is finished (summary.json): nothing to do")
        return 0
    if (out / "config.json").exists():
        return main(["train", "--resume", str(out)])
    return main(TRAIN + ["--out", str(out)])


def record(out: Path) -> None:
    """validation.csv as the run wrote it; progress.csv, the training episodes in windows of
    WINDOW (success and mean steps, the updates and epsilon at the window's end); curve.png."""
    HERE.mkdir(exist_ok=True)
    shutil.copyfile(out / "validation.csv", HERE / "validation.csv")
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    progress = []
    for start in range(0, len(rows) - WINDOW + 1, WINDOW):
        window = rows[start : start + WINDOW]
        progress.append(
            {
                "episode": window[-1]["episode"],
                "updates": window[-1]["updates"],
                "epsilon": window[-1]["epsilon"],
                "success_rate": round(sum(int(r["success"]) for r in window) / WINDOW, 4),
                "steps_mean": round(sum(int(r["steps"]) for r in window) / WINDOW, 2),
            }
        )
    with open(HERE / "progress.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["episode", "updates", "epsilon", "success_rate", "steps_mean"])
        writer.writeheader()
        writer.writerows(progress)
    plot()


def plot() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    validation = np.atleast_1d(np.genfromtxt(HERE / "validation.csv", delimiter=",", names=True))
    progress = np.atleast_1d(np.genfromtxt(HERE / "progress.csv", delimiter=",", names=True))
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4))
    for ax, key, label in ((left, "success_rate", "success (%)"), (right, "steps_mean", "mean steps")):
        scale = 100 if key == "success_rate" else 1
        if progress.size:
            ax.plot(progress["episode"], scale * progress[key], color="C0", label=f"training episodes ({WINDOW}-episode windows)")
        if validation.size:
            ax.plot(validation["episode"], scale * validation[key], "o-", color="C2", label="validation check (2000 episodes)")
        ax.set_xlabel("training episode")
        ax.set_ylabel(label)
        ax.set_xlim(0, 30_000)
        ax.grid(alpha=0.3)
        ax.legend(loc="center right")
    left.axhline(99, color="C3", linestyle="--", linewidth=1)
    left.text(300, 96, "paper: 99 %", color="C3")
    left.set_ylim(0, 101)
    fig.suptitle("--recipe paper on no_walls from rewards alone, seed 0, one thread")
    fig.tight_layout()
    fig.savefig(HERE / "curve.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=("run", "record"))
    parser.add_argument("--out", type=Path, default=DEFAULT_RUN)
    args = parser.parse_args()
    if args.action == "run":
        sys.exit(run(args.out))
    record(args.out)
