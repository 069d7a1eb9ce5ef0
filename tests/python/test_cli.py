"""The command line's own options: plumeseek --version."""

import subprocess
import sys

import numpy as np
import onnxruntime
import pytest
import torch

import plumeseek
from plumeseek import _core
from plumeseek.cli import main


def test_version_names_plumeseek_its_core_and_the_libraries_one_a_line(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        f"plumeseek {plumeseek.__version__}",
        f"compiled core {_core.__version__} ({_core.BUILD_INFO})",
        f"torch {torch.__version__}",
        f"numpy {np.__version__}",
        f"onnxruntime {onnxruntime.__version__}",
        f"python {sys.version.split()[0]}",
    ]


def test_version_from_the_installed_command():
    out = subprocess.run([sys.executable, "-m", "plumeseek", "--version"], capture_output=True, text=True, check=True).stdout
    assert out.splitlines()[0] == f"plumeseek {plumeseek.__version__}"
