"""pytest setup: the numpy reference (numpy_reference.py) and the shared cases (cases.py) are
imported from this folder, whatever the import mode."""

import pathlib
import sys

import numpy as np
import pytest

HERE = pathlib.Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
