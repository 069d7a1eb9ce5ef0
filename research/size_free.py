"""One size-free learner (`--view egocentric`) trained on a mixture of grid sizes, and its test
table against the searchers on every size: the paper's three 10 x 10 worlds, the site presets
and the hall and warehouse at 80 x 80.

    python research/size_free.py run --seed 0     # trains seed 0, or resumes it from its checkpoint
    python research/size_free.py table            # plays the test episodes, writes research/size-free/
    python research/size_free.py ship             # exports the chosen seed to models/size_free/ with its card
    plumeseek revisit-penalty models/size_free/policy.onnx --episodes 500   # its revisit rule, on validation
    python research/size_free.py card             # the table again, with the shipped file's rule, into its card

Runs live outside the work tree (--runs, default ~/plumeseek-runs/sizefree/seedS); `table` keeps
every policy's per-episode outcomes in research/size-free/outcomes/, so a later seed plays only
its own episodes, and a seed whose run is gone keeps its row from them (table.json names the
seeds). The seed shipped is the one whose kept check has the best mean validation return; the
test episodes never choose anything. The table's last learner column is the shipped file deciding
with the revisit rule its metadata records.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "size-free"
RUNS = Path.home() / "plumeseek-runs" / "sizefree"
# The recipe: the anneal of the shipped all_random learner (teacher weight 10 -> 1 over updates
# 3,000-9,000) on six worlds of 10 x 10 to 40 x 40, with 300 validation episodes per world, to
# 12,000 updates (three seeds side by side on the 2-core machine in about an hour).
MIX = ["no_walls", "fixed_start", "room", "hall", "warehouse"]
TRAIN = [
    "train",
    "--config",
    "all_random",
    "--mix",
    *MIX,
    "--observation",
    "belief",
    "--view",
    "egocentric",
    "--updates",
    "12000",
    "--eval-updates",
    "3000",
    "--eval-episodes",
    "300",
    "--checkpoint-updates",
    "2000",
    "--teacher-weight-end",
    "1",
    "--teacher-anneal-start",
    "3000",
    "--teacher-anneal-updates",
    "6000",
    "--threads",
    "1",
    "--quiet",
]
# The test table's worlds by their grid; the 80 x 80 ones and the ROS map were never trained on.
ROOT = Path(__file__).resolve().parents[1]
WORLDS = {
    "10 x 10": ["all_random", "no_walls", "fixed_start"],
    "20 x 20": ["room"],
    "40 x 40": ["hall", "warehouse"],
    "80 x 80": ["hall@80", "warehouse@80"],
    "ROS map": ["examples/site.toml", "examples/site-fine.toml"],
}
BASELINES = ["space_aware_infotaxis", "infotaxis", "oracle"]
REFERENCE = "space_aware_infotaxis"
SHIPPED = ROOT / "models" / "size_free" / "policy.onnx"


def run(seed: int, runs: Path) -> int:
    from plumeseek.cli import main

    out = runs / f"seed{seed}"
    if (out / "summary.json").exists():
        print(f"{out} is finished (summary.json): nothing to do")
        return 0
    if (out / "checkpoint.pt").exists():
        return main(["train", "--resume", str(out)])
    return main(TRAIN + ["--seed", str(seed), "--out", str(out)])


def outcomes(policy: str, name: str, world: str, episodes: int) -> dict:
    """The first `episodes` test episodes of `world` played by `policy`: steps and successes per
    episode, kept in outcomes/ under `name` (played again only where it holds fewer episodes)."""
    from plumeseek.evaluation import evaluate
    from plumeseek.worlds import load_world

    path = HERE / "outcomes" / f"{name}--{Path(world).stem}.json"
    if path.exists():
        kept = json.loads(path.read_text())
        if kept["episodes"] >= episodes:  # the test episodes of a count are the first of a larger one
            return {**kept, "episodes": episodes, "steps": kept["steps"][:episodes], "successes": kept["successes"][:episodes]}
    result = evaluate(policy, load_world(ROOT / world) if world.endswith(".toml") else world, episodes=episodes, seed=0)
    kept = {
        "policy": name,
        "world": world,
        "episodes": episodes,
        "steps": result.steps.astype(int).tolist(),
        "successes": result.successes.astype(int).tolist(),
        "wall_seconds": round(result.wall_seconds, 1),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(kept))
    print(f"{name} on {world}: {100 * np.mean(kept['successes']):.1f} % / {np.mean(kept['steps']):.2f} steps", flush=True)
    return kept


def summary(played: dict, reference: dict) -> dict:
    """Success rate, mean steps, and the steps paired with the reference's on the same episodes."""
    from plumeseek.stats import paired_difference

    steps = np.array(played["steps"])
    return {
        "success": float(np.mean(played["successes"])),
        "steps": float(steps.mean()),
        "paired": None if played is reference else paired_difference(steps, np.array(reference["steps"])),
    }


def seeds_found(runs: Path) -> tuple[list[tuple[int, Path]], int]:
    """(seed, policy.pt) of every finished run, and the seed whose kept check has the best mean
    validation return; where no run is left, the seeds and the choice table.json records (their
    outcomes are kept)."""
    found = []
    for summary in sorted(runs.glob("seed*/summary.json")):
        counters = json.loads(summary.read_text())["counters"]
        found.append((int(summary.parent.name[4:]), summary.parent / "policy.pt", counters["best"]["reward_mean"]))
    if found:
        return [(seed, policy) for seed, policy, _ in found], max(found, key=lambda s: s[2])[0]
    if not (HERE / "table.json").exists():
        raise SystemExit(f"no finished run under {runs}: train one with  python research/size_free.py run --seed 0")
    record = json.loads((HERE / "table.json").read_text())
    return [(seed, runs / f"seed{seed}" / "policy.pt") for seed in record["seeds"]], record["chosen"]


def shipped_rule() -> str:
    from plumeseek_runtime import OnnxPolicy

    metadata = OnnxPolicy(SHIPPED).metadata
    return f"penalty {float(metadata['revisit_penalty']):g}, escape {int(metadata['escape_visits'])}"


def table(runs: Path, episodes: int, episodes_80: int) -> str:
    from plumeseek.stats import bootstrap, interval_text

    seeds, chosen = seeds_found(runs)
    rule = shipped_rule()
    lines = [
        f"Test episodes of seed 0 ({episodes} per world, {episodes_80} at 80 x 80), the same for every policy. "
        f"Learner: seeds {', '.join(str(s) for s, _ in seeds)}, each its kept check (greedy); the mean over seeds with its "
        f"95 % bootstrap interval; seed {chosen} has the best mean validation return and is shipped. Shipped file: "
        f"seed {chosen} deciding with its revisit rule ({rule}, chosen on the validation episodes of its six training "
        "worlds). Paired: steps minus space-aware infotaxis's on the same episodes (mean, standard error).",
        "",
        "| grid | world | learner success % | learner steps | paired vs SAI | "
        f"seed {chosen}: success / steps / paired | shipped file ({rule}) | SAI | infotaxis | oracle |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    record = {"seeds": [s for s, _ in seeds], "chosen": chosen, "shipped_rule": rule, "worlds": {}}
    for grid, worlds in WORLDS.items():
        count = episodes_80 if grid == "80 x 80" else episodes
        for world in worlds:
            played = {name: outcomes(name, name, world, count) for name in BASELINES}
            for seed, policy in seeds:
                played[f"seed{seed}"] = outcomes(str(policy), f"sizefree-seed{seed}", world, count)
            played["shipped"] = outcomes(
                str(SHIPPED), f"sizefree-shipped-{rule.replace(', ', '-').replace(' ', '')}", world, count
            )
            each = {name: summary(played[name], played[REFERENCE]) for name in played}
            learners = [each[f"seed{s}"] for s, _ in seeds]
            success = bootstrap([r["success"] for r in learners])
            steps = bootstrap([r["steps"] for r in learners])
            paired = bootstrap([r["paired"]["mean"] for r in learners])
            pick = each[f"seed{chosen}"]

            def short(r):
                return f"{100 * r['success']:.1f} / {r['steps']:.2f}"

            lines.append(
                f"| {grid} | {world} | {interval_text(success, 100)} | {interval_text(steps, digits=2)} | "
                f"{interval_text(paired, digits=2)} | {short(pick)} / {pick['paired']['mean']:+.2f} "
                f"({pick['paired']['standard_error']:.2f}) | {short(each['shipped'])} / {each['shipped']['paired']['mean']:+.2f} "
                f"({each['shipped']['paired']['standard_error']:.2f}) | {short(each[REFERENCE])} | {short(each['infotaxis'])} "
                f"(paired {each['infotaxis']['paired']['mean']:+.2f}) | {each['oracle']['steps']:.2f} |"
            )
            record["worlds"][world] = {"grid": grid, "episodes": count, "policies": each}
    HERE.mkdir(exist_ok=True)
    (HERE / "table.json").write_text(json.dumps(record, indent=1))
    text = "\n".join(lines) + "\n"
    (HERE / "table.md").write_text(text)
    return text


def ship(runs: Path) -> Path:
    """models/size_free/: the chosen seed's policy.onnx (checked against PyTorch on the way) and
    report.md, its card: what it is, the command that trains it, and the test table."""
    from plumeseek.cli import main

    record = json.loads((HERE / "table.json").read_text())
    SHIPPED.parent.mkdir(parents=True, exist_ok=True)
    if main(["export", str(runs / f"seed{record['chosen']}"), "-o", str(SHIPPED)]) != 0:
        raise SystemExit("the export failed")
    return card()


def card() -> Path:
    """models/size_free/report.md from the table, for the file as it is shipped."""
    record = json.loads((HERE / "table.json").read_text())
    command = " ".join(["plumeseek", *TRAIN[:-1], "--seed", str(record["chosen"])])
    lines = [
        "# Shipped policy: one size-free learner for every map (`size_free`)",
        "",
        "A belief learner that reads the robot-centred view of `plumeseek_runtime.egocentric` (`--view egocentric`),",
        "so the one file runs on any grid of 8 to 83 cells a side, square or not, with any walls (`docs/deploy.md`,",
        f'"One policy for every map"). Trained on {", ".join(["all_random", *MIX])} at once.',
        f"Seed {record['chosen']} of seeds {', '.join(map(str, record['seeds']))}, chosen on the best mean validation return.",
        f"It decides with the revisit rule its metadata records ({shipped_rule()}; `docs/deploy.md`), chosen on 500",
        "validation episodes of each training world with `plumeseek revisit-penalty models/size_free/policy.onnx --episodes 500`.",
        "",
        "Trained with (one thread; `python research/size_free.py run --seed S` runs or resumes it):",
        "",
        f"    {command}",
        "",
        "## Test episodes",
        "",
        (HERE / "table.md").read_text().rstrip(),
        "",
        "Regenerate the table with `python research/size_free.py table` (docs/results.md).",
        "",
    ]
    (SHIPPED.parent / "report.md").write_text("\n".join(lines))
    return SHIPPED.parent


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=("run", "table", "ship", "card"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--runs", type=Path, default=RUNS)
    parser.add_argument("--episodes", type=int, default=1000, help="test episodes per world")
    parser.add_argument("--episodes-80", type=int, default=200, help="test episodes per 80 x 80 world")
    args = parser.parse_args()
    if args.action == "run":
        sys.exit(run(args.seed, args.runs))
    if args.action in ("ship", "card"):
        print(f"wrote {ship(args.runs) if args.action == 'ship' else card()}")
        sys.exit(0)
    print(table(args.runs, args.episodes, args.episodes_80))
