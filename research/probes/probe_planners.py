"""How many steps could a searcher save over space-aware infotaxis on one map? Two planners over
the exact belief, each played against space-aware infotaxis on the same sources.

A diagnostic behind research/size-free.md (the 0.9 times target at 20 x 20 and 40 x 40, and
what would teach a learner past space-aware infotaxis). One search is a POMDP whose hidden state
is the source cell: the robot knows its cell, the walls and the wind measured at the start; a
move costs one step; a reading is the Poisson count of the plume model (Eq. 4-7) at the cell
moved to; the search ends when the robot comes within success_distance of the source, or after
episode_length moves. The map, start and wind of each search are those of a validation episode
of the world (its env draws them; the plume is the tracker's, checked against the env's expected
reading), and the planner knows that map alone.

  pbvi     point-based value iteration: with the robot's cell observed, the value is a set of
           alpha vectors over source cells for each robot cell (a mixed-observability POMDP).
           Beliefs are collected by space-aware infotaxis with a share of random legal moves on
           sources drawn from the prior and solved (Pineau et al. 2003, with Perseus's rule of
           keeping a point's old vector where the backup would lower its value, Spaan and
           Vlassis 2005); then collected again by the solved policy, added, and solved again.
           The value starts at -episode_length for every belief (a lower bound on any
           searcher's), the backups undiscounted; reading counts above `--bins` - 2 are one
           observation in the backup alone, the belief acted on takes the exact count.
  rollout  one step of policy improvement over space-aware infotaxis (Bertsekas's rollout
           algorithm): at every decision each legal move is scored by searches that make it and
           then follow space-aware infotaxis (the core's ReadingSearcher, its belief replayed)
           to the end, each source drawn from the posterior, the same sources and reading
           tables for every move; space-aware infotaxis's own move is kept unless another
           leads it by `--margin` standard errors of the paired difference.

Each map plays `--play` sources drawn from the prior, each searched by the planner and by
space-aware infotaxis with one ReadingTable (a reading drawn once per cell and visit, so the two
read alike where they walk alike), and the oracle's shortest walk beside them.

    python research/probes/probe_planners.py --planner pbvi --config room --maps 3 --searches 150 --play 50 \
      --out research/size-free/planners-pbvi-room.json
    python research/probes/probe_planners.py --planner rollout --config room --maps 100 --play 1 --first-map 0 \
      --out research/size-free/planners-rollout-table-room-0.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter
from pathlib import Path

import numpy as np

from plumeseek._core import Env, ReadingSearcher
from plumeseek.evaluation import episode_seeds
from plumeseek.stats import paired_difference
from plumeseek.worlds import sized_preset
from plumeseek_runtime.belief import MOVES, BeliefTracker, bfs_distances

REFERENCE = "space_aware_infotaxis"


class MapModel:
    """One episode's map, start and measured wind as a POMDP over the candidate source cells."""

    def __init__(self, config, seed: int, bins: int):
        env = Env(config)
        env.reset(int(seed))
        self.config, self.walls = config, np.asarray(env.walls, np.uint8)
        self.height, self.width = self.walls.shape
        self.start, self.wind = env.start, env.measured_wind_angle
        self.episode_length = config.episode_length
        tracker = BeliefTracker(config.to_dict(), self.walls, self.start, self.wind)
        self.sources = np.flatnonzero(tracker.belief > 0)
        self.prior = tracker.belief[self.sources]
        cells = self.height * self.width
        terms = [tracker.terms_at(*divmod(cell, self.width)) for cell in range(cells)]
        self.lam = np.stack([lam[self.sources] for lam, _, _ in terms])  # (cells, sources)
        self.log_lam = np.log(self.lam)
        self.outside = np.stack([outside[self.sources] for _, _, outside in terms])
        # The env's source is a candidate, and the plume it reads is the tracker's.
        source = self.width * env.source[0] + env.source[1]
        here = self.start[0] * self.width + self.start[1]
        assert source in self.sources, (env.source, "not a candidate of the prior")
        modelled = self.lam[here, np.searchsorted(self.sources, source)]
        assert abs(modelled - env.expected_reading(*self.start)) < 1e-9, (modelled, env.expected_reading(*self.start))
        counts = np.arange(bins - 1)[None, :, None]
        pmf = np.exp(
            counts * self.log_lam[:, None, :]
            - self.lam[:, None, :]
            - np.array([math.lgamma(k + 1.0) for k in range(bins - 1)])[None, :, None]
        )
        tail = np.clip(1.0 - pmf.sum(1, keepdims=True), 0.0, None)
        # P(observation | robot at the cell, source), 0 where the search ends on reaching it.
        self.reading_weights = np.concatenate([pmf, tail], 1) * self.outside[:, None, :]
        rows, cols = np.divmod(np.arange(cells), self.width)
        self.next_cell = np.full((cells, len(MOVES)), -1)
        for move, (dr, dc) in enumerate(MOVES):
            r, c = rows + dr, cols + dc
            ok = (r >= 0) & (r < self.height) & (c >= 0) & (c < self.width)
            ok[ok] &= self.walls[r[ok], c[ok]] == 0
            self.next_cell[ok, move] = (r * self.width + c)[ok]
        self.next_cell[self.walls.ravel() != 0] = -1
        self.start_cell = here
        self.start_distances = bfs_distances(self.walls, self.start).ravel()

    def update(self, belief: np.ndarray, cell: int, reading: int) -> np.ndarray:
        """The posterior after `reading` at `cell` (the search not ended there)."""
        likelihood = np.exp(reading * self.log_lam[cell] - self.lam[cell] - math.lgamma(reading + 1.0)) * self.outside[cell]
        posterior = belief * likelihood
        total = posterior.sum()
        return posterior / total if total > 0 else belief

    def oracle_steps(self, source_index: int) -> int:
        """The fewest moves from the start to a cell within success distance of the source."""
        ends = (self.outside[:, source_index] == 0) & (self.start_distances >= 0)
        return int(self.start_distances[ends].min())


class PointPolicy:
    """Alpha vectors per robot cell: the value of a belief at a cell is its best dot product."""

    def __init__(self, model: MapModel):
        self.model = model
        floor = -float(model.episode_length)
        self.alphas = {cell: np.full((1, len(model.sources)), floor) for cell in range(model.height * model.width)}

    def value(self, cells: np.ndarray, beliefs: np.ndarray) -> np.ndarray:
        values = np.empty(len(cells))
        for cell in np.unique(cells):
            rows = np.flatnonzero(cells == cell)
            values[rows] = (beliefs[rows] @ self.alphas[cell].T).max(1)
        return values

    def backup(self, cells: np.ndarray, beliefs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For every point: the backed-up value of each move (-inf where illegal) and, per move,
        the best vector's index for each observation."""
        model = self.model
        q = np.full((len(cells), len(MOVES)), -np.inf)
        best = np.zeros((len(cells), len(MOVES), model.reading_weights.shape[1]), np.int64)
        for move in range(len(MOVES)):
            targets = model.next_cell[cells, move]
            for target in np.unique(targets[targets >= 0]):
                rows = np.flatnonzero(targets == target)
                weighted = beliefs[rows][:, None, :] * model.reading_weights[target][None]  # (n, O, S)
                scores = weighted @ self.alphas[target].T  # (n, O, vectors)
                best[rows, move] = scores.argmax(2)
                q[rows, move] = -1.0 + scores.max(2).sum(1)
        return q, best

    def sweep(self, cells: np.ndarray, beliefs: np.ndarray) -> float:
        """One backup of every point; returns the largest gain in a point's value."""
        model = self.model
        old = self.value(cells, beliefs)
        q, best = self.backup(cells, beliefs)
        moves = q.argmax(1)
        new_alphas = np.empty_like(beliefs)
        targets = model.next_cell[cells, moves]
        for target in np.unique(targets):
            rows = np.flatnonzero(targets == target)
            chosen = self.alphas[target][best[rows, moves[rows]]]  # (n, O, S)
            new_alphas[rows] = -1.0 + (model.reading_weights[target][None] * chosen).sum(1)
        gained = (new_alphas * beliefs).sum(1)
        keep = gained < old  # Perseus: a backup that would lower a point's value keeps its old vector
        for cell in np.unique(cells):
            rows = np.flatnonzero(cells == cell)
            vectors = new_alphas[rows]
            stay = rows[keep[rows]]
            if len(stay):
                old_best = (beliefs[stay] @ self.alphas[cell].T).argmax(1)
                vectors = np.concatenate([vectors[~keep[rows]], self.alphas[cell][old_best]])
            self.alphas[cell] = np.unique(vectors, axis=0)
        return float(np.max(self.value(cells, beliefs) - old))

    def solve(self, cells: np.ndarray, beliefs: np.ndarray, max_sweeps: int, tolerance: float) -> int:
        for sweep in range(1, max_sweeps + 1):
            if self.sweep(cells, beliefs) < tolerance:
                return sweep
        return max_sweeps

    def move(self, cell: int, belief: np.ndarray) -> int:
        q, _ = self.backup(np.array([cell]), belief[None])
        return int(q[0].argmax())


class ReadingTable:
    """The Poisson readings of one source, each (cell, visit) drawn once: searchers that share a
    table read alike wherever they stand at a cell for the same time (each searcher's readings are
    still independent draws)."""

    def __init__(self, model: MapModel, source_index: int, rng: np.random.Generator):
        self.means, self.rng, self.draws = model.lam[:, source_index], rng, {}

    def reader(self):
        visits: Counter = Counter()

        def read(cell: int) -> int:
            key = (cell, visits[cell])
            visits[cell] += 1
            if key not in self.draws:
                self.draws[key] = int(self.rng.poisson(self.means[cell]))
            return self.draws[key]

        return read


def play(model: MapModel, source_index: int, read, chooser, record=None) -> tuple[bool, int]:
    """One search for the source, read(cell) its readings; chooser(cell, belief, reading) names
    each move. Returns (found, steps)."""
    cell, belief = model.start_cell, model.prior.copy()
    reading = read(cell)
    for step in range(1, model.episode_length + 1):
        belief = model.update(belief, cell, reading)
        if record is not None:
            record.append((cell, belief))
        move = chooser(cell, belief, reading)
        cell = int(model.next_cell[cell, move])
        assert cell >= 0, "a searcher moved into a wall"
        if model.outside[cell, source_index] == 0:
            return True, step
        reading = read(cell)
    return False, model.episode_length


class RolloutChooser:
    """One step of policy improvement over space-aware infotaxis (Bertsekas's rollout algorithm):
    each legal move is scored by the steps of searches that make it and then follow space-aware
    infotaxis to the end (or to the episode's length), each source drawn from the posterior, the
    same sources and reading tables for every move. Space-aware infotaxis's own move is kept
    unless another's mean is below it by `margin` standard errors of the paired difference;
    samples are added `batch` at a time up to `most` while a move might be better."""

    def __init__(self, model: MapModel, batch: int, most: int, margin: float, rng: np.random.Generator):
        self.model, self.batch, self.most, self.margin, self.rng = model, batch, most, margin, rng
        self.history: list[tuple[int, int]] = []  # (cell, reading) of the search so far
        self.searcher = reference_searcher(model)
        self.samples = self.switches = self.decisions = 0

    def __call__(self, cell: int, belief: np.ndarray, reading: int) -> int:
        model = self.model
        self.history.append((cell, reading))
        own = self.searcher.next_move(divmod(cell, model.width), reading)
        others = [move for move in np.flatnonzero(model.next_cell[cell] >= 0) if move != own]
        moves_left = model.episode_length - len(self.history) + 1
        costs: list[list[int]] = [[] for _ in range(1 + len(others))]
        self.decisions += 1
        while others and len(costs[0]) < self.most:
            sources = self.rng.choice(len(model.sources), size=self.batch, p=belief)
            streams = self.rng.integers(2**63, size=self.batch)
            tables = [ReadingTable(model, source, np.random.default_rng(int(stream))) for source, stream in zip(sources, streams)]
            for row, move in zip(costs, [own, *others]):
                row += [self.rollout(cell, move, source, table.reader(), moves_left) for source, table in zip(sources, tables)]
            self.samples += self.batch
            gains = np.array(costs[1:], np.float64) - np.array(costs[0], np.float64)  # (others, samples)
            mean, error = gains.mean(1), gains.std(1, ddof=1) / math.sqrt(gains.shape[1]) + 1e-12
            if (mean < -self.margin * error).any():
                self.switches += 1
                return int(others[int(np.argmin(mean / error))])
            if not (mean < 0).any():
                break  # no move is ahead of space-aware infotaxis's
        return int(own)

    def rollout(self, cell: int, move: int, source: int, read, moves_left: int) -> int:
        model = self.model
        searcher = reference_searcher(model)
        for visited, reading in self.history:  # the searcher has no copy: its belief is replayed
            searcher.next_move(divmod(visited, model.width), reading)
        cell = int(model.next_cell[cell, move])
        for step in range(1, moves_left):
            if model.outside[cell, source] == 0:
                return step
            reading = read(cell)
            cell = int(model.next_cell[cell, searcher.next_move(divmod(cell, model.width), reading)])
        return moves_left


def reference_searcher(model: MapModel) -> ReadingSearcher:
    searcher = ReadingSearcher(REFERENCE)
    searcher.begin(model.config, model.walls, model.start, model.wind)
    return searcher


def reference_chooser(model: MapModel):
    searcher = reference_searcher(model)
    return lambda cell, belief, reading: searcher.next_move(divmod(cell, model.width), reading)


def explorer(chooser, rng: np.random.Generator, model: MapModel, share: float):
    def choose(cell, belief, reading):
        move = chooser(cell, belief, reading)  # every reading reaches the searcher, its state kept
        if rng.random() < share:
            legal = np.flatnonzero(model.next_cell[cell] >= 0)
            move = int(rng.choice(legal))
        return move

    return choose


def collect(model: MapModel, rng: np.random.Generator, searches: int, share: float, make_chooser) -> list:
    points: list = []
    for _ in range(searches):
        source = int(rng.choice(len(model.sources), p=model.prior))
        play(model, source, ReadingTable(model, source, rng).reader(), explorer(make_chooser(), rng, model, share), points)
    return points


def as_arrays(points: list) -> tuple[np.ndarray, np.ndarray]:
    return np.array([cell for cell, _ in points]), np.stack([belief for _, belief in points])


def probe_map(config, seed: int, args, rng: np.random.Generator) -> dict:
    began = time.perf_counter()
    model = MapModel(config, seed, args.bins)
    result = {"seed": int(seed), "sources": len(model.sources)}
    if args.planner == "pbvi":
        policy = PointPolicy(model)

        def solved_move(cell, belief, reading):
            return policy.move(cell, belief)

        def make_planner():
            return solved_move

        points = collect(model, rng, args.searches, args.random_share, lambda: reference_chooser(model))
        sweeps = [policy.solve(*as_arrays(points), args.max_sweeps, args.tolerance)]
        for _ in range(args.rounds - 1):
            points += collect(model, rng, args.searches, args.random_share, make_planner)
            sweeps.append(policy.solve(*as_arrays(points), args.max_sweeps, args.tolerance))
        result |= {
            "points": len(points),
            "vectors": int(sum(len(a) for a in policy.alphas.values())),
            "sweeps": sweeps,
            "solve_s": round(time.perf_counter() - began, 1),
            # The steps the solved vectors promise from the start: what the point set supports.
            "prior_value_steps": float(-policy.value(np.array([model.start_cell]), model.prior[None])[0]),
        }
    else:

        def make_planner():
            return RolloutChooser(model, args.batch, args.most, args.margin, np.random.default_rng(int(rng.integers(2**63))))

    rows, counts = [], dict.fromkeys(("decisions", "switches", "samples"), 0)
    for _ in range(args.play):
        source = int(rng.choice(len(model.sources), p=model.prior))
        stream = int(rng.integers(2**63))
        table = ReadingTable(model, source, np.random.default_rng(stream))
        reference = play(model, source, table.reader(), reference_chooser(model))
        planner = make_planner()
        planned = play(model, source, table.reader(), planner)
        rows.append((*reference, *planned, model.oracle_steps(source)))
        if args.planner == "rollout":  # how often, and at what cost, it left SAI's move
            for key in counts:
                counts[key] += getattr(planner, key)
    if args.planner == "rollout":
        result |= counts
    rows = np.array(rows, np.float64)
    return result | {
        "seconds": round(time.perf_counter() - began, 1),
        "reference_found": float(rows[:, 0].mean()),
        "reference_steps": float(rows[:, 1].mean()),
        "planned_found": float(rows[:, 2].mean()),
        "planned_steps": float(rows[:, 3].mean()),
        "oracle_steps": float(rows[:, 4].mean()),
        "paired_steps": float((rows[:, 3] - rows[:, 1]).mean()),
        "rows": rows.tolist(),
    }


def summary(maps: list) -> dict:
    """The means over the maps, and the paired difference of their mean steps (planner minus SAI;
    its 95 % interval is 1.96 standard errors either side)."""

    def mean(key: str) -> float:
        return round(float(np.mean([m[key] for m in maps])), 3)

    reference = np.array([m["reference_steps"] for m in maps])
    planned = np.array([m["planned_steps"] for m in maps])
    keys = ("reference_steps", "planned_steps", "oracle_steps", "reference_found", "planned_found")
    return {
        "maps": len(maps),
        **{key: mean(key) for key in keys},
        "paired_steps": paired_difference(planned, reference) if len(maps) > 1 else None,
        "ratio_of_means": round(float(planned.mean() / reference.mean()), 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="room", help="a world: PRESET, PRESET@N or PRESET@HxW")
    parser.add_argument("--maps", type=int, default=20, help="validation episodes whose map, start and wind are played")
    parser.add_argument("--planner", choices=("pbvi", "rollout"), default="pbvi")
    parser.add_argument("--batch", type=int, default=32, help="rollout: searches added per legal move at a time")
    parser.add_argument("--most", type=int, default=256, help="rollout: the most searches per legal move at a decision")
    parser.add_argument("--margin", type=float, default=2.0, help="rollout: standard errors a move must lead by")
    parser.add_argument("--first-map", type=int, default=0, help="the first validation episode (to split a run)")
    parser.add_argument("--searches", type=int, default=150, help="searches that collect beliefs, each round")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of collecting and solving")
    parser.add_argument("--random-share", type=float, default=0.15, help="the share of random legal moves while collecting")
    parser.add_argument("--bins", type=int, default=6, help="reading counts 0 .. bins-2 and one bin above, in the backup")
    parser.add_argument("--max-sweeps", type=int, default=300)
    parser.add_argument("--tolerance", type=float, default=1e-3, help="stop when no point's value gains this much")
    parser.add_argument("--play", type=int, default=100, help="sources each map's two searchers play")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    config = sized_preset(args.config)
    maps = []
    seeds = episode_seeds(args.seed, args.first_map + args.maps, "validation")
    for index in range(args.first_map, args.first_map + args.maps):
        # One stream per map, so that a run split with --first-map plays what one run would.
        maps.append(probe_map(config, int(seeds[index]), args, np.random.default_rng([args.seed, index])))
        print(json.dumps({k: v for k, v in maps[-1].items() if k != "rows"}), flush=True)
    result = {"config": args.config, "args": {k: str(v) for k, v in vars(args).items()}, "maps": maps, "summary": summary(maps)}
    print(json.dumps(result["summary"]))
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
