"""The whole pipeline on a tiny budget: every output, tables that agree with the data, figures."""

import json
import os
import re

import pytest
from PIL import Image

from plumeseek.reproduce import CONFIGS, reproduce

TINY_UPDATES = 60  # per configuration
TINY = dict(num_envs=8, learning_starts=100, batch_size=8, eval_episodes=20, eval_updates=10**9, checkpoint_updates=10**9,
            warmup_episodes=5)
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
        for name in ("policy.onnx", "results.json", "train/policy.pt", "train/summary.json"):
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
        training = results["configs"][config]["training"]
        assert training["env_steps"] > 0 and training["seed"] == 0 and training["eval_episodes"] == TINY["eval_episodes"]
    training_rows = [line for line in report.split("## Training")[1].splitlines() if line.startswith("| ") and "(update " in line]
    assert len(training_rows) == len(CONFIGS) and all(line.split("|")[2].strip() == "0" and f"; {TINY['eval_episodes']})" in line for line in training_rows)
    assert results["machine"] in report


def modified_times(pipeline, name):
    return {c: (pipeline / c / name).stat().st_mtime_ns for c in CONFIGS}


def test_running_again_resumes_the_finished_parts(pipeline):
    stamps = modified_times(pipeline, "train/summary.json")
    onnx = modified_times(pipeline, "policy.onnx")
    reproduce(pipeline, updates=TINY_UPDATES, episodes=40, seed=0, overrides=TINY)
    assert stamps == modified_times(pipeline, "train/summary.json")
    assert onnx == modified_times(pipeline, "policy.onnx")


def test_a_retrained_policy_is_exported_and_evaluated_again(pipeline):
    onnx = modified_times(pipeline, "policy.onnx")
    results = modified_times(pipeline, "results.json")
    policy = pipeline / "no_walls" / "train" / "policy.pt"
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
        assert f"plumeseek reproduce --updates {TINY_UPDATES}" in card and f"--config {config}" in card
        assert (models / config / "policy.onnx").read_bytes() == (pipeline / config / "policy.onnx").read_bytes()
    out = reproduce(tmp_path / "shipped", skip_training=True, episodes=30, seed=0, configs=("no_walls",), models=models)
    results = json.loads((out / "results.json").read_text())
    assert results["skip_training"] and results["configs"]["no_walls"]["results"]["drqn"]["episodes"] == 30
    assert "shipped" in (out / "report.md").read_text()
    with pytest.raises(ValueError, match="--skip-training"):
        reproduce(tmp_path / "bad", skip_training=True, ship_to=tmp_path / "m")
