"""Where does space-aware infotaxis spend its steps on a large map, and does a sweep beat it there?

A diagnostic behind research/size-free.md ("The blind phase"). A search has two phases: the
blind one, every reading 0, until the first reading above 0; and the tracking one after it. This
probe plays space-aware infotaxis (SAI, plumeseek.ReadingSearcher fed every reading) and counts
each search's blind steps; --policy plays policy files on the same episodes and counts theirs.
Then it plays hybrids that move otherwise in the blind phase, on the same posterior as SAI's, and
as SAI from the first reading above 0 on:

- --gamma: head for the cell of the highest discounted chance of an event,
  argmax_c gamma^d(c) P(reading above 0 at c, or the source found there), d the walking distance
  around the walls, one step along a shortest path to it, planned again at every step;
- --horizon: the first move of the walk of that many moves of least expected wait for the first
  event, kept best per end cell at each length (plan_walk, every walk kept), planned again at
  every step. At 10 moves this is the compiled core's sweep_infotaxis (plume::BlindSweep in
  C++), move for move;
- --walk: the whole walk of that many moves of least expected wait for the first event, planned
  by the same programme with --beam walks kept at each length, followed while every reading is 0
  and planned again when used up, or with --replan K after its first K moves; --weight adds
  that many times the expected walking distance from where the first event comes to the source
  (the tracking phase still to walk), and --charge-left the same from the walk's end for the
  chance of no event on it.

Each hybrid is paired against SAI and against the compiled sweep_infotaxis on the same episodes.

If a hybrid walks less than SAI on the same episodes, a better blind sweep is a teacher past SAI.

    python research/probes/probe_blind_phase.py --config warehouse --episodes 500 --horizon 10 20
    python research/probes/probe_blind_phase.py --config hall --episodes 300 --walk 100 --weight 0 1
    python research/probes/probe_blind_phase.py --config warehouse --episodes 300 --walk 100 --weight 1 --charge-left
    python research/probes/probe_blind_phase.py --config warehouse --episodes 300 --walk 100 --replan 10
    python research/probes/probe_blind_phase.py --config hall --episodes 500 --policy models/size_free/policy.onnx
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import plumeseek
from plumeseek._core import SourceBelief, bfs_distances
from plumeseek.evaluation import episode_seeds, evaluate
from plumeseek.policy_files import observed_by
from plumeseek.stats import paired_difference
from plumeseek.worlds import preset_world
from plumeseek_runtime import OnnxPolicy
from plumeseek_runtime.belief import MOVES


class EventChance:
    """P(reading above 0 at cell c, or the source found there) from a posterior over source cells."""

    def __init__(self, env: plumeseek.Env):
        belief = SourceBelief()
        belief.reset(env)
        height, width = env.walls.shape
        self.free = np.flatnonzero(~env.walls.ravel())
        rows, cols = np.divmod(self.free, width)
        source_rows, source_cols = np.indices((height, width))
        source_rows, source_cols = source_rows.ravel(), source_cols.ravel()
        # silent[i, s]: P(reading 0 at free cell i and the source s not found there).
        self.silent = np.empty((self.free.size, height * width))
        for i, (r, c) in enumerate(zip(rows, cols)):
            far = np.abs(source_rows - r) + np.abs(source_cols - c) > env.config.success_distance
            self.silent[i] = np.exp(-np.asarray(belief.lambda_at(int(r), int(c))).ravel()) * far
        self.index = np.full(height * width, -1)
        self.index[self.free] = np.arange(self.free.size)

    def __call__(self, posterior: np.ndarray) -> np.ndarray:
        """The chance at every cell of the grid (0 on walls)."""
        chance = np.zeros(posterior.size)
        chance[self.free] = 1.0 - self.silent @ posterior.ravel()
        return chance


def sweep_move(env: plumeseek.Env, chance: np.ndarray, gamma: float) -> int:
    """One step towards the cell of the highest gamma^distance * chance."""
    height, width = env.walls.shape
    distance = np.asarray(bfs_distances(env.walls, env.position)).ravel()
    reachable = distance > 0  # the robot's own cell is not a target: it cannot stay
    value = np.where(reachable, chance * gamma ** np.maximum(distance, 0), -1.0)
    target = divmod(int(value.argmax()), width)
    to_target = np.asarray(bfs_distances(env.walls, target))
    best, best_distance = None, None
    for action, (dr, dc) in enumerate(MOVES):
        r, c = env.position[0] + dr, env.position[1] + dc
        if 0 <= r < height and 0 <= c < width and to_target[r, c] >= 0:
            if best_distance is None or to_target[r, c] < best_distance:
                best, best_distance = action, to_target[r, c]
    return best


class Neighbours:
    """For every free cell, its free neighbour by each of MOVES (-1 where a wall or the edge is)."""

    def __init__(self, env: plumeseek.Env, events: EventChance):
        height, width = env.walls.shape
        rows, cols = np.divmod(events.free, width)
        self.table = np.full((events.free.size, len(MOVES)), -1)
        for action, (dr, dc) in enumerate(MOVES):
            r, c = rows + dr, cols + dc
            inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
            target = np.full(rows.size, -1)
            target[inside] = events.index[r[inside] * width + c[inside]]
            self.table[:, action] = target


def walking_distances(env: plumeseek.Env, events: EventChance) -> np.ndarray:
    """distance[i, s]: the walking distance around the walls from free cell i to cell s (0 where s
    is a wall: its posterior is 0)."""
    width = env.walls.shape[1]
    distance = np.empty_like(events.silent)
    for i, cell in enumerate(events.free):
        distance[i] = np.asarray(bfs_distances(env.walls, divmod(int(cell), width))).ravel()
    return np.maximum(distance, 0)


def plan_walk(
    env: plumeseek.Env,
    events: EventChance,
    neighbours: Neighbours,
    posterior: np.ndarray,
    length: int,
    beam: int,
    distance: np.ndarray | None = None,
    weight: float = 0.0,
    charge_left: bool = False,
) -> list[int]:
    """The walk of `length` moves of least expected wait for the first event, plus `weight` times the
    expected walking distance (`distance`, walking_distances' table) from where that event comes to
    the source, and with `charge_left` from the walk's end to the source for the chance of no event
    on the walk.

    A dynamic programme over walks, kept best per end cell at each length and at most `beam` of
    them, the cheapest so far: survival[s] is P(source s and no event yet), a reading at a cell
    multiplies it by that cell's silent chance. The whole walk is returned: followed while every
    reading is 0, the posterior evolves as the plan assumed. With `beam` the free cells, its first
    move is the sweep's (--horizon)."""
    width = env.walls.shape[1]
    ends = np.array([events.index[env.position[0] * width + env.position[1]]])
    survival = posterior.ravel()[None, :]
    cost = np.zeros(1)
    history = []  # per length: the parent walk and the move of each walk kept
    for _ in range(length):
        parents, actions = np.nonzero(neighbours.table[ends] >= 0)
        grown_ends = neighbours.table[ends[parents], actions]
        grown = survival[parents] * events.silent[grown_ends]
        grown_cost = cost[parents] + grown.sum(axis=1)
        if weight:
            reached = distance[grown_ends]
            grown_cost = grown_cost + weight * np.einsum(
                "ks,ks->k", survival[parents], (1.0 - events.silent[grown_ends]) * reached
            )
        rank = grown_cost
        if weight and charge_left:  # else a walk gains by putting its events off
            rank = grown_cost + weight * np.einsum("ks,ks->k", grown, reached)
        order = np.lexsort((rank, grown_ends))  # by end cell, cheapest first
        first_of_end = np.ones(order.size, bool)
        first_of_end[1:] = grown_ends[order][1:] != grown_ends[order][:-1]
        keep = order[first_of_end]
        keep = keep[np.argsort(rank[keep], kind="stable")[:beam]]
        history.append((parents[keep], actions[keep]))
        ends, survival, cost, rank = grown_ends[keep], grown[keep], grown_cost[keep], rank[keep]
    walk, k = [], int(rank.argmin())
    for parents, actions in reversed(history):
        walk.append(int(actions[k]))
        k = int(parents[k])
    return walk[::-1]


def play(
    config: plumeseek.EnvConfig,
    seeds: np.ndarray,
    gamma: float | None = None,
    horizon: int | None = None,
    walk: int | None = None,
    beam: int = 400,
    weight: float = 0.0,
    charge_left: bool = False,
    replan: int | None = None,
) -> dict:
    """None set: SAI alone; otherwise the sweep (gamma), the plan (horizon) or the planned walk
    (walk: planned once, again when followed to its end, or after its first `replan` moves; weight
    and charge_left: plan_walk's) until the first reading above 0, then SAI."""
    env = plumeseek.Env(config)
    steps, success, blind, decisions = [], [], [], []
    for seed in seeds:
        env.reset(int(seed))
        searcher = plumeseek.ReadingSearcher("space_aware_infotaxis")
        searcher.begin(config, env.walls.astype(np.uint8), env.position, env.measured_wind_angle)
        events = EventChance(env) if (gamma, horizon, walk) != (None, None, None) else None
        neighbours = Neighbours(env, events) if walk is not None or horizon is not None else None
        distance = walking_distances(env, events) if weight else None
        planned: list[int] = []
        first_reading = None
        while True:
            start = time.perf_counter()
            reading = env.last_reading
            if reading > 0 and first_reading is None:
                first_reading = env.steps
            move = searcher.next_move(env.position, float(reading))  # every reading reaches SAI's belief
            if first_reading is None and events is not None:
                if walk is not None:
                    if not planned:
                        planned = plan_walk(
                            env, events, neighbours, searcher.posterior, walk, beam, distance, weight, charge_left
                        )[:replan]
                    move = planned.pop(0)
                elif horizon is not None:
                    move = plan_walk(env, events, neighbours, searcher.posterior, horizon, beam=events.free.size)[0]
                else:
                    move = sweep_move(env, events(searcher.posterior), gamma)
            decisions.append(time.perf_counter() - start)
            _, terminated, truncated, found = env.step(move)
            if terminated or truncated:
                break
        steps.append(env.steps)
        success.append(bool(found))
        blind.append(env.steps if first_reading is None else first_reading)
    return {
        "success": float(np.mean(success)),
        "steps": float(np.mean(steps)),
        "blind_steps": float(np.mean(blind)),
        "episode_steps": steps,
        "episode_blind_steps": blind,
        "decision_p50_ms": 1e3 * float(np.median(decisions)),
        "decision_mean_ms": 1e3 * float(np.mean(decisions)),
    }


class ReadingLog:
    """A policy file as evaluate() plays it, noting the step of each search's first reading above 0;
    with `sweep_first`, the sweep (ReadingSearcher "sweep_infotaxis", fed every reading) moves
    until that reading, and the file from there on (it sees every observation throughout)."""

    def __init__(self, path: str, config: plumeseek.EnvConfig | None = None, sweep_first: bool = False):
        self.policy = OnnxPolicy(path)
        self.observation = self.policy.observation
        self.config, self.sweep_first = config, sweep_first

    def reset(self, batch: int) -> None:
        self.policy.reset(batch)
        self.calls = 0
        self.first_reading = np.full(batch, np.iinfo(np.int64).max)
        self.sweeps = [plumeseek.ReadingSearcher("sweep_infotaxis") for _ in range(batch)] if self.sweep_first else []
        self.first_episode = np.ones(batch, bool)

    def act(self, obs: np.ndarray) -> np.ndarray:
        here = obs[:, 0] == plumeseek.TRAJECTORY_CURRENT
        readings = obs[:, 1][here]  # one current cell a robot, in batch order
        self.first_reading = np.where((readings > 0) & (self.calls < self.first_reading), self.calls, self.first_reading)
        actions = np.asarray(self.policy.act(obs))
        for i, sweep in enumerate(self.sweeps):
            row, col = (int(v) for v in np.argwhere(here[i])[0])
            if self.calls > 0 and np.count_nonzero(obs[i, 0]) == 1:
                self.first_episode[i] = False  # evaluate() counts each env's first search only
            if not self.first_episode[i]:
                continue
            if self.calls == 0:  # the map, the start, the wind measured there
                sweep.begin(self.config, obs[i, 3].astype(np.uint8), (row, col), float(obs[i, 2, row, col]) * 2 * np.pi)
            move = sweep.next_move((row, col), float(readings[i]))
            if self.first_reading[i] > self.calls:  # no reading above 0 yet, this one included
                actions[i] = move
        self.calls += 1
        return actions


def play_file(path: str, config: plumeseek.EnvConfig, episodes: int, seed: int, stream: str, sweep_first: bool = False) -> dict:
    log = ReadingLog(path, config, sweep_first)
    outcome = evaluate(log, observed_by(log, config), episodes=episodes, seed=seed, stream=stream)
    steps = np.asarray(outcome.steps)
    blind = np.minimum(log.first_reading, steps)
    return {
        "success": outcome.success_rate,
        "steps": outcome.steps_mean,
        "blind_steps": float(blind.mean()),
        "episode_steps": steps.tolist(),
        "episode_blind_steps": blind.tolist(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="hall", help="a preset, or PRESET@N")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stream", choices=("test", "validation"), default="validation")
    parser.add_argument("--gamma", type=float, nargs="*", default=[], help="the sweep's discount per cell walked")
    parser.add_argument("--horizon", type=int, nargs="*", default=[], help="the plan's moves")
    parser.add_argument("--walk", type=int, nargs="*", default=[], help="moves of the walk planned whole (plan_walk)")
    parser.add_argument(
        "--beam", type=int, nargs="+", default=[400], help="walks the planned walk's programme keeps at each length"
    )
    parser.add_argument("--replan", type=int, help="plan the walk again after this many of its moves (default: all of them)")
    parser.add_argument(
        "--weight",
        type=float,
        nargs="*",
        default=[0.0],
        help="the planned walk's weight on the distance from its first event to the source",
    )
    parser.add_argument(
        "--charge-left",
        action="store_true",
        help="also charge the planned walk that weight on the distance from its end to the source, for the chance of no event",
    )
    parser.add_argument("--policy", nargs="*", default=[], help="policy files (.onnx) to play beside SAI")
    parser.add_argument(
        "--sweep-first", action="store_true", help="also play each file with the sweep's moves until its first reading above 0"
    )
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args()
    if args.replan is not None and not 0 < args.replan <= min(args.walk, default=0):
        parser.error(f"--replan must be from 1 to the shortest --walk, got {args.replan}")
    config = preset_world(args.config).env_config()
    seeds = episode_seeds(args.seed, args.episodes, args.stream)
    baseline = evaluate("space_aware_infotaxis", config, episodes=args.episodes, seed=args.seed, stream=args.stream)
    alone = play(config, seeds, None)
    check = paired_difference(np.array(alone["episode_steps"]), np.asarray(baseline.steps))
    print(
        f"{args.config}, {args.episodes} {args.stream} episodes (seed {args.seed}), one thread\n"
        f"  SAI: success {100 * alone['success']:.1f} %  steps {alone['steps']:.2f}  blind steps "
        f"{alone['blind_steps']:.2f} ({100 * alone['blind_steps'] / alone['steps']:.0f} %)  "
        f"minus the baseline's, paired {check['mean']:+.2f} (s.e. {check['standard_error']:.2f})",
        flush=True,
    )
    compiled_sweep = evaluate("sweep_infotaxis", config, episodes=args.episodes, seed=args.seed, stream=args.stream)
    sweep = {
        "success": compiled_sweep.success_rate,
        "steps": compiled_sweep.steps_mean,
        "episode_steps": np.asarray(compiled_sweep.steps).tolist(),
        "paired": paired_difference(np.asarray(compiled_sweep.steps), np.array(alone["episode_steps"])),
    }
    print(
        f"  sweep_infotaxis: success {100 * sweep['success']:.1f} %  steps {sweep['steps']:.2f}  minus SAI, paired "
        f"{sweep['paired']['mean']:+.2f} (s.e. {sweep['paired']['standard_error']:.2f})",
        flush=True,
    )
    results = {"space_aware_infotaxis": alone, "sweep_infotaxis": sweep}
    for path, sweep_first in [(path, False) for path in args.policy] + [(path, True) for path in args.policy if args.sweep_first]:
        result = play_file(path, config, args.episodes, args.seed, args.stream, sweep_first)
        for key in ("steps", "blind_steps"):
            result[f"paired_{key}"] = paired_difference(np.array(result[f"episode_{key}"]), np.array(alone[f"episode_{key}"]))
        name = f"sweep, then {path}" if sweep_first else path
        results[name] = result
        print(
            f"  {name}: success {100 * result['success']:.1f} %  steps {result['steps']:.2f}  blind steps "
            f"{result['blind_steps']:.2f}  minus SAI, paired: steps {result['paired_steps']['mean']:+.2f} "
            f"(s.e. {result['paired_steps']['standard_error']:.2f}), blind steps {result['paired_blind_steps']['mean']:+.2f} "
            f"(s.e. {result['paired_blind_steps']['standard_error']:.2f})",
            flush=True,
        )
    for name, kwargs in (
        [(f"sweep gamma {g}", {"gamma": g}) for g in args.gamma]
        + [(f"plan horizon {h}", {"horizon": h}) for h in args.horizon]
        + [
            (
                f"walk {w}, beam {b}, weight {a:g}"
                + (", charge left" if args.charge_left and a else "")
                + (f", replanned every {args.replan}" if args.replan else ""),
                {"walk": w, "beam": b, "weight": a, "charge_left": args.charge_left, "replan": args.replan},
            )
            for w in args.walk
            for b in args.beam
            for a in args.weight
        ]
    ):
        result = play(config, seeds, **kwargs)
        result["paired"] = paired_difference(np.array(result["episode_steps"]), np.array(alone["episode_steps"]))
        result["paired_vs_sweep"] = paired_difference(np.array(result["episode_steps"]), np.array(sweep["episode_steps"]))
        results[name] = result
        print(
            f"  {name}: success {100 * result['success']:.1f} %  steps {result['steps']:.2f}  "
            f"blind steps {result['blind_steps']:.2f}  minus SAI, paired {result['paired']['mean']:+.2f} "
            f"(s.e. {result['paired']['standard_error']:.2f}), minus the sweep {result['paired_vs_sweep']['mean']:+.2f} "
            f"(s.e. {result['paired_vs_sweep']['standard_error']:.2f})  decision p50 {result['decision_p50_ms']:.1f} ms, "
            f"mean {result['decision_mean_ms']:.1f}",
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"args": vars(args), "results": results}, out, indent=1)


if __name__ == "__main__":
    main()
