"""Does handing a revisit to space-aware infotaxis beat the revisit penalty on all_random?

A diagnostic behind docs/results.md ("a revisit penalty at decision time"). The learner decides
with its file's revisit penalty (or --penalty) and without the file's escape, which the teacher
replaces here; whenever the move it picks would
take the robot to a cell it has already stood on `limit` times or more, the move of space-aware
infotaxis (plumeseek.ReadingSearcher, fed every reading of the search, so that its posterior is
the robot's) is played instead. It needs the compiled core, so it is a probe, not a robot policy.
Prints success, steps, return and the share of moves handed over, on the validation and the test
episodes, beside space-aware infotaxis alone.

    python benchmarks/probe_fallback.py --policy models/all_random/policy.onnx --limit 1 2 --penalty 0
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.policy_files import observed_by
from plumeseek.worlds import preset_world
from plumeseek_runtime import OnnxPolicy
from plumeseek_runtime.belief import MOVES


class TeacherAtRevisits:
    """A batch policy: the learner's moves, the searcher's where the learner would revisit."""

    def __init__(self, path: str, config: plumeseek.EnvConfig, limit: int, penalty: float | None):
        self.learner, self.config, self.limit = OnnxPolicy(path, revisit_penalty=penalty, escape_visits=0), config, limit
        self.handed = self.moves = 0

    def reset(self, batch: int) -> None:
        self.learner.reset(batch)
        self.searchers = [plumeseek.ReadingSearcher("space_aware_infotaxis") for _ in range(batch)]
        self.visits = np.zeros((batch, self.config.height, self.config.width), np.int64)
        self.searches = np.zeros(batch, np.int64)  # the evaluation counts each env's first search only

    def act(self, obs: np.ndarray) -> np.ndarray:
        actions = np.asarray(self.learner.act(obs))
        for i, robot in enumerate(obs):
            row, col = (int(v) for v in np.argwhere(robot[0] == plumeseek.TRAJECTORY_CURRENT)[0])
            if np.count_nonzero(robot[0]) == 1:  # a search starts: the map, the start, the wind there
                self.searchers[i].begin(self.config, robot[3].astype(np.uint8), (row, col), float(robot[2, row, col]) * 2 * math.pi)
                self.visits[i] = 0
                self.searches[i] += 1
            self.visits[i, row, col] += 1
            teacher = self.searchers[i].next_move((row, col), float(robot[1, row, col]))
            dr, dc = MOVES[actions[i]]
            first = self.searches[i] == 1
            self.moves += first
            if self.visits[i, row + dr, col + dc] >= self.limit:
                actions[i] = teacher
                self.handed += first
        return actions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="models/all_random/policy.onnx", help="a belief policy.onnx trained on all_random")
    parser.add_argument("--limit", type=int, nargs="+", default=[1, 2], help="hand over a move into a cell visited this many times")
    parser.add_argument("--penalty", type=float, default=None, help="the learner's revisit penalty (default: its file's)")
    parser.add_argument("--episodes", type=int, default=1000)
    args = parser.parse_args()
    world = preset_world("all_random")
    config = observed_by(OnnxPolicy(args.policy), world.env_config())
    print("| policy | stream | success % | steps | return | moves handed over |\n|---|---|---|---|---|---|")
    for stream in ("validation", "test"):
        alone = evaluate("space_aware_infotaxis", world, episodes=args.episodes, seed=0, stream=stream)
        print(f"| space-aware infotaxis | {stream} | {100 * alone.success_rate:.1f} | {alone.steps_mean:.2f} | {alone.reward_mean:.2f} | |")
        for limit in args.limit:
            policy = TeacherAtRevisits(args.policy, world.env_config(), limit, args.penalty)
            result = evaluate(policy, config, episodes=args.episodes, seed=0, stream=stream)
            print(f"| learner (penalty {policy.learner.revisits.penalty:g}), the teacher at a cell's visit {limit + 1} | {stream} | "
                  f"{100 * result.success_rate:.1f} | {result.steps_mean:.2f} | {result.reward_mean:.2f} | "
                  f"{100 * policy.handed / policy.moves:.0f} % |", flush=True)


if __name__ == "__main__":
    main()
