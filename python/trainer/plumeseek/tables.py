"""The paper's Tables II-IV (Kulbaka et al., as published) and ours, in the paper's layout."""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

from plumeseek.evaluation import EvaluationResult

CONFIG_TITLES = {"all_random": "All Random", "no_walls": "No Walls", "fixed_start": "Set Robot Position"}
PAPER_ROWS = {"random": "Random", "greedy": "Greedy", "drqn": "Ours (DRQN)"}
TABLES = (
    ("II", "Average reward per test episode (mean ± std)", "reward"),
    ("III", "Average steps per test episode (mean ± std)", "steps"),
    ("IV", "Success rate (%) on the test episodes", "success"),
)


@lru_cache(maxsize=1)
def paper_tables() -> dict:
    """The paper's Tables I-IV, from the copy shipped as package data."""
    return json.loads(resources.files("plumeseek").joinpath("data/paper_tables.json").read_text())


def paper_cell(row: str, config: str, metric: str) -> str:
    """The paper's number for a row ('random', 'greedy', 'drqn'), or '' where it has none."""
    tables = paper_tables()
    key = {"reward": "table_II_reward_mean_std", "steps": "table_III_steps_mean_std", "success": "table_IV_success_percent"}[
        metric
    ]
    value = tables[key].get(row, {}).get(config)
    if value is None:
        return ""
    if metric == "success":
        return f"{value:g}"
    return f"{value[0]:g} ± {value[1]:.2f}"


def our_cell(summary: dict, metric: str) -> str:
    """One cell from EvaluationResult.summary() numbers."""
    if metric == "reward":
        return f"{summary['reward_mean']:.1f} ± {summary['reward_std']:.2f}"
    if metric == "steps":
        return f"{summary['steps_mean']:.1f} ± {summary['steps_std']:.2f}"
    return f"{100 * summary['success_rate']:.1f}"


def aligned(header: list[str], rows: list[list[str]]) -> list[str]:
    """A text table's lines: the header, a rule, the rows, each column as wide as its widest cell."""
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    return [
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in [header, ["-" * w for w in widths]] + rows
    ]


def format_tables(
    results: dict[tuple[str, str], EvaluationResult], configs: list[str], policies: list[str], with_paper: bool = True
) -> str:
    """Tables II, III and IV as aligned text: one column per configuration, paper rows first."""
    lines = []
    for number, title, metric in TABLES:
        header = ["Policy"] + [CONFIG_TITLES.get(c, c) for c in configs]
        rows = []
        if with_paper:
            for key, label in PAPER_ROWS.items():
                cells = [paper_cell(key, c, metric) for c in configs]
                if any(cells):
                    rows.append([f"{label} (paper)"] + cells)
        for policy in policies:
            rows.append(
                [f"{policy} (ours)"]
                + [our_cell(results[(policy, c)].summary(), metric) if (policy, c) in results else "" for c in configs]
            )
        lines.append(f"TABLE {number}: {title}")
        lines.extend(aligned(header, rows))
        lines.append("")
    return "\n".join(lines)


def format_paired(differences: dict[tuple[str, str], dict], configs: list[str], policies: list[str], reference: str) -> str:
    """Each policy's steps minus the reference policy's, episode by episode on the same seeded
    episodes (stats.paired_difference per (policy, configuration)): the mean difference, its
    standard error and the episodes that differ, per configuration."""
    header = ["Policy"] + [CONFIG_TITLES.get(c, c) for c in configs]
    rows = []
    for policy in policies:
        cells = []
        for c in configs:
            d = differences[(policy, c)]
            cells.append(f"{d['mean']:+.2f} (s.e. {d['standard_error']:.2f}; {d['differ']} differ)")
        rows.append([f"{policy} (ours)"] + cells)
    title = f"PAIRED WITH {reference}: each policy's steps minus {reference}'s on the same episodes, mean (standard error; episodes that differ)"
    return "\n".join([title] + aligned(header, rows)) + "\n"


def config_title(config: str) -> str:
    """The paper's name of a configuration (All Random, ...), or the name itself."""
    return CONFIG_TITLES.get(config, config)
