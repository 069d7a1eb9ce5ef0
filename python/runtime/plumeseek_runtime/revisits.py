"""The revisit rule: a decision rule on a recurrent policy's Q-values that ends the loops a
greedy policy can fall into (back and forth between two or three cells beside a wall, until the
episode times out). At each decision a move's Q-value is lowered by `penalty` times the number
of times the robot has already stood on the cell the move leads to; 0 leaves the policy greedy.
A belief policy can also escape: at a cell it stands on for the `escape_visits`-th time, the
robot walks towards the posterior instead. The visits are counted from the observation's
trajectory channel, one decision at a time."""

from __future__ import annotations

import math

import numpy as np

from plumeseek_runtime.belief import MOVES, distances_from

# The trajectory channel's mark of the robot's cell (docs/deploy.md): 1.0 in the paper's
# encoding; -n on the n-th visit with visit counts.
CURRENT_CELL = {"paper": lambda trajectory: trajectory > 0.75, "visits": lambda trajectory: trajectory < -0.5}
WALLS_CHANNEL, BELIEF_CHANNEL = 3, 4  # of the observation (docs/deploy.md)


def check_revisit_penalty(value) -> float:
    """A finite number >= 0, or a ValueError naming it."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not math.isfinite(value)
        or value < 0
    ):
        raise ValueError(f"revisit_penalty must be a finite number >= 0, got {value!r}")
    return float(value)


def check_escape_visits(value, observation: str = "belief") -> int:
    """A whole number >= 0 (0: never escape), > 0 only for a policy that observes the posterior;
    else a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"escape_visits must be a whole number >= 0 (0: never escape), got {value!r}")
    if value > 0 and observation == "paper":
        raise ValueError(
            f"escape_visits {int(value)} needs a belief policy: a model-free policy observes no posterior to walk towards"
        )
    return int(value)


class RevisitRule:
    """Per-robot visit counts over one search, reset(batch, height, width) at its start; at each
    decision visit(obs) counts the robots' cells, then actions(q) gives the moves (penalised(q)
    the Q-values they are chosen on).

    escape_visits > 0: at a cell the robot stands on for the escape_visits-th time or more, it
    takes the legal move to the cell of least expected walking distance to the source, under the
    posterior of the observation's belief channel and around its walls (ties go to the higher
    penalised Q-value)."""

    def __init__(self, penalty: float, trajectory: str = "paper", escape_visits: int = 0):
        self.penalty = check_revisit_penalty(penalty)
        self.escape_visits = check_escape_visits(escape_visits)
        if trajectory not in CURRENT_CELL:
            raise ValueError(f"trajectory must be one of {sorted(CURRENT_CELL)}, got {trajectory!r}")
        self._current_cell = CURRENT_CELL[trajectory]
        self.reset(1, 1, 1)

    def reset(self, batch: int, height: int, width: int) -> None:
        # Cells by flat index, with one more slot that stays 0: where a move leaves the grid.
        cells = height * width
        self.visits = np.zeros((batch, cells + 1), np.int64)
        self.shape = (batch, height, width)
        rows, cols = np.divmod(np.arange(cells), width)
        target_rows, target_cols = (
            rows[:, None] + np.array([dr for dr, _ in MOVES]),
            cols[:, None] + np.array([dc for _, dc in MOVES]),
        )
        inside = (target_rows >= 0) & (target_rows < height) & (target_cols >= 0) & (target_cols < width)
        self._neighbours = np.where(inside, target_rows * width + target_cols, cells)  # (cells, actions)
        self._robots = np.arange(batch)
        # A decision indexes the visits through one flat view, robot by robot: the fewest numpy
        # calls per decision, which is most of the rule's cost on a robot.
        self._flat_visits = self.visits.reshape(-1)
        self._robot_offsets = self._robots * (cells + 1)
        self._robot_rows = self._robots * cells
        self._flat_neighbours = (self._robot_offsets[:, None, None] + self._neighbours).reshape(batch * cells, -1)
        self._cells = None
        self._visits_here = None
        self._obs = None

    def restart(self, robots) -> None:
        """New searches for these robots (indices of the batch): their visits start again at 0."""
        self.visits[robots] = 0

    def visit(self, obs: np.ndarray) -> None:
        """obs (batch, C, H, W): counts each robot's cell (its trajectory channel's mark) as
        visited once more. Checks the observation before anything is counted or acted on."""
        if self.penalty == 0.0 and self.escape_visits == 0:
            return  # greedy: nothing to count
        batch, channels, height, width = obs.shape
        if self.shape != (batch, height, width):
            raise ValueError(
                f"obs of shape {obs.shape} does not fit the revisit counts of {self.shape[0]} robots on a "
                f"{self.shape[1]} x {self.shape[2]} grid: call reset(batch) first"
            )
        if self.escape_visits and channels <= BELIEF_CHANNEL:
            raise ValueError(
                f"obs of shape {obs.shape} has no belief channel {BELIEF_CHANNEL}: escape_visits needs the posterior"
            )
        marks = self._current_cell(obs[:, 0].reshape(batch, -1))
        robots, cells = np.nonzero(marks)
        if robots.size != batch or (batch > 1 and (robots != self._robots).any()):
            counts = marks.sum(axis=1)
            robot = int(np.flatnonzero(counts != 1)[0])
            raise ValueError(
                f"obs channel 0 (trajectory) of robot {robot} marks {int(counts[robot])} cells as the robot's; "
                "the revisit rule needs exactly one"
            )
        here = self._robot_offsets + cells
        self._flat_visits[here] += 1
        self._visits_here = self._flat_visits[here]
        self._cells = cells
        self._obs = obs

    def penalised(self, q: np.ndarray) -> np.ndarray:
        """q (batch, actions) less penalty x the earlier visits of each move's cell, from the
        cells of the last visit(). Masked moves stay -inf."""
        if self.penalty == 0.0:
            return q
        if self._cells is None:
            raise ValueError("penalised() needs the robots' cells: call visit(obs) first")
        earlier = self._flat_visits[self._flat_neighbours[self._robot_rows + self._cells]]
        return q - self.penalty * earlier

    def actions(self, q: np.ndarray) -> np.ndarray:
        """The robots' moves (batch,) int64 from their Q-values (batch, actions) and the last
        visit(): the best penalised Q-value, or where a robot escapes, its walk towards the posterior."""
        q = self.penalised(q)
        moves = q.argmax(axis=1)
        if self.escape_visits == 0:
            return moves
        if self._cells is None:
            raise ValueError("actions() needs the robots' cells: call visit(obs) first")
        for robot in np.flatnonzero(self._visits_here >= self.escape_visits):
            reach = self._expected_distances(robot, self._neighbours[self._cells[robot]])
            reach[~np.isfinite(q[robot])] = math.inf  # masked moves stay out
            moves[robot] = np.where(reach == reach.min(), q[robot], -math.inf).argmax()
        return moves

    def _expected_distances(self, robot: int, cells: np.ndarray) -> np.ndarray:
        """The posterior's mean walking distance to the source from each of `cells` (flat
        indices; the grid's size for off the grid), around the walls of the robot's map; inf
        at walls and off the grid. A breadth-first search from each of them: memory in
        proportion to the map, not to its square."""
        _, height, width = self.shape
        walls = self._obs[robot, WALLS_CHANNEL] != 0
        free = cells < height * width
        free[free] = ~walls.ravel()[cells[free]]
        belief = self._obs[robot, BELIEF_CHANNEL].ravel().astype(np.float64)
        reach = np.full(cells.shape, math.inf)
        reach[free] = distances_from(walls, cells[free]) @ belief
        return reach
