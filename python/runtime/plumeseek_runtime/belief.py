"""The posterior over source cells from what a robot measures, in numpy: the belief channel of a
policy exported with ``observation="belief"``, and for ``"belief_distance"`` also the posterior's
expected walking distance to the source from every cell.

It is the simulator's ``SourceBelief`` (cpp/plume/src/belief.cpp) step for step, and matches it
to 1e-9 (tests/python/test_belief_tracker.py). Prior: uniform over the free cells reachable from
the start at Manhattan distance >= min_start_distance. A reading C at cell p weighs each
candidate source s by the Poisson likelihood lambda_s(p)^C exp(-lambda_s(p)) / C!, with
lambda_s the paper's Eq. 4-7 for a source at s, the known walls and the wind measured at the
start; every candidate within success_distance of p is ruled out (the search did not end there).
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from functools import lru_cache

import numpy as np

PLUME_FIELDS = ("a_w", "a_d", "a_c", "a_r", "a_s")
# Metres per cell, in which the plume's lengths are read; files from before it was recorded had 1 m.
# The sizes the simulator takes (its MIN_CELL_M and MAX_CELL_M; a test keeps them equal).
CELL_FIELD, CELL_DEFAULT = "cell_m", 1.0
MIN_CELL_M, MAX_CELL_M = 1e-3, 1e3
RULE_FIELDS = ("min_start_distance", "success_distance")
MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))  # up, down, left, right
MOVE_ROWS, MOVE_COLS = np.array(MOVES).T
# Up to this many cells, every expected reading is computed when the tracker starts (cells^2
# pairs, vectorised): a step is then a lookup and the Poisson update.
# Larger maps compute each target cell on first use and keep the CACHED_TARGETS used last, so
# that a long search on a large map holds a bounded table rather than one column per cell.
PRECOMPUTE_CELLS = 1024
PRECOMPUTE_CHUNK = 128
CACHED_TARGETS = 256
MAX_READING = 1e7  # a count above any gas sensor's, as the C++ ReadingSearcher allows


@lru_cache(maxsize=2)
def segment_cells(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """For every offset (dr, dc) between two cells of an H x W grid, the cells whose interior
    the segment between their centres crosses, strictly between its ends, as flat offsets from
    its first end: (offsets, longest) int32 padded with 0, and each one's count. Index an offset
    by offset_index(dr, dc, H, W). Which cells a segment crosses depends only on its offset, so
    one table serves every wall map and wind of a grid size.

    The walk is the C++ segment_blocked's, vectorised over the offsets, in exact integer
    arithmetic (a corner crossing steps diagonally), so no rounding decides a case."""
    drs, dcs = np.meshgrid(np.arange(1 - height, height), np.arange(1 - width, width), indexing="ij")
    br, bc = drs.ravel().astype(np.int64), dcs.ravel().astype(np.int64)
    adr, adc = np.abs(br), np.abs(bc)
    srow, scol = np.where(br > 0, 1, -1), np.where(bc > 0, 1, -1)
    r, c = np.zeros_like(br), np.zeros_like(bc)
    rows_crossed, cols_crossed = np.zeros_like(br), np.zeros_like(bc)
    counts = np.zeros_like(br)
    crossed = []
    active = (adr > 0) | (adc > 0)
    while active.any():
        t_row = (2 * rows_crossed + 1) * adc
        t_col = (2 * cols_crossed + 1) * adr
        step_row = active & ((cols_crossed >= adc) | ((rows_crossed < adr) & (t_row <= t_col)))
        step_col = active & ((rows_crossed >= adr) | ((cols_crossed < adc) & (t_col <= t_row)))
        r += srow * step_row
        c += scol * step_col
        rows_crossed += step_row
        cols_crossed += step_col
        active &= (r != br) | (c != bc)
        crossed.append(np.where(active, r * width + c, 0))
        counts += active
    table = np.stack(crossed, axis=1) if crossed else np.zeros((br.size, 0), np.int64)
    return table[:, : int(counts.max())].astype(np.int32), counts


def offset_index(row_offsets, col_offsets, height: int, width: int):
    """The row of segment_cells (and of a tracker's per-offset tables) for offsets (dr, dc)."""
    return (row_offsets + height - 1) * (2 * width - 1) + col_offsets + width - 1


def bfs_distances(walls: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Moves from `start` to every cell around the walls; -1 where unreachable."""
    height, width = walls.shape
    distance = np.full((height, width), -1, np.int64)
    distance[start] = 0
    queue = deque([start])
    while queue:
        row, col = queue.popleft()
        for dr, dc in MOVES:
            n = (row + dr, col + dc)
            if 0 <= n[0] < height and 0 <= n[1] < width and not walls[n] and distance[n] < 0:
                distance[n] = distance[row, col] + 1
                queue.append(n)
    return distance


def distances_from(walls: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """(len(sources), cells) moves from each source (flat indices of free cells) to every cell
    around the walls, 0 where it cannot walk: one breadth-first search per source, all of them
    advanced together a move at a time."""
    height, width = walls.shape
    free = walls == 0
    reached = np.zeros((sources.size, height, width), bool)
    reached[np.arange(sources.size), sources // width, sources % width] = True
    frontier, moves_from = reached.copy(), np.zeros(reached.shape)
    moves = 0
    while frontier.any():
        moves += 1
        grown = np.zeros_like(frontier)
        grown[:, 1:] |= frontier[:, :-1]
        grown[:, :-1] |= frontier[:, 1:]
        grown[:, :, 1:] |= frontier[:, :, :-1]
        grown[:, :, :-1] |= frontier[:, :, 1:]
        frontier = grown & free & ~reached
        reached |= frontier
        moves_from[frontier] = moves
    return moves_from.reshape(sources.size, walls.size)


def walking_distances(walls: np.ndarray, region: np.ndarray) -> np.ndarray:
    """(cells, cells) moves between every pair of cells of a free region ((cells,) mask; 0
    outside it)."""
    sources = np.flatnonzero(region)
    table = np.zeros((walls.size, walls.size))
    table[:, sources] = distances_from(walls, sources).T
    return table


class SightLines:
    """Segments of given offsets from a source to a target, the cells each crosses laid end to
    end (segment_cells without its padding), to test many of them against one map at once.

    offsets: their segment_cells rows; target_less_source: each one's flat offset on the map."""

    def __init__(self, height: int, width: int, offsets: np.ndarray, target_less_source: np.ndarray):
        table, counts = segment_cells(height, width)
        self.counts = counts[offsets]
        crossed = np.arange(table.shape[1]) < self.counts[:, None]
        self.cells = (table[offsets] - target_less_source[:, None])[crossed]  # flat, relative to the target
        self.starts = np.cumsum(self.counts) - self.counts

    def blocked(self, walls: np.ndarray, targets: np.ndarray, segments: np.ndarray) -> np.ndarray:
        """Whether each segment (its index) into the flat cell targets crosses a wall: walls is
        the map flat and boolean, every segment's ends on it."""
        counts = self.counts[segments]
        crossing = np.flatnonzero(counts)  # a segment between neighbours crosses nothing
        blocked = np.zeros(segments.shape, bool)
        if crossing.size:
            counts, segments = counts[crossing], segments[crossing]
            ends = np.cumsum(counts)
            firsts = ends - counts
            # Each segment's cells, one after another: its start in self.cells, then the next ones.
            at = np.arange(int(ends[-1])) + np.repeat(self.starts[segments] - firsts, counts)
            crossed = walls[np.repeat(targets[crossing], counts) + self.cells[at]]
            blocked[crossing] = np.logical_or.reduceat(crossed, firsts)
        return blocked


class BeliefTracker:
    """P(source at cell) over an H x W map from a robot's readings: ``observe(position,
    reading)`` once per reading (the start's first), then ``probabilities`` is the belief
    channel of the observation, row-major (H, W) float64.

    model: the plume parameters a_w, a_d, a_c, a_r, a_s, the cell size cell_m (1 m if absent) and
    the rules min_start_distance and success_distance (an EnvConfig as a dict, as a policy's
    metadata ``env_config`` holds them);
    walls: (H, W) of 0/1, 1 a wall; start: the free cell the search begins at; wind_angle: the
    measured wind direction at the start, radians counter-clockwise from +column.
    """

    def __init__(self, model: dict, walls, start, wind_angle: float):
        check_model(model)
        self.walls = checked_walls(walls)
        self.height, self.width = self.walls.shape
        self.start = self.free_cell("start", start)
        if (
            isinstance(wind_angle, bool)
            or not isinstance(wind_angle, (int, float, np.floating, np.integer))
            or not math.isfinite(wind_angle)
        ):
            raise ValueError(f"wind_angle must be a finite number of radians, got {wind_angle!r}")
        self.a_w, self.a_d, self.a_c, self.a_r, self.a_s = (float(model[k]) for k in PLUME_FIELDS)
        self.success_distance = int(model["success_distance"])
        cell_m = float(model.get(CELL_FIELD, CELL_DEFAULT))
        # Distances in metres, multiplied out as the C++ WindFrame does.
        self.cos, self.sin = math.cos(wind_angle) * cell_m, math.sin(wind_angle) * cell_m
        self.has_walls = bool(self.walls.any())
        cells = self.height * self.width
        self.rows, self.cols = np.divmod(np.arange(cells), self.width)
        self.region = bfs_distances(self.walls, self.start).ravel() >= 0  # the free cells reachable from the start
        far = np.abs(self.rows - self.start[0]) + np.abs(self.cols - self.start[1]) >= int(model["min_start_distance"])
        prior = (self.region & far).astype(np.float64)
        if prior.sum() == 0:
            raise ValueError(
                f"no candidate source: no free cell reachable from start {self.start} lies at distance "
                f">= min_start_distance {int(model['min_start_distance'])}"
            )
        self.belief = prior / prior.sum()
        self.moves: np.ndarray | None = None  # moves between every pair of cells, on first use
        self.plume_by_offset()
        if self.has_walls:
            self.sight_lines()
        # Per cell the robot reads at, for every candidate source: lambda, its log, and 0 where the
        # source lies within success distance (the search would have ended there), else 1.
        self.columns: OrderedDict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
        self.precomputed = cells <= PRECOMPUTE_CELLS
        if self.precomputed:
            for targets in np.array_split(np.arange(cells), -(-cells // PRECOMPUTE_CHUNK)):  # bounded temporaries
                self.columns.update(zip(targets.tolist(), zip(*self.reading_terms(targets))))

    @property
    def probabilities(self) -> np.ndarray:
        return self.belief.reshape(self.height, self.width)

    def expected_distances(self) -> np.ndarray:
        """(H, W) float64: the posterior's mean walking distance in moves from each cell to the
        source, around the walls; H x W at cells no walk reaches a candidate from (walls, enclosed
        pockets). The expected_distance channel of a belief_distance policy, as the C++
        WalkingDistances computes it."""
        if self.moves is None:
            self.moves = walking_distances(self.walls, self.region)
        cells = self.height * self.width
        return np.where(self.region, self.moves @ self.belief, float(cells)).reshape(self.height, self.width)

    def entropy_bits(self) -> float:
        p = self.belief[self.belief > 0]
        return float(-(p * np.log2(p)).sum())

    def free_cell(self, name: str, cell) -> tuple[int, int]:
        try:
            row, col = (int(v) for v in cell)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a (row, col) pair of integers, got {cell!r}") from None
        if not (0 <= row < self.height and 0 <= col < self.width):
            raise ValueError(f"{name} ({row}, {col}) is off the {self.height} x {self.width} map")
        if self.walls[row, col]:
            raise ValueError(f"{name} ({row}, {col}) is a wall cell of the map")
        return row, col

    def observe(self, position, reading) -> np.ndarray:
        """The reading measured at `position` (a whole count >= 0): updates and returns the
        posterior. A reading every candidate finds impossible (it underflows) changes nothing."""
        row, col = self.free_cell("position", position)
        if (
            isinstance(reading, bool)
            or not isinstance(reading, (int, float, np.integer, np.floating))
            or not math.isfinite(reading)
            or reading < 0
            or reading != math.floor(reading)
            or reading > MAX_READING
        ):
            raise ValueError(f"reading must be a whole count in 0..{MAX_READING:g}, got {reading!r}")
        k = int(reading)
        lam, log_lam, outside = self.terms_at(row, col)
        with np.errstate(under="ignore"):
            updated = np.exp(k * log_lam - lam - math.lgamma(k + 1.0))  # the reading's Poisson likelihood
        updated *= self.belief
        updated *= outside
        total = float(updated.sum())
        if total > 0 and math.isfinite(total):
            updated /= total
            self.belief = updated
        return self.probabilities

    def terms_at(self, row: int, col: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What a reading at (row, col) needs, for a source at every cell: the expected reading
        lambda (Eq. 4-7), its log, and 1.0 where the source is beyond success distance (0.0 within)."""
        target = row * self.width + col
        if target in self.columns:
            self.columns.move_to_end(target)
        else:
            self.columns[target] = tuple(terms[0] for terms in self.reading_terms(np.array([target])))
            if not self.precomputed and len(self.columns) > CACHED_TARGETS:
                self.columns.popitem(last=False)  # the one used longest ago
        return self.columns[target]

    def plume_by_offset(self) -> None:
        """Eq. 4-7 for every offset (dr, dc) from a source to the cell read at, once per search: the
        plume depends on the offset alone, but for the walls, which choose one of three values
        (direct airflow; airflow only past a free neighbour, A_o; none). Indexed by offset_index."""
        height, width = self.height, self.width
        dr, dc = np.divmod(np.arange((2 * height - 1) * (2 * width - 1)), 2 * width - 1)
        east, north = dc - (width - 1), (height - 1) - dr
        x = east * self.cos + north * self.sin
        y = north * self.cos - east * self.sin
        # Lines of sight are traced only where the plume can reach (downwind, within its length),
        # as the C++ belief does.
        self.reaches = (x >= 0.0) & (x * x * self.a_c <= 1.0)
        r_x = np.where(self.reaches, 1.0 - self.a_c * x * x, 0.0)
        plume_width = self.a_w + self.a_d * x
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = y / plume_width
            r_y = np.where(plume_width > 0.0, np.exp(-2.0 * ratio * ratio), (y == 0.0).astype(np.float64))
        r_m = 1.0 / (self.a_r * (x * x + y * y + 1.0))
        self.lambda_airflow = self.a_s * (np.where(r_x > 0.0, r_x * r_y, 0.0) + r_m)
        self.lambda_past_neighbour = self.a_s * (np.where(r_x > 0.0, 0.5 * r_x, 0.0) + r_m)
        self.lambda_no_airflow = self.a_s * (0.0 + r_m)
        self.outside = (np.abs(dr - (height - 1)) + np.abs(east) > self.success_distance).astype(np.float64)
        self.source_offsets = offset_index(-self.rows, -self.cols, height, width)

    def sight_lines(self) -> None:
        """The walls' shadows need the segment from each source to the cell read at, for the
        offsets of the plume's cone (self.reaches) alone, and from the source to each of that
        cell's four neighbours (A_o): each a SightLines of the cells it crosses."""
        height, width = self.height, self.width
        self.cone = np.flatnonzero(self.reaches)
        self.cone_rows, self.cone_cols = np.divmod(self.cone, 2 * width - 1)
        self.cone_rows -= height - 1  # row and column of the cell read at, less the source's
        self.cone_cols -= width - 1
        self.cone_flat = self.cone_rows * width + self.cone_cols
        n_rows, n_cols = self.cone_rows[:, None] + MOVE_ROWS, self.cone_cols[:, None] + MOVE_COLS
        # Offsets beyond the grid's belong to neighbours off the map, which are never traced.
        on_grid = (np.abs(n_rows) < height) & (np.abs(n_cols) < width)
        neighbours = np.where(on_grid, offset_index(n_rows, n_cols, height, width), self.cone[:, None])
        self.to_target = SightLines(height, width, self.cone, self.cone_flat)
        self.to_neighbours = SightLines(height, width, neighbours.ravel(), np.repeat(self.cone_flat, len(MOVES)))
        self.wall_cells = self.walls.ravel() != 0
        rows, cols = self.rows[:, None] + MOVE_ROWS, self.cols[:, None] + MOVE_COLS
        on_map = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
        self.free_neighbours = on_map & ~self.wall_cells[np.where(on_map, rows * width + cols, 0)]

    def pair_offsets(self, targets: np.ndarray) -> np.ndarray:
        """(len(targets), cells): the offset_index from every source cell to each target cell."""
        t_rows, t_cols = np.divmod(targets, self.width)
        return self.source_offsets + (t_rows * (2 * self.width - 1) + t_cols)[:, None]

    def reading_terms(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """terms_at for each target cell index, each (len(targets), cells)."""
        pairs = self.pair_offsets(targets)
        lam = self.lambdas(targets, pairs)
        return lam, np.log(lam), self.outside[pairs]

    def lambdas(self, targets: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """(len(targets), cells): the expected reading at each target cell index for a source at
        every cell, vectorised over the targets; pairs: pair_offsets(targets). A segment test as
        the C++ segment_blocked's, for the sources of the cone on the map alone."""
        lam = self.lambda_airflow[pairs]
        if not self.has_walls:
            return lam
        t_rows, t_cols = np.divmod(targets, self.width)
        s_rows, s_cols = t_rows[:, None] - self.cone_rows, t_cols[:, None] - self.cone_cols
        pair_target, cone = np.nonzero((s_rows >= 0) & (s_rows < self.height) & (s_cols >= 0) & (s_cols < self.width))
        target = targets[pair_target]
        blocked = self.to_target.blocked(self.wall_cells, target, cone)
        pair_target, cone, target = pair_target[blocked], cone[blocked], target[blocked]
        # A_o: no direct airflow, but a free neighbour of the target has it.
        shadow, move = np.nonzero(self.free_neighbours[target])
        sight = ~self.to_neighbours.blocked(self.wall_cells, target[shadow], cone[shadow] * len(MOVES) + move)
        past_neighbour = np.zeros(target.shape, bool)
        past_neighbour[shadow[sight]] = True
        offset = self.cone[cone]
        lam[pair_target, target - self.cone_flat[cone]] = np.where(
            past_neighbour, self.lambda_past_neighbour[offset], self.lambda_no_airflow[offset]
        )
        return lam


def check_model(model) -> dict:
    """The plume parameters (finite, a_c, a_r and a_s > 0, a_w and a_d >= 0) and the rules (whole
    numbers >= 0) a tracker reasons with, or a ValueError naming the field."""
    if not isinstance(model, dict):
        raise ValueError(
            f"model must be a dict of the plume parameters and rules (a policy's env_config), got {type(model).__name__}"
        )
    missing = [k for k in PLUME_FIELDS + RULE_FIELDS if k not in model]
    if missing:
        raise ValueError(f"model lacks {missing}: give the plume parameters and rules of the policy's env_config")
    for key in PLUME_FIELDS:
        value = model[key]
        positive = key in ("a_c", "a_r", "a_s")  # a plume that releases nothing gives no reading to reason with
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
            or (value <= 0 if positive else value < 0)
        ):
            raise ValueError(f"model field {key} must be a finite number {'> 0' if positive else '>= 0'}, got {value!r}")
    cell_m = model.get(CELL_FIELD, CELL_DEFAULT)
    if isinstance(cell_m, bool) or not isinstance(cell_m, (int, float)) or not MIN_CELL_M <= cell_m <= MAX_CELL_M:
        raise ValueError(
            f"model field {CELL_FIELD} must be a cell size in metres in {MIN_CELL_M:g}..{MAX_CELL_M:g}, got {cell_m!r}"
        )
    for key in RULE_FIELDS:
        value = model[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"model field {key} must be a whole number >= 0, got {value!r}")
    return model


def checked_walls(walls) -> np.ndarray:
    """A map of 0 (free) and 1 (wall) as bool, integers or floats (a float map's values exactly 0.0 and 1.0)."""
    array = np.asarray(walls)
    if array.ndim != 2 or array.size == 0:
        raise ValueError(f"walls must be a 2-D (height, width) array of 0/1, got shape {array.shape}")
    if array.dtype.kind not in "biuf":
        raise ValueError(f"walls must hold only 0 (free) and 1 (wall), got dtype {array.dtype}")
    bad = ~np.isin(array, (0, 1))  # NaN is neither
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"walls must hold only 0 (free) and 1 (wall), got {array[row, col].item()!r} at ({row}, {col})")
    return array.astype(np.uint8)
