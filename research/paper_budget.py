"""The paper's recipe run to the paper's budget (Table I: no_walls, 30,000 episodes, one update
per step, rewards alone), one seed at one thread, resumed across sessions.

    python research/paper_budget.py run      # starts the run, or resumes it from its checkpoint
    python research/paper_budget.py record   # copies its curve into research/paper-budget/
    python research/paper_budget.py probe mask   # the recipe with one change, one seed, to PROBE_UPDATES
    python research/paper_budget.py probes       # the probes' validation checks beside the runs', probes.md

The run directory lives outside the work tree (--out, default ~/plumeseek-runs/paper-no_walls-seed0)
so that a fresh checkout of the repository leaves it alone; what `record` writes is committed.
research/paper-budget/first-run/ keeps the curve of a first run of the same command whose
checkpoint was lost with its machine; the figure draws it beside this one's.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent / "paper-budget"
FIRST_RUN = HERE / "first-run"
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
# The candidates the issue names for a gap to the paper's 99 %, each the recipe with one change,
# run to the first validation check (20,000 updates, about 40 minutes of one core) and compared
# with the runs' own check there.
PROBE_UPDATES = 20_000
PROBES = {
    "mask": ["--mask-illegal"],  # moves into known walls or off the grid masked
    "stored_state": ["--sequence-state", "stored", "--burn-in", "3"],  # R2D2's stored LSTM state, not zeros
    "reward_tenth": ["--set", "reward_success=2", "--set", "reward_failure=-1", "--set", "reward_step=-0.05"],
    "release_x2": ["--set", "a_s=2"],  # a plume twice as strong: readings further from the source
}
PROBE_RUNS = Path.home() / "plumeseek-runs" / "paper-probes"


def run(out: Path) -> int:
    from plumeseek.cli import main

    if (out / "summary.json").exists():
        print(f"{out} is finished (summary.json): nothing to do")
        return 0
    if (out / "config.json").exists():
        return main(["train", "--resume", str(out)])
    return main(TRAIN + ["--out", str(out)])


def probe(name: str, runs: Path) -> int:
    """One probe: the run's command with PROBES[name], to PROBE_UPDATES, or its resumption."""
    from plumeseek.cli import main

    out = runs / name
    if (out / "summary.json").exists():
        print(f"{out} is finished (summary.json): nothing to do")
        return 0
    if (out / "config.json").exists():
        return main(["train", "--resume", str(out)])
    return main(TRAIN + PROBES[name] + ["--updates", str(PROBE_UPDATES), "--quiet", "--out", str(out)])


def probes(runs: Path) -> str:
    """probes.md: each run's and each finished probe's validation check at PROBE_UPDATES (success,
    mean steps, and the share of its episodes that ended against a wall), with the kept policy's."""
    from plumeseek.evaluation import evaluate

    rows = [("recipe (this run)", DEFAULT_RUN), ("recipe (first run)", None)] + [(name, runs / name) for name in PROBES]
    lines = [
        f"The paper's recipe on no_walls, seed 0, one thread, at its validation check of update {PROBE_UPDATES:,} "
        "(2000 validation episodes); each probe changes one setting. Crashes: episodes ended by a move into a wall or "
        "off the grid, played again by the check's policy.pt on the same validation episodes.",
        "",
        "| run | change | success % | mean steps | crashes % |",
        "|---|---|---|---|---|",
    ]
    for name, folder in rows:
        path = (FIRST_RUN if folder is None else folder) / "validation.csv"
        if not path.exists():
            continue
        with open(path, newline="") as f:
            checks = list(csv.DictReader(f))
        check = next((r for r in checks if int(r["updates"]) == PROBE_UPDATES), None)
        if check is None:
            continue
        crashes = "-"  # the first run's policy.pt is gone with its machine
        if folder is not None and len(checks) == 1:  # policy.pt is that check's
            played = evaluate(str(folder / "policy.pt"), "no_walls", episodes=2000, seed=0, stream="validation")
            crashes = f"{100 * played.crash_rate:.1f}"
        change = " ".join(PROBES.get(name, ["-"]))
        lines.append(
            f"| {name} | `{change}` | {100 * float(check['success_rate']):.1f} | {float(check['steps_mean']):.1f} | {crashes} |"
        )
    text = "\n".join(lines) + "\n"
    (HERE / "probes.md").write_text(text)
    return text


def record(out: Path) -> None:
    """validation.csv as the run wrote it; progress.csv, the training episodes in windows of
    WINDOW (success and mean steps, the updates and epsilon at the window's end); curve.png."""
    HERE.mkdir(exist_ok=True)
    if (out / "validation.csv").exists():  # written at the first validation check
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

    def read(path: Path):
        return np.atleast_1d(np.genfromtxt(path, delimiter=",", names=True)) if path.exists() else np.array([])

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4))
    for ax, key, label in ((left, "success_rate", "success (%)"), (right, "steps_mean", "mean steps")):
        scale = 100 if key == "success_rate" else 1
        for folder, name, alpha in ((FIRST_RUN, "first run", 0.4), (HERE, "this run", 1.0)):
            progress, validation = read(folder / "progress.csv"), read(folder / "validation.csv")
            if progress.size:
                ax.plot(progress["episode"], scale * progress[key], color="C0", alpha=alpha,
                        label=f"{name}: training episodes ({WINDOW}-episode windows)")  # fmt: skip
            if validation.size:
                ax.plot(validation["episode"], scale * validation[key], "o-", color="C2", alpha=alpha,
                        label=f"{name}: validation check (2000 episodes)")  # fmt: skip
        ax.set_xlabel("training episode")
        ax.set_ylabel(label)
        ax.set_xlim(0, 30_000)
        ax.grid(alpha=0.3)
        ax.legend(loc="center right", fontsize=7)
    left.axhline(99, color="C3", linestyle="--", linewidth=1)
    left.text(300, 96, "paper: 99 %", color="C3")
    left.set_ylim(0, 101)
    fig.suptitle("--recipe paper on no_walls from rewards alone, seed 0, one thread")
    fig.tight_layout()
    fig.savefig(HERE / "curve.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=("run", "record", "probe", "probes"))
    parser.add_argument("name", nargs="?", choices=tuple(PROBES), help="the probe (with probe)")
    parser.add_argument("--out", type=Path, default=DEFAULT_RUN)
    parser.add_argument("--probe-runs", type=Path, default=PROBE_RUNS)
    args = parser.parse_args()
    if args.action == "run":
        sys.exit(run(args.out))
    if args.action == "probe":
        if args.name is None:
            parser.error(f"probe needs a name: one of {', '.join(PROBES)}")
        sys.exit(probe(args.name, args.probe_runs))
    if args.action == "probes":
        print(probes(args.probe_runs))
        sys.exit(0)
    record(args.out)
