"""Every searcher and every shipped learner on intermittent plumes: the puff plume of the paper's
three worlds and of the site presets, and a movie world, on the same seeded test episodes, with
steps paired against space-aware infotaxis. The model-based searchers and the belief learners'
posterior keep reasoning with Eq. 4-7: that mismatch is what is measured.

    python research/puff_worlds.py table            # plays what outcomes/ lacks, writes research/puff-worlds/table.md
    python research/puff_worlds.py run --seed 0     # the shipped all_random recipe on the puff world, 12,000 updates
    python research/puff_worlds.py run --seed 0 --control   # the same recipe on Eq. 4-7: the comparison
    python research/puff_worlds.py trained          # both arms' finished seeds on puff and Eq. 4-7 test episodes

A run resumes from its checkpoint; runs live outside the work tree (--runs, default
~/plumeseek-runs/puff/{puff,eq47}-seedS).

The movie world replays one puff plume (test episode 0 of seed 0 of `no_walls` with plume =
puff, 2,000 frames, written by `plumeseek movie`) from a start frame each episode's seed picks.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from size_free import digest

HERE = Path(__file__).resolve().parent / "puff-worlds"
ROOT = Path(__file__).resolve().parents[1]
BASELINES = ["random", "greedy", "infotaxis", "space_aware_infotaxis", "oracle"]
REFERENCE = "space_aware_infotaxis"
LEARNERS = {
    "all_random": ["models/all_random/policy.onnx", "models/size_free/policy.onnx"],
    "no_walls": ["models/no_walls/policy.onnx", "models/size_free/policy.onnx"],
    "fixed_start": ["models/fixed_start/policy.onnx", "models/size_free/policy.onnx"],
    "room": ["models/size_free/policy.onnx"],
    "hall": ["models/size_free/policy.onnx"],
    "warehouse": ["models/size_free/policy.onnx"],
    "movie": ["models/no_walls/policy.onnx", "models/size_free/policy.onnx"],
}
MOVIE = HERE / "no_walls-puff-movie.npz"
RUNS = Path.home() / "plumeseek-runs" / "puff"
# The shipped all_random learner's recipe (models/all_random/report.md) at a third of its budget.
RECIPE = [
    "train", "--config", "all_random", "--observation", "belief", "--centred", "--channels", "8", "--crop", "6",
    "--teacher-anneal-start", "3000", "--teacher-anneal-updates", "6000", "--teacher-weight-end", "1.0",
    "--updates", "12000", "--threads", "1", "--quiet",
]  # fmt: skip
MOVIE_FRAMES = 2000


def movie_world():
    """The movie's world file (both written first, where the movie is missing)."""
    from plumeseek import cli
    from plumeseek.worlds import load_world

    if not MOVIE.exists():
        cli.main(["movie", "--config", "no_walls", "--set", "plume=puff", "--frames", str(MOVIE_FRAMES), "--out", str(MOVIE)])
    return load_world(MOVIE.with_suffix(".toml"))


def world_of(name: str):
    from plumeseek.worlds import preset_world

    if name == "movie":
        return movie_world()
    return preset_world(name).with_fields(plume="puff")


def outcomes(policy: str, world_name: str, episodes: int) -> dict:
    """The first `episodes` test episodes (seed 0) of the world, kept in outcomes/ per policy (a
    policy file's under its folder and its digest, so that a file shipped anew plays them again)."""
    from plumeseek.evaluation import evaluate

    label = f"{Path(policy).parent.name}-{digest(ROOT / policy)}" if policy.endswith(".onnx") else policy
    path = HERE / "outcomes" / f"{label}--{world_name}.json"
    if path.exists():
        kept = json.loads(path.read_text())
        if kept["episodes"] >= episodes:
            return {**kept, "episodes": episodes, "steps": kept["steps"][:episodes], "successes": kept["successes"][:episodes]}
    world = world_of(world_name)
    result = evaluate(
        str(ROOT / policy) if policy.endswith(".onnx") else policy, world, episodes=episodes, seed=0, other_world=True
    )
    kept = {
        "policy": policy,
        "world": world.name,
        "episodes": episodes,
        "steps": result.steps.astype(int).tolist(),
        "successes": result.successes.astype(int).tolist(),
        "wall_seconds": round(result.wall_seconds, 1),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(kept))
    print(f"{label} on {world_name}: {100 * np.mean(kept['successes']):.1f} % / {np.mean(kept['steps']):.2f} steps "
          f"({kept['wall_seconds']} s)", flush=True)  # fmt: skip
    return kept


def table(episodes: int, episodes_large: int) -> str:
    from plumeseek.stats import paired_difference, wilson_interval

    lines = [
        f"Test episodes of seed 0 with plume = puff ({episodes} per 10 x 10 world and on the movie, {episodes_large} on the "
        "site presets), the same for every policy; learners greedy with their files' own revisit rules. Success with its "
        "95 % Wilson interval; paired: steps minus space-aware infotaxis's on the same episodes (mean, standard error).",
        "",
        "| world | policy | success % | mean steps | paired vs SAI |",
        "|---|---|---|---|---|",
    ]
    record = {}
    for world_name, learners in LEARNERS.items():
        count = episodes if world_name in ("all_random", "no_walls", "fixed_start", "movie") else episodes_large
        played = {name: outcomes(name, world_name, count) for name in BASELINES + learners}
        reference = np.array(played[REFERENCE]["steps"])
        record[world_name] = {}
        for name, kept in played.items():
            steps, successes = np.array(kept["steps"]), np.array(kept["successes"])
            low, high = wilson_interval(int(successes.sum()), len(successes))
            paired = None if name == REFERENCE else paired_difference(steps, reference)
            record[world_name][name] = {"success": float(successes.mean()), "steps": float(steps.mean()), "paired": paired}
            paired_text = "" if paired is None else f"{paired['mean']:+.2f} ({paired['standard_error']:.2f})"
            lines.append(
                f"| {world_name} | {name} | {100 * successes.mean():.1f} [{100 * low:.1f}, {100 * high:.1f}] | "
                f"{steps.mean():.2f} | {paired_text} |"
            )
    HERE.mkdir(exist_ok=True)
    (HERE / "table.json").write_text(json.dumps(record, indent=1))
    text = "\n".join(lines) + "\n"
    (HERE / "table.md").write_text(text)
    return text


def run(seed: int, control: bool, runs: Path) -> int:
    """One training seed on the puff world (or, with control, on Eq. 4-7), or its resumption."""
    from plumeseek.cli import main

    out = runs / f"{'eq47' if control else 'puff'}-seed{seed}"
    if (out / "summary.json").exists():
        print(f"{out} is finished (summary.json): nothing to do")
        return 0
    if (out / "checkpoint.pt").exists():
        return main(["train", "--resume", str(out)])
    return main(RECIPE + ([] if control else ["--set", "plume=puff"]) + ["--seed", str(seed), "--out", str(out)])


def trained(runs: Path, episodes: int) -> str:
    """Each arm's finished seeds (their kept policy.pt, greedy) on the same test episodes of
    all_random with the puff plume and with Eq. 4-7, paired against space-aware infotaxis; the
    mean over seeds with its 95 % bootstrap interval."""
    from plumeseek.evaluation import evaluate
    from plumeseek.stats import bootstrap, interval_text, paired_difference
    from plumeseek.worlds import preset_world

    worlds = {"puff": preset_world("all_random").with_fields(plume="puff"), "Eq. 4-7": preset_world("all_random")}
    lines = [
        f"all_random, {episodes} test episodes of seed 0 per world; each arm's seeds greedy (their kept checks); mean over "
        "seeds [95 % bootstrap interval]; paired: steps minus space-aware infotaxis's on the same episodes.",
        "",
        "| trained on | tested on | seeds | success % | mean steps | paired vs SAI |",
        "|---|---|---|---|---|---|",
    ]
    record = {}
    for arm in ("puff", "eq47"):
        policies = sorted(runs.glob(f"{arm}-seed*/summary.json"))
        if not policies:
            continue
        for tested, world in worlds.items():
            reference = evaluate(REFERENCE, world, episodes=episodes, seed=0).steps
            rows = []
            for summary in policies:
                kept = HERE / "outcomes" / f"trained-{summary.parent.name}--{'puff' if tested == 'puff' else 'eq47'}.json"
                if kept.exists() and json.loads(kept.read_text())["episodes"] == episodes:
                    steps, successes = (np.array(v) for v in json.loads(kept.read_text()).values() if isinstance(v, list))
                else:
                    result = evaluate(str(summary.parent / "policy.pt"), world, episodes=episodes, seed=0, other_world=True)
                    steps, successes = result.steps.astype(int), result.successes.astype(int)
                    kept.parent.mkdir(parents=True, exist_ok=True)
                    kept.write_text(json.dumps({"episodes": episodes, "steps": steps.tolist(), "successes": successes.tolist()}))
                paired = paired_difference(steps, reference)
                rows.append({"seed": summary.parent.name, "success": float(successes.mean()),
                             "steps": float(steps.mean()), "paired": paired["mean"]})  # fmt: skip
            record[f"{arm} on {tested}"] = rows
            each = "; ".join(f"{r['seed']}: {100 * r['success']:.1f} % / {r['paired']:+.2f}" for r in rows)
            lines.append(
                f"| {'puff' if arm == 'puff' else 'Eq. 4-7'} | {tested} | {len(rows)} ({each}) | "
                f"{interval_text(bootstrap([r['success'] for r in rows]), 100)} | "
                f"{interval_text(bootstrap([r['steps'] for r in rows]), digits=2)} | "
                f"{interval_text(bootstrap([r['paired'] for r in rows]), digits=2)} |"
            )
    HERE.mkdir(exist_ok=True)
    (HERE / "trained.json").write_text(json.dumps(record, indent=1))
    text = "\n".join(lines) + "\n"
    (HERE / "trained.md").write_text(text)
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("table")
    t.add_argument("--episodes", type=int, default=1000)
    t.add_argument("--episodes-large", type=int, default=300)
    r = sub.add_parser("run")
    r.add_argument("--seed", type=int, required=True)
    r.add_argument("--control", action="store_true", help="train on Eq. 4-7, the same recipe and seed")
    r.add_argument("--runs", type=Path, default=RUNS)
    c = sub.add_parser("trained")
    c.add_argument("--runs", type=Path, default=RUNS)
    c.add_argument("--episodes", type=int, default=1000)
    args = parser.parse_args()
    if args.command == "run":
        raise SystemExit(run(args.seed, args.control, args.runs))
    if args.command == "trained":
        print(trained(args.runs, args.episodes))
        return
    print(table(args.episodes, args.episodes_large))


if __name__ == "__main__":
    main()
