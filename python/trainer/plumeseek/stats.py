"""Across-seed statistics: a mean and its 95 % percentile-bootstrap interval, with a fixed
resampling seed so every interval recomputes exactly from the numbers it was drawn from."""

from __future__ import annotations

import numpy as np

BOOTSTRAP_SEED = 0
BOOTSTRAP_RESAMPLES = 10_000


def bootstrap(values: list[float]) -> dict:
    """The mean and a 95 % percentile-bootstrap interval of it (resampling the seeds)."""
    if not values:
        return {"mean": None, "ci95": None}
    sample = np.asarray(values, dtype=np.float64)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    means = rng.choice(sample, size=(BOOTSTRAP_RESAMPLES, len(sample))).mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return {"mean": float(sample.mean()), "ci95": [float(low), float(high)]}


def interval_text(stat: dict, scale: float = 1.0, digits: int = 1) -> str:
    """'mean [low, high]' of a bootstrap() result, times scale; '-' without values."""
    if stat["mean"] is None:
        return "-"
    low, high = stat["ci95"]
    return f"{scale * stat['mean']:.{digits}f} [{scale * low:.{digits}f}, {scale * high:.{digits}f}]"
