"""Files from others never run code: a .pt file whose pickle would create a marker file is
refused by every command that reads one, in one line with exit 2, and the marker never appears;
a checkpoint of plumeseek 0.1.0 (numpy revisit counts) still resumes."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from plumeseek import torch_files
from plumeseek.cli import main
from plumeseek.policy_files import POLICY_FORMAT
from plumeseek.train import CHECKPOINT, load_run_config, train
from cases import TINY_TRAIN

PACKAGE = Path(torch_files.__file__).resolve().parent


class CreatesMarker:
    """Unpickling this calls open(marker, "w"): the file appears if the loader runs code."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return open, (self.marker, "w")


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("safe") / "run"
    assert main(["train", *TINY_TRAIN, "--out", str(out)]) == 0
    return out


def crafted_run(run: Path, tmp_path: Path, name: str, payload) -> tuple[Path, Path]:
    folder, marker = tmp_path / "run", tmp_path / "marker"
    shutil.copytree(run, folder)
    torch.save(payload(CreatesMarker(marker)), folder / name)
    return folder, marker


COMMANDS = {
    "policy.pt": [
        ["evaluate", "--policy", "D/policy.pt", "--config", "no_walls", "--episodes", "5"],
        ["compare", "--policies", "D/policy.pt", "--config", "no_walls", "--episodes", "5"],
        ["render", "--policy", "D/policy.pt", "--config", "no_walls", "--out", "D/episode.png"],
        ["export", "D", "-o", "D/exported.onnx", "--test-episodes", "0"],
        ["revisit-penalty", "D/policy.pt", "--set", "1"],
    ],
    "checkpoint.pt": [["train", "--resume", "D", "--quiet"]],
}
PAYLOADS = {  # the crafted object on its own, and hidden inside a file that looks right
    "alone": lambda crafted: crafted,
    "inside": lambda crafted: {
        "format": POLICY_FORMAT,
        "network_config": {},
        "state_dict": {"w": torch.zeros(2)},
        "extra": crafted,
    },
}


@pytest.mark.parametrize("payload", list(PAYLOADS))
@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_crafted_pickle_is_refused_without_running(run, tmp_path, capsys, name, payload):
    folder, marker = crafted_run(run, tmp_path, name, PAYLOADS[payload])
    for command in COMMANDS[name]:
        argv = [part.replace("D", str(folder)) for part in command]
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, (argv, err)
        assert not marker.exists(), f"{argv} ran the file's code"
        if command[0] != "revisit-penalty":  # that one takes an .onnx file and refuses a .pt by its name
            assert str(folder / name) in err[0] and "nothing in it was run" in err[0], (argv, err)
            assert "io.open" in err[0], err  # the refusal names what the file would have called


def test_the_checks_of_a_file_run_on_data_loaded_without_code(tmp_path):
    """The payload of the issue: a well-formed file with the tag and a wrong network_config."""
    path = tmp_path / "bogus.pt"
    torch.save({"format": POLICY_FORMAT, "network_config": {"bogus": 1}, "state_dict": {}}, path)
    assert main(["evaluate", "--policy", str(path), "--config", "no_walls", "--episodes", "5"]) == 2


def test_a_checkpoint_of_plumeseek_0_1_0_resumes(run, tmp_path):
    """0.1.0 wrote the revisit counts as a numpy array: it loads under the numpy allowlist (its
    array constructor and dtypes, nothing that calls code) and resumes."""
    folder = tmp_path / "old"
    shutil.copytree(run, folder)
    checkpoint = torch_files.load(folder / CHECKPOINT, "checkpoint")
    checkpoint["loop"]["visits"] = checkpoint["loop"]["visits"].numpy()
    torch.save(checkpoint, folder / CHECKPOINT)
    assert set(torch.serialization.get_unsafe_globals_in_checkpoint(folder / CHECKPOINT)) <= torch_files.ALLOWED_NAMES
    done = checkpoint["counters"]["updates"]
    cfg = load_run_config(folder)
    train(cfg.__class__(**{**cfg.__dict__, "updates": done + 10}), folder, resume=True, progress=False)
    later = torch_files.load(folder / CHECKPOINT, "checkpoint")
    assert later["counters"]["updates"] >= done + 10
    assert isinstance(later["loop"]["visits"], torch.Tensor)  # new files hold tensors only
    assert torch.serialization.get_unsafe_globals_in_checkpoint(folder / CHECKPOINT) == []


def test_files_written_now_hold_no_numpy_objects(run):
    for name in ("policy.pt", CHECKPOINT):
        assert torch.serialization.get_unsafe_globals_in_checkpoint(run / name) == [], name


def test_storable_turns_numpy_into_tensors_and_numbers():
    value = torch_files.storable({"a": np.arange(3), "b": [np.float64(0.5), (np.int64(2),)], "c": "x"})
    assert isinstance(value["a"], torch.Tensor) and value["a"].tolist() == [0, 1, 2]
    assert value["b"] == [0.5, (2,)] and type(value["b"][0]) is float and type(value["b"][1][0]) is int


def test_no_reader_of_a_users_file_loads_unsafely():
    """No source of the package or the runtime asks torch or numpy to unpickle code."""
    sources = sorted(PACKAGE.rglob("*.py")) + sorted((PACKAGE.parent / "plumeseek_runtime").rglob("*.py"))
    assert len(sources) > 10
    for path in sources:
        text = path.read_text()
        assert "weights_only=False" not in text and "allow_pickle=True" not in text, path
