"""The simulator as a ``gymnasium.Env``, one episode at a time."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from plumeseek._core import NUM_ACTIONS, Env, EnvConfig

# Render colours (RGB).
_FREE = np.array([250, 250, 250], np.uint8)
_WALL = np.array([40, 40, 40], np.uint8)
_SOURCE = np.array([220, 30, 30], np.uint8)
_ROBOT = np.array([30, 90, 220], np.uint8)
_READING = np.array([120, 40, 160], np.uint8)
_VISITED = np.array([200, 200, 230], np.uint8)


def resolve_config(config: EnvConfig | str) -> EnvConfig:
    """An EnvConfig as given, or the preset of that name."""
    if isinstance(config, EnvConfig):
        return config
    if isinstance(config, str):
        return EnvConfig.preset(config)
    raise ValueError(f"config must be an EnvConfig or a preset name, got {config!r}")


class GasSourceEnv(gym.Env):
    """Gas source search on a grid (the paper's Eq. 1-8).

    Observation: float32 (4, H, W): trajectory (1 current, 0.5 visited; or visit counts with
    EnvConfig.trajectory = "visits": -n at the current cell, +n elsewhere), latest reading at each
    visited cell (raw count), wind direction in turns at each visited cell, walls (1); with
    EnvConfig.observation = "belief", (5, H, W): and P(source at cell) from the readings so far;
    with "belief_distance", (6, H, W): and that belief's expected walking distance to the source
    from each cell (H x W where no walk reaches a candidate).
    Actions: 0 up, 1 down, 2 left, 3 right. ``reset(options={"episode_seed": s})`` replays a
    given episode; otherwise the episode seed is drawn from the env's seeded generator.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, config: EnvConfig | str = "all_random", render_mode: str | None = None, cell_pixels: int = 24):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if not isinstance(cell_pixels, int) or cell_pixels < 2:
            raise ValueError(f"cell_pixels must be an integer >= 2, got {cell_pixels!r}")
        self.config = resolve_config(config)
        self.render_mode = render_mode
        self.cell_pixels = cell_pixels
        self._env = Env(self.config)
        low = np.zeros(self.config.obs_shape, np.float32)
        if self.config.trajectory == "visits":  # -n marks the current cell on its n-th visit
            low[0] = -float(self.config.episode_length + 1)
        high = np.full(self.config.obs_shape, np.inf, np.float32)
        if self.config.observation != "paper":
            high[4] = 1.0  # a probability
        if self.config.observation == "belief_distance":
            high[5] = float(self.config.height * self.config.width)
        self.observation_space = gym.spaces.Box(low=low, high=high, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(NUM_ACTIONS)

    @property
    def core(self) -> Env:
        """The C++ episode: walls, source, position, expected-reading field."""
        return self._env

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"episode_seed"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}: only 'episode_seed' is accepted")
        if "episode_seed" in options:
            episode_seed = options["episode_seed"]
            if isinstance(episode_seed, bool) or not isinstance(episode_seed, (int, np.integer)) or not 0 <= episode_seed < 2**64:
                raise ValueError(f"episode_seed must be an integer in [0, 2**64), got {episode_seed!r}")
            episode_seed = int(episode_seed)
        else:
            episode_seed = int(self.np_random.integers(0, 2**62))
        self._env.reset(episode_seed)
        return self._env.obs.copy(), self._info(success=False)

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in 0..3, got {action!r}")
        reward, terminated, truncated, success = self._env.step(int(action))
        return self._env.obs.copy(), float(reward), terminated, truncated, self._info(success=success)

    def _info(self, success: bool) -> dict:
        return {
            "success": success,
            "episode_seed": self._env.episode_seed,
            "position": self._env.position,
            "steps": self._env.steps,
            "reading": self._env.last_reading,
        }

    def expected_reading_field(self) -> np.ndarray:
        """Lambda of the current episode, (H, W), 0 on walls."""
        return self._env.expected_reading_field()

    def wall_map(self) -> np.ndarray:
        """Walls of the current episode, (H, W) bool."""
        return self._env.walls

    def render(self):
        if self.render_mode == "ansi":
            return render_ansi(self._env)
        if self.render_mode == "rgb_array":
            return render_rgb(self._env, self.cell_pixels)
        return None


def render_ansi(env: Env) -> str:
    """Text grid: '#' wall, 'S' source, 'R' robot, digits the latest reading at visited cells."""
    obs = env.obs
    walls = env.walls
    height, width = walls.shape
    lines = [f"step {env.steps}  wind {math.degrees(env.wind_angle):5.1f} deg (counter-clockwise from east)"]
    for r in range(height):
        row = []
        for c in range(width):
            if (r, c) == env.position:
                row.append("R")
            elif (r, c) == env.source:
                row.append("S")
            elif walls[r, c]:
                row.append("#")
            elif obs[0, r, c] != 0:
                reading = int(obs[1, r, c])
                row.append(str(reading) if reading < 10 else "+")
            else:
                row.append(".")
        lines.append(" ".join(row))
    return "\n".join(lines) + "\n"


def render_rgb(env: Env, cell_pixels: int = 24) -> np.ndarray:
    """(H * cell_pixels, W * cell_pixels, 3) uint8: walls dark, source red, robot blue, visited
    cells shaded by their latest reading (darker purple = higher)."""
    obs = env.obs
    walls = env.walls
    height, width = walls.shape
    image = np.empty((height, width, 3), np.uint8)
    image[:] = _FREE
    image[walls] = _WALL
    visited = obs[0] != 0
    readings = obs[1]
    peak = max(float(readings.max()), 1.0)
    shade = (readings / peak)[..., None]
    tinted = (_VISITED * (1 - shade) + _READING * shade).astype(np.uint8)
    image[visited] = tinted[visited]
    image[env.source] = _SOURCE
    image[env.position] = _ROBOT
    image = np.repeat(np.repeat(image, cell_pixels, axis=0), cell_pixels, axis=1)
    image[::cell_pixels, :] = 160  # grid lines
    image[:, ::cell_pixels] = 160
    return image
