"""Does handing moves to space-aware infotaxis beat the learner, or the teacher, on all_random?

A diagnostic behind research/learner-log.md ("a revisit penalty at decision time"). The move of
space-aware infotaxis (plumeseek.ReadingSearcher, fed every reading of the search, so that its
posterior is the robot's) replaces the learner's in one of two ways:

* --limit N: the learner decides with its file's revisit penalty (or --penalty) and without the
  file's escape, which the teacher replaces here; whenever the move it picks would take the robot
  to a cell it has already stood on N times or more, the teacher's move is played instead;
* --gap TAU: the learner decides with its file's whole rule, and its move is kept only where its
  penalised Q-value is at least TAU above the next move's, or where it escapes; elsewhere the
  teacher moves. A large TAU is the teacher with the learner's surest disagreements.

It needs the compiled core, so it is a probe, not a robot policy. Prints success, steps, return
and the share of the first searches' moves handed over, on the validation and the test episodes,
beside space-aware infotaxis alone.

    python research/probes/probe_fallback.py --policy models/all_random/policy.onnx --limit 1 2 --penalty 0
    python research/probes/probe_fallback.py --policy models/all_random/policy.onnx --gap 3 8 12 --episodes 10000
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.policy_files import observed_by
from plumeseek.stats import paired_difference
from plumeseek.worlds import preset_world
from plumeseek_runtime import OnnxPolicy
from plumeseek_runtime.belief import MOVES


class TeacherAtRevisits:
    """A batch policy: the learner's moves, the searcher's where the learner would revisit
    (limit) or where the learner is unsure (gap); exactly one of the two is set."""

    def __init__(
        self,
        path: str,
        config: plumeseek.EnvConfig,
        limit: int | None = None,
        penalty: float | None = None,
        gap: float | None = None,
    ):
        self.learner = OnnxPolicy(path, revisit_penalty=penalty, escape_visits=0 if gap is None else None)
        self.config, self.limit, self.gap = config, limit, gap
        self.handed = self.moves = 0

    def reset(self, batch: int) -> None:
        self.learner.reset(batch)
        self.searchers = [plumeseek.ReadingSearcher("space_aware_infotaxis") for _ in range(batch)]
        self.visits = np.zeros((batch, self.config.height, self.config.width), np.int64)
        self.searches = np.zeros(batch, np.int64)  # the evaluation counts each env's first search only

    def act(self, obs: np.ndarray) -> np.ndarray:
        rule = self.learner.revisits
        rule.visit(obs)
        q = self.learner.q_values(obs)
        actions = rule.actions(q)
        penalised = rule.penalised(q)  # masked moves stay -inf
        escaping = actions != penalised.argmax(axis=1)
        ranked = np.sort(penalised, axis=1)
        sure = (ranked[:, -1] - ranked[:, -2] >= self.gap) if self.gap is not None else None
        for i, robot in enumerate(obs):
            row, col = (int(v) for v in np.argwhere(robot[0] == plumeseek.TRAJECTORY_CURRENT)[0])
            if np.count_nonzero(robot[0]) == 1:  # a search starts: the map, the start, the wind there
                self.searchers[i].begin(
                    self.config, robot[3].astype(np.uint8), (row, col), float(robot[2, row, col]) * 2 * math.pi
                )
                self.visits[i] = 0
                self.searches[i] += 1
            self.visits[i, row, col] += 1
            teacher = self.searchers[i].next_move((row, col), float(robot[1, row, col]))
            dr, dc = MOVES[actions[i]]
            first = self.searches[i] == 1
            self.moves += first
            hand = (self.visits[i, row + dr, col + dc] >= self.limit) if self.gap is None else not (sure[i] or escaping[i])
            if hand:
                self.handed += first
                actions[i] = teacher
        return actions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="models/all_random/policy.onnx", help="a belief policy.onnx trained on all_random")
    ways = parser.add_mutually_exclusive_group()
    ways.add_argument("--limit", type=int, nargs="+", help="hand over a move into a cell visited this many times (default: 1 2)")
    ways.add_argument("--gap", type=float, nargs="+", help="keep the learner's move only where its Q-value leads by this much")
    parser.add_argument("--penalty", type=float, default=None, help="the learner's revisit penalty (default: its file's)")
    parser.add_argument("--episodes", type=int, default=1000)
    args = parser.parse_args()
    world = preset_world("all_random")
    config = observed_by(OnnxPolicy(args.policy), world.env_config())
    ways = [{"gap": gap} for gap in args.gap] if args.gap else [{"limit": limit} for limit in args.limit or (1, 2)]
    print(
        "| policy | stream | success % | steps | return | steps less the teacher's, paired (s.e.) | moves handed over |\n"
        "|---|---|---|---|---|---|---|"
    )
    for stream in ("validation", "test"):
        alone = evaluate("space_aware_infotaxis", world, episodes=args.episodes, seed=0, stream=stream)
        print(
            f"| space-aware infotaxis | {stream} | {100 * alone.success_rate:.1f} | {alone.steps_mean:.2f} | {alone.reward_mean:.2f} | | |"
        )
        for way in ways:
            policy = TeacherAtRevisits(args.policy, world.env_config(), penalty=args.penalty, **way)
            result = evaluate(policy, config, episodes=args.episodes, seed=0, stream=stream)
            when = (
                f"the teacher at a cell's visit {way['limit'] + 1}"
                if "limit" in way
                else f"the teacher where the learner's lead is under {way['gap']:g}"
            )
            paired = paired_difference(result.steps, alone.steps)
            print(
                f"| learner (penalty {policy.learner.revisits.penalty:g}), {when} | {stream} | "
                f"{100 * result.success_rate:.1f} | {result.steps_mean:.2f} | {result.reward_mean:.2f} | "
                f"{paired['mean']:+.2f} ({paired['standard_error']:.2f}) | {100 * policy.handed / policy.moves:.0f} % |",
                flush=True,
            )


if __name__ == "__main__":
    main()
