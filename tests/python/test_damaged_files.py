"""Damaged files: every command that reads a policy.pt, policy.onnx, checkpoint.pt or config.json
that is truncated, random bytes, empty or of another kind exits with status 2 and one line
naming the file, and leaves every file of the run as it was."""

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from plumeseek.cli import main
from cases import TINY_TRAIN

DAMAGES = ("truncated", "random", "empty", "wrong_kind")
# Each file, and the commands that read it (D: the run directory).
READERS = {
    "policy.pt": [
        ["evaluate", "--policy", "D/policy.pt", "--config", "no_walls", "--episodes", "5"],
        ["compare", "--policies", "D/policy.pt", "--config", "no_walls", "--episodes", "5"],
        ["render", "--policy", "D/policy.pt", "--config", "no_walls", "--out", "D/episode.png"],
        ["export", "D", "-o", "D/exported.onnx", "--test-episodes", "0"],
    ],
    "policy.onnx": [
        ["evaluate", "--policy", "D/policy.onnx", "--config", "no_walls", "--episodes", "5"],
        ["render", "--policy", "D/policy.onnx", "--config", "no_walls", "--out", "D/episode.png"],
    ],
    "checkpoint.pt": [["train", "--resume", "D", "--quiet"]],
    "config.json": [["train", "--resume", "D", "--quiet"]],
}
# What a file of the wrong kind holds instead: another of the run's files.
WRONG_KIND = {
    "policy.pt": "config.json",
    "policy.onnx": "policy.pt",
    "checkpoint.pt": "policy.onnx",
    "config.json": "training_curves.png",
}


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("damaged") / "run"
    assert main(["train", *TINY_TRAIN, "--out", str(out)]) == 0
    assert main(["export", str(out), "-o", str(out / "policy.onnx"), "--test-episodes", "0"]) == 0
    return out


def damaged(data: bytes, how: str, run: Path, name: str) -> bytes:
    if how == "truncated":
        return data[: len(data) // 2]
    if how == "random":
        return bytes((i * 197 + 71) % 256 for i in range(max(64, len(data) // 8)))
    if how == "empty":
        return b""
    return (run / WRONG_KIND[name]).read_bytes()


def digests(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()
    }


@pytest.mark.parametrize("how", DAMAGES)
@pytest.mark.parametrize("name", list(READERS))
def test_a_damaged_file_is_refused_by_every_reader_in_one_line(run, tmp_path, capsys, name, how):
    folder = tmp_path / "run"
    shutil.copytree(run, folder)
    (folder / name).write_bytes(damaged((run / name).read_bytes(), how, run, name))
    before = digests(folder)
    for command in READERS[name]:
        argv = [part.replace("D", str(folder)) for part in command]
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(folder / name) in err[0], (argv, err)
        assert digests(folder) == before, f"{argv} changed the run directory"


def test_a_run_of_another_network_shape_is_refused_on_resume(run, tmp_path, capsys):
    folder = tmp_path / "run"
    shutil.copytree(run, folder)
    config = json.loads((folder / "config.json").read_text())
    config["train"]["conv"] = "valid"
    (folder / "config.json").write_text(json.dumps(config))
    before = digests(folder)
    assert main(["train", "--resume", str(folder), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "checkpoint.pt" in err[0] and "network of another shape" in err[0]
    assert digests(folder) == before
