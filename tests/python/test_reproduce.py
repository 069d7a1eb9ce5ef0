"""The whole pipeline on a tiny budget: every output, tables that agree with the data, figures."""

import json
import os
import re

import numpy as np
import pytest
import torch
from PIL import Image

from plumeseek.reproduce import CONFIGS, reproduce

TINY_UPDATES = 60  # per configuration
TINY = dict(
    num_envs=8,
    learning_starts=100,
    batch_size=8,
    eval_episodes=20,
    eval_updates=10**9,
    checkpoint_updates=10**9,
    warmup_episodes=5,
)
FIGURES = {"fig1_episodes.png": (900, 900), "fig5_improvement.png": (1350, 405)}


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "latest"
    reproduce(out, updates=TINY_UPDATES, episodes=40, seed=0, overrides=TINY, ship_to=out.parent / "models")
    return out


def test_every_output_file_is_written(pipeline):
    for name in ("report.md", "results.json", *FIGURES, *(f"fig4_training_{c}.png" for c in CONFIGS)):
        assert (pipeline / name).is_file(), name
    for config in CONFIGS:
        for name in ("policy.onnx", "results.json", "seeds.json", "seed0/policy.pt", "seed0/summary.json"):
            assert (pipeline / config / name).is_file(), f"{config}/{name}"


def test_figures_are_non_empty_images_of_the_expected_size(pipeline):
    sizes = dict(FIGURES, **{f"fig4_training_{c}.png": (1500, 400) for c in CONFIGS})
    for name, size in sizes.items():
        with Image.open(pipeline / name) as image:
            assert image.size == size, name
            extrema = image.convert("L").getextrema()
            assert extrema[0] < extrema[1], f"{name} is blank"


def test_report_and_results_agree(pipeline):
    results = json.loads((pipeline / "results.json").read_text())
    report = (pipeline / "report.md").read_text()
    table_iv = report.split("## Table IV")[1].split("##")[0]
    for policy, label in (("random", "random"), ("greedy", "greedy"), ("drqn", "DRQN"), ("oracle", "oracle")):
        row = next(line for line in table_iv.splitlines() if line.startswith(f"| {label}"))
        cells = [c.strip() for c in row.strip("|").split("|")[1:]]
        expected = [f"{100 * results['configs'][c]['results'][policy]['success_rate']:.1f}" for c in CONFIGS]
        assert cells == expected, (policy, cells, expected)
    table_iii = report.split("## Table III")[1].split("##")[0]
    row = next(line for line in table_iii.splitlines() if line.startswith("| DRQN"))
    means = [float(m) for m in re.findall(r"(-?\d+\.\d) ±", row)]
    assert means == [round(results["configs"][c]["results"]["drqn"]["steps_mean"], 1) for c in CONFIGS]
    for config in CONFIGS:
        learner = results["configs"][config]["results"]["drqn"]
        assert learner["episodes"] == 40
        assert learner["pytorch_onnx_same_successes"] is True
        [training] = results["configs"][config]["training"]
        assert training["env_steps"] > 0 and training["seed"] == 0 and training["eval_episodes"] == TINY["eval_episodes"]
    training_rows = [line for line in report.split("## Training")[1].splitlines() if line.startswith("| ") and "(update " in line]
    assert len(training_rows) == len(CONFIGS) and all(
        line.split("|")[2].strip() == "0"
        and line.split("|")[3].strip() == str(training["threads"])
        and f"; {TINY['eval_episodes']})" in line
        for line in training_rows
    )
    assert results["machine"] in report and f"torch {torch.__version__}, numpy {np.__version__}" in results["machine"]
    # One training seed: its value, said to be one seed, and no interval that is one number twice.
    seeds_table = report.split("## The learner across training seeds")[1].split("##")[0]
    assert "(1 seed)" in seeds_table and not re.search(r"\[(-?\d+\.\d), \1\]", seeds_table)


def modified_times(pipeline, name):
    return {c: (pipeline / c / name).stat().st_mtime_ns for c in CONFIGS}


def test_running_again_resumes_the_finished_parts(pipeline):
    stamps = modified_times(pipeline, "seed0/summary.json")
    onnx = modified_times(pipeline, "policy.onnx")
    reproduce(pipeline, updates=TINY_UPDATES, episodes=40, seed=0, overrides=TINY)
    assert stamps == modified_times(pipeline, "seed0/summary.json")
    assert onnx == modified_times(pipeline, "policy.onnx")


def test_a_larger_budget_goes_on_from_the_runs_it_finds(tmp_path):
    out = tmp_path / "extended"
    reproduce(out, updates=TINY_UPDATES, episodes=20, seed=0, configs=("no_walls",), overrides={**TINY, "threads": 3})
    reproduce(out, updates=TINY_UPDATES + 20, episodes=20, seed=0, configs=("no_walls",), overrides=TINY)
    run = out / "no_walls" / "seed0"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["counters"]["updates"] == TINY_UPDATES + 20 and summary["counters"]["resumes"] == 1
    assert summary["config"]["threads"] == 3  # it goes on with its own settings, not this call's defaults
    assert json.loads((run / "config.json").read_text())["train"]["updates"] == TINY_UPDATES + 20
    with pytest.raises(ValueError, match=f"updates={TINY_UPDATES + 20} there"):  # a smaller budget than the run's
        reproduce(out, updates=TINY_UPDATES, episodes=20, seed=0, configs=("no_walls",), overrides=TINY)


def test_a_retrained_policy_is_exported_and_evaluated_again(pipeline):
    onnx = modified_times(pipeline, "policy.onnx")
    results = modified_times(pipeline, "results.json")
    policy = pipeline / "no_walls" / "seed0" / "policy.pt"
    newer = onnx["no_walls"] + 10**9
    os.utime(policy, ns=(newer, newer))  # as if the run had been replaced by another one
    reproduce(pipeline, updates=TINY_UPDATES, episodes=40, seed=0, overrides=TINY, ship_to=pipeline.parent / "models")
    onnx_after, results_after = modified_times(pipeline, "policy.onnx"), modified_times(pipeline, "results.json")
    for config in CONFIGS:
        redone = config == "no_walls"
        assert (onnx_after[config] != onnx[config]) == redone, config
        assert (results_after[config] != results[config]) == redone, config


def test_shipped_policies_carry_a_card_and_serve_skip_training(pipeline, tmp_path):
    models = pipeline.parent / "models"
    for config in CONFIGS:
        card = (models / config / "report.md").read_text()
        assert f"--updates {TINY_UPDATES} --seeds 0 " in card and f"--config {config}" in card
        assert (models / config / "policy.onnx").read_bytes() == (pipeline / config / "policy.onnx").read_bytes()
    out = reproduce(tmp_path / "shipped", skip_training=True, episodes=30, seed=0, configs=("no_walls",), models=models)
    results = json.loads((out / "results.json").read_text())
    assert results["skip_training"] and results["configs"]["no_walls"]["results"]["drqn"]["episodes"] == 30
    assert "shipped" in (out / "report.md").read_text()
    with pytest.raises(ValueError, match="--skip-training"):
        reproduce(tmp_path / "bad", skip_training=True, ship_to=tmp_path / "m")


def test_several_training_seeds_ship_the_one_best_on_validation(tmp_path):
    out = tmp_path / "seeds"
    reproduce(
        out,
        updates=TINY_UPDATES,
        episodes=30,
        seed=0,
        configs=("no_walls",),
        overrides=TINY,
        training_seeds=(3, 4, 5),
        ship_to=tmp_path / "models",
    )
    results = json.loads((out / "results.json").read_text())["configs"]["no_walls"]
    seeds = results["seeds"]
    validation = {e["seed"]: e["validation"]["reward_mean"] for e in seeds["per_seed"]}
    assert seeds["chosen"] == max(validation, key=validation.get) and [e["seed"] for e in seeds["per_seed"]] == [3, 4, 5]
    successes = [e["success_rate"] for e in seeds["per_seed"]]
    assert seeds["success_rate"]["mean"] == pytest.approx(np.mean(successes))
    low, high = seeds["success_rate"]["ci95"]
    assert min(successes) - 1e-12 <= low <= high <= max(successes) + 1e-12
    from plumeseek_runtime import OnnxPolicy

    assert OnnxPolicy(out / "no_walls" / "policy.onnx").describe()["train_config"]["seed"] == seeds["chosen"]
    card = (tmp_path / "models" / "no_walls" / "report.md").read_text()
    assert "## The learner across training seeds" in card and f"| {seeds['chosen']} (" in card
    assert "--seeds 3 4 5" in card
    # A finished run of another recipe in the same place is refused, not reported.
    with pytest.raises(ValueError, match=r"seed3 holds a run with other settings \(batch_size=8 there, 16 here\)"):
        reproduce(
            out,
            updates=TINY_UPDATES,
            episodes=30,
            seed=0,
            configs=("no_walls",),
            overrides=dict(TINY, batch_size=16),
            training_seeds=(3,),
        )


def test_a_world_file_runs_through_the_pipeline(tmp_path):
    from pathlib import Path

    from plumeseek.worlds import load_world

    room = load_world(Path(__file__).resolve().parents[2] / "examples" / "room.toml")
    out = reproduce(tmp_path / "room", updates=TINY_UPDATES, episodes=20, seed=0, configs=(room,), overrides=TINY)
    results = json.loads((out / "results.json").read_text())["configs"]["room"]
    assert results["world"]["source"].endswith("room.toml") and results["results"]["drqn"]["episodes"] == 20
    report = (out / "report.md").read_text()
    assert "| policy | room |" in report and "no paper target" in report


def test_a_belief_run_is_the_same_recipe_whether_its_world_or_its_settings_asked_for_it(tmp_path):
    """`--set observation=belief` names a world, `--observation belief` sets the training
    setting: the same environment and settings, so reproduce reuses either for the other, and
    refuses it for the model-free recipe."""
    from plumeseek.reproduce import check_same_recipe, train_stage
    from plumeseek.train import recipe_config
    from plumeseek.worlds import preset_world

    world = preset_world("no_walls")
    named = world.__class__(name="no_walls (observation=belief)", preset="no_walls", fields={"observation": "belief"})
    run = tmp_path / "seed0"
    train_stage(named, run, TINY_UPDATES, 0, TINY)
    belief = recipe_config("fast", config="no_walls", observation="belief", updates=TINY_UPDATES, seed=0, **TINY)
    check_same_recipe(run, belief)
    with pytest.raises(
        ValueError,
        match=r"other settings \(observation='belief' there, 'paper' here, env.observation='belief' there, 'paper' here\)",
    ):
        check_same_recipe(run, recipe_config("fast", config="no_walls", updates=TINY_UPDATES, seed=0, **TINY))


def test_any_training_setting_reaches_reproduce_and_its_card_gives_it_back():
    from plumeseek.cli import build_parser, reproduce_overrides
    from plumeseek.reproduce import settings_options, train_options

    parser = build_parser()
    argv = ["reproduce", "--observation", "belief", "--train-set", "td_target=expected", "n-step=1", "edge_walls=true"]
    overrides = reproduce_overrides(parser.parse_args(argv))
    assert overrides == {"observation": "belief", "td_target": "expected", "n_step": 1, "edge_walls": True}
    text = settings_options(overrides)
    assert text == " --observation belief --train-set edge_walls=true n_step=1 td_target=expected"
    assert reproduce_overrides(parser.parse_args(["reproduce", *text.split()])) == overrides  # the card's command trains the same
    train_args = parser.parse_args(["train", *train_options(overrides).split()])  # and its plumeseek train line
    assert {name: getattr(train_args, name) for name in overrides} == overrides
    for bad, named in (
        ("n_step=two", "n_step takes an int"),
        ("seed=3", "--seeds"),
        ("observation=paper", "--observation"),
        ("learning_rate=1", "'learning_rate' is no training setting"),
        ("n_step", "FIELD=VALUE"),
    ):
        with pytest.raises(ValueError, match=named):
            reproduce_overrides(parser.parse_args(["reproduce", "--train-set", bad]))
