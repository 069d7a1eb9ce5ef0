"""plumeseek robustness on a few episodes: every axis and combination evaluated, the unperturbed
cells equal to a plain evaluation, the plume section's puff and movie worlds with steps paired
against space-aware infotaxis, the outputs written, and bad input refused."""

import json
from pathlib import Path

import pytest

import plumeseek
from plumeseek.cli import main
from plumeseek.evaluation import evaluate
from plumeseek.robustness import AXES, COMBINED, robustness
from plumeseek.stats import paired_difference
from plumeseek.worlds import load_world

MODELS = Path(__file__).resolve().parents[2] / "models"


def test_every_axis_and_combination_on_the_same_episodes(tmp_path):
    policies = ["greedy", "space_aware_infotaxis", str(MODELS / "no_walls" / "policy.onnx")]
    report = robustness("no_walls", policies, episodes=30, out=tmp_path)
    assert set(report["axes"]) == set(AXES) and set(report["combined"]) == set(COMBINED)
    names = ["greedy", "space_aware_infotaxis", "policy.onnx"]
    plain = {n: evaluate(p, "no_walls", episodes=30) for n, p in zip(names, policies)}
    for axis, (_, values, _) in AXES.items():
        unperturbed = values.index(1.0 if axis == "release_rate" else 0.0)
        for name in names:
            cell = report["axes"][axis]["results"][name][unperturbed]
            assert cell == {"success_rate": plain[name].success_rate, "steps_mean": plain[name].steps_mean}, (axis, name)
    # Dropping every other reading hurts the model-based searcher somewhere on the grid.
    dropout = report["axes"]["sensor_dropout"]["results"]["space_aware_infotaxis"]
    assert dropout[-1]["steps_mean"] > dropout[0]["steps_mean"]
    assert json.loads((tmp_path / "robustness.json").read_text()) == report
    md = (tmp_path / "robustness.md").read_text()
    assert all(f"## {axis}" in md for axis in AXES) and "## Combined" in md
    assert (tmp_path / "robustness.png").stat().st_size > 10_000
    # The plume section: the model itself, then the puff plume with the searchers still reasoning with it.
    assert list(report["plumes"]) == ["Eq. 4-7", "puff"] and "## Plume" in md
    model = plumeseek.EnvConfig.preset("no_walls")
    puff = {n: evaluate(p, model.replace(plume="puff"), episodes=30, model=model) for n, p in zip(names, policies)}
    for label, played in (("Eq. 4-7", plain), ("puff", puff)):
        cells = report["plumes"][label]["results"]
        for name in names:
            assert (cells[name]["success_rate"], cells[name]["steps_mean"]) == (
                played[name].success_rate,
                played[name].steps_mean,
            )
        assert "paired" not in cells["space_aware_infotaxis"]
        assert cells["greedy"]["paired"] == paired_difference(played["greedy"].steps, played["space_aware_infotaxis"].steps)
    assert puff["greedy"].steps_mean != plain["greedy"].steps_mean  # another plume: other readings


def test_a_world_that_recurs_is_played_once(tmp_path, monkeypatch):
    import plumeseek.robustness as module

    calls = []
    monkeypatch.setattr(module, "evaluate", lambda *args, **kwargs: calls.append(args) or evaluate(*args, **kwargs))
    report = robustness("no_walls", ["greedy", "random"], episodes=4, out=tmp_path)
    # The unperturbed world is one value of each of the five axes and the plume section's Eq. 4-7.
    distinct = sum(len(values) for _, values, _ in AXES.values()) - (len(AXES) - 1) + len(COMBINED) + 1
    assert len(calls) == 2 * distinct
    unperturbed = report["axes"]["sensor_dropout"]["results"]["greedy"][0]
    assert report["plumes"]["Eq. 4-7"]["results"]["greedy"] == unperturbed


def test_a_site_preset_has_its_grid_and_its_puff_plume(tmp_path):
    report = robustness("room", ["random"], episodes=2, out=tmp_path)
    room = plumeseek.EnvConfig.preset("room")
    puff = evaluate("random", room.replace(plume="puff"), episodes=2, model=room)
    cell = report["plumes"]["puff"]["results"]["random"]
    assert (cell["success_rate"], cell["steps_mean"]) == (puff.success_rate, puff.steps_mean)


def test_bad_input_is_refused(tmp_path, capsys):
    assert (
        main(["robustness", "--config", "no_walls", "--policies", "nowhere.onnx", "--episodes", "5", "--out", str(tmp_path)]) == 2
    )
    assert "neither a baseline" in capsys.readouterr().err
    with pytest.raises(ValueError, match="episodes"):
        robustness("no_walls", ["greedy"], episodes=0, out=tmp_path)
    with pytest.raises(ValueError, match="config must be one of all_random, no_walls, fixed_start, room, hall, warehouse"):
        robustness("hall@80", ["greedy"], episodes=5, out=tmp_path)
    with pytest.raises(ValueError, match="each policy once"):
        robustness("no_walls", ["greedy", "greedy"], episodes=5, out=tmp_path)


def test_a_movie_world_is_a_column_of_the_plume_section_and_a_bad_one_is_refused(tmp_path, capsys):
    movie = tmp_path / "plume.npz"
    assert main(["movie", "--config", "no_walls", "--set", "plume=puff", "--frames", "150", "--out", str(movie)]) == 0
    world_file = tmp_path / "plume.toml"
    world_file.write_text('preset = "no_walls"\nmovie = "plume.npz"\n')
    argv = ["robustness", "--config", "all_random", "--policies", "greedy", "space_aware_infotaxis", "--episodes", "6"]
    assert main(argv + ["--movie", str(world_file), "--out", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert list(report["plumes"]) == ["Eq. 4-7", "puff", "movie"] and report["plumes"]["movie"]["world"] == "plume"
    played = evaluate("greedy", load_world(world_file), episodes=6)
    cell = report["plumes"]["movie"]["results"]["greedy"]
    assert (cell["success_rate"], cell["steps_mean"]) == (played.success_rate, played.steps_mean)
    assert "`plume`" in (tmp_path / "out" / "robustness.md").read_text()
    assert main(argv + ["--movie", str(movie), "--out", str(tmp_path / "bad")]) == 2
    assert "give a world file (.toml) with movie = FILE" in capsys.readouterr().err
    plain = tmp_path / "plain.toml"
    plain.write_text('preset = "no_walls"\n')
    assert main(argv + ["--movie", str(plain), "--out", str(tmp_path / "bad")]) == 2
    assert "names no movie" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()  # refused before any episode was played


def test_two_policy_files_of_one_name_are_told_apart_by_their_paths(tmp_path):
    shipped = MODELS / "no_walls" / "policy.onnx"
    copy = tmp_path / "policy.onnx"
    copy.write_bytes(shipped.read_bytes())
    report = robustness("no_walls", [str(shipped), str(copy)], episodes=5, out=tmp_path / "out")
    assert report["policies"] == [str(shipped), str(copy)]
    cells = report["axes"]["sensor_background"]["results"]
    assert cells[str(shipped)] == cells[str(copy)]


def test_a_folder_of_training_seeds_is_each_seed_and_their_mean_with_an_interval(tmp_path):
    from plumeseek.train import train
    from test_train import small_settings

    folder = tmp_path / "recipe"
    for seed in (0, 1):
        train(small_settings(height=10, width=10, updates=60, seed=seed), folder / f"seed{seed}", progress=False)
    report = robustness("no_walls", ["greedy", str(folder)], episodes=8, out=tmp_path / "out")
    members = [str(folder / f"seed{s}" / "policy.pt") for s in (0, 1)]
    assert report["policies"] == ["greedy", *members]
    group = report["groups"][str(folder)]
    assert group["members"] == members
    for axis, data in report["axes"].items():
        for i, cell in enumerate(group["axes"][axis]):
            each = [data["results"][m][i]["success_rate"] for m in members]
            assert cell["success_rate"]["mean"] == pytest.approx(sum(each) / 2)
            assert min(each) <= cell["success_rate"]["ci95"][0] <= cell["success_rate"]["ci95"][1] <= max(each)
    worst = [
        min(
            [c["success_rate"] for d in report["axes"].values() for c in d["results"][m]]
            + [c["results"][m]["success_rate"] for c in report["combined"].values()]
        )
        for m in members
    ]
    assert group["worst_success_rate"]["mean"] == pytest.approx(sum(worst) / 2)
    assert "2 training seeds as one recipe" in (tmp_path / "out" / "robustness.md").read_text()
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="holds no seed"):
        robustness("no_walls", [str(tmp_path / "empty")], episodes=5, out=tmp_path / "none")
