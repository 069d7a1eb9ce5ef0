"""An independent numpy implementation of the plume model (the paper's Eq. 4-7) and the episode
rules, written from the paper's specification (Eq. 4-7 and the episode rules below), not from the C++.

The tests compare the C++ simulator against it through the binding; ``benchmarks/bench_sim.py``
times ``NumpyEnv`` as "the numpy reference". tests/cpp/test_support.hpp keeps a C++ reference of
its own because ctest runs on the library alone, without Python (its header says what each covers). Nothing here imports plumeseek: configurations are read through their
``to_dict()`` (or given as plain dicts), so this file stands on numpy alone.

Conventions:
- Cells are unit squares centred on integer coordinates (row, col); row 0 is the top.
- Wind angle theta: radians counter-clockwise from the +column direction (east), rows growing
  downward (south). For cell (r, c) and source (rs, cs): east = c - cs, north = rs - r,
  x = east cos + north sin (downwind), y = north cos - east sin (crosswind).
- A_b(cell) = 0 iff the straight segment between the centres of the source and the cell passes
  through the interior of a wall cell other than its two endpoints (through a corner point only
  does not count); A_o(cell) = 1 iff A_b(cell) = 0 and a free 4-neighbour on the grid has A_b = 1.
"""

from __future__ import annotations

import math
from collections import deque
from fractions import Fraction
from collections.abc import Mapping

import numpy as np

TWO_PI = 2.0 * np.pi

DEFAULTS = {
    "height": 10,
    "width": 10,
    "episode_length": 100,
    "a_w": 1.0,
    "a_d": 0.4,
    "a_c": 0.01,
    "a_r": 1.5,
    "a_s": 1.0,
    "wall_mode": "random",
    "wall_segments_min": 1,
    "wall_segments_max": 3,
    "wall_length_min": 2,
    "wall_length_max": 5,
    "fixed_walls": None,
    "start_mode": "random",
    "start_row": 3,
    "start_col": 3,
    "min_start_distance": 2,
    "success_distance": 1,
    "reward_success": 20.0,
    "reward_failure": -10.0,
    "reward_step": -0.5,
}

PRESETS = {
    "all_random": {},
    "no_walls": {"wall_mode": "none"},
    "fixed_start": {"wall_mode": "none", "start_mode": "fixed", "start_row": 3, "start_col": 3},
}

# Action order: up (row-1), down (row+1), left (col-1), right (col+1).
ACTION_DELTAS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def config_dict(config=None, **overrides) -> dict:
    """A complete settings dict from a preset name, a dict, or anything with ``to_dict()``."""
    if config is None:
        base = {}
    elif isinstance(config, str):
        base = dict(PRESETS[config])
    elif isinstance(config, Mapping):
        base = dict(config)
    else:
        base = dict(config.to_dict())
    out = dict(DEFAULTS)
    out.update(base)
    out.update(overrides)
    return out


# ----------------------------------------------------------------------------------------------
# Wind frame and Eq. 4-7
# ----------------------------------------------------------------------------------------------


def wind_coordinates(rows, cols, source, angle, cell_m=1.0):
    """Downwind x and crosswind y (metres, cells of cell_m) of cells (rows, cols) from `source`."""
    rows = np.asarray(rows, dtype=np.float64)
    cols = np.asarray(cols, dtype=np.float64)
    east = cols - source[1]
    north = source[0] - rows
    cos, sin = np.cos(angle), np.sin(angle)
    return (east * cos + north * sin) * cell_m, (north * cos - east * sin) * cell_m


def eq4_7(x, y, a_b, a_o, a_w, a_d, a_c, a_r, a_s):
    """lambda = a_s (r_x r_y A_b + (r_x / 2) A_o + r_m), elementwise; walls are not handled here."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    shape = np.broadcast_shapes(x.shape, y.shape, np.shape(a_b), np.shape(a_o))
    x, y = np.broadcast_to(x, shape), np.broadcast_to(y, shape)
    a_b = np.broadcast_to(np.asarray(a_b, dtype=bool), shape)
    a_o = np.broadcast_to(np.asarray(a_o, dtype=bool), shape)

    # Eq. 5: r_x = 1 - a_c x^2 for 0 <= x <= a_c^(-1/2), else 0.
    inside = (x >= 0.0) & (a_c * x * x <= 1.0)
    r_x = np.where(inside, 1.0 - a_c * x * x, 0.0)

    # Eq. 4, only where r_x > 0 (x >= 0 there, so the width a_w + a_d x is >= 0). A zero width
    # (a_w = 0 at x = 0) is the limit of a vanishing Gaussian: 1 on the axis, 0 off it.
    r_y = np.zeros(shape)
    live = r_x > 0.0
    width = a_w + a_d * x[live]
    y_live = y[live]
    with np.errstate(divide="ignore", invalid="ignore"):
        gauss = np.exp(-2.0 * (y_live / width) ** 2)
    r_y[live] = np.where(width > 0.0, gauss, np.where(y_live == 0.0, 1.0, 0.0))

    # Eq. 6
    r_m = 1.0 / (a_r * (x * x + y * y + 1.0))
    # Eq. 7
    return a_s * (r_x * r_y * a_b + 0.5 * r_x * a_o + r_m)


def eq4_7_scalar(x, y, a_b, a_o, a_w, a_d, a_c, a_r, a_s):
    """`eq4_7` for one cell, in plain floats (the numpy reference env's per-visit path)."""
    r_x = 1.0 - a_c * x * x if (x >= 0.0 and a_c * x * x <= 1.0) else 0.0
    plume = 0.0
    if r_x > 0.0:
        if a_b:
            width = a_w + a_d * x
            r_y = math.exp(-2.0 * (y / width) ** 2) if width > 0.0 else float(y == 0.0)
            plume = r_x * r_y
        elif a_o:
            plume = 0.5 * r_x
    return a_s * (plume + 1.0 / (a_r * (x * x + y * y + 1.0)))


# ----------------------------------------------------------------------------------------------
# A_b: exact segment / open-square clipping (Liang-Barsky) in integers
# ----------------------------------------------------------------------------------------------


def _axis_bounds(p0, d, centre):
    """Per axis, the open parameter interval (lo/den, hi/den), den > 0, of the t at which
    p0 + t d lies strictly inside (centre - 1, centre + 1). Everything is doubled so that cell
    centres are even and cell edges odd integers. An axis where d == 0 gives (-1, 2) (all of
    [0, 1]) when p0 is inside, else the empty (1, 0)."""
    p0, d, centre = np.broadcast_arrays(np.asarray(p0), np.asarray(d), np.asarray(centre))
    low_edge, high_edge = centre - 1, centre + 1
    lo = np.where(d > 0, low_edge - p0, p0 - high_edge)
    hi = np.where(d > 0, high_edge - p0, p0 - low_edge)
    den = np.abs(d)
    flat = d == 0
    inside = (low_edge < p0) & (p0 < high_edge)
    lo = np.where(flat, np.where(inside, -1, 1), lo)
    hi = np.where(flat, np.where(inside, 2, 0), hi)
    den = np.where(flat, 1, den)
    return lo.astype(np.int64), hi.astype(np.int64), den.astype(np.int64)


def segments_enter_cells(a, targets, cells):
    """enters[i, k]: whether the segment from the centre of cell `a` to the centre of
    targets[i] meets the open unit square of cells[k]. a: (row, col); targets: (T, 2); cells:
    (K, 2). Exact: integer Liang-Barsky with the t-range clipped to [0, 1]."""
    targets = np.asarray(targets, dtype=np.int64).reshape(-1, 2)
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    p0 = 2 * np.asarray(a, dtype=np.int64)
    d = 2 * (targets - np.asarray(a, dtype=np.int64))  # (T, 2)
    bounds = [_axis_bounds(p0[axis], d[:, axis, None], 2 * cells[None, :, axis]) for axis in (0, 1)]
    (lo_r, hi_r, den_r), (lo_c, hi_c, den_c) = bounds

    def less(n1, d1, n2, d2):  # n1/d1 < n2/d2 with positive denominators
        return n1 * d2 < n2 * d1

    # max(lower bounds) < min(upper bounds), the lower bounds < 1 and the upper bounds > 0.
    return (
        less(lo_r, den_r, hi_r, den_r)
        & less(lo_r, den_r, hi_c, den_c)
        & less(lo_c, den_c, hi_r, den_r)
        & less(lo_c, den_c, hi_c, den_c)
        & (lo_r < den_r)
        & (lo_c < den_c)
        & (hi_r > 0)
        & (hi_c > 0)
    )


def segment_enters_cell_fraction(a, b, cell) -> bool:
    """Scalar Liang-Barsky with Fractions, for cross-checking `segments_enter_cells`."""
    lower, upper = Fraction(0), Fraction(1)
    for axis in (0, 1):
        p0 = Fraction(a[axis])
        d = Fraction(b[axis] - a[axis])
        low_edge = Fraction(cell[axis]) - Fraction(1, 2)
        high_edge = Fraction(cell[axis]) + Fraction(1, 2)
        if d == 0:
            if not low_edge < p0 < high_edge:
                return False
            continue
        t1, t2 = (low_edge - p0) / d, (high_edge - p0) / d
        if t1 > t2:
            t1, t2 = t2, t1
        lower, upper = max(lower, t1), min(upper, t2)
    # Open in space, closed in t: some t in [0, 1] strictly between the open-interval bounds.
    return lower < upper


def airflow(walls, source, targets):
    """A_b at each of `targets` ((T, 2) cells): False where the source-to-target segment passes
    through the interior of a wall cell other than the source and the target."""
    walls = np.asarray(walls, dtype=bool)
    targets = np.asarray(targets, dtype=np.int64).reshape(-1, 2)
    wall_cells = np.argwhere(walls)
    if len(wall_cells) == 0 or len(targets) == 0:
        return np.ones(len(targets), dtype=bool)
    enters = segments_enter_cells(source, targets, wall_cells)
    is_endpoint = (wall_cells[None, :, 0] == targets[:, None, 0]) & (wall_cells[None, :, 1] == targets[:, None, 1])
    is_endpoint |= (wall_cells[:, 0] == source[0]) & (wall_cells[:, 1] == source[1])
    return ~(enters & ~is_endpoint).any(axis=1)


def airflow_field(walls, source):
    """A_b over the whole grid, (H, W) bool."""
    walls = np.asarray(walls, dtype=bool)
    h, w = walls.shape
    rows, cols = np.indices((h, w))
    targets = np.stack([rows.ravel(), cols.ravel()], axis=1)
    return airflow(walls, source, targets).reshape(h, w)


def around_edge_field(walls, a_b):
    """A_o over the grid: A_b = 0 here, and some on-grid, free 4-neighbour has A_b = 1."""
    walls = np.asarray(walls, dtype=bool)
    good = a_b & ~walls  # neighbours that let gas around the edge
    padded = np.pad(good, 1, constant_values=False)
    neighbour = padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]
    return ~a_b & neighbour


def expected_field(walls, source, angle, a_w, a_d, a_c, a_r, a_s, cell_m=1.0):
    """lambda over the grid (H, W), 0 on wall cells."""
    walls = np.asarray(walls, dtype=bool)
    h, w = walls.shape
    rows, cols = np.indices((h, w))
    x, y = wind_coordinates(rows, cols, source, angle, cell_m)
    a_b = airflow_field(walls, source)
    a_o = around_edge_field(walls, a_b)
    lam = eq4_7(x, y, a_b, a_o, a_w, a_d, a_c, a_r, a_s)
    lam[walls] = 0.0
    return lam


def expected_field_for(config, walls, source, angle):
    """`expected_field` with the plume parameters of a config (EnvConfig, dict or preset name)."""
    c = config_dict(config)
    return expected_field(walls, source, angle, c["a_w"], c["a_d"], c["a_c"], c["a_r"], c["a_s"], c.get("cell_m", 1.0))


# ----------------------------------------------------------------------------------------------
# Grid search and the episode rules
# ----------------------------------------------------------------------------------------------


def bfs_distances(walls, start):
    """Moves through free cells from `start` to every cell; -1 where unreachable."""
    walls = np.asarray(walls, dtype=bool)
    h, w = walls.shape
    dist = np.full((h, w), -1, dtype=np.int64)
    dist[start] = 0
    queue = deque([tuple(start)])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ACTION_DELTAS:
            nr, nc = r + dr, c + dc
            if 0 <= nr < h and 0 <= nc < w and not walls[nr, nc] and dist[nr, nc] < 0:
                dist[nr, nc] = dist[r, c] + 1
                queue.append((nr, nc))
    return dist


def reachable(walls, start, goal) -> bool:
    """Whether `goal` can be reached from `start` through free cells (BFS, stopping early)."""
    walls = np.asarray(walls, dtype=bool)
    h, w = walls.shape
    blocked = walls.ravel().tolist()
    goal_index = goal[0] * w + goal[1]
    first = start[0] * w + start[1]
    seen = [False] * (h * w)
    seen[first] = True
    queue = deque([first])
    while queue:
        i = queue.popleft()
        if i == goal_index:
            return True
        r, c = divmod(i, w)
        for n, ok in ((i - w, r > 0), (i + w, r < h - 1), (i - 1, c > 0), (i + 1, c < w - 1)):
            if ok and not seen[n] and not blocked[n]:
                seen[n] = True
                queue.append(n)
    return False


class NumpyEnv:
    """The episode in plain numpy: walls, source, start and wind drawn with a numpy
    Generator; Poisson readings with ``rng.poisson``; lambda computed lazily at visited cells.

    reset(seed=None) -> obs; step(action) -> (obs, reward, terminated, truncated, success).
    ``obs`` is float32 (4, H, W), updated in place: trajectory (1 current, 0.5 visited), latest
    reading at each visited cell, wind direction in turns at each visited cell, walls.
    """

    def __init__(self, config=None, seed=None):
        c = config_dict(config)
        self.config = c
        self.height, self.width = int(c["height"]), int(c["width"])
        self.params = tuple(float(c[k]) for k in ("a_w", "a_d", "a_c", "a_r", "a_s"))
        self.cell_m = float(c.get("cell_m", 1.0))
        self.rng = np.random.default_rng(seed)
        self.obs = np.zeros((4, self.height, self.width), dtype=np.float32)
        self.walls = np.zeros((self.height, self.width), dtype=bool)
        if c["wall_mode"] == "fixed":
            self.fixed_walls = np.asarray(c["fixed_walls"], dtype=bool)
            if self.fixed_walls.shape != (self.height, self.width):
                raise ValueError(f"fixed_walls must be {self.height} x {self.width}, got {self.fixed_walls.shape}")
        else:
            self.fixed_walls = None
        self.source = self.start = self.position = (0, 0)
        self.wind_angle = 0.0
        self.steps = 0
        self.done = True
        self.last_reading = 0

    # -- layout ---------------------------------------------------------------------------------

    def _draw_walls(self):
        c, rng = self.config, self.rng
        walls = np.zeros((self.height, self.width), dtype=bool)
        for _ in range(int(rng.integers(c["wall_segments_min"], c["wall_segments_max"] + 1))):
            horizontal = bool(rng.integers(2))
            extent = self.width if horizontal else self.height
            length = int(rng.integers(c["wall_length_min"], min(c["wall_length_max"], extent) + 1))
            if horizontal:
                r = int(rng.integers(self.height))
                c0 = int(rng.integers(self.width - length + 1))
                walls[r, c0 : c0 + length] = True
            else:
                r0 = int(rng.integers(self.height - length + 1))
                col = int(rng.integers(self.width))
                walls[r0 : r0 + length, col] = True
        return walls

    def _draw_layout(self):
        c, rng = self.config, self.rng
        for _ in range(10000):
            if c["wall_mode"] == "random":
                walls = self._draw_walls()
            elif c["wall_mode"] == "fixed":
                walls = self.fixed_walls.copy()
            else:
                walls = np.zeros((self.height, self.width), dtype=bool)
            free = np.flatnonzero(~walls.ravel())
            if len(free) == 0:
                continue
            source = divmod(int(free[rng.integers(len(free))]), self.width)
            if c["start_mode"] == "fixed":
                start = (int(c["start_row"]), int(c["start_col"]))
                if walls[start]:
                    continue
            else:
                start = divmod(int(free[rng.integers(len(free))]), self.width)
            if abs(start[0] - source[0]) + abs(start[1] - source[1]) < c["min_start_distance"]:
                continue
            if walls.any() and not reachable(walls, start, source):
                continue
            return walls, source, start, float(rng.uniform(0.0, TWO_PI))
        raise RuntimeError("could not draw a valid episode")

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        walls, source, start, angle = self._draw_layout()
        return self.load_episode(walls, source, start, angle)

    def load_episode(self, walls, source, start, wind_angle):
        """Starts an episode on a given layout (e.g. one drawn by the C++ Env) and observes the
        start cell."""
        self.walls = np.asarray(walls, dtype=bool).copy()
        self.has_walls = bool(self.walls.any())
        self.source = (int(source[0]), int(source[1]))
        self.start = self.position = (int(start[0]), int(start[1]))
        self.wind_angle = float(wind_angle)
        self.wind_turns = np.float32(self.wind_angle / TWO_PI)
        if self.wind_turns >= 1.0:
            self.wind_turns = np.float32(0.0)
        self._cos, self._sin = np.cos(self.wind_angle), np.sin(self.wind_angle)
        self._lambda = {}
        self._airflow = {}
        self.steps = 0
        self.done = False
        self.obs[:3] = 0.0
        self.obs[3] = self.walls
        self._observe()
        return self.obs

    # -- plume, lazily ----------------------------------------------------------------------------

    def _airflow_at(self, cells):
        missing = [cell for cell in cells if cell not in self._airflow]
        if missing:
            for cell, value in zip(missing, airflow(self.walls, self.source, np.array(missing))):
                self._airflow[cell] = bool(value)
        return [self._airflow[cell] for cell in cells]

    def expected_reading(self, cell):
        cell = (int(cell[0]), int(cell[1]))
        lam = self._lambda.get(cell)
        if lam is not None:
            return lam
        if self.walls[cell]:
            lam = 0.0
        else:
            a_w, a_d, a_c, a_r, a_s = self.params
            east = cell[1] - self.source[1]
            north = self.source[0] - cell[0]
            x = (east * self._cos + north * self._sin) * self.cell_m
            y = (north * self._cos - east * self._sin) * self.cell_m
            a_b = a_o = False
            if self.has_walls and x >= 0.0 and a_c * x * x <= 1.0:  # both indicators multiply r_x
                neighbours = [
                    (cell[0] + dr, cell[1] + dc)
                    for dr, dc in ACTION_DELTAS
                    if 0 <= cell[0] + dr < self.height
                    and 0 <= cell[1] + dc < self.width
                    and not self.walls[cell[0] + dr, cell[1] + dc]
                ]
                flows = self._airflow_at([cell] + neighbours)
                a_b = flows[0]
                a_o = not a_b and any(flows[1:])
            elif not self.has_walls:
                a_b = True
            lam = eq4_7_scalar(x, y, a_b, a_o, a_w, a_d, a_c, a_r, a_s)
        self._lambda[cell] = lam
        return lam

    def expected_reading_field(self):
        return expected_field(self.walls, self.source, self.wind_angle, *self.params, self.cell_m)

    def _observe(self):
        r, c = self.position
        self.last_reading = int(self.rng.poisson(self.expected_reading(self.position)))
        self.obs[0, r, c] = 1.0
        self.obs[1, r, c] = self.last_reading
        self.obs[2, r, c] = self.wind_turns

    # -- stepping ---------------------------------------------------------------------------------

    def step(self, action):
        if self.done:
            raise RuntimeError("step() after the episode ended: call reset() first")
        action = int(action)
        if not 0 <= action < 4:
            raise ValueError(f"action must be in 0..3, got {action}")
        c = self.config
        self.steps += 1
        dr, dc = ACTION_DELTAS[action]
        r, col = self.position[0] + dr, self.position[1] + dc
        if not (0 <= r < self.height and 0 <= col < self.width) or self.walls[r, col]:
            self.done = True  # crash: robot and observation stay where they were
            return self.obs, float(c["reward_failure"]), True, False, False
        self.obs[0][self.position] = 0.5
        self.position = (r, col)
        self._observe()
        terminated = truncated = success = False
        if abs(r - self.source[0]) + abs(col - self.source[1]) <= c["success_distance"]:
            reward, terminated, success = float(c["reward_success"]), True, True
        elif self.steps >= c["episode_length"]:
            reward, truncated = float(c["reward_failure"]), True
        else:
            reward = float(c["reward_step"])
        self.done = terminated or truncated
        return self.obs, reward, terminated, truncated, success
