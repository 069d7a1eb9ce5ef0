"""`plumeseek reproduce`: train, export, verify and evaluate per configuration, then the paper's
Tables II-IV and Figures 1, 4 and 5 with our numbers beside the paper's.

Each finished part leaves its output in OUT/CONFIG/ (seedS/, one training run per seed;
policy.onnx, the seed best on validation; results.json; seeds.json, every seed on the test
episodes), so an interrupted run started again picks up where it stopped.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import shutil
import time
from pathlib import Path


from plumeseek._core import PRESETS
from plumeseek.evaluation import evaluate
from plumeseek.revisit_rule import revisit_rule_on_validation
from plumeseek.run_directory import read_json
from plumeseek.stats import bootstrap, interval_text
from plumeseek.figures import draw_fig1, draw_fig5
from plumeseek.tables import CONFIG_TITLES, TABLES, config_title, our_cell, paper_cell
from plumeseek.worlds import World, path_name, preset_world

CONFIGS = PRESETS  # the core's presets, the paper's three configurations
BASELINE_ROWS = ("random", "greedy", "infotaxis", "space_aware_infotaxis", "oracle")
LEARNER = "drqn"
# Per configuration: what `make run` trains, enough to meet the paper's success on all three.
MAKE_RUN_UPDATES = 24_000
MODELS_DIR = Path("models")  # the shipped policies, relative to the repository root (where make runs)


def log(message: str) -> None:
    print(f"[reproduce {time.strftime('%H:%M:%S')}] {message}", flush=True)


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from plumeseek.train import library_versions

    libraries = ", ".join(f"{name} {version}" for name, version in library_versions().items())
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}, {libraries}"


def train_stage(world: World, run: Path, updates: int, seed: int, overrides: dict) -> dict:
    """One training seed of a world in `run`: reused when finished with the same settings,
    resumed from its checkpoint when interrupted or trained on a smaller budget, started otherwise."""
    from plumeseek.train import load_run_config, recipe_config, train, world_settings

    cfg = recipe_config("fast", **{**world_settings(world), **overrides, "updates": updates, "seed": seed})
    label = f"{world.name} seed {seed}"
    trained = read_json(run / "config.json", "train")["updates"] if (run / "config.json").exists() else updates
    if trained < updates and (run / "checkpoint.pt").exists():
        # The same recipe on a smaller budget goes on from its last checkpoint with its own
        # settings, threads included, as train --resume --updates does.
        check_same_recipe(run, dataclasses.replace(cfg, updates=trained))
        log(f"{label}: extending the training in {run} from {trained:,} to {updates:,} updates")
        train(dataclasses.replace(load_run_config(run), updates=updates), run, resume=True)
    elif (run / "summary.json").exists():
        check_same_recipe(run, cfg)
        log(f"{label}: training already finished in {run}")
    elif (run / "checkpoint.pt").exists():
        check_same_recipe(run, cfg)
        log(f"{label}: resuming the interrupted training in {run}")
        train(load_run_config(run), run, resume=True)
    else:
        if run.exists():
            shutil.rmtree(run)  # started but never checkpointed: nothing to keep
        log(f"{label}: no finished or checkpointed run in {run}: training from scratch for {updates:,} updates (fast recipe)")
        train(cfg, run)
    return read_json(run / "summary.json")


# Settings that change how fast a run goes, not what it learns from: a finished run may differ in them.
HOST_SETTINGS = ("threads", "device", "minutes")


def check_same_recipe(run: Path, cfg) -> None:
    """A run found in OUT is reported only if it was trained with this very recipe and seed: the
    same settings and the same environment, however its world was named (`--set
    observation=belief` and `--observation belief` train the same run)."""
    saved = read_json(run / "config.json", "train")
    wanted = dataclasses.asdict(cfg)
    differing = [
        f"{k}={saved.get(k)!r} there, {wanted[k]!r} here"
        for k in sorted(wanted)
        if k not in HOST_SETTINGS + ("world",) and saved.get(k, wanted[k]) != wanted[k]
    ]
    env = read_json(run / "config.json", "env")
    differing += [
        f"env.{k}={env.get(k)!r} there, {v!r} here" for k, v in cfg.env_config().to_dict().items() if env.get(k, v) != v
    ]
    if differing:
        raise ValueError(f"{run} holds a run with other settings ({', '.join(differing)}): remove it or choose another --out")


def up_to_date(output: Path, source: Path) -> bool:
    """A finished part is reused only if it is newer than what it was made from: a retrained (or
    replaced) policy.pt must not be reported with the previous policy's export and results."""
    return output.exists() and (not source.exists() or output.stat().st_mtime_ns >= source.stat().st_mtime_ns)


def chosen_seed(trainings: dict[int, dict]) -> int:
    """The seed whose kept check scored best on the validation episodes (by mean return, the
    trainer's own criterion); the test episodes play no part in the choice."""
    return max(trainings, key=lambda seed: (trainings[seed]["counters"]["best"]["reward_mean"], -seed))


def export_stage(world: World, folder: Path, chosen: int | None, episodes: int, seed: int, models: Path) -> Path:
    """folder/policy.onnx: the chosen seed's policy, exported and verified (or the shipped one)."""
    from plumeseek_runtime import OnnxPolicy

    target = folder / "policy.onnx"
    if chosen is None:
        shipped = models / folder.name / "policy.onnx"
        if not shipped.exists():
            raise ValueError(f"--skip-training needs the shipped policy {shipped}, which is missing")
        shutil.copyfile(shipped, target)
        log(f"{world.name}: using the shipped {shipped}")
        return target
    source = folder / f"seed{chosen}"
    from plumeseek.export import export_onnx
    from plumeseek.revisit_rule import set_revisit_rule

    exported = OnnxPolicy(target).describe() if target.exists() else {}
    if not (up_to_date(target, source / "policy.pt") and exported["train_config"]["seed"] == chosen):
        log(f"{world.name}: exporting seed {chosen} (best on validation) and verifying policy.onnx against PyTorch")
        export_onnx(source, target, test_episodes=episodes, test_seed=seed)
        exported = {}
    if "escape_visits" not in exported.get("revisit_penalty_validation", [{}])[0]:
        log(f"{world.name}: choosing the revisit rule on {episodes} validation episodes")
        set_revisit_rule(target, episodes=episodes)
    return target


def evaluate_stage(world: World, folder: Path, policy_path: Path, episodes: int, seed: int, torch_policy: Path | None) -> dict:
    """The baselines and the exported learner on the test episodes; the learner's successes must
    be the same through PyTorch (torch_policy) and ONNX Runtime."""
    path = folder / "results.json"
    if up_to_date(path, policy_path):
        return read_json(path)
    from plumeseek_runtime import OnnxPolicy

    log(f"{world.name}: evaluating {', '.join(BASELINE_ROWS)} and the learner on {episodes} test episodes")
    results = {name: evaluate(name, world, episodes=episodes, seed=seed).summary() for name in BASELINE_ROWS}
    learner = OnnxPolicy(policy_path)
    recorded = learner.describe().get("test_results") or {}
    if recorded.get("episodes") == episodes and recorded.get("seed") == seed:
        results[LEARNER] = {**recorded, "world": world.to_dict()}  # the export evaluated these very episodes through ONNX Runtime
    else:
        results[LEARNER] = evaluate(policy_path, world, episodes=episodes, seed=seed).summary()
    rule = {"revisit_penalty": learner.revisits.penalty, "escape_visits": learner.revisits.escape_visits}
    results[LEARNER].update(rule)
    if torch_policy is not None:
        via_torch = evaluate(torch_policy, world, episodes=episodes, seed=seed, **rule).summary()
        same = round(via_torch["success_rate"] * episodes) == round(results[LEARNER]["success_rate"] * episodes)
        results[LEARNER]["pytorch_success_rate"] = via_torch["success_rate"]
        results[LEARNER]["pytorch_onnx_same_successes"] = same
        if not same:
            raise RuntimeError(
                f"{world.name}: PyTorch and ONNX Runtime disagree on the test episodes "
                f"({via_torch['success_rate']:.3f} against {results[LEARNER]['success_rate']:.3f})"
            )
    oracle_steps = results["oracle"]["steps_mean"]
    for summary in results.values():
        summary["steps_per_oracle"] = summary["steps_mean"] / oracle_steps
    path.write_text(json.dumps(results, indent=2) + "\n")
    return results


def seeds_stage(world: World, folder: Path, trainings: dict[int, dict], chosen: int, episodes: int, seed: int) -> dict:
    """Every training seed's policy.pt on the test episodes, and their mean with a 95 % bootstrap
    interval across the seeds (folder/seeds.json, redone when a seed's policy changes)."""
    path = folder / "seeds.json"
    policies = [folder / f"seed{s}" / "policy.pt" for s in trainings]
    if path.exists() and all(up_to_date(path, p) for p in policies):
        recorded = read_json(path)
        if (
            [entry["seed"] for entry in recorded["per_seed"]] == list(trainings)
            and recorded["test_episodes"] == episodes
            and all("escape_visits" in entry for entry in recorded["per_seed"])
        ):
            return recorded
    per_seed = []
    for s, training in trainings.items():
        policy = folder / f"seed{s}" / "policy.pt"
        test = evaluate(policy, world, episodes=episodes, seed=seed, revisit_penalty=0.0)
        rule, _ = revisit_rule_on_validation(policy, {world.name: world.env_config()}, episodes)
        penalised = test if not any(rule.values()) else evaluate(policy, world, episodes=episodes, seed=seed, **rule)
        per_seed.append(
            {
                "seed": s,
                "threads": training["config"]["threads"],
                "updates": training["counters"]["updates"],
                "validation": training["counters"]["best"],
                "success_rate": test.success_rate,
                "steps_mean": test.steps_mean,
                **rule,
                "with_revisit_penalty": {"success_rate": penalised.success_rate, "steps_mean": penalised.steps_mean},
            }
        )
    entry = {
        "per_seed": per_seed,
        "chosen": chosen,
        "test_episodes": episodes,
        "test_seed": seed,
        "success_rate": bootstrap([e["success_rate"] for e in per_seed]),
        "steps_mean": bootstrap([e["steps_mean"] for e in per_seed]),
        "with_revisit_penalty": {
            key: bootstrap([e["with_revisit_penalty"][key] for e in per_seed]) for key in ("success_rate", "steps_mean")
        },
    }
    path.write_text(json.dumps(entry, indent=2) + "\n")
    return entry


def improvement(ours: dict, base: dict) -> dict:
    """The paper's Fig. 5: % improvement of the learner over a baseline, per metric."""
    return {
        "reward": 100 * (ours["reward_mean"] - base["reward_mean"]) / abs(base["reward_mean"]),
        "steps": 100 * (base["steps_mean"] - ours["steps_mean"]) / base["steps_mean"],
        "success": 100 * (ours["success_rate"] - base["success_rate"]) / max(base["success_rate"], 1e-9),
    }


def training_entry(training: dict) -> dict:
    c = training["counters"]
    return {
        "wall_seconds": c["wall_seconds"],
        "env_steps": c["env_steps"],
        "updates": c["updates"],
        "episodes": c["episodes"],
        "best_validation": c["best"],
        "paper_target_first_met": c["first_target_met"],
        # a reused run may have been trained apart, with its own checks and threads
        "seed": training["config"]["seed"],
        "threads": training["config"]["threads"],
        "eval_episodes": training["config"]["eval_episodes"],
        "randomize": training["config"].get("randomize", {}),
    }


def reproduce(
    out: str | os.PathLike = "runs/latest",
    updates: int = MAKE_RUN_UPDATES,
    skip_training: bool = False,
    episodes: int = 1000,
    seed: int = 0,
    configs: tuple = CONFIGS,
    overrides: dict | None = None,
    ship_to: str | os.PathLike | None = None,
    models: str | os.PathLike = MODELS_DIR,
    training_seeds: tuple = (0,),
) -> Path:
    """configs: preset names or Worlds. Trains each on every training seed, ships the seed best
    on validation, and plays the test episodes of `seed` with it, every baseline and every seed."""
    if ship_to is not None and skip_training:
        raise ValueError("--ship needs trained policies: it cannot be combined with --skip-training")
    if not training_seeds or len(set(training_seeds)) < len(training_seeds):
        raise ValueError(f"--seeds: give one training seed or more, each once, got {list(training_seeds)}")
    worlds = [preset_world(c) if isinstance(c, str) else c for c in configs]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    report = {
        "machine": machine_description(),
        "episodes": episodes,
        "seed": seed,
        "skip_training": skip_training,
        "updates_per_config": None if skip_training else updates,
        "training_seeds": None if skip_training else list(training_seeds),
        "configs": {},
    }
    for world in worlds:
        name = path_name(world.name)
        folder = out / name
        folder.mkdir(exist_ok=True)
        trainings = (
            {}
            if skip_training
            else {s: train_stage(world, folder / f"seed{s}", updates, s, overrides or {}) for s in training_seeds}
        )
        chosen = chosen_seed(trainings) if trainings else None
        policy_path = export_stage(world, folder, chosen, episodes, seed, Path(models))
        torch_policy = None if chosen is None else folder / f"seed{chosen}" / "policy.pt"
        results = evaluate_stage(world, folder, policy_path, episodes, seed, torch_policy)
        entry = {
            "world": world.to_dict(),
            "results": results,
            "improvement": {b: improvement(results[LEARNER], results[b]) for b in ("random", "greedy", "infotaxis")},
        }
        if trainings:
            entry["training"] = [training_entry(t) for t in trainings.values()]
            entry["seeds"] = seeds_stage(world, folder, trainings, chosen, episodes, seed)
            shutil.copyfile(folder / f"seed{chosen}" / "training_curves.png", out / f"fig4_training_{name}.png")
        report["configs"][name] = entry
    log("drawing figures")
    draw_fig1(out, worlds, seed)
    draw_fig5(out, report)
    report["wall_seconds"] = time.perf_counter() - started
    (out / "results.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "report.md").write_text(render_report(report))
    if ship_to is not None:
        seeds_text = " ".join(str(s) for s in training_seeds)
        world_options = " ".join(f"--world {w.source}" if w.source else f"--config {w.name}" for w in worlds)
        settings = settings_options(overrides or {})
        ship(
            out,
            Path(ship_to),
            f"plumeseek reproduce {world_options}{settings} --updates {updates} --seeds {seeds_text} "
            f"--episodes {episodes} --seed {seed} --ship {ship_to}",
            train_options(overrides or {}),
        )
    log(f"done: {out / 'report.md'}")
    return out


def settings_options(overrides: dict) -> str:
    """Training settings as the reproduce options that give them: --observation, --randomize and
    --train-set for the others."""
    options = "".join(setting_option(k, v) for k, v in overrides.items() if k in ("observation", "randomize"))
    others = [
        f"{k}={str(v).lower() if isinstance(v, bool) else v}"
        for k, v in overrides.items()
        if k not in ("observation", "randomize")
    ]
    return options + (" --train-set " + " ".join(others) if others else "")


def train_options(overrides: dict) -> str:
    """Training settings as plumeseek train's options that give them (one --option per field)."""
    out = ""
    for name, value in overrides.items():
        flag = "--" + name.replace("_", "-")
        if name in ("observation", "randomize"):
            out += setting_option(name, value)
        elif isinstance(value, bool):
            out += f" {flag}" if value else f" --no-{name.replace('_', '-')}"
        else:
            out += f" {flag} {value}"
    return out


def setting_option(name: str, value) -> str:
    """--observation or --randomize as the command-line option that gives it."""
    if name == "randomize":
        return " --randomize " + " ".join(f"{field}={low:g}:{high:g}" for field, (low, high) in value.items())
    return f" --{name.replace('_', '-')} {value}"


def ship(out: Path, models: Path, command: str, settings: str = "") -> None:
    """Copies each configuration's policy.onnx into models/CONFIG/ with a card: its numbers
    beside the baselines' and the paper's, the seed it comes from, and the command that
    regenerates it (`settings`: the training options it was given, as plumeseek train's options)."""
    report = read_json(out / "results.json")
    for name, entry in report["configs"].items():
        folder = models / name
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / name / "policy.onnx", folder / "policy.onnx")
        single = dict(report, configs={name: entry})
        card = render_report(single).replace(
            "# plumeseek reproduction of Kulbaka et al., Tables II-IV", f"# Shipped policy: {config_title(name)} (`{name}`)"
        )
        world = World.from_dict(entry["world"])
        where = f"--world {world.source}" if world.source else f"--config {name}"
        (folder / "report.md").write_text(
            card + f"\nRegenerate with:\n\n    {command}\n\n"
            "A seed's weights are bit-identical only with the same thread count (the threads column above): "
            f"`plumeseek train {where}{settings} --updates U --seed S --threads T --out OUT/{name}/seedS` retrains one seed, "
            "and reproduce uses a finished run it finds there.\n\nEvaluate in one line:\n\n"
            f"    plumeseek evaluate --policy models/{name}/policy.onnx {where}\n"
        )
    log(f"shipped {', '.join(report['configs'])} into {models}")


def kept_text(check: dict, episodes: int) -> str:
    return f"{100 * check['success_rate']:.1f}% / {check['steps_mean']:.1f} (update {check['updates']:,}; {episodes:,})"


def rule_text(entry: dict) -> str:
    """A revisit rule as the report names it: "penalty 3", "penalty 3, escape 3"."""
    escape = entry.get("escape_visits", 0)
    return f"penalty {entry.get('revisit_penalty', 0.0):g}" + (f", escape {escape}" if escape else "")


def render_report(report: dict) -> str:
    configs = list(report["configs"])
    rows = ("random", "greedy", LEARNER, "infotaxis", "space_aware_infotaxis", "oracle")
    label = {LEARNER: "DRQN, ONNX Runtime", "space_aware_infotaxis": "space-aware infotaxis"}
    columns = " | ".join(config_title(c) for c in configs)
    lines = [
        "# plumeseek reproduction of Kulbaka et al., Tables II-IV",
        "",
        f"Machine: {report['machine']}. {report['episodes']} seeded test episodes per configuration (seed {report['seed']}), "
        "the same episodes for every policy. Paper numbers from the published tables (Kulbaka, Dutta, Bölöni, Kreidl, Roy). "
        "Mean ± population standard deviation.",
        "",
    ]
    if report["skip_training"]:
        lines += ["Policies: the shipped `models/*/policy.onnx` (no training in this run).", ""]
    else:
        lines += [
            f"The DRQN rows are the policy of the training seed that scored best on the validation episodes "
            f"(of seeds {', '.join(map(str, report['training_seeds']))}; chosen before the test episodes are played); "
            "every seed's test numbers follow the tables.",
            "",
        ]
    penalties = ", ".join(f"{config_title(c)} {rule_text(report['configs'][c]['results'][LEARNER])}" for c in configs)
    lines += [
        f"The DRQN rows decide with the policy file's revisit rule, chosen on validation episodes ({penalties}; "
        "penalty 0 without an escape is greedy on the Q-values).",
        "",
    ]
    for number, table_title, metric in TABLES:
        lines += [f"## Table {number}: {table_title}", "", f"| policy | {columns} |", "|---|" + "---|" * len(configs)]
        for key, name in (("random", "Random (paper)"), ("greedy", "Greedy (paper)"), ("drqn", "Ours (paper's DRQN)")):
            lines.append(f"| {name} | " + " | ".join(paper_cell(key, c, metric) for c in configs) + " |")
        for row in rows:
            cells = [our_cell(report["configs"][c]["results"][row], metric) for c in configs]
            lines.append(f"| {label.get(row, row)} (plumeseek) | " + " | ".join(cells) + " |")
        lines.append("")
    if not report["skip_training"]:
        lines += [
            "## The learner across training seeds",
            "",
            "Each seed's kept `policy.pt` on the same test episodes; mean with a 95 % bootstrap interval across the seeds. "
            "Greedy on its Q-values, then with the revisit rule that seed scored best with on as many "
            "validation episodes (docs/deploy.md), as the shipped `policy.onnx` decides.",
            "",
            "| configuration | seeds | success % | steps | per seed: success % / steps (threads) | with the revisit rule: success % | steps | per seed: rule: success % / steps | shipped: seed (validation return) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for c in configs:
            seeds = report["configs"][c]["seeds"]
            per_seed = ", ".join(
                f"{e['seed']}: {100 * e['success_rate']:.1f} / {e['steps_mean']:.1f} ({e['threads']})" for e in seeds["per_seed"]
            )
            shipped = next(e for e in seeds["per_seed"] if e["seed"] == seeds["chosen"])
            penalised = seeds["with_revisit_penalty"]
            per_seed_penalised = ", ".join(
                f"{rule_text(e)}: {100 * e['with_revisit_penalty']['success_rate']:.1f} / "
                f"{e['with_revisit_penalty']['steps_mean']:.1f}"
                for e in seeds["per_seed"]
            )
            lines.append(
                f"| {config_title(c)} | {len(seeds['per_seed'])} | {interval_text(seeds['success_rate'], 100)} | "
                f"{interval_text(seeds['steps_mean'])} | {per_seed} | {interval_text(penalised['success_rate'], 100)} | "
                f"{interval_text(penalised['steps_mean'])} | {per_seed_penalised} | "
                f"{seeds['chosen']} ({shipped['validation']['reward_mean']:.2f}) |"
            )
        lines.append("")
    lines += [
        "## Mean steps as a ratio to the oracle's (shortest path)",
        "",
        f"| policy | {columns} |",
        "|---|" + "---|" * len(configs),
    ]
    for row in rows:
        lines.append(
            f"| {label.get(row, row)} | "
            + " | ".join(f"{report['configs'][c]['results'][row]['steps_per_oracle']:.2f}" for c in configs)
            + " |"
        )
    lines += [
        "",
        "## Improvement of the learner over the baselines (%, the paper's Fig. 5)",
        "",
        "| configuration | over | reward | steps | success |",
        "|---|---|---|---|---|",
    ]
    for c in configs:
        for base, imp in report["configs"][c]["improvement"].items():
            lines.append(f"| {config_title(c)} | {base} | {imp['reward']:+.1f} | {imp['steps']:+.1f} | {imp['success']:+.1f} |")
    if not report["skip_training"]:
        lines += [
            "",
            "## Training (fast recipe)",
            "",
            "| configuration | training seed | threads | wall clock (min) | env steps | updates | episodes | kept policy's validation: success / steps (when; episodes per check) | paper's success first met on validation |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for c in configs:
            for t in report["configs"][c]["training"]:
                met = t["paper_target_first_met"]
                met_text = (
                    f"update {met['updates']:,} ({met['wall_seconds'] / 60:.1f} min here)"
                    if met
                    else ("not met" if c in CONFIG_TITLES else "no paper target")
                )
                lines.append(
                    f"| {config_title(c)} | {t['seed']} | {t['threads']} | {t['wall_seconds'] / 60:.1f} | {t['env_steps']:,} | {t['updates']:,} | {t['episodes']:,} | "
                    f"{kept_text(t['best_validation'], t['eval_episodes'])} | {met_text} |"
                )
        randomized = sorted(
            {
                setting_option("randomize", t["randomize"])
                for c in configs
                for t in report["configs"][c]["training"]
                if t.get("randomize")
            }
        )
        if randomized:
            lines += [
                "",
                "Trained with domain randomization ("
                + "; ".join(r.strip() for r in randomized)
                + "): its training and validation "
                "episodes drew those world fields per episode, so the validation columns are on randomized worlds; the test "
                "episodes above are the configuration's own.",
            ]
    lines += [
        "",
        "Figures: `fig1_episodes.png` (test episodes, the paper's Fig. 1), `fig4_training_*.png` (training curves of the "
        "shipped seed, Fig. 4), `fig5_improvement.png` (Fig. 5).",
        "",
    ]
    return "\n".join(lines)
