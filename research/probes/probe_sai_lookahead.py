"""How much room is there past space-aware infotaxis? Its own score, searched deeper.

A diagnostic behind research/size-free.md ("Room past space-aware infotaxis"). Space-aware
infotaxis (SAI) moves to the neighbour of least expected score J = E_k[log2(D_k + 2^(H_k - 1) -
1/2)] over the next reading k (D_k the posterior's mean walking distance, H_k its entropy; a move
that finds the source scores 0): a one-step search whose leaf is that heuristic. This probe
searches `--depth` moves ahead over the same exact belief (plumeseek.SourceBelief, the plume model
the world is drawn from) with the same leaf, an expectimax:

    Q_1(b, a) = J(b, a)            Q_d(b, a) = sum_k p(k | b, a) min_a' Q_{d-1}(b_k, a')

where the sum runs over the readings the move can give (the source not found), cut where the
remaining mass is under --tail-mass, and b_k is the posterior after reading k at the moved-to cell.
Depth 1 is SAI itself, move for move (the probe checks its steps against the baseline's on the same
episodes). If a deeper search of SAI's own score walks much less than SAI, there is room for a
policy past it on these worlds; if it does not, the one-step heuristic is near what a search over
it can reach.

    python research/probes/probe_sai_lookahead.py --config hall --stream validation --episodes 200 --depth 1 2
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import plumeseek
from plumeseek._core import SourceBelief
from plumeseek.evaluation import episode_seeds, evaluate
from plumeseek.stats import paired_difference
from plumeseek.worlds import preset_world
from plumeseek_runtime.belief import MOVES


class ExpectimaxSearcher:
    """SAI's score searched `depth` moves ahead over the robot's exact belief."""

    def __init__(self, env: plumeseek.Env, depth: int, tail_mass: float):
        self.depth, self.tail_mass = depth, tail_mass
        self.walls = env.walls
        self.height, self.width = self.walls.shape
        self.success_distance = env.config.success_distance
        self.belief = SourceBelief()  # the robot's: every real reading
        self.belief.reset(env)
        self.scratch = SourceBelief()  # hypothetical posteriors, one after another
        self.scratch.reset(env)
        rows, cols = np.indices((self.height, self.width))
        self.rows, self.cols = rows.ravel(), cols.ravel()
        self.scored = 0

    def free_moves(self, cell: tuple[int, int]) -> list[tuple[int, tuple[int, int]]]:
        out = []
        for action, (dr, dc) in enumerate(MOVES):
            r, c = cell[0] + dr, cell[1] + dc
            if 0 <= r < self.height and 0 <= c < self.width and not self.walls[r, c]:
                out.append((action, (r, c)))
        return out

    def score(self, probabilities: np.ndarray, cell: tuple[int, int], depth: int) -> float:
        """Q_depth of moving to `cell` from a belief whose robot-side posterior is `probabilities`."""
        if depth == 1:
            self.scratch.set_probabilities(probabilities)
            self.scored += 1
            return self.scratch.score_move(*cell)["expected_space_aware"]
        # The robot's belief's columns are zero outside its support, which holds every hypothetical one.
        lam = np.asarray(self.belief.lambda_at(*cell)).ravel()
        live = probabilities * (np.abs(self.rows - cell[0]) + np.abs(self.cols - cell[1]) > self.success_distance)
        p_continue = live.sum()
        total, covered, k = 0.0, 0.0, 0
        joint = live * np.exp(-lam)  # P(reading k and source at s), advanced one k at a time
        while covered < p_continue * (1.0 - self.tail_mass):
            if k > 0:
                joint = joint * lam / k
            p_k = joint.sum()
            if p_k > 0.0:
                covered += p_k
                total += p_k * min(self.score(joint / p_k, nxt, depth - 1) for _, nxt in self.free_moves(cell))
            k += 1
        return total

    def next_move(self, position: tuple[int, int], reading: int) -> int:
        self.belief.observe(*position, reading)
        b = self.belief.probabilities.ravel()
        best, best_score, best_found = None, np.inf, -1.0
        for action, cell in self.free_moves(position):
            s = self.score(b, cell, self.depth)
            self.scratch.set_probabilities(b)
            found = self.scratch.score_move(*cell)["p_found"]
            tie = abs(s - best_score) <= 1e-12 * max(1.0, abs(s))
            if (not tie and s < best_score) or (tie and found > best_found):
                best, best_score, best_found = action, s, found
        return best


def play(config: plumeseek.EnvConfig, seeds: np.ndarray, depth: int, tail_mass: float) -> dict:
    env = plumeseek.Env(config)
    steps, success, decisions, scored = [], [], [], 0
    for seed in seeds:
        env.reset(int(seed))
        searcher = ExpectimaxSearcher(env, depth, tail_mass)
        while True:
            start = time.perf_counter()
            move = searcher.next_move(env.position, env.last_reading)
            decisions.append(time.perf_counter() - start)
            _, terminated, truncated, found = env.step(move)
            if terminated or truncated:
                break
        steps.append(env.steps)
        success.append(bool(found))
        scored += searcher.scored
    return {
        "success": float(np.mean(success)),
        "steps": float(np.mean(steps)),
        "episode_steps": steps,
        "decision_p50_ms": 1e3 * float(np.median(decisions)),
        "leaves_per_decision": scored / len(decisions),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="hall", help="a preset, or PRESET@N")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stream", choices=("test", "validation"), default="validation")
    parser.add_argument("--depth", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--tail-mass", type=float, default=1e-6, help="readings left out of each expectation, by mass")
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args()
    config = preset_world(args.config).env_config()
    seeds = episode_seeds(args.seed, args.episodes, args.stream)
    baseline = evaluate("space_aware_infotaxis", config, episodes=args.episodes, seed=args.seed, stream=args.stream)
    print(
        f"{args.config}, {args.episodes} {args.stream} episodes (seed {args.seed}), one thread; space-aware infotaxis "
        f"{100 * baseline.success_rate:.1f} % / {baseline.steps_mean:.2f} steps",
        flush=True,
    )
    results = {"space_aware_infotaxis": {"success": baseline.success_rate, "steps": baseline.steps_mean}}
    for depth in args.depth:
        result = play(config, seeds, depth, args.tail_mass)
        paired = paired_difference(np.array(result["episode_steps"]), np.asarray(baseline.steps))
        result["paired"] = paired
        results[f"depth {depth}"] = result
        print(
            f"  depth {depth}: success {100 * result['success']:.1f} %  steps {result['steps']:.2f}  "
            f"minus SAI, paired {paired['mean']:+.2f} (s.e. {paired['standard_error']:.2f})  "
            f"decision p50 {result['decision_p50_ms']:.1f} ms  leaves {result['leaves_per_decision']:.0f}",
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"args": vars(args), "results": results}, out, indent=1)


if __name__ == "__main__":
    main()
