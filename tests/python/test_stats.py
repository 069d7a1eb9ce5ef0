"""plumeseek.stats: the bootstrap interval across seeds, and what one seed shows instead."""

import numpy as np
import pytest

from plumeseek.stats import bootstrap, interval_text


def test_one_seed_has_a_value_and_no_interval():
    stat = bootstrap([0.945])
    assert stat == {"mean": 0.945, "ci95": None, "seeds": 1}
    assert interval_text(stat, 100) == "94.5 (1 seed)"
    assert interval_text(bootstrap([])) == "-"


def test_several_seeds_have_a_bootstrap_interval_inside_their_range():
    values = [0.91, 0.95, 0.97]
    stat = bootstrap(values)
    low, high = stat["ci95"]
    assert stat["mean"] == pytest.approx(np.mean(values)) and stat["seeds"] == 3
    assert min(values) - 1e-12 <= low < high <= max(values) + 1e-12
    assert interval_text(stat, 100) == f"{100 * np.mean(values):.1f} [{100 * low:.1f}, {100 * high:.1f}]"
    assert bootstrap(values) == stat  # a fixed resampling seed: the same numbers give the same interval
