"""The size-free view of a belief observation: the grid seen from the robot at three scales.

Each scale is a WINDOW x WINDOW map of view cells centred on the robot; a view cell of scale s
covers s x s grid cells. At scale 1 the view is the robot's neighbourhood cell by cell; at the
coarsest (15) it spans 165 cells a side, so from any cell of a grid up to MAX_SIDE a side it
holds the whole grid. A network that reads these planes has one input shape on every grid, an
8 x 8 room or an 80 x 80 warehouse, and its cost per decision does not grow with the map.

Every plane is an average over the grid cells a view cell covers, so it means the same at each
scale and on each grid size. Per scale, in this order (PLANES):

  visits     the fraction of those cells visited (trajectory "paper"), or their mean log1p(visit
             count) (trajectory "visits")
  reading    the mean log1p(latest reading) over the visited cells among them (0 where none)
  wind_cos,  the mean wind direction measured there (cos and sin of its angle), over the visited
  wind_sin   cells among them
  walls      the fraction that are walls, a cell beyond the grid counted as a wall
  belief     log1p of the posterior's mass there over the mass a uniform posterior over the
             grid would give it (log 2 where the source is as likely as on average)
  mass       the posterior's mass there (it sums to 1 over the grid)
  nearness   (observation "belief_distance" only) the mean of 1 / (1 + the expected walking
             distance to the source)

The views are computed from summed-area tables, four lookups per view cell, so a decision costs
one cumulative sum over the grid and a fixed amount beyond it.
"""

from __future__ import annotations

import math

import numpy as np

from plumeseek_runtime.revisits import CURRENT_CELL

WINDOW = 11  # view cells a side at every scale
SCALES = (1, 4, 15)  # grid cells a side of one view cell, finest first
CENTRE = WINDOW // 2  # the robot's view cell
# The sides a view holds: the coarsest scale sees the whole grid from any cell up to MAX_SIDE,
# and MIN_SIDE keeps the robot's neighbourhood on the grid for most of the finest view.
MIN_SIDE, MAX_SIDE = 8, (WINDOW * SCALES[-1] + 1) // 2
PLANES = ("visits", "reading", "wind_cos", "wind_sin", "walls", "belief", "mass")
DISTANCE_PLANES = PLANES + ("nearness",)
# The raw observation's channels (docs/deploy.md) and how many a belief policy's has.
TRAJECTORY, READING, WIND, WALLS, BELIEF, DISTANCE = range(6)
RAW_CHANNELS = {"belief": 5, "belief_distance": 6}


def plane_names(observation: str) -> tuple[str, ...]:
    """The names of the view's channels for a policy that observes `observation`, scale by scale."""
    check_observation(observation)
    planes = DISTANCE_PLANES if observation == "belief_distance" else PLANES
    return tuple(f"{name}@{scale}" for scale in SCALES for name in planes)


def view_channels(observation: str) -> int:
    return len(plane_names(observation))


def check_observation(observation: str) -> None:
    if observation not in RAW_CHANNELS:
        raise ValueError(
            f"observation must be one of {tuple(RAW_CHANNELS)} for the egocentric view (it reads the posterior), "
            f"got {observation!r}"
        )


def check_grid(height: int, width: int) -> None:
    """A grid the view holds, or a ValueError naming its size and the sizes the view supports."""
    if not (MIN_SIDE <= height <= MAX_SIDE and MIN_SIDE <= width <= MAX_SIDE):
        raise ValueError(f"the egocentric view runs on grids of {MIN_SIDE} to {MAX_SIDE} cells a side, got {height} x {width}")


def robot_cells(trajectory: np.ndarray, encoding: str) -> tuple[np.ndarray, np.ndarray]:
    """(N, H, W) trajectory channels -> the robot's row and column in each, or a ValueError for
    an observation that does not mark exactly one robot cell."""
    if encoding not in CURRENT_CELL:
        raise ValueError(f"trajectory must be one of {tuple(CURRENT_CELL)}, got {encoding!r}")
    current = CURRENT_CELL[encoding](trajectory).reshape(len(trajectory), -1)
    marked = current.sum(axis=1)
    if (marked != 1).any():
        index = int(np.flatnonzero(marked != 1)[0])
        raise ValueError(
            f"observation {index}: the trajectory channel must mark exactly one robot cell, it marks {int(marked[index])}"
        )
    return np.divmod(current.argmax(axis=1), trajectory.shape[2])


def egocentric_view(
    obs: np.ndarray, observation: str, trajectory: str, *, window: int = WINDOW, scales: tuple[int, ...] = SCALES
) -> np.ndarray:
    """(N, C, H, W) raw belief observations (C = 5, or 6 with the expected distance) -> the
    view, (N, view_channels(observation), WINDOW, WINDOW) float32: PLANES at each of SCALES.
    window, scales: the view of another reach, (N, len(scales) x planes, window, window), for a
    network other than the policies' (a probe's); the policies read the defaults."""
    check_observation(observation)
    if isinstance(window, bool) or not isinstance(window, int) or window < 1 or window % 2 == 0:
        raise ValueError(f"window must be an odd number of view cells >= 1, got {window!r}")
    if not scales or any(isinstance(s, bool) or not isinstance(s, int) or s < 1 for s in scales):
        raise ValueError(f"scales must be grid cells a side >= 1, one or more, got {scales!r}")
    obs = np.asarray(obs, dtype=np.float32)
    if obs.ndim != 4 or obs.shape[1] != RAW_CHANNELS[observation]:
        raise ValueError(
            f"obs must be (batch, {RAW_CHANNELS[observation]}, H, W) for observation {observation!r}, got shape {obs.shape}"
        )
    n, _, height, width = obs.shape
    check_grid(height, width)
    rows, cols = robot_cells(obs[:, TRAJECTORY], trajectory)

    # (N, K, H + 1, W + 1): each input plane's cell values after a zero row and column, summed
    # in place into its summed-area table.
    table = np.zeros((n, len(DISTANCE_PLANES if observation == "belief_distance" else PLANES), height + 1, width + 1))
    values = table[:, :, 1:, 1:]
    path, visited = obs[:, TRAJECTORY], values[:, 0]
    np.not_equal(path, 0, out=visited)
    if trajectory == "paper":
        values[:, 1] = visited
    else:
        np.log1p(np.abs(path), out=values[:, 1])
    np.log1p(np.maximum(obs[:, READING], 0.0), out=values[:, 2])
    angle = obs[:, WIND] * (2 * math.pi)
    np.cos(angle, out=values[:, 3])
    np.sin(angle, out=values[:, 4])
    values[:, 2:5] *= visited[:, None]  # readings and winds count where the robot measured them
    values[:, 5] = obs[:, WALLS]
    values[:, 6] = obs[:, BELIEF]
    if observation == "belief_distance":
        values[:, 7] = 1.0 / (1.0 + np.maximum(obs[:, DISTANCE], 0.0))
    np.cumsum(values, axis=2, out=values)
    np.cumsum(values, axis=3, out=values)

    # All scales at once: edges of the view cells in grid indices, (N, scales, window + 1),
    # clipped to the grid, so that the sums below cover only the grid cells inside each view cell.
    centre, scales = window // 2, np.array(scales)[None, :, None]
    steps = np.arange(window + 1)
    row_edges = np.minimum(np.maximum(rows[:, None, None] - centre * scales - scales // 2 + scales * steps, 0), height)
    col_edges = np.minimum(np.maximum(cols[:, None, None] - centre * scales - scales // 2 + scales * steps, 0), width)
    batch = np.arange(n)[:, None, None, None]
    corners = table[batch, :, row_edges[..., None], col_edges[:, :, None, :]]  # (N, scales, window + 1, window + 1, K)
    sums = corners[:, :, 1:, 1:] - corners[:, :, :-1, 1:] - corners[:, :, 1:, :-1] + corners[:, :, :-1, :-1]
    rows_inside, cols_inside = row_edges[:, :, 1:] - row_edges[:, :, :-1], col_edges[:, :, 1:] - col_edges[:, :, :-1]
    inside = (rows_inside[..., None] * cols_inside[:, :, None, :]).astype(np.float64)
    area = scales[..., None] * scales[..., None]
    seen = sums[..., 0]
    per_cell = 1.0 / np.maximum(inside, 1.0)
    per_seen = 1.0 / np.maximum(seen, 1.0)
    mass = np.maximum(sums[..., 6], 0.0)
    planes = [
        sums[..., 1] * per_cell,
        sums[..., 2] * per_seen,
        sums[..., 3] * per_seen,
        sums[..., 4] * per_seen,
        (sums[..., 5] + area - inside) / area,
        np.log1p(mass * per_cell * (height * width)),
        mass,
    ]
    if observation == "belief_distance":
        planes.append(sums[..., 7] * per_cell)
    views = np.stack(planes, axis=2)  # (N, scales, planes, window, window): plane_names' order
    return views.reshape(n, -1, window, window).astype(np.float32)
