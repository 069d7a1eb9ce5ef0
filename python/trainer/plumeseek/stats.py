"""Statistics of the reports: across seeds, a mean and its 95 % percentile-bootstrap interval,
with a fixed resampling seed so every interval recomputes exactly from the numbers it was drawn
from; across the same seeded episodes, a paired difference and its standard error; for one
success rate, its Wilson interval."""

from __future__ import annotations

import math

import numpy as np

BOOTSTRAP_SEED = 0
BOOTSTRAP_RESAMPLES = 10_000


def bootstrap(values: list[float]) -> dict:
    """The mean and a 95 % percentile-bootstrap interval of it (resampling the seeds); one
    seed has no interval (ci95 None): resampling one number only gives it back."""
    if not values:
        return {"mean": None, "ci95": None, "seeds": 0}
    sample = np.asarray(values, dtype=np.float64)
    if len(sample) == 1:
        return {"mean": float(sample[0]), "ci95": None, "seeds": 1}
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    means = rng.choice(sample, size=(BOOTSTRAP_RESAMPLES, len(sample))).mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return {"mean": float(sample.mean()), "ci95": [float(low), float(high)], "seeds": len(sample)}


def interval_text(stat: dict, scale: float = 1.0, digits: int = 1) -> str:
    """'mean [low, high]' of a bootstrap() result, times scale; 'mean (1 seed)' for one value,
    '-' for none."""
    if stat["mean"] is None:
        return "-"
    if stat["ci95"] is None:
        return f"{scale * stat['mean']:.{digits}f} (1 seed)"
    low, high = stat["ci95"]
    return f"{scale * stat['mean']:.{digits}f} [{scale * low:.{digits}f}, {scale * high:.{digits}f}]"


def paired_difference(values: np.ndarray, reference: np.ndarray) -> dict:
    """The mean of values - reference over pairs measured on the same episodes, its standard error
    (the differences' sample deviation over the root of their count) and how many pairs differ.
    Pairing removes what the episodes share, so it resolves far smaller differences than two means."""
    values = np.asarray(values, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if values.ndim != 1 or values.shape != reference.shape or len(values) < 2:
        raise ValueError(f"need two equal 1-D samples of at least 2 pairs, got shapes {values.shape} and {reference.shape}")
    differences = values - reference
    return {
        "mean": float(differences.mean()),
        "standard_error": float(differences.std(ddof=1) / np.sqrt(len(differences))),
        "differ": int(np.count_nonzero(differences)),
        "pairs": len(differences),
    }


def wilson_interval(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson interval of a success rate."""
    z, p = 1.96, successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)  # only rounding crosses 0 or 1
