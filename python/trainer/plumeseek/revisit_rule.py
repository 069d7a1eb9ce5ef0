"""The revisit rule's settings for a policy file: its revisit penalty and escape, chosen on
validation episodes or given, and written into a policy.onnx's metadata. The rule itself, which a
robot runs, is plumeseek_runtime.revisits.RevisitRule."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from plumeseek._core import EnvConfig
from plumeseek.evaluation import EvaluationResult, evaluate

# torch, onnx and ONNX Runtime are imported where a rule is chosen or written, so that the
# command line, which reads the constants below, starts without them.

# The revisit penalties (OnnxPolicy's decision rule) tried on validation episodes: none, and
# Q-value costs of a third, one and three times the teacher's margin per earlier visit.
REVISIT_PENALTIES = (0.0, 1.0, 3.0, 10.0)
# The escapes tried beside them for a belief policy: never, and at a cell's third visit (the first
# that a two-cell loop makes).
ESCAPE_VISITS = (0, 3)
SIGNIFICANT_GAIN = 2.0  # standard errors of the paired gain in validation return a decision rule must beat


def revisit_rule_on_validation(
    policy: str | os.PathLike,
    worlds: dict[str, EnvConfig],
    episodes: int = 1000,
    candidates: tuple = REVISIT_PENALTIES,
    escapes: tuple | None = None,
) -> tuple[dict, list[dict]]:
    """The revisit rule a policy file decides with: its revisit_penalty (of `candidates`) and
    escape_visits (of `escapes`; None: ESCAPE_VISITS for a belief policy, else 0), chosen on
    `episodes` validation episodes of each of `worlds` (by name), and every pair's validation result. Each
    pair's return is compared, episode by episode, with the smallest pair's (0 and 0: greedy),
    world by world; over several worlds, the gain is the mean of theirs. The chosen pair has the
    highest mean return among those whose mean gain exceeds SIGNIFICANT_GAIN standard errors of
    that paired difference, else it is the smallest: a decision rule changes the trained policy
    only where the validation episodes show that it pays. Returns ({"revisit_penalty": ...,
    "escape_visits": ...}, the table)."""
    if not candidates:
        raise ValueError("candidates: give at least one revisit penalty")
    if not worlds:
        raise ValueError("worlds: give at least one world to choose the revisit rule on")
    if escapes is None:
        from plumeseek.policy_files import load_policy

        escapes = (
            ESCAPE_VISITS if load_policy(policy, next(iter(worlds.values())), other_world=True).observation != "paper" else (0,)
        )
    if not escapes:
        raise ValueError("escapes: give at least one escape_visits")
    rules = [{"revisit_penalty": p, "escape_visits": e} for e in sorted(escapes) for p in sorted(float(p) for p in candidates)]
    results = [
        [
            evaluate(policy, world, episodes=episodes, seed=0, stream="validation", other_world=True, **rule)
            for world in worlds.values()
        ]
        for rule in rules
    ]
    return choose_revisit_rule(rules, results, list(worlds))


def choose_revisit_rule(rules: list[dict], results: list[list[EvaluationResult]], names: list[str]) -> tuple[dict, list[dict]]:
    """revisit_rule_on_validation's choice among `rules` from their validation `results` (per
    rule, one per world of `names`), the first rule the baseline the others' paired gains are
    measured against."""
    bases = [result.rewards for result in results[0]]
    table = []
    for rule, played in zip(rules, results):
        worlds = []
        for name, base, result in zip(names, bases, played):
            difference = result.rewards - base
            episodes = len(difference)
            worlds.append(
                {
                    "world": name,
                    "episodes": episodes,
                    "reward_mean": result.reward_mean,
                    "success_rate": result.success_rate,
                    "steps_mean": result.steps_mean,
                    "gain": float(difference.mean()),
                    "gain_standard_error": float(difference.std(ddof=1) / math.sqrt(episodes)) if episodes > 1 else math.inf,
                }
            )
        table.append(
            {
                **rule,
                **{
                    key: sum(w[key] for w in worlds) / len(worlds)
                    for key in ("reward_mean", "success_rate", "steps_mean", "gain")
                },
                "episodes": sum(w["episodes"] for w in worlds),
                "gain_standard_error": math.sqrt(sum(w["gain_standard_error"] ** 2 for w in worlds)) / len(worlds),
                "worlds": worlds,
            }
        )
    paying = [row for row in table[1:] if row["gain"] > SIGNIFICANT_GAIN * row["gain_standard_error"]]
    best = (
        max(paying, key=lambda row: (row["reward_mean"], -row["revisit_penalty"], -row["escape_visits"])) if paying else table[0]
    )
    return {key: best[key] for key in ("revisit_penalty", "escape_visits")}, table


def training_worlds(policy) -> dict[str, EnvConfig]:
    """The worlds an OnnxPolicy was trained on, by name: its metadata's env_config, then its
    train_config's --mix worlds, if any."""
    from plumeseek.policy_files import onnx_env_config
    from plumeseek.worlds import mix_world

    trained = policy.metadata_entry("train_config", dict, default={})
    return {trained.get("config") or "trained world": onnx_env_config(policy)} | {
        entry: mix_world(entry) for entry in trained.get("mix", [])
    }


def set_revisit_rule(
    path: str | os.PathLike,
    penalty: float | None = None,
    episodes: int = 1000,
    candidates: tuple = REVISIT_PENALTIES,
    escape_visits: int = 0,
    escapes: tuple | None = None,
    worlds: dict[str, EnvConfig] | None = None,
) -> dict:
    """Writes a policy.onnx's revisit rule into its metadata: `penalty` and `escape_visits`, or
    (penalty None) the pair best on `episodes` validation episodes of each of `worlds` (by name;
    None: the worlds it was trained on, training_worlds) of `candidates` and `escapes`
    (revisit_rule_on_validation, whose table goes into `revisit_penalty_validation`). The
    `test_results` it carries are played again with it, on the same test episodes. Returns the
    entries written."""
    import onnx

    from plumeseek.export import recorded_test_results, write_metadata
    from plumeseek.policy_files import onnx_env_config
    from plumeseek_runtime import OnnxPolicy
    from plumeseek_runtime.revisits import check_escape_visits, check_revisit_penalty

    path = Path(path)
    if path.suffix != ".onnx":
        raise ValueError(f"policy {os.fspath(path)!r}: the revisit penalty is recorded in an exported .onnx file")
    policy = OnnxPolicy(path)
    metadata = policy.metadata
    config = onnx_env_config(policy)
    entries = {}
    if penalty is None:
        rule, table = revisit_rule_on_validation(
            path, training_worlds(policy) if worlds is None else worlds, episodes, candidates, escapes
        )
        entries["revisit_penalty_validation"] = json.dumps(table)
    else:
        rule = {
            "revisit_penalty": check_revisit_penalty(penalty),
            "escape_visits": check_escape_visits(escape_visits, policy.observation),
        }
    entries.update({key: repr(value) for key, value in rule.items()})
    if "test_results" in metadata:
        recorded = recorded_test_results(policy)
        if any(recorded.get(key, 0) != value for key, value in rule.items()):
            recorded = {
                **evaluate(path, config, episodes=recorded["episodes"], seed=recorded["seed"], **rule).summary(),
                "config": recorded.get("config"),
            }
        entries["test_results"] = json.dumps({**recorded, **rule})
    tmp = path.with_suffix(".onnx.tmp")
    write_metadata(onnx.load(path), entries, tmp)
    os.replace(tmp, path)
    return entries
