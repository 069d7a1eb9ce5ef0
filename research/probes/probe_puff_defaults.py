"""The grid search behind the puff plume's defaults (research/puff-worlds.md): for each candidate
of puff spread rate, centre-line diffusion, meander gain and radius, the time-mean concentration
of 12 plumes (60 s each, a 21 x 21 grid of 1 m cells, the source at its centre), binned in the
wind's frame, against Eq. 4-7 on the cells within 4 m (Manhattan) of the source; puff_amount is
each candidate's least-squares scale. Prints the five best and the chosen one's profiles.

    python research/probes/probe_puff_defaults.py
"""

from __future__ import annotations

import itertools

import numpy as np

from plumeseek._core import Env, EnvConfig

SIZE, FRAMES, PLUMES = 21, 60, 12
GRID = {
    "puff_spread_rate": (0.01, 0.05, 0.2, 0.5, 1.0),
    "puff_diffusion": (0.1, 0.2, 0.4, 0.7),
    "wind_meander_gain": (0.1, 0.2, 0.4, 0.8),
    "puff_radius_m": (0.1, 0.3),
}


def eq47(x: np.ndarray, y: np.ndarray, c: EnvConfig) -> np.ndarray:
    r_x = np.where((x >= 0) & (x * x * c.a_c <= 1), 1 - c.a_c * x * x, 0.0)
    width = c.a_w + c.a_d * np.maximum(x, 0)
    return c.a_s * (r_x * np.exp(-2 * (y / width) ** 2) + 1 / (c.a_r * (x * x + y * y + 1)))


def wind_frame_mean(fields: dict, plumes: int = PLUMES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Downwind x, crosswind y (whole metres) and the time-mean concentration there."""
    centre = SIZE // 2
    config = EnvConfig.preset("no_walls").replace(
        height=SIZE, width=SIZE, plume="puff", puff_substeps=10, start_mode="fixed", start_row=0, start_col=0,
        source_mode="fixed", source_row=centre, source_col=centre, episode_length=FRAMES, **fields,
    )  # fmt: skip
    env = Env(config)
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    east, north = cols - centre, centre - rows
    sums, counts = {}, {}
    for seed in range(plumes):
        env.reset(seed)
        angle = env.wind_angle
        x = np.rint(east * np.cos(angle) + north * np.sin(angle)).astype(int)
        y = np.rint(north * np.cos(angle) - east * np.sin(angle)).astype(int)
        frames = env.record_movie(FRAMES).concentration
        for key in itertools.product(range(-2, 9), range(-4, 5)):
            chosen = (x == key[0]) & (y == key[1])
            if chosen.any():
                values = frames[:, chosen]
                sums[key] = sums.get(key, 0.0) + values.sum()
                counts[key] = counts.get(key, 0) + values.size
    keys = sorted(sums)
    return (np.array([k[0] for k in keys]), np.array([k[1] for k in keys]), np.array([sums[k] / counts[k] for k in keys]))


def main() -> None:
    paper = EnvConfig()
    scored = []
    for values in itertools.product(*GRID.values()):
        fields = dict(zip(GRID, values))
        x, y, mean = wind_frame_mean(fields)
        reference = eq47(x.astype(float), y.astype(float), paper)
        near = (np.abs(x) + np.abs(y) <= 4) & ~((x == 0) & (y == 0))
        # The mean scales with puff_amount: the least-squares amount is the default's times this.
        scale = (reference[near] * mean[near]).sum() / (mean[near] ** 2).sum() * EnvConfig().puff_amount
        fit = scale / EnvConfig().puff_amount * mean[near]
        error = np.sqrt(((fit - reference[near]) ** 2).mean()) / reference[near].mean()
        scored.append((error, scale, fields))
    scored.sort(key=lambda s: s[0])
    for error, scale, fields in scored[:5]:
        print(f"error {error:.3f}  puff_amount {scale:.3f}  {fields}")
    error, scale, fields = scored[0]
    x, y, mean = wind_frame_mean(fields, plumes=30)
    reference = eq47(x.astype(float), y.astype(float), paper)
    for offset in (0, 1, 2):
        chosen = y == offset
        print(f"{offset} m across, x = {x[chosen].tolist()}")
        print("  puff    ", np.round(scale / EnvConfig().puff_amount * mean[chosen], 2).tolist())
        print("  Eq. 4-7 ", np.round(reference[chosen], 2).tolist())


if __name__ == "__main__":
    main()
