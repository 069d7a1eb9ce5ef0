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


# Hypothesis: the same examples on every run and host (derandomized, no example database) and no
# deadline, so no property test depends on the host's speed.
from hypothesis import settings  # noqa: E402

settings.register_profile("plumeseek", derandomize=True, database=None, deadline=None, max_examples=100)
settings.load_profile("plumeseek")
