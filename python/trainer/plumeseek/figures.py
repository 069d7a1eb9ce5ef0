"""The paper's figures, drawn from what the pipeline wrote: Fig. 1 (test episodes of a learned
policy), Fig. 4 (a run's training curves) and Fig. 5 (the learner's improvement over the
baselines). Matplotlib is imported only when a figure is drawn."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np

from plumeseek._core import stream_episode_seed
from plumeseek.run_directory import read_json
from plumeseek.tables import config_title
from plumeseek.worlds import World, path_name


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_fig1(out: Path, worlds: list[World], seed: int) -> None:
    """2 x 2 test episodes of the learner on the first configuration (the paper's Fig. 1)."""
    plt = _pyplot()
    from plumeseek.episodes import draw_episode, play_episode

    world = worlds[0]
    fig, axes = plt.subplots(2, 2, figsize=(10, 10), constrained_layout=True)
    for k, ax in enumerate(axes.flat):
        trace = play_episode(
            out / path_name(world.name) / "policy.onnx", world.env_config(), stream_episode_seed("test", seed, k)
        )
        points = draw_episode(
            ax,
            trace,
            title=f"test episode {k}: " + (f"found in {len(trace.positions) - 1} steps" if trace.success else "not found"),
        )
    fig.colorbar(points, ax=axes, shrink=0.6, label="measured gas count")
    caption = (
        f"Learned policy on {config_title(world.name)} test episodes: walls black, source red star, start blue square, "
        "path blue with dots shaded by the measured count, green the expected reading"
    )
    fig.suptitle("\n".join(textwrap.wrap(caption, 80)))  # one line would run past the figure's edges
    fig.savefig(out / "fig1_episodes.png", dpi=90)
    plt.close(fig)


def draw_fig5(out: Path, report: dict) -> None:
    plt = _pyplot()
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
        ax.set_xticks(np.arange(len(configs)), [config_title(c) for c in configs])
        ax.set_ylabel("improvement (%)")
        ax.set_title(f"Improvement in {label}")
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Improvement of the learned policy over the baselines (the paper's Fig. 5)")
    fig.tight_layout()
    fig.savefig(out / "fig5_improvement.png", dpi=90)
    plt.close(fig)


def plot_training_curves(run_dir: str | os.PathLike) -> Path:
    """training_curves.png: rolling-average reward and steps per episode (the paper's Fig. 4)
    and the validation success rate."""
    plt = _pyplot()
    run_dir = Path(run_dir)
    metrics = np.genfromtxt(run_dir / "metrics.csv", delimiter=",", names=True)
    validation = np.genfromtxt(run_dir / "validation.csv", delimiter=",", names=True)
    metrics, validation = np.atleast_1d(metrics), np.atleast_1d(validation)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    if metrics.size:
        window = max(1, min(1000, metrics.size // 10))
        kernel = np.ones(window) / window
        episodes = metrics["episode"][window - 1 :]
        for ax, key, label in ((axes[0], "reward", "reward per episode"), (axes[1], "steps", "steps per episode")):
            ax.plot(episodes, np.convolve(metrics[key], kernel, mode="valid"), color="C0", label=f"{window}-episode rolling mean")
            ax.set_xlabel("training episode")
            ax.set_ylabel(label)
            ax.legend(loc="best")
            ax.grid(alpha=0.3)
    if validation.size:
        axes[2].plot(validation["updates"], 100 * validation["success_rate"], "o-", color="C2")
    axes[2].set_xlabel("gradient updates")
    axes[2].set_ylabel("validation success (%)")
    axes[2].set_ylim(0, 101)
    axes[2].grid(alpha=0.3)
    config = read_json(run_dir / "config.json", "train", "config")
    fig.suptitle(f"DRQN training on {config}: reward, steps (paper's Fig. 4) and held-out success")
    fig.tight_layout()
    path = run_dir / "training_curves.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
