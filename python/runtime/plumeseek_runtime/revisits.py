"""The revisit penalty: a decision rule on a recurrent policy's Q-values that ends the loops a
greedy policy can fall into (back and forth between two or three cells beside a wall, until the
episode times out). At each decision a move's Q-value is lowered by `penalty` times the number
of times the robot has already stood on the cell the move leads to; 0 leaves the policy greedy.
The visits are counted from the observation's trajectory channel, one decision at a time."""

from __future__ import annotations

import math

import numpy as np

from plumeseek_runtime.belief import MOVES
# The trajectory channel's mark of the robot's cell (docs/deploy.md): 1.0 in the paper's
# encoding; -n on the n-th visit with visit counts.
CURRENT_CELL = {"paper": lambda trajectory: trajectory > 0.75, "visits": lambda trajectory: trajectory < -0.5}


def check_revisit_penalty(value) -> float:
    """A finite number >= 0, or a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"revisit_penalty must be a finite number >= 0, got {value!r}")
    return float(value)


class RevisitPenalty:
    """Per-robot visit counts over one search, reset(batch, height, width) at its start; at each
    decision visit(obs) counts the robots' cells, then penalised(q) gives the Q-values to act on."""

    def __init__(self, penalty: float, trajectory: str = "paper"):
        self.penalty = check_revisit_penalty(penalty)
        if trajectory not in CURRENT_CELL:
            raise ValueError(f"trajectory must be one of {sorted(CURRENT_CELL)}, got {trajectory!r}")
        self._current_cell = CURRENT_CELL[trajectory]
        self.reset(1, 1, 1)

    def reset(self, batch: int, height: int, width: int) -> None:
        # Cells by flat index, with one more slot that stays 0: where a move leaves the grid.
        self.visits = np.zeros((batch, height * width + 1), np.int64)
        self.shape = (batch, height, width)
        rows, cols = np.divmod(np.arange(height * width), width)
        target_rows, target_cols = rows[:, None] + np.array([dr for dr, _ in MOVES]), cols[:, None] + np.array([dc for _, dc in MOVES])
        inside = (target_rows >= 0) & (target_rows < height) & (target_cols >= 0) & (target_cols < width)
        self._neighbours = np.where(inside, target_rows * width + target_cols, height * width)  # (cells, actions)
        self._robots = np.arange(batch)
        self._cells = None

    def restart(self, robots) -> None:
        """New searches for these robots (indices of the batch): their visits start again at 0."""
        self.visits[robots] = 0

    def visit(self, obs: np.ndarray) -> None:
        """obs (batch, C, H, W): counts each robot's cell (its trajectory channel's mark) as
        visited once more. Checks the observation before anything is counted or acted on."""
        if self.penalty == 0.0:
            return  # greedy: nothing to count
        batch, _, height, width = obs.shape
        if self.shape != (batch, height, width):
            raise ValueError(f"obs of shape {obs.shape} does not fit the revisit counts of {self.shape[0]} robots on a "
                             f"{self.shape[1]} x {self.shape[2]} grid: call reset(batch) first")
        marks = self._current_cell(obs[:, 0].reshape(batch, -1))
        counts = marks.sum(axis=1)
        if (counts != 1).any():
            robot = int(np.flatnonzero(counts != 1)[0])
            raise ValueError(f"obs channel 0 (trajectory) of robot {robot} marks {int(counts[robot])} cells as the robot's; "
                             "the revisit penalty needs exactly one")
        self._cells = marks.argmax(axis=1)
        self.visits[self._robots, self._cells] += 1

    def penalised(self, q: np.ndarray) -> np.ndarray:
        """q (batch, actions) less penalty x the earlier visits of each move's cell, from the
        cells of the last visit(). Masked moves stay -inf."""
        if self.penalty == 0.0:
            return q
        if self._cells is None:
            raise ValueError("penalised() needs the robots' cells: call visit(obs) first")
        earlier = self.visits[self._robots[:, None], self._neighbours[self._cells]]
        return q - self.penalty * earlier
