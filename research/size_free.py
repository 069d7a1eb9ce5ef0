"""One size-free learner (`--view egocentric`) trained on a mixture of grid sizes, and its test
table against the searchers on every size: the paper's three 10 x 10 worlds, the site presets
and the hall and warehouse at 80 x 80.

    python research/size_free.py run --seed 0     # trains seed 0, resumes it from its checkpoint or to a larger budget
    python research/size_free.py play --seed 0    # its test episodes (seeds play side by side), optional
    python research/size_free.py table            # plays the test episodes, writes research/size-free/
    python research/size_free.py ship             # the chosen seed's export to models/size_free/, with its card
    python research/size_free.py table            # again: the shipped file's column
    python research/size_free.py card             # the table again into its card

Runs live outside the work tree (--runs, default ~/plumeseek-runs/sizefree/seedS); `table` keeps
every policy's per-episode outcomes in research/size-free/outcomes/, so a later seed plays only
its own episodes, and a seed whose run is gone keeps its row from them (table.json names the
seeds). The seed shipped is the one whose kept check has the best mean validation return; the
test episodes never choose anything. Every seed decides with the recipe's revisit rule (RULE),
from its run's export, and the shipped file is the chosen seed's; the outcomes are kept under
each file's digest, so a retrained seed plays its episodes anew.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "size-free"
RUNS = Path.home() / "plumeseek-runs" / "sizefree"
# The recipe: the anneal of the shipped all_random learner (teacher weight 10 -> 1 over updates
# 3,000-9,000) on six worlds of 10 x 10 to 40 x 40, taught by the sweep, with 300 validation
# episodes per world, to 24,000 updates (three seeds side by side on the 2-core machine in about
# an hour each).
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
    "24000",
    "--eval-updates",
    "3000",
    "--eval-episodes",
    "300",
    "--checkpoint-updates",
    "2000",
    "--teacher",
    "sweep_infotaxis",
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
BASELINES = ["space_aware_infotaxis", "sweep_infotaxis", "walk_infotaxis", "infotaxis", "oracle"]
REFERENCE = "space_aware_infotaxis"
SHIPPED = ROOT / "models" / "size_free" / "policy.onnx"
SHIPPED_RUN = HERE / "shipped.json"  # the run `ship` exported: its seed and its policy.pt's digest
# The recipe's revisit rule (penalty, escape_visits), applied to every seed: the one plumeseek
# revisit-penalty chose on its validation episodes for the recipe's first run to be shipped.
RULE = (1.0, 3)


def run(seed: int, runs: Path) -> int:
    from plumeseek.cli import main

    out = runs / f"seed{seed}"
    updates = TRAIN[TRAIN.index("--updates") + 1]
    if (out / "summary.json").exists():
        trained = json.loads((out / "config.json").read_text())["train"]["updates"]
        if trained >= int(updates):
            print(f"{out} is finished at {trained} updates (summary.json): nothing to do")
            return 0
        return main(["train", "--resume", str(out), "--updates", updates])  # a run of a smaller budget goes on
    if (out / "checkpoint.pt").exists():
        return main(["train", "--resume", str(out)])
    return main(TRAIN + ["--seed", str(seed), "--out", str(out)])


def outcomes(policy: str | None, name: str, world: str, episodes: int) -> dict:
    """The first `episodes` test episodes of `world` played by `policy`: steps and successes per
    episode, kept in outcomes/ under `name` (played again only where it holds fewer episodes;
    None: a policy whose file is gone, which only its kept outcomes can give)."""
    from plumeseek.evaluation import evaluate
    from plumeseek.worlds import load_world

    path = HERE / "outcomes" / f"{name}--{Path(world).stem}.json"
    if path.exists():
        kept = json.loads(path.read_text())
        if kept["episodes"] >= episodes:  # the test episodes of a count are the first of a larger one
            return {**kept, "episodes": episodes, "steps": kept["steps"][:episodes], "successes": kept["successes"][:episodes]}
    if policy is None:
        raise SystemExit(f"{path} holds fewer than {episodes} episodes, and the policy {name} is gone")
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


def seeds_found(runs: Path) -> tuple[list[dict], int]:
    """Every finished run: its seed, its policy.pt and the name its outcomes are kept under (its
    digest and the recipe's rule), and the seed whose kept check has the best mean validation
    return; where no run is left, the seeds, names and choice table.json records (their
    outcomes are kept)."""
    found = []
    for summary in sorted(runs.glob("seed*/summary.json")):
        counters = json.loads(summary.read_text())["counters"]
        policy = summary.parent / "policy.pt"
        name = f"sizefree-{digest(policy)}-{slug(rule_text(*RULE))}"
        found.append(({"seed": int(summary.parent.name[4:]), "policy": policy, "name": name}, counters["best"]["reward_mean"]))
    if found:
        return [seed for seed, _ in found], max(found, key=lambda s: s[1])[0]["seed"]
    if not (HERE / "table.json").exists():
        raise SystemExit(f"no finished run under {runs}: train one with  python research/size_free.py run --seed 0")
    record = json.loads((HERE / "table.json").read_text())
    return [{**seed, "policy": None} for seed in record["seeds"]], record["chosen"]


def rule_text(penalty: float, escape: int) -> str:
    return f"penalty {penalty:g}, escape {escape}"


def rule_of(path: Path) -> str:
    """The revisit rule an exported file's metadata records, as the table writes it."""
    from plumeseek_runtime import OnnxPolicy

    metadata = OnnxPolicy(path).metadata
    return rule_text(float(metadata.get("revisit_penalty", 0)), int(metadata.get("escape_visits", 0)))


def shipped_rule() -> str:
    return rule_of(SHIPPED)


def shipped_seed() -> int:
    """The seed of the run the shipped file was exported from (its metadata's train_config)."""
    from plumeseek_runtime import OnnxPolicy

    return OnnxPolicy(SHIPPED).metadata_entry("train_config", dict)["seed"]


def shipped_seed_of(seeds: list[dict]) -> dict | None:
    """The recipe's seed the shipped file was exported from (SHIPPED_RUN), if it is one of them."""
    record = json.loads(SHIPPED_RUN.read_text()) if SHIPPED_RUN.exists() else {}
    return next((seed for seed in seeds if record and seed["name"].startswith(f"sizefree-{record['policy']}-")), None)


def shipped_run(seeds: list[dict]) -> str:
    """Which run the shipped file is, for the table's caption."""
    seed = shipped_seed_of(seeds)
    return f"the recipe's seed {seed['seed']}" if seed else f"another run of the recipe (seed {shipped_seed()})"


def shipped_outcomes(seeds: list[dict]) -> str:
    """The name the shipped file's outcomes are kept under: its seed's, where it is that seed's
    export with the recipe's rule (the same file), else its own digest."""
    seed = shipped_seed_of(seeds)
    return seed["name"] if seed and shipped_rule() == rule_text(*RULE) else f"sizefree-{digest(SHIPPED)}"


def slug(rule: str) -> str:
    return rule.replace(", ", "-").replace(" ", "")


def digest(path: Path) -> str:
    """The first hex digits of a file's SHA-256: outcomes are kept under the file they were
    played by, so a retrained seed or a shipped file with another rule plays its episodes anew."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12]


def ruled_export(policy: Path) -> Path:
    """A run's policy.pt exported beside it as policy.onnx, deciding with the recipe's rule."""
    from plumeseek.cli import main

    onnx = policy.with_suffix(".onnx")
    stale = not onnx.exists() or onnx.stat().st_mtime < policy.stat().st_mtime  # a resumed run kept a later check
    if stale or rule_of(onnx) != rule_text(*RULE):
        if main(["export", str(policy.parent), "-o", str(onnx)]) != 0:
            raise SystemExit(f"the export of {policy.parent} failed")
        penalty, escape = RULE
        if main(["revisit-penalty", str(onnx), "--set", f"{penalty:g}", "--escape-visits", str(escape)]) != 0:
            raise SystemExit(f"recording the rule in {onnx} failed")
    return onnx


def short(result: dict) -> str:
    return f"{100 * result['success']:.1f} / {result['steps']:.2f}"


def over_seeds(learners: list[dict]) -> str:
    """Success, steps and paired steps: the mean over the seeds and its 95 % bootstrap interval,
    as three table cells."""
    from plumeseek.stats import bootstrap, interval_text

    return " | ".join(
        [
            interval_text(bootstrap([r["success"] for r in learners]), 100),
            interval_text(bootstrap([r["steps"] for r in learners]), digits=2),
            interval_text(bootstrap([r["paired"]["mean"] for r in learners]), digits=2),
        ]
    )


def play(seed: int, runs: Path, episodes: int, episodes_80: int) -> None:
    """One seed's test episodes on every world, so that seeds play side by side (table plays
    what is still missing, one policy after another), and its rows against space-aware
    infotaxis on them: a probe's run (another recipe, its own --runs) is read this way too."""
    found = next((s for s in seeds_found(runs)[0] if s["seed"] == seed), None)
    if found is None or found["policy"] is None:
        raise SystemExit(f"no finished run of seed {seed} under {runs}")
    policy = str(ruled_export(found["policy"]))
    rows = [
        f"{runs / f'seed{seed}'} ({found['name']}), with the recipe's rule:",
        "",
        "| world | success % / steps | paired vs SAI |",
        "|---|---|---|",
    ]
    for grid, worlds in WORLDS.items():
        count = episodes_80 if grid == "80 x 80" else episodes
        for world in worlds:
            result = summary(outcomes(policy, found["name"], world, count), outcomes(REFERENCE, REFERENCE, world, count))
            rows.append(
                f"| {world} | {short(result)} | {result['paired']['mean']:+.2f} ({result['paired']['standard_error']:.2f}) |"
            )
    print("\n".join(rows))


def table(runs: Path, episodes: int, episodes_80: int) -> str:
    seeds, chosen = seeds_found(runs)
    rule, shipped_rule_text = rule_text(*RULE), shipped_rule()
    lines = [
        f"Test episodes of seed 0 ({episodes} per world, {episodes_80} at 80 x 80), the same for every policy. "
        f"Recipe: seeds {', '.join(str(s['seed']) for s in seeds)}, each its kept check, deciding with the recipe's "
        f"revisit rule ({rule}, chosen on validation episodes for its first run to be shipped); the mean over seeds with "
        f"its 95 % bootstrap interval. Shipped file: models/size_free/policy.onnx, {shipped_run(seeds)}, deciding with "
        f"its rule ({shipped_rule_text}). Paired: steps minus space-aware infotaxis's on the same episodes (mean, standard error).",
        "",
        "| grid | world | recipe: success % | steps | paired vs SAI | shipped file: success % / steps / paired | SAI | "
        "sweep | walk | infotaxis | oracle |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    shipped_name = shipped_outcomes(seeds)
    # Each run's export with the recipe's rule, made once (None where the run is gone).
    files = {s["seed"]: s["policy"] and str(ruled_export(s["policy"])) for s in seeds}
    record = {"seeds": [{"seed": s["seed"], "name": s["name"]} for s in seeds], "chosen": chosen, "rule": rule, "worlds": {}}
    for grid, worlds in WORLDS.items():
        count = episodes_80 if grid == "80 x 80" else episodes
        for world in worlds:
            played = {name: outcomes(name, name, world, count) for name in BASELINES}
            played["shipped"] = outcomes(str(SHIPPED), shipped_name, world, count)
            for seed in seeds:
                played[f"seed{seed['seed']}"] = outcomes(files[seed["seed"]], seed["name"], world, count)
            each = {name: summary(played[name], played[REFERENCE]) for name in played}
            shipped, recipe = each["shipped"], over_seeds([each[f"seed{s['seed']}"] for s in seeds])
            lines.append(
                f"| {grid} | {world} | {recipe} | {short(shipped)} / "
                f"{shipped['paired']['mean']:+.2f} ({shipped['paired']['standard_error']:.2f}) | {short(each[REFERENCE])} | "
                f"{short(each['sweep_infotaxis'])} (paired {each['sweep_infotaxis']['paired']['mean']:+.2f}) | "
                f"{short(each['walk_infotaxis'])} (paired {each['walk_infotaxis']['paired']['mean']:+.2f}) | "
                f"{short(each['infotaxis'])} (paired {each['infotaxis']['paired']['mean']:+.2f}) | {each['oracle']['steps']:.2f} |"
            )
            record["worlds"][world] = {"grid": grid, "episodes": count, "policies": each}
    HERE.mkdir(exist_ok=True)
    (HERE / "table.json").write_text(json.dumps(record, indent=1))
    text = "\n".join(lines) + "\n"
    (HERE / "table.md").write_text(text)
    return text


def ship(runs: Path) -> Path:
    """models/size_free/: the chosen seed's export with the recipe's rule (checked against
    PyTorch when it was made) and report.md, its card: what it is, the command that trains it,
    and the test table."""
    record = json.loads((HERE / "table.json").read_text())
    run = runs / f"seed{record['chosen']}"
    SHIPPED.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ruled_export(run / "policy.pt"), SHIPPED)
    SHIPPED_RUN.write_text(json.dumps({"seed": record["chosen"], "policy": digest(run / "policy.pt")}) + "\n")
    return card()


def sweep_command(seeds: str = "0 1 2") -> str:
    """The recipe as a plumeseek sweep of its seeds (one trial a seed, on Ray Tune: a cluster's
    way to run it), from TRAIN."""
    words, options = TRAIN[1:], []
    while words:
        flag, words = words[0], words[1:]
        values = []
        while words and not words[0].startswith("--"):
            values, words = values + [words[0]], words[1:]
        if flag in ("--config", "--updates"):
            options += [flag, *values]
        elif flag == "--threads":
            options += ["--cpus-per-trial", *values]
        elif flag != "--quiet":
            options.append(f"--set {flag[2:]}={'+'.join(values)}")
    return " ".join(["plumeseek sweep", *options, "--seeds", seeds, "--out", "runs/size-free-sweep"])


def card() -> Path:
    """models/size_free/report.md from the table, for the file as it is shipped."""
    seed = shipped_seed()
    command = " ".join(["plumeseek", *TRAIN[:-1], "--seed", str(seed)])
    lines = [
        "# Shipped policy: one size-free learner for every map (`size_free`)",
        "",
        "A belief learner that reads the robot-centred view of `plumeseek_runtime.egocentric` (`--view egocentric`),",
        "so the one file runs on any grid of 8 to 83 cells a side, square or not, with any walls (`docs/deploy.md`,",
        f'"One policy for every map"). Trained on {", ".join(["all_random", *MIX])} at once.',
        f"Seed {seed} of its set of three runs, the one with the best mean validation return.",
        f"It decides with the revisit rule its metadata records ({shipped_rule()}; `docs/deploy.md`), the recipe's:",
        "the rule `plumeseek revisit-penalty POLICY.onnx --episodes 500` chose on 500 validation episodes of each",
        "training world for the recipe's first run to be shipped.",
        "",
        "Trained with (one thread; `python research/size_free.py run --seed S` runs or resumes it):",
        "",
        f"    {command}",
        "",
        "The recipe's seeds as one sweep (Ray Tune, one trial a seed, each tested on 1000 `all_random` episodes):",
        "",
        f"    {sweep_command()}",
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
    parser.add_argument("action", choices=("run", "play", "table", "ship", "card"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--runs", type=Path, default=RUNS)
    parser.add_argument("--episodes", type=int, default=1000, help="test episodes per world")
    parser.add_argument("--episodes-80", type=int, default=200, help="test episodes per 80 x 80 world")
    args = parser.parse_args()
    if args.action == "run":
        sys.exit(run(args.seed, args.runs))
    if args.action == "play":
        sys.exit(play(args.seed, args.runs, args.episodes, args.episodes_80))
    if args.action in ("ship", "card"):
        print(f"wrote {ship(args.runs) if args.action == 'ship' else card()}")
        sys.exit(0)
    print(table(args.runs, args.episodes, args.episodes_80))
