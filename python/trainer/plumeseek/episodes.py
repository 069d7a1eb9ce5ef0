"""Play one seeded episode with any policy and draw it: walls, source, trajectory, readings (the
paper's Fig. 1), for `plumeseek render` and the reproduction report."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from plumeseek._core import Env, EnvConfig, make_policy, policy_seed
from plumeseek.evaluation import BASELINES, play_one
from plumeseek.worlds import World, preset_world


@dataclass
class EpisodeTrace:
    walls: np.ndarray
    source: tuple
    wind_angle: float
    positions: list  # robot cell at each observation, start first
    readings: list  # reading at each of those cells
    success: bool
    reward: float
    field: np.ndarray  # expected reading lambda, for the background

    @property
    def steps(self) -> int:
        return len(self.positions) - 1 if self.success or len(self.positions) > 1 else 0


def play_episode(policy, config: EnvConfig, episode_seed: int, other_world: bool = False) -> EpisodeTrace:
    """policy: a baseline name, a policy file path, or a batch policy (reset(batch), act(obs))."""
    if isinstance(policy, (str, os.PathLike)) and policy not in BASELINES:
        from plumeseek.policy_files import load_policy, observed_by

        policy = load_policy(policy, config, other_world)
        config = observed_by(policy, config)
    env = Env(config)
    env.reset(int(episode_seed))
    if isinstance(policy, str):
        baseline = make_policy(policy)
        baseline.begin_episode(env, policy_seed(env.episode_seed))
        choose = lambda: baseline.act(env)  # noqa: E731
    else:
        policy.reset(1)
        choose = lambda: int(np.asarray(policy.act(np.array(env.obs)[None]))[0])  # noqa: E731
    positions, readings = [env.position], [env.last_reading]

    def record() -> None:
        if env.position != positions[-1]:
            positions.append(env.position)
            readings.append(env.last_reading)

    outcome = play_one(env, choose, record)
    return EpisodeTrace(
        env.walls, env.source, env.wind_angle, positions, readings, outcome.success, outcome.reward, env.expected_reading_field()
    )


def draw_episode(ax, trace: EpisodeTrace, upto: int | None = None, title: str | None = None) -> None:
    """Walls black, source red, the trajectory as a line with markers coloured by reading."""
    height, width = trace.walls.shape
    positions = trace.positions[: (upto + 1) if upto is not None else None]
    readings = trace.readings[: len(positions)]
    ax.imshow(np.log1p(trace.field), cmap="Greens", alpha=0.35, origin="upper", extent=(-0.5, width - 0.5, height - 0.5, -0.5))
    wall_rgba = np.zeros((height, width, 4))
    wall_rgba[trace.walls] = (0, 0, 0, 1)
    ax.imshow(wall_rgba, origin="upper", extent=(-0.5, width - 0.5, height - 0.5, -0.5))
    rows = [p[0] for p in positions]
    cols = [p[1] for p in positions]
    ax.plot(cols, rows, "-", color="tab:blue", lw=1.5, alpha=0.7)
    points = ax.scatter(
        cols, rows, c=readings, cmap="Purples", vmin=0, vmax=max(3, max(readings)), s=60, edgecolors="k", zorder=3
    )
    ax.scatter([cols[0]], [rows[0]], marker="s", s=90, facecolors="none", edgecolors="tab:blue", lw=2, zorder=4, label="start")
    ax.scatter([trace.source[1]], [trace.source[0]], marker="*", s=220, color="red", edgecolors="k", zorder=5, label="source")
    dx, dy = np.cos(trace.wind_angle), -np.sin(trace.wind_angle)
    ax.annotate(
        "",
        xy=(width - 1.2 + 0.6 * dx, 0.8 + 0.6 * dy),
        xytext=(width - 1.2, 0.8),
        arrowprops=dict(arrowstyle="->", color="tab:orange", lw=2),
    )
    ax.text(width - 1.2, 1.9, "wind", color="tab:orange", ha="center", fontsize=8)
    ax.set_xticks(range(width))
    ax.set_yticks(range(height))
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(height - 0.5, -0.5)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.grid(color="0.85", lw=0.5)
    ax.set_title(title or (f"found in {len(trace.positions) - 1} steps" if trace.success else "not found"), fontsize=10)
    return points


def save_episode(policy, world: World | str, seed: int, index: int, out: str | os.PathLike, other_world: bool = False) -> str:
    """Test episode `index` of `seed` on `world` (or a preset name): a .gif with one frame per
    step, or a .png of the whole path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plumeseek._core import stream_episode_seed

    world = preset_world(world) if isinstance(world, str) else world
    out = os.fspath(out)
    if not out.endswith((".gif", ".png")):
        raise ValueError(f"--out must end in .gif or .png, got {out!r}")
    if not isinstance(index, int) or index < 0:
        raise ValueError(f"index must be an integer >= 0, got {index!r}")
    trace = play_episode(policy, world.env_config(), stream_episode_seed("test", seed, index), other_world)
    name = os.path.basename(os.fspath(policy))
    outcome = f"found in {len(trace.positions) - 1} steps" if trace.success else "not found"
    frames = range(len(trace.positions)) if out.endswith(".gif") else [len(trace.positions) - 1]
    images = []
    for t in frames:
        fig, ax = plt.subplots(figsize=(5, 5))
        draw_episode(
            ax,
            trace,
            upto=t,
            title=f"{name} on {world.name}, test episode {index}\nstep {t} of {len(trace.positions) - 1}: {outcome}",
        )
        fig.tight_layout()
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    from PIL import Image

    frames_pil = [Image.fromarray(image) for image in images]
    if out.endswith(".gif"):
        frames_pil[0].save(out, save_all=True, append_images=frames_pil[1:], duration=300, loop=0)
    else:
        frames_pil[0].save(out)
    return out
