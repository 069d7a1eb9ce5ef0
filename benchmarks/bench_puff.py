"""The puff plume (plume = "puff") against the paper's time-averaged plume and pompy, and its cost.

Part 1 checks the model: plumeseek's puff plume and pompy 0.1.1 (Farrell et al. 2002 in Python),
run with the same parameters on the same region, and the paper's Eq. 4-7 beside them. From the
concentration a sensor sees every second, after the plumes' warm-up, it compares
- the time-mean concentration along the wind and across it, 5 m downwind;
- intermittency: the fraction of zero readings (Poisson counts of the concentration) against distance;
- the autocorrelation of the concentration, and of the readings, 5 m downwind.
Part 2 times VecEnv steps with random moves on Eq. 4-7 worlds and on the same worlds with
plume = "puff" (resets and their warm-up included; random moves crash within a few steps, so
resets weigh much more than in a search), in one run, and prints the ratio; then the puff plume
alone: a reset (its warm-up) and a step with one reading.

    pip install ".[puff-reference]"      # pompy 0.1.1 and scipy, for part 1's reference
    python benchmarks/bench_puff.py --plot docs/puff_validation.png

pompy 0.1.1 converts a (1, 1) array to a float, which current numpy refuses; the shim below
reads the spline's value with .item(). pompy's centre-line diffusion is a velocity scaled by dt
(its displacement per sub-step is scale x dt): scale = puff_diffusion / sqrt(dt) matches ours.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from plumeseek._core import EnvConfig, PuffPlume, VecEnv

HEIGHT, WIDTH, SOURCE = 15, 21, (7, 2)  # the wind blows east along row 7
ALONG = np.arange(1, 16)  # metres downwind of the source, on the axis
ACROSS = np.arange(-6, 7)  # metres across the wind, 5 m downwind
LAGS = np.arange(16)  # seconds


def world() -> EnvConfig:
    return EnvConfig.preset("no_walls").replace(height=HEIGHT, width=WIDTH, plume="puff")


def eq47(config: EnvConfig, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The paper's expected reading without walls (Eq. 4-7), x downwind and y across, metres."""
    r_x = np.where((x >= 0) & (x * x * config.a_c <= 1), 1 - config.a_c * x * x, 0.0)
    width = config.a_w + config.a_d * np.maximum(x, 0)
    return config.a_s * (r_x * np.exp(-2 * (y / width) ** 2) + 1 / (config.a_r * (x * x + y * y + 1)))


def sample_points() -> list[tuple[int, int]]:
    row, col = SOURCE
    return [(row, col + int(d)) for d in ALONG] + [(row - int(y), col + 5) for y in ACROSS]


def plumeseek_series(config: EnvConfig, runs: int, seconds: int) -> np.ndarray:
    """(runs, seconds, points): the concentration at sample_points() every step."""
    points = sample_points()
    out = np.empty((runs, seconds, len(points)))
    plume = PuffPlume(config)
    walls = np.zeros((config.height, config.width), bool)
    for run in range(runs):
        plume.reset(walls, SOURCE, 0.0, run)
        for t in range(seconds):
            out[run, t] = [plume.concentration(r, c) for r, c in points]
            plume.advance_step()
    return out


def pompy_series(config: EnvConfig, runs: int, seconds: int) -> np.ndarray:
    """The same sampling of pompy's plume, with plumeseek's parameters and region."""
    from pompy import models, processors

    class WindModel(models.WindModel):
        def velocity_at_pos(self, x, y):  # the shim: .item(), not float(), of the spline's (1, 1) array
            if not self._interp_set:
                self._set_interpolators()
            return np.array([self._interp_u(x, y).item(), self._interp_v(x, y).item()])

    margin = config.wind_node_m
    region = models.Rectangle(-margin, WIDTH * config.cell_m + margin, -margin, HEIGHT * config.cell_m + margin)
    nodes_x = int(math.floor(region.w / config.wind_node_m)) + 1
    nodes_y = int(math.floor(region.h / config.wind_node_m)) + 1
    dt = config.step_s / config.puff_substeps
    warmup = math.ceil(PuffPlume(config).warmup_s / config.step_s)  # the same warm-up as ours
    concentration = processors.ConcentrationValueCalculator(config.puff_amount)
    # pompy's y grows the other way from our rows: the plume is symmetric across the wind.
    points = [((c + 0.5) * config.cell_m, (r + 0.5) * config.cell_m) for r, c in sample_points()]
    out = np.empty((runs, seconds, len(points)))
    for run in range(runs):
        rng = np.random.RandomState(run)
        wind = WindModel(
            region, nodes_x, nodes_y, u_av=config.wind_speed_mps, v_av=0.0, k_x=config.wind_diffusivity,
            k_y=config.wind_diffusivity, noise_gain=config.wind_meander_gain, noise_damp=config.wind_meander_damping,
            noise_bandwidth=config.wind_meander_bandwidth, rng=rng,
        )  # fmt: skip
        plume = models.PlumeModel(
            region, ((SOURCE[1] + 0.5) * config.cell_m, (SOURCE[0] + 0.5) * config.cell_m, 0.0), wind,
            model_z_disp=False, centre_rel_diff_scale=config.puff_diffusion / math.sqrt(dt),
            puff_init_rad=config.puff_radius_m, puff_spread_rate=config.puff_spread_rate,
            puff_release_rate=config.puff_release_rate, init_num_puffs=0, max_num_puffs=8192, rng=rng,
        )  # fmt: skip
        for t in range(warmup + seconds):
            if t >= warmup:
                puffs = plume.puff_array
                out[run, t - warmup] = [
                    concentration.calc_conc_point(puffs, x, y) if len(puffs) else 0.0 for x, y in points
                ]  # fmt: skip
            for _ in range(config.puff_substeps):
                wind.update(dt)
                plume.update(dt)
    return out


def autocorrelation(series: np.ndarray) -> np.ndarray:
    """Of (runs, seconds) samples, at LAGS, pooled over runs."""
    centred = series - series.mean()
    return np.array(
        [(centred[:, : centred.shape[1] - lag] * centred[:, lag:]).mean() / max(centred.var(), 1e-300) for lag in LAGS]
    )


def statistics(series: np.ndarray, seed: int) -> dict:
    """Means along and across, zero-reading fractions along, and the autocorrelation 5 m downwind
    of the concentration and of the readings (Poisson counts of it)."""
    along, across = slice(0, len(ALONG)), slice(len(ALONG), None)
    readings = np.random.default_rng(seed).poisson(series)
    return {
        "mean_along": series[:, :, along].mean(axis=(0, 1)),
        "mean_across": series[:, :, across].mean(axis=(0, 1)),
        "zeros_along": (readings[:, :, along] == 0).mean(axis=(0, 1)),
        "autocorrelation": autocorrelation(series[:, :, 4]),
        "reading_autocorrelation": autocorrelation(readings[:, :, 4].astype(float)),
    }


def step_rate(config: EnvConfig, envs: int, steps: int) -> float:
    vec = VecEnv(config, envs, 0)
    vec.reset()
    actions = np.random.default_rng(0).integers(0, 4, (steps, envs), dtype=np.int64)
    start = time.perf_counter()
    for a in actions:
        vec.step(a)
    return steps * envs / (time.perf_counter() - start)


def plume_costs(config: EnvConfig, resets: int, steps: int) -> tuple[float, float]:
    """Milliseconds per reset (the warm-up) and microseconds per step of the puff plume alone, with one reading."""
    plume = PuffPlume(config)
    walls = np.zeros((config.height, config.width), bool)
    start = time.perf_counter()
    for seed in range(resets):
        plume.reset(walls, (config.height // 2, 1), 0.3, seed)
    reset_ms = 1e3 * (time.perf_counter() - start) / resets
    start = time.perf_counter()
    for _ in range(steps):
        plume.advance_step()
        plume.concentration(config.height // 2, config.width // 2)
    return reset_ms, 1e6 * (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=8, help="plumes per model (seeds)")
    parser.add_argument("--seconds", type=int, default=300, help="seconds sampled per plume, after the warm-up")
    parser.add_argument("--plot", default=None, help="write the four panels to this .png")
    parser.add_argument("--no-reference", action="store_true", help="skip pompy")
    args = parser.parse_args()
    config = world()
    print(f"puff plume: {config.height} x {config.width} cells of {config.cell_m:g} m, wind east at {config.wind_speed_mps:g} m/s, "
          f"{args.runs} plumes x {args.seconds} s each\n")  # fmt: skip
    models = {"plumeseek puff": statistics(plumeseek_series(config, args.runs, args.seconds), 1)}
    if not args.no_reference:
        start = time.perf_counter()
        models["pompy 0.1.1"] = statistics(pompy_series(config, args.runs, args.seconds), 1)
        print(f"(pompy took {time.perf_counter() - start:.0f} s)\n")
    paper_along = eq47(config, ALONG.astype(float), np.zeros(len(ALONG)))
    paper_across = eq47(config, np.full(len(ACROSS), 5.0), ACROSS.astype(float))
    print("| metres downwind | " + " | ".join(str(d) for d in ALONG[:10]) + " |")
    print("|---" * 11 + "|")
    for name, s in models.items():
        print(f"| {name}: mean | " + " | ".join(f"{v:.2f}" for v in s["mean_along"][:10]) + " |")
        print(f"| {name}: zero readings % | " + " | ".join(f"{100 * v:.0f}" for v in s["zeros_along"][:10]) + " |")
    print("| Eq. 4-7: mean | " + " | ".join(f"{v:.2f}" for v in paper_along[:10]) + " |")
    print("| Eq. 4-7: zero readings % | " + " | ".join(f"{100 * math.exp(-v):.0f}" for v in paper_along[:10]) + " |")
    print("\n| metres across, 5 m downwind | " + " | ".join(str(y) for y in ACROSS) + " |")
    print("|---" * (len(ACROSS) + 1) + "|")
    for name, s in models.items():
        print(f"| {name} | " + " | ".join(f"{v:.2f}" for v in s["mean_across"]) + " |")
    print("| Eq. 4-7 | " + " | ".join(f"{v:.2f}" for v in paper_across) + " |")
    print("\n| autocorrelation 5 m downwind, lag (s) | " + " | ".join(str(lag) for lag in LAGS[:9]) + " |")
    print("|---" * 10 + "|")
    for name, s in models.items():
        print(f"| {name}: concentration | " + " | ".join(f"{v:.2f}" for v in s["autocorrelation"][:9]) + " |")
        print(f"| {name}: readings | " + " | ".join(f"{v:.2f}" for v in s["reading_autocorrelation"][:9]) + " |")

    print("\n| world | Eq. 4-7 steps/s | puff steps/s | puff / Eq. 4-7 | puff reset (warm-up) | puff step |")
    print("|---|---|---|---|---|---|")
    for name, preset in (("no_walls 10 x 10", "no_walls"), ("all_random 10 x 10", "all_random"), ("hall 40 x 40", "hall"),
                         ("warehouse 40 x 40", "warehouse")):  # fmt: skip
        base = EnvConfig.preset(preset)
        steps = 4000 if base.height == 10 else 1000
        model_rate = step_rate(base, 16, steps)
        puff_rate = step_rate(base.replace(plume="puff"), 16, steps)
        reset_ms, step_us = plume_costs(base.replace(plume="puff"), 20, 200)
        print(f"| {name} | {model_rate:,.0f} | {puff_rate:,.0f} | 1/{model_rate / puff_rate:.0f} | {reset_ms:.1f} ms | "
              f"{step_us:.0f} us |")  # fmt: skip

    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
        panels = [
            (axes[0, 0], ALONG, "mean_along", paper_along, "metres downwind", "time-mean concentration on the axis"),
            (axes[0, 1], ACROSS, "mean_across", paper_across, "metres across the wind", "time-mean, 5 m downwind"),
            (axes[1, 0], ALONG, "zeros_along", np.exp(-paper_along), "metres downwind", "fraction of zero readings"),
            (axes[1, 1], LAGS, "autocorrelation", None, "lag (s)", "concentration's autocorrelation, 5 m downwind"),
        ]
        for ax, x, key, paper, xlabel, title in panels:
            for (name, s), marker in zip(models.items(), "os"):
                ax.plot(x, s[key], marker=marker, label=name)
            if paper is not None:
                ax.plot(x, paper, "k--", label="Eq. 4-7 (paper)")
            ax.set_xlabel(xlabel)
            ax.set_title(title)
            ax.grid(alpha=0.3)
        axes[0, 0].legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"\nwrote {args.plot}")


if __name__ == "__main__":
    main()
