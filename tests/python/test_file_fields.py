"""Well-formed files with the wrong contents (Hypothesis): a valid policy.pt, checkpoint.pt and
policy.onnx metadata, each mutated (a field dropped or added, a type changed, NaN or an
out-of-range value put in), either load and play or are refused with a one-line ValueError
naming the file and the field; never any other exception."""

import copy
import json
import math
import shutil
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import plumeseek
from plumeseek import torch_files
from plumeseek.cli import main
from plumeseek.policy_files import load_policy, load_policy_file
from plumeseek.run_directory import RunDirectory
from plumeseek.train import CHECKPOINT, Training, load_checkpoint, load_run_config
from cases import TINY_TRAIN

# The tiny run with 4 envs and a 2,000-transition replay (a later option overrides an earlier one).
SMALL_RUN = [*TINY_TRAIN, "--num-envs", "4", "--replay-size", "2000"]
# What a mutation puts in place of a field.
VALUES = [
    None,
    "text",
    -1,
    0,
    2**40,
    1.5,
    math.nan,
    math.inf,
    True,
    [],
    {},
    [1, 2],
    {"unexpected": 1},
    torch.zeros(3),
    torch.tensor(math.nan),
    np.arange(2),
]
UNKNOWN = "unexpected_field"


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    """A model-free and a belief run of a few updates, each exported."""
    base = tmp_path_factory.mktemp("fields")
    out = {}
    for observation in ("paper", "belief"):
        run = base / observation
        assert main(["train", *SMALL_RUN, "--observation", observation, "--out", str(run)]) == 0
        assert main(["export", str(run), "-o", str(run / "policy.onnx"), "--test-episodes", "5"]) == 0
        out[observation] = run
    out["scratch"] = base / "scratch"
    out["scratch"].mkdir()
    return out


def paths_of(value, prefix=(), depth=4) -> list:
    """Every path to a field inside dicts (and short lists and tuples), tensors as leaves."""
    found = []
    items = (
        value.items()
        if isinstance(value, dict)
        else enumerate(value)
        if isinstance(value, (list, tuple)) and len(value) <= 4
        else ()
    )
    for key, item in items:
        path = (*prefix, key)
        found.append(path)
        if depth > 1:
            found += paths_of(item, path, depth - 1)
    return found


def mutations(paths: list):
    """(path, operation, replacement): drop the field, add one beside it, or replace it."""
    replaced = st.tuples(st.sampled_from(paths), st.just("replace"), st.sampled_from(range(len(VALUES))))
    tensor_edit = st.tuples(st.sampled_from(paths), st.sampled_from(["nan", "reshape", "retype"]), st.just(0))
    structural = st.tuples(st.sampled_from(paths), st.sampled_from(["drop", "add"]), st.just(0))
    return st.one_of(replaced, tensor_edit, structural)


def mutated(payload, mutation):
    path, operation, index = mutation
    payload = copy.deepcopy(payload)
    parent = payload
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    if isinstance(parent, tuple):  # rebuild the tuple as a list, edit, and put it back
        grand = payload
        for step in path[:-2]:
            grand = grand[step]
        parent = list(parent)
        grand[path[-2]] = parent
    value = parent[key]
    if operation == "drop":
        del parent[key]
    elif operation == "add":
        (value if isinstance(value, dict) else parent if isinstance(parent, dict) else payload)[UNKNOWN] = 1
    elif operation == "replace":
        parent[key] = copy.deepcopy(VALUES[index])
    elif isinstance(value, torch.Tensor) and value.numel():
        if operation == "nan" and value.is_floating_point():
            value.view(-1)[0] = math.nan
        elif operation == "reshape":
            parent[key] = value.reshape(-1)[:-1] if value.numel() > 1 else value.reshape(1, 1)
        elif operation == "retype":
            parent[key] = value.to(torch.float64 if value.dtype != torch.float64 else torch.int64)
    return payload


def check_refusal(error: ValueError, path: Path, mutation) -> None:
    message = str(error)
    assert "\n" not in message, message
    assert str(path) in message, message
    top = mutation[0][0]
    # The field, or (a world changed into another valid one) the world it now says it was trained on.
    assert str(top) in message or UNKNOWN in message or "format" in message or "was trained on" in message, (mutation, message)


@settings(max_examples=150)
@given(data=st.data())
def test_a_mutated_policy_file_loads_and_plays_or_is_refused_by_name(runs, data):
    original = torch_files.load(runs["paper"] / "policy.pt", "policy")
    mutation = data.draw(mutations(paths_of(original)))
    path = runs["scratch"] / "policy.pt"
    torch.save(mutated(original, mutation), path)
    try:
        load_policy_file(path)
        policy = load_policy(path, plumeseek.EnvConfig.preset("no_walls"))
    except ValueError as error:
        check_refusal(error, path, mutation)
        return
    policy.reset(1)
    env = plumeseek.Env(plumeseek.EnvConfig.preset("no_walls"))
    env.reset(7)
    assert policy.act(np.asarray(env.obs, np.float32)[None]).shape == (1,)


def resumed_training(run: Path, folder: Path) -> Training:
    """The training that a resume of `run` from `folder` checks the checkpoint there against."""
    return Training(load_run_config(run), RunDirectory(folder))


@settings(max_examples=150)
@given(data=st.data())
def test_a_mutated_checkpoint_is_checked_before_anything_is_restored(runs, data):
    original = torch_files.load(runs["paper"] / CHECKPOINT, "checkpoint")
    mutation = data.draw(mutations(paths_of(original)))
    folder = runs["scratch"] / "run"
    folder.mkdir(exist_ok=True)
    path = folder / CHECKPOINT
    torch.save(mutated(original, mutation), path)
    try:
        load_checkpoint(resumed_training(runs["paper"], folder))
    except ValueError as error:
        check_refusal(error, path, mutation)


@settings(max_examples=15)
@given(data=st.data())
def test_a_mutated_checkpoint_resumes_or_is_refused_in_one_line(runs, tmp_path_factory, data):
    """The whole `train --resume`, restore included: exit 0, or exit 2 and one line."""
    import contextlib
    import io

    original = torch_files.load(runs["paper"] / CHECKPOINT, "checkpoint")
    mutation = data.draw(mutations(paths_of(original)))
    folder = runs["scratch"] / "resumed"
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(runs["paper"], folder)
    torch.save(mutated(original, mutation), folder / CHECKPOINT)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["train", "--resume", str(folder), "--quiet"])
    lines = err.getvalue().strip().splitlines()
    assert code == 0 or (code == 2 and len(lines) == 1 and str(folder / CHECKPOINT) in lines[0]), (mutation, code, lines)


def onnx_metadata(path: Path) -> dict:
    return {p.key: p.value for p in onnx.load(path).metadata_props}


def metadata_mutations(metadata: dict):
    """Drop an entry, add one, replace one with text that is not what it should hold, or change
    one field inside a JSON entry."""
    keys = sorted(metadata)
    garbage = ["", "nan", "-1", "0", "1e400", "[1, 2]", "{}", '{"a": 1}', "null", "true", '"text"', '["reading"]']
    inner = [k for k in keys if isinstance(json.loads(metadata[k]) if metadata[k][:1] in "[{" else None, dict)]
    return st.one_of(
        st.tuples(st.just("drop"), st.sampled_from(keys), st.just("")),
        st.tuples(st.just("add"), st.just(UNKNOWN), st.sampled_from(garbage)),
        st.tuples(st.just("replace"), st.sampled_from(keys), st.sampled_from(garbage)),
        st.tuples(
            st.just("inner"),
            st.sampled_from(inner),
            st.tuples(
                st.sampled_from(["a_w", "a_r", "height", "wall_mode", "trajectory", "success_distance", "fixed_walls"]),
                st.sampled_from(garbage),
            ),
        ),
    )


def with_metadata(source: Path, target: Path, entries: dict) -> None:
    model = onnx.load(source)
    del model.metadata_props[:]
    for key, value in entries.items():
        prop = model.metadata_props.add()
        prop.key, prop.value = key, value
    onnx.save(model, target)


@settings(max_examples=100)
@given(data=st.data(), observation=st.sampled_from(["paper", "belief"]))
def test_mutated_onnx_metadata_loads_and_plays_or_is_refused_by_name(runs, data, observation):
    from plumeseek_runtime import OnnxPolicy

    source = runs[observation] / "policy.onnx"
    entries = onnx_metadata(source)
    operation, key, value = data.draw(metadata_mutations(entries))
    if operation == "drop":
        del entries[key]
    elif operation == "inner":
        inner = json.loads(entries[key])
        inner[value[0]] = json.loads(value[1]) if value[1] not in ("", "nan") else value[1]
        entries[key] = json.dumps(inner)
    else:
        entries[key] = value
    path = runs["scratch"] / "policy.onnx"
    with_metadata(source, path, entries)
    config = plumeseek.EnvConfig.preset("no_walls").replace(observation=observation)
    try:
        policy = OnnxPolicy(path)
        load_policy(path, config)
        env = plumeseek.Env(config)
        env.reset(3)
        obs = np.asarray(env.obs, np.float32)
        if observation == "belief":
            tracker = policy.belief_tracker(np.zeros((10, 10), np.uint8), env.position, 0.0)
            tracker.observe(env.position, 0)
        policy.act(obs)
    except ValueError as error:
        message = str(error)
        assert "\n" not in message and (str(path) in message or "model" in message), (operation, key, value, message)
