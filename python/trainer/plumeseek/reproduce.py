"""`plumeseek reproduce`: train, export, verify and evaluate per configuration, then the paper's
Tables II-IV and Figures 1, 4 and 5 with our numbers beside the paper's.

Each finished part leaves its output in OUT/CONFIG/ (train/summary.json, policy.onnx,
results.json), so an interrupted run started again picks up where it stopped.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import time
from pathlib import Path

import numpy as np

import plumeseek
from plumeseek._core import EnvConfig, stream_episode_seed
from plumeseek.evaluation import evaluate
from plumeseek.tables import CONFIG_TITLES, TABLES, our_cell, paper_cell

CONFIGS = ("all_random", "no_walls", "fixed_start")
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
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def train_stage(config: str, folder: Path, updates: int, seed: int, overrides: dict) -> dict:
    from plumeseek.train import preset_config, train

    run = folder / "train"
    cfg = preset_config("fast", config=config, updates=updates, seed=seed, **overrides)
    if (run / "summary.json").exists():
        log(f"{config}: training already finished in {run}")
    elif (run / "checkpoint.pt").exists():
        log(f"{config}: resuming the interrupted training in {run}")
        train(cfg, run, resume=True)
    else:
        if run.exists():
            shutil.rmtree(run)  # started but never checkpointed: nothing to keep
        log(f"{config}: training for {updates:,} updates (fast preset)")
        train(cfg, run)
    return json.loads((run / "summary.json").read_text())


def up_to_date(output: Path, source: Path) -> bool:
    """A finished part is reused only if it is newer than what it was made from: a retrained (or
    replaced) train/policy.pt must not be reported with the previous policy's export and results."""
    return output.exists() and (not source.exists() or output.stat().st_mtime_ns >= source.stat().st_mtime_ns)


def export_stage(config: str, folder: Path, skip_training: bool, episodes: int, seed: int, models: Path) -> Path:
    target = folder / "policy.onnx"
    if up_to_date(target, folder / "train" / "policy.pt"):
        return target
    if skip_training:
        shipped = models / config / "policy.onnx"
        if not shipped.exists():
            raise ValueError(f"--skip-training needs the shipped policy {shipped}, which is missing")
        shutil.copyfile(shipped, target)
        log(f"{config}: using the shipped {shipped}")
    else:
        from plumeseek.export import export_onnx

        log(f"{config}: exporting and verifying policy.onnx against PyTorch")
        export_onnx(folder / "train", target, test_episodes=episodes, test_seed=seed)
    return target


def evaluate_stage(config: str, folder: Path, policy_path: Path, episodes: int, seed: int, skip_training: bool) -> dict:
    path = folder / "results.json"
    if up_to_date(path, policy_path):
        return json.loads(path.read_text())
    from plumeseek.deploy import OnnxPolicy

    log(f"{config}: evaluating {', '.join(BASELINE_ROWS)} and the learner on {episodes} test episodes")
    results = {name: evaluate(name, config, episodes=episodes, seed=seed).summary() for name in BASELINE_ROWS}
    recorded = OnnxPolicy(policy_path).describe().get("test_results") or {}
    if recorded.get("episodes") == episodes and recorded.get("seed") == seed:
        results[LEARNER] = recorded  # the export evaluated these very episodes through ONNX Runtime
    else:
        results[LEARNER] = evaluate(policy_path, config, episodes=episodes, seed=seed).summary()
    if not skip_training:
        via_torch = evaluate(folder / "train" / "policy.pt", config, episodes=episodes, seed=seed).summary()
        same = round(via_torch["success_rate"] * episodes) == round(results[LEARNER]["success_rate"] * episodes)
        results[LEARNER]["pytorch_success_rate"] = via_torch["success_rate"]
        results[LEARNER]["pytorch_onnx_same_successes"] = same
        if not same:
            raise RuntimeError(f"{config}: PyTorch and ONNX Runtime disagree on the test episodes "
                               f"({via_torch['success_rate']:.3f} against {results[LEARNER]['success_rate']:.3f})")
    oracle_steps = results["oracle"]["steps_mean"]
    for summary in results.values():
        summary["steps_per_oracle"] = summary["steps_mean"] / oracle_steps
    path.write_text(json.dumps(results, indent=2) + "\n")
    return results


def improvement(ours: dict, base: dict) -> dict:
    """The paper's Fig. 5: % improvement of the learner over a baseline, per metric."""
    return {
        "reward": 100 * (ours["reward_mean"] - base["reward_mean"]) / abs(base["reward_mean"]),
        "steps": 100 * (base["steps_mean"] - ours["steps_mean"]) / base["steps_mean"],
        "success": 100 * (ours["success_rate"] - base["success_rate"]) / max(base["success_rate"], 1e-9),
    }


def reproduce(out: str | os.PathLike = "runs/latest", updates: int = MAKE_RUN_UPDATES, skip_training: bool = False,
              episodes: int = 1000, seed: int = 0, configs: tuple = CONFIGS, overrides: dict | None = None,
              ship_to: str | os.PathLike | None = None, models: str | os.PathLike = MODELS_DIR) -> Path:
    if ship_to is not None and skip_training:
        raise ValueError("--ship needs trained policies: it cannot be combined with --skip-training")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    report = {"machine": machine_description(), "episodes": episodes, "seed": seed, "skip_training": skip_training,
              "updates_per_config": None if skip_training else updates, "configs": {}}
    for config in configs:
        folder = out / config
        folder.mkdir(exist_ok=True)
        training = None if skip_training else train_stage(config, folder, updates, seed, overrides or {})
        policy_path = export_stage(config, folder, skip_training, episodes, seed, Path(models))
        results = evaluate_stage(config, folder, policy_path, episodes, seed, skip_training)
        entry = {"results": results, "improvement": {b: improvement(results[LEARNER], results[b]) for b in ("random", "greedy", "infotaxis")}}
        if training:
            c = training["counters"]
            entry["training"] = {"wall_seconds": c["wall_seconds"], "env_steps": c["env_steps"], "updates": c["updates"],
                                 "episodes": c["episodes"], "best_validation": c["best"], "paper_target_first_met": c["first_target_met"],
                                 # a reused run may have been trained apart, with its own seed and checks
                                 "seed": training["config"]["seed"], "eval_episodes": training["config"]["eval_episodes"]}
            shutil.copyfile(folder / "train" / "training_curves.png", out / f"fig4_training_{config}.png")
        report["configs"][config] = entry
    log("drawing figures")
    draw_fig1(out, configs, seed)
    draw_fig5(out, report)
    report["wall_seconds"] = time.perf_counter() - started
    (out / "results.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "report.md").write_text(render_report(report))
    if ship_to is not None:
        ship(out, Path(ship_to), f"plumeseek reproduce --updates {updates} --episodes {episodes} --seed {seed} --ship {ship_to}")
    log(f"done: {out / 'report.md'}")
    return out


def ship(out: Path, models: Path, command: str) -> None:
    """Copies each configuration's policy.onnx into models/CONFIG/ with a card: its numbers
    beside the baselines' and the paper's, and the command that regenerates it."""
    report = json.loads((out / "results.json").read_text())
    for config, entry in report["configs"].items():
        folder = models / config
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / config / "policy.onnx", folder / "policy.onnx")
        single = dict(report, configs={config: entry})
        card = render_report(single).replace("# plumeseek reproduction of Kulbaka et al., Tables II-IV",
                                             f"# Shipped policy: {CONFIG_TITLES[config]} (`{config}`)")
        (folder / "report.md").write_text(
            card + f"\nRegenerate with:\n\n    {command}\n\nEvaluate in one line:\n\n"
            f"    plumeseek evaluate --policy models/{config}/policy.onnx --config {config}\n")
    log(f"shipped {', '.join(report['configs'])} into {models}")


def draw_fig1(out: Path, configs, seed: int) -> None:
    """2 x 2 test episodes of the learner on the first configuration (the paper's Fig. 1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plumeseek.episodes import draw_episode, play_episode

    config = configs[0]
    fig, axes = plt.subplots(2, 2, figsize=(10, 10), constrained_layout=True)
    for k, ax in enumerate(axes.flat):
        trace = play_episode(out / config / "policy.onnx", EnvConfig.preset(config), stream_episode_seed("test", seed, k))
        points = draw_episode(ax, trace, title=f"test episode {k}: " + (f"found in {len(trace.positions) - 1} steps" if trace.success else "not found"))
    fig.colorbar(points, ax=axes, shrink=0.6, label="measured gas count")
    fig.suptitle(f"Learned policy on {CONFIG_TITLES[config]} test episodes: walls black, source red star, start blue square, "
                 "path blue with dots shaded by the measured count, green the expected reading")
    fig.savefig(out / "fig1_episodes.png", dpi=90)
    plt.close(fig)


def draw_fig5(out: Path, report: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    configs = list(report["configs"])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    metrics = (("reward", "reward"), ("steps", "steps (fewer is better)"), ("success", "success rate"))
    for ax, (metric, label) in zip(axes, metrics):
        width = 0.25
        for j, base in enumerate(("random", "greedy", "infotaxis")):
            values = [report["configs"][c]["improvement"][base][metric] for c in configs]
            bars = ax.bar(np.arange(len(configs)) + (j - 1) * width, values, width, label=f"over {base}")
            ax.bar_label(bars, fmt="%.0f", fontsize=7)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(np.arange(len(configs)), [CONFIG_TITLES[c] for c in configs])
        ax.set_ylabel("improvement (%)")
        ax.set_title(f"Improvement in {label}")
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Improvement of the learned policy over the baselines (the paper's Fig. 5)")
    fig.tight_layout()
    fig.savefig(out / "fig5_improvement.png", dpi=90)
    plt.close(fig)


def kept_text(check: dict, episodes: int) -> str:
    return f"{100 * check['success_rate']:.1f}% / {check['steps_mean']:.1f} (update {check['updates']:,}; {episodes:,})"


def render_report(report: dict) -> str:
    configs = list(report["configs"])
    rows = ("random", "greedy", LEARNER, "infotaxis", "space_aware_infotaxis", "oracle")
    label = {LEARNER: "DRQN, ONNX Runtime", "space_aware_infotaxis": "space-aware infotaxis"}
    lines = ["# plumeseek reproduction of Kulbaka et al., Tables II-IV", "",
             f"Machine: {report['machine']}. {report['episodes']} seeded test episodes per configuration (seed {report['seed']}), "
             "the same episodes for every policy. Paper numbers from the published tables (Kulbaka, Dutta, Bölöni, Kreidl, Roy). "
             "Mean ± population standard deviation.", ""]
    if report["skip_training"]:
        lines += ["Policies: the shipped `models/*/policy.onnx` (no training in this run).", ""]
    for number, title, metric in TABLES:
        lines += [f"## Table {number}: {title}", "", "| policy | " + " | ".join(CONFIG_TITLES[c] for c in configs) + " |",
                  "|---|" + "---|" * len(configs)]
        for key, name in (("random", "Random (paper)"), ("greedy", "Greedy (paper)"), ("drqn", "Ours (paper's DRQN)")):
            lines.append(f"| {name} | " + " | ".join(paper_cell(key, c, metric) for c in configs) + " |")
        for row in rows:
            cells = [our_cell(report["configs"][c]["results"][row], metric) for c in configs]
            lines.append(f"| {label.get(row, row)} (plumeseek) | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## Mean steps as a ratio to the oracle's (shortest path)", "", "| policy | " + " | ".join(CONFIG_TITLES[c] for c in configs) + " |",
              "|---|" + "---|" * len(configs)]
    for row in rows:
        lines.append(f"| {label.get(row, row)} | " + " | ".join(f"{report['configs'][c]['results'][row]['steps_per_oracle']:.2f}" for c in configs) + " |")
    lines += ["", "## Improvement of the learner over the baselines (%, the paper's Fig. 5)", "",
              "| configuration | over | reward | steps | success |", "|---|---|---|---|---|"]
    for c in configs:
        for base, imp in report["configs"][c]["improvement"].items():
            lines.append(f"| {CONFIG_TITLES[c]} | {base} | {imp['reward']:+.1f} | {imp['steps']:+.1f} | {imp['success']:+.1f} |")
    if not report["skip_training"]:
        lines += ["", "## Training (fast preset)", "", "| configuration | training seed | wall clock (min) | env steps | updates | episodes | kept policy's validation: success / steps (when; episodes per check) | paper's success first met on validation |",
                  "|---|---|---|---|---|---|---|---|"]
        for c in configs:
            t = report["configs"][c]["training"]
            met = t["paper_target_first_met"]
            met_text = f"update {met['updates']:,} ({met['wall_seconds'] / 60:.1f} min here)" if met else "not met"
            lines.append(f"| {CONFIG_TITLES[c]} | {t['seed']} | {t['wall_seconds'] / 60:.1f} | {t['env_steps']:,} | {t['updates']:,} | {t['episodes']:,} | "
                         f"{kept_text(t['best_validation'], t['eval_episodes'])} | {met_text} |")
    lines += ["", "Figures: `fig1_episodes.png` (test episodes, the paper's Fig. 1), `fig4_training_*.png` (training curves, Fig. 4), "
              "`fig5_improvement.png` (Fig. 5).", ""]
    return "\n".join(lines)

