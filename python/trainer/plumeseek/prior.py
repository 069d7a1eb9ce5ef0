"""The prior of a belief searcher unsure of the plume model: a grid of hypotheses over the
release rate, the wind offset and the sensor background (SourceBelief's PlumeHypothesis), which
the MARGINAL searchers and the robustness grid's searchers marginalise over."""

from __future__ import annotations

import math

from plumeseek._core import EnvConfig

# The robustness grid's release rates and wind offsets, as a uniform prior (a_s absolute).
DEFAULT_PRIOR = {"a_s": (0.25, 4.0), "wind_offset_deg": (-90.0, 90.0)}
PRIOR_POINTS = 5  # per field: 25 hypotheses for DEFAULT_PRIOR

# The model's numbers a marginalising belief can be unsure of (SourceBelief's PlumeHypothesis).
PRIOR_FIELDS = ("a_s", "wind_offset_deg", "sensor_background")


def marginal_prior(model: EnvConfig, ranges: dict | None = None, points: int | None = None) -> list[tuple[float, float, float]]:
    """The hypotheses of a belief unsure of the model's release rate, wind offset or sensor
    background: for each field of `ranges` ({field: (low, high)}, a uniform prior, a_s absolute as
    in --randomize; default DEFAULT_PRIOR), the midpoints of `points` (default PRIOR_POINTS) equal
    bins; every combination, equally likely."""
    ranges = DEFAULT_PRIOR if ranges is None else ranges
    points = PRIOR_POINTS if points is None else points
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise ValueError(f"points must be an integer >= 1, got {points!r}")
    unknown = sorted(set(ranges) - set(PRIOR_FIELDS))
    if unknown:
        raise ValueError(f"prior: fields {unknown} cannot be marginalised; expected some of {', '.join(PRIOR_FIELDS)}")
    axes = {}
    for name in PRIOR_FIELDS:
        low, high = ranges.get(name, (None, None))
        if low is None:
            axes[name] = [model.a_s if name == "a_s" else 0.0]
            continue
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(f"prior {name}={low:g}:{high:g}: need finite LOW <= HIGH")
        axes[name] = [low + (high - low) * (i + 0.5) / points for i in range(points)]
    if model.a_s <= 0:
        raise ValueError(f"prior: the model's a_s must be > 0 to scale, got {model.a_s!r}")
    return [
        (a_s / model.a_s, offset, background)
        for a_s in axes["a_s"]
        for offset in axes["wind_offset_deg"]
        for background in axes["sensor_background"]
    ]
