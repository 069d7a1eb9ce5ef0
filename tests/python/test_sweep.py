"""plumeseek sweep on a local Ray: a two-trial sweep checked against fresh test evaluations, a
rerun that keeps the finished trials, a failed trial reported beside a finished one, and bad
input refused before Ray starts."""

import json
import shutil
import socket
import sys

import numpy as np
import pytest
import ray

from plumeseek.evaluation import evaluate
from plumeseek.cli import build_parser
from plumeseek.sweep import aggregate, build_grid, check_fits, sweep, trial_name
from plumeseek.train import recipe_config

# A few seconds of training per trial; threads come from cpus_per_trial (1).
TINY = dict(
    height=6,
    width=6,
    num_envs=8,
    batch_size=8,
    learning_starts=200,
    replay_ratio=0.5,
    warmup_episodes=20,
    eval_episodes=30,
    replay_size=5000,
    eval_updates=20,
)
UPDATES = 40
EPISODES = 40


def run_sweep(out, seeds=(0,), **changes):
    arguments = dict(
        configs=["no_walls"], seeds=list(seeds), settings={}, updates=UPDATES, out=out, episodes=EPISODES, overrides=TINY
    )
    arguments.update(changes)
    return sweep(**arguments)


def trial_files(out):
    """Every file of the trials' run directories and its modification time."""
    return {path: path.stat().st_mtime_ns for path in (out / "trials").rglob("*") if path.is_file()}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "two-seeds"
    return out, run_sweep(out, [0, 1])


def refuse_ray(*args, **kwargs):
    raise AssertionError("Ray was started")


@pytest.fixture
def no_ray(monkeypatch):
    monkeypatch.setattr(ray, "init", refuse_ray)


def test_a_sweep_writes_its_summary_and_each_trial_matches_a_fresh_evaluation(finished):
    out, summary = finished
    for name in ("summary.json", "summary.md", "curves.png", "sweep.json"):
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text()) == summary
    assert [(t["seed"], t["error"]) for t in summary["trials"]] == [(0, None), (1, None)]
    for trial in summary["trials"]:
        assert trial["updates"] >= UPDATES
        env = recipe_config("fast", config="no_walls", seed=trial["seed"], updates=UPDATES, **TINY).env_config()
        fresh = evaluate(f"{trial['run_dir']}/policy.pt", env, episodes=EPISODES, seed=0)
        assert (trial["success_rate"], trial["steps_mean"]) == (fresh.success_rate, fresh.steps_mean)
    assert aggregate(summary["trials"]) == summary["aggregate"]  # the intervals recompute exactly
    (row,) = summary["aggregate"]
    successes = [t["success_rate"] for t in summary["trials"]]
    assert row["seeds"] == 2 and row["failed"] == 0
    assert row["success_rate"]["mean"] == pytest.approx(np.mean(successes))
    low, high = row["success_rate"]["ci95"]
    assert min(successes) <= low <= high <= max(successes)
    assert "no_walls-seed1" in (out / "summary.md").read_text()


def test_a_rerun_keeps_the_finished_trials_and_runs_only_the_added_seed(finished, tmp_path, monkeypatch):
    out = tmp_path / "sweep"
    shutil.copytree(finished[0], out)  # keeps the modification times
    before = trial_files(out)
    with monkeypatch.context() as patch:  # nothing to run: Ray is not even started
        patch.setattr(ray, "init", refuse_ray)
        again = run_sweep(out, [0, 1])
    assert trial_files(out) == before
    assert [t["success_rate"] for t in again["trials"]] == [t["success_rate"] for t in finished[1]["trials"]]
    grown = run_sweep(out, [0, 1, 2])
    assert {path: time for path, time in trial_files(out).items() if path in before} == before
    assert [(t["seed"], t["error"]) for t in grown["trials"]] == [(0, None), (1, None), (2, None)]
    assert grown["aggregate"][0]["seeds"] == 3
    tune_runs = sorted(path.name for path in (out / "ray").iterdir())
    assert tune_runs == ["run-001", "run-002"]  # Tune's records: the first sweep, then the one with seed 2 only
    assert [path.name for path in (out / "ray" / "run-002").iterdir() if path.is_dir()] == ["no_walls-seed2"]


def test_a_failed_trial_is_reported_and_the_other_finishes(tmp_path):
    out = tmp_path / "sweep"
    broken = out / "trials" / trial_name("no_walls", {}, 1)
    broken.mkdir(parents=True)
    (broken / "checkpoint.pt").write_bytes(b"not a checkpoint")  # the trial resumes from it, and fails
    summary = run_sweep(out, [0, 1])
    done, failed = summary["trials"]
    assert done["error"] is None and (out / "trials" / done["name"] / "test.json").is_file()
    assert failed["error"] and failed["success_rate"] is None
    assert summary["aggregate"][0]["seeds"] == 1 and summary["aggregate"][0]["failed"] == 1
    assert failed["error"] in (out / "summary.md").read_text()


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"settings": {"no_such_field": ["1"]}}, r"no_such_field"),
        ({"settings": {"batch_size": ["abc"]}}, r"batch_size.*'abc'"),
        ({"settings": {"batch_size": ["1.5"]}}, r"batch_size.*'1.5'"),
        ({"settings": {"mask_illegal": ["yes"]}}, r"mask_illegal.*'yes'"),
        ({"settings": {"lr": ["0.001", "-1"]}}, r"lr.*-1"),  # valid by type, refused by TrainConfig.validate
        ({"settings": {"lr": ["0.001", "1e-3"]}}, r"lr.*twice"),
        ({"settings": {"seed": ["3"]}}, r"seed.*--seeds"),
        ({"overrides": {"num_envz": 4}}, r"num_envz"),
        ({"updates": 0}, r"updates.*0"),
        ({"seeds": []}, r"seeds"),
        ({"seeds": [1, 2, 1]}, r"seeds.*\[1\]"),
        ({"configs": ["nowhere"]}, r"config.*nowhere"),
        ({"cpus_per_trial": 0}, r"cpus_per_trial.*0"),
        ({"address": "no-port-here"}, r"address.*no-port-here"),
        ({"address": f"127.0.0.1:{closed_port()}"}, r"address.*127\.0\.0\.1"),
    ],
)
def test_bad_input_is_refused_before_ray_starts(changes, message, tmp_path, no_ray):
    with pytest.raises(ValueError, match=message):
        run_sweep(tmp_path / "never", **changes)
    assert not (tmp_path / "never").exists()


def test_a_rerun_with_other_shared_settings_is_refused(finished, no_ray):
    with pytest.raises(ValueError, match=rf"updates={UPDATES}.*{UPDATES + 1}"):
        run_sweep(finished[0], [0, 1], updates=UPDATES + 1)


def test_the_command_line_parses_set_values_with_the_fields_types(tmp_path, no_ray):
    parser = build_parser()
    base = ["sweep", "--config", "no_walls", "--seeds", "0", "--updates", "10", "--out", str(tmp_path / "never")]
    for setting, message in (("lr=fast", r"lr.*'fast'"), ("lr", r"FIELD=V1,V2"), ("edge-walls=maybe", r"edge_walls.*'maybe'")):
        args = parser.parse_args(base + ["--set", setting])
        with pytest.raises(ValueError, match=message):
            args.run(args)


def test_trial_names_follow_the_settings_in_name_order(tmp_path):
    trials = build_grid(["no_walls"], [3], {"mask_illegal": ["false"], "lr": ["0.001", "1e-4"]}, UPDATES, tmp_path, 1, TINY)
    assert [t.name for t in trials] == [
        "no_walls-lr=0.001-mask_illegal=false-seed3",
        "no_walls-lr=0.0001-mask_illegal=false-seed3",
    ]
    assert trials[1].train_config.lr == 1e-4 and trials[1].train_config.mask_illegal is False
    assert trials[0].train_config.threads == 1 and trials[0].run_dir == tmp_path / "trials" / trials[0].name


def test_a_mixture_of_worlds_is_swept_as_one_setting(tmp_path):
    size_free = {"observation": "belief", "view": "egocentric", "height": 10, "width": 10}
    trials = build_grid(["all_random"], [0], {"mix": ["room+hall@60", "hall"]}, UPDATES, tmp_path, 1, {**TINY, **size_free})
    assert [t.name for t in trials] == ["all_random-mix=room+hall_60-seed0", "all_random-mix=hall-seed0"]
    assert trials[0].train_config.mix == ["room", "hall@60"] and trials[1].train_config.mix == ["hall"]
    with pytest.raises(ValueError, match=r"trial all_random-mix=attic-seed0: world 'attic' must be a preset"):
        build_grid(["all_random"], [0], {"mix": ["attic"]}, UPDATES, tmp_path, 1, {**TINY, **size_free})


def test_a_trial_no_node_can_hold_is_refused():
    nodes = [{"Alive": True, "Resources": {"CPU": 2.0}}, {"Alive": False, "Resources": {"CPU": 64.0, "GPU": 8.0}}]
    check_fits(nodes, 2, 0)
    with pytest.raises(ValueError, match=r"cpus_per_trial=3.*2 CPUs"):
        check_fits(nodes, 3, 0)
    with pytest.raises(ValueError, match=r"gpus_per_trial=1"):
        check_fits(nodes, 1, 1)


def test_without_ray_the_sweep_exits_2_saying_what_to_install(tmp_path, monkeypatch, capsys):
    """Ray is an extra (pip install 'plumeseek[sweep]'): without it, one line and status 2."""
    from plumeseek.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    code = main(["sweep", "--config", "no_walls", "--seeds", "0", "--updates", "10", "--out", str(tmp_path / "sweep")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Ray Tune, which is not installed: pip install 'plumeseek[sweep]'" in err[0], err
