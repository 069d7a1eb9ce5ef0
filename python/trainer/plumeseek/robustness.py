"""`plumeseek robustness`: every policy on the same seeded test episodes of worlds that differ
from the model, one perturbation axis at a time from none to strong, plus a few combined.

The model-based searchers reason with the unperturbed configuration (the model); the world is
that configuration with one perturbation applied (docs/worlds.md, "When the world is not the
model"). An infotaxis searcher named with MARGINAL ("space_aware_infotaxis+marginal") does not
trust the model's numbers: its belief marginalises over a uniform prior on the release rate and
the wind offset (--prior), its best answer to not knowing them. A folder of training seeds is
each seed's policy, and their mean with a 95 % interval.

Beside the axes, the plume's form: the same episodes with the puff plume (plume = "puff",
docs/worlds.md) and, given a world file that plays a concentration movie, on that world, with
each policy's steps paired against space-aware infotaxis's. Writes DIR/robustness.json,
robustness.md (success % / mean steps per axis) and robustness.png (success against strength,
one line per policy, one panel per axis).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from plumeseek._core import PRESETS, SITE_PRESETS, EnvConfig
from plumeseek.evaluation import BASELINES, MARGINAL, MARGINALISING, check_episodes, evaluate
from plumeseek.prior import DEFAULT_PRIOR, PRIOR_POINTS, marginal_prior
from plumeseek.run_directory import write_json
from plumeseek.stats import bootstrap, interval_text, paired_difference
from plumeseek.worlds import World, load_world

# Each axis: the EnvConfig field it sets, its values from none to strong, and how a value reads.
# release_rate scales the world's a_s; the others set the field itself.
AXES = {
    "release_rate": ("a_s", (0.25, 0.5, 1.0, 2.0, 4.0), "x{:g}"),
    "wind_offset_deg": ("wind_offset_deg", (0.0, 15.0, 30.0, 60.0, 90.0), "{:g} deg"),
    "wind_drift_deg": ("wind_drift_deg", (0.0, 2.0, 5.0, 10.0, 20.0), "{:g} deg/step"),
    "sensor_background": ("sensor_background", (0.0, 0.1, 0.25, 0.5, 1.0), "{:g}"),
    "sensor_dropout": ("sensor_dropout", (0.0, 0.1, 0.2, 0.3, 0.5), "{:g}"),
}
COMBINED = {
    "mild": {"release_rate": 2.0, "wind_offset_deg": 15.0, "sensor_background": 0.1, "sensor_dropout": 0.1},
    "hard": {
        "release_rate": 0.5,
        "wind_offset_deg": 30.0,
        "wind_drift_deg": 5.0,
        "sensor_background": 0.25,
        "sensor_dropout": 0.2,
    },
}


REFERENCE = "space_aware_infotaxis"  # the plume section's steps are paired against it


def perturbed(model: EnvConfig, settings: dict) -> EnvConfig:
    """The world: the model with the given axis values."""
    fields = {}
    for axis, value in settings.items():
        field, _, _ = AXES[axis]
        fields[field] = model.a_s * value if axis == "release_rate" else value
    return model.replace(**fields)


def robustness(
    config: str,
    policies: list[str],
    episodes: int = 1000,
    seed: int = 0,
    out: str | os.PathLike = "runs/robustness",
    prior: dict | None = None,
    prior_points: int = PRIOR_POINTS,
    movie: str | os.PathLike | None = None,
) -> dict:
    """prior, prior_points: the marginalising searchers' prior (marginal_prior; default
    DEFAULT_PRIOR). movie: a world file (.toml) that plays a concentration movie, a column of the
    plume section."""
    if config not in PRESETS + SITE_PRESETS:
        raise ValueError(f"config must be one of {', '.join(PRESETS + SITE_PRESETS)}, got {config!r}")
    model = EnvConfig.preset(config)
    plumes = plume_worlds(model, movie)  # a bad movie is refused before any episode is played
    check_episodes(episodes)
    if not policies:
        raise ValueError("policies: give at least one baseline or policy file")
    groups = {}  # a training folder (reproduce's OUT/CONFIG): its seeds' policies, reported as one recipe too
    expanded = []
    for policy in policies:
        if os.path.isdir(policy):
            members = sorted(str(p) for p in Path(policy).glob("seed*/policy.pt"))
            if not members:
                raise ValueError(
                    f"policy folder {policy!r} holds no seed*/policy.pt (a folder of `plumeseek reproduce --seeds ...`)"
                )
            groups[policy] = members
            expanded += members
        elif policy not in BASELINES + MARGINALISING and not os.path.isfile(policy):
            raise ValueError(
                f"policy {policy!r} is neither a baseline ({', '.join(BASELINES + MARGINALISING)}), a policy file "
                "nor a folder of training seeds"
            )
        else:
            expanded.append(policy)
    policies = expanded
    prior = dict(DEFAULT_PRIOR if prior is None else prior)
    hypotheses = marginal_prior(model, prior, prior_points)
    names = [os.path.basename(p) if p not in BASELINES + MARGINALISING else p for p in policies]
    if len(set(names)) < len(names):  # two files of one name (every run's policy.onnx): their paths tell them apart
        names = list(policies)
    if len(set(names)) < len(names):
        raise ValueError(f"policies: each policy once, got {policies}")

    played = {}  # by the world's fields: the unperturbed world, on every axis and in the plume section, plays once

    def play(world: EnvConfig | World, world_model: EnvConfig | None = model, other_world: bool = False) -> tuple:
        """Each policy's success and mean steps (a dict of its own per call), and its steps per episode."""
        plain = isinstance(world, EnvConfig) and world_model is model and not other_world
        key = json.dumps(world.to_dict(), sort_keys=True) if plain else None
        if key in played:
            results, steps = played[key]
            return {name: dict(cell) for name, cell in results.items()}, steps
        results, steps = {}, {}
        for policy, name in zip(policies, names):
            r = evaluate(
                policy,
                world,
                episodes=episodes,
                seed=seed,
                model=world_model,
                hypotheses=hypotheses if policy in MARGINALISING else None,
                other_world=other_world,
            )
            results[name] = {"success_rate": r.success_rate, "steps_mean": r.steps_mean}
            steps[name] = r.steps
        if key is not None:
            played[key] = results, steps
        return {name: dict(cell) for name, cell in results.items()}, steps

    report = {"config": config, "episodes": episodes, "seed": seed, "policies": names, "axes": {}, "combined": {}}
    if any(p in MARGINALISING for p in policies):
        report["prior"] = {"ranges": prior, "points": prior_points, "hypotheses": len(hypotheses)}
    for axis, (_, values, _) in AXES.items():
        cells = [play(perturbed(model, {axis: value}))[0] for value in values]
        report["axes"][axis] = {"values": list(values), "results": {n: [cell[n] for cell in cells] for n in names}}
    for label, settings in COMBINED.items():
        report["combined"][label] = {"settings": settings, "results": play(perturbed(model, settings))[0]}
    report["plumes"] = {}
    for label, (world, world_model, other_world) in plumes.items():
        results, steps = play(world, world_model, other_world)
        if REFERENCE in steps and episodes > 1:
            for name in names:
                if name != REFERENCE:
                    results[name]["paired"] = paired_difference(steps[name], steps[REFERENCE])
        report["plumes"][label] = {"world": world.name if isinstance(world, World) else config, "results": results}
    name_of = dict(zip(policies, names))
    report["groups"] = {folder: seed_statistics(report, [name_of[m] for m in members]) for folder, members in groups.items()}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "robustness.json", report)
    (out / "robustness.md").write_text(render(report))
    draw(report, out / "robustness.png")
    return report


def plume_worlds(model: EnvConfig, movie: str | os.PathLike | None) -> dict:
    """The plume section's worlds, by label: (world, the model the searchers reason with (None:
    the world's own), whether a policy file plays it as another world)."""
    worlds = {"Eq. 4-7": (model, model, False), "puff": (model.replace(plume="puff"), model, False)}
    if movie is not None:
        if not os.fspath(movie).endswith(".toml"):
            raise ValueError(f"movie {os.fspath(movie)!r}: give a world file (.toml) with movie = FILE (docs/worlds.md)")
        world = load_world(movie)
        if not world.movie:
            raise ValueError(f"movie {os.fspath(movie)!r}: the world file names no movie = FILE")
        worlds["movie"] = (world, None, True)
    return worlds


def seed_statistics(report: dict, members: list[str]) -> dict:
    """Training seeds of one recipe: per cell, and for each seed's worst cell over the grid, the
    mean and a 95 % bootstrap interval across the seeds."""

    def across(cells: list[dict]) -> dict:
        return {
            "success_rate": bootstrap([c["success_rate"] for c in cells]),
            "steps_mean": bootstrap([c["steps_mean"] for c in cells]),
        }

    axes = {
        axis: [across([data["results"][m][i] for m in members]) for i in range(len(data["values"]))]
        for axis, data in report["axes"].items()
    }
    combined = {label: across([c["results"][m] for m in members]) for label, c in report["combined"].items()}
    plumes = {}
    for label, plume in report["plumes"].items():
        cells = [plume["results"][m] for m in members]
        plumes[label] = across(cells)
        if all("paired" in cell for cell in cells):
            plumes[label]["paired"] = bootstrap([cell["paired"]["mean"] for cell in cells])
    worst = [min(cell["success_rate"] for cell in grid_cells(report, m)) for m in members]
    return {"members": members, "axes": axes, "combined": combined, "plumes": plumes, "worst_success_rate": bootstrap(worst)}


def grid_cells(report: dict, name: str) -> list[dict]:
    """Every cell of the grid for one policy: each axis's, then each combined setting's."""
    return [cell for data in report["axes"].values() for cell in data["results"][name]] + [
        c["results"][name] for c in report["combined"].values()
    ]


def render(report: dict) -> str:
    lines = [
        f"# Robustness on {report['config']}: the world apart from the model",
        "",
        f"{report['episodes']} seeded test episodes per cell (seed {report['seed']}), the same episodes for every policy; "
        "the model-based searchers reason with the unperturbed configuration. Success % / mean steps.",
        "",
    ]
    if "prior" in report:
        prior = report["prior"]
        lines += [
            f"The `{MARGINAL}` searchers marginalise over a uniform prior on "
            + ", ".join(f"{f} {lo:g} to {hi:g}" for f, (lo, hi) in prior["ranges"].items())
            + f" ({prior['points']} points each, {prior['hypotheses']} hypotheses).",
            "",
        ]
    for axis, (_, values, fmt) in AXES.items():
        data = report["axes"][axis]
        lines += [
            f"## {axis}",
            "",
            "| policy | " + " | ".join(fmt.format(v) for v in values) + " | worst success % |",
            "|---|" + "---|" * (len(values) + 1),
        ]
        for name in report["policies"]:
            cells = data["results"][name]
            lines.append(
                f"| {name} | "
                + " | ".join(f"{100 * c['success_rate']:.1f} / {c['steps_mean']:.1f}" for c in cells)
                + f" | {100 * min(c['success_rate'] for c in cells):.1f} |"
            )
        lines.append("")
    lines += [
        "## Combined",
        "",
        "| policy | " + " | ".join(report["combined"]) + " |",
        "|---|" + "---|" * len(report["combined"]),
    ]
    for name in report["policies"]:
        lines.append(
            f"| {name} | "
            + " | ".join(
                f"{100 * c['results'][name]['success_rate']:.1f} / {c['results'][name]['steps_mean']:.1f}"
                for c in report["combined"].values()
            )
            + " |"
        )
    lines += [
        "",
        "Combined settings: "
        + "; ".join(
            f"{label}: " + ", ".join(f"{k} {v:g}" for k, v in c["settings"].items()) for label, c in report["combined"].items()
        ),
        "",
    ]
    plumes = report["plumes"]
    lines += [
        "## Plume",
        "",
        "The same episodes with the plume's form changed and its numbers kept: Eq. 4-7 (the model), the puff plume "
        '(`plume = "puff"`)'
        + (f", and the movie world `{plumes['movie']['world']}`" if "movie" in plumes else "")
        + ". Success % / mean steps"
        + (
            f", then the steps paired against {REFERENCE}'s on the same episodes (mean, standard error)."
            if REFERENCE in report["policies"]
            else "."
        ),
        "",
        "| policy | " + " | ".join(plumes) + " |",
        "|---|" + "---|" * len(plumes),
    ]
    for name in report["policies"]:
        cells = []
        for plume in plumes.values():
            cell = plume["results"][name]
            text = f"{100 * cell['success_rate']:.1f} / {cell['steps_mean']:.2f}"
            if "paired" in cell:
                text += f" ({cell['paired']['mean']:+.2f}, {cell['paired']['standard_error']:.2f})"
            cells.append(text)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    for folder, group in report.get("groups", {}).items():
        lines += [
            f"## {folder}: {len(group['members'])} training seeds as one recipe",
            "",
            "Mean success % [95 % bootstrap interval across the seeds] / mean steps; worst cell over the grid, per seed, "
            f"then averaged: {interval_text(group['worst_success_rate'], 100)} %.",
            "",
            "| axis | "
            + " | ".join(f"value {i + 1}" for i in range(max(len(d["values"]) for d in report["axes"].values())))
            + " |",
            "|---|" + "---|" * max(len(d["values"]) for d in report["axes"].values()),
        ]
        for axis, (_, values, fmt) in AXES.items():
            cells = group["axes"][axis]
            lines.append(
                f"| {axis} | "
                + " | ".join(
                    f"{fmt.format(v)}: {interval_text(c['success_rate'], 100)} / {c['steps_mean']['mean']:.1f}"
                    for v, c in zip(values, cells)
                )
                + " |"
            )
        lines.append(
            "| combined | "
            + " | ".join(
                f"{label}: {interval_text(c['success_rate'], 100)} / {c['steps_mean']['mean']:.1f}"
                for label, c in group["combined"].items()
            )
            + " |"
        )
        lines.append(
            "| plume | "
            + " | ".join(
                f"{label}: {interval_text(c['success_rate'], 100)} / {c['steps_mean']['mean']:.2f}"
                + (f", paired {interval_text(c['paired'], digits=2)}" if "paired" in c else "")
                for label, c in group["plumes"].items()
            )
            + " |"
        )
        lines.append("")
    return "\n".join(lines)


def draw(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(AXES), figsize=(4 * len(AXES), 3.8), sharey=True)
    for ax, (axis, (_, values, fmt)) in zip(axes, AXES.items()):
        for name in report["policies"]:
            ax.plot(
                range(len(values)),
                [100 * c["success_rate"] for c in report["axes"][axis]["results"][name]],
                marker="o",
                label=name,
            )
        ax.set_xticks(range(len(values)), [fmt.format(v) for v in values], fontsize=8)
        ax.set_title(axis)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success %")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{report['config']}: success when the world is not the model ({report['episodes']} test episodes per point)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
