"""Does the form of the revisit penalty matter? Forms of it on validation episodes, beside the shipped one.

A diagnostic behind research/learner-log.md ("a revisit penalty at decision time"). The shipped rule
lowers a move's Q-value by `penalty` x the earlier visits of its cell. The forms tried here count
those visits otherwise: only the visits within the last W decisions (`window`), only the visits
past the first (`excess`), their square (`square`), or each visit weighed by decay^(its age in
decisions) (`decay`). Each form is played on the same validation episodes and compared, episode
by episode, with greedy decisions: mean return, the paired gain over greedy and its standard
error, success and steps. It reads only validation episodes: the choice it informs is made there.

    python research/probes/probe_penalty_forms.py --policy models/all_random/policy.onnx --config all_random
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.policy_files import observed_by
from plumeseek_runtime import OnnxPolicy, RevisitRule

# (form, its parameter, penalty): the shipped form first, greedy (penalty 0) as the reference.
FORMS = (
    [("shipped", None, p) for p in (0.0, 3.0, 10.0)]
    + [("window", w, p) for w in (8, 16, 32) for p in (3.0, 10.0)]
    + [("excess", 1, p) for p in (3.0, 10.0)]
    + [("square", None, p) for p in (1.0, 3.0)]
    + [("decay", d, p) for d in (0.9, 0.95) for p in (3.0, 10.0)]
)


class PenaltyForm(RevisitRule):
    """RevisitRule with the earlier visits of each move's cell counted as `form` says."""

    def __init__(self, penalty: float, form: str, parameter, trajectory: str):
        super().__init__(penalty, trajectory)
        self.form, self.parameter = form, parameter

    def reset(self, batch: int, height: int, width: int) -> None:
        super().reset(batch, height, width)
        self.history = []  # each decision's cells, for the window
        self.weighted = np.zeros(self.visits.shape)  # visits weighed by decay^age

    def visit(self, obs: np.ndarray) -> None:
        super().visit(obs)
        if self.penalty == 0.0:
            return
        self.history.append(self._cells.copy())
        if self.form == "window" and len(self.history) > self.parameter:
            self.visits[self._robots, self.history[-self.parameter - 1]] -= 1
        if self.form == "decay":
            self.weighted *= self.parameter
            self.weighted[self._robots, self._cells] += 1.0

    def penalised(self, q: np.ndarray) -> np.ndarray:
        if self.penalty == 0.0:
            return q
        cells = self._neighbours[self._cells]
        earlier = self.visits[self._robots[:, None], cells]
        if self.form == "excess":
            earlier = np.maximum(earlier - self.parameter, 0)
        elif self.form == "square":
            earlier = earlier**2
        elif self.form == "decay":
            earlier = self.weighted[self._robots[:, None], cells]
        return q - self.penalty * earlier


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="models/all_random/policy.onnx", help="an exported policy.onnx")
    parser.add_argument("--config", default="all_random", help="the configuration whose validation episodes are played")
    parser.add_argument("--episodes", type=int, default=1000, help="validation episodes per form")
    args = parser.parse_args()
    config = observed_by(OnnxPolicy(args.policy), plumeseek.EnvConfig.preset(args.config))
    print(f"{args.policy}, {args.episodes} {args.config} validation episodes (seed 0)\n")
    print("| form | parameter | penalty | return | gain over greedy (s.e.) | success % | steps |")
    print("|---|---|---|---|---|---|---|")
    trajectory = OnnxPolicy(args.policy).describe()["network_config"]["trajectory"]
    greedy = None
    for form, parameter, penalty in FORMS:
        policy = OnnxPolicy(args.policy, revisit_penalty=0.0)
        policy.revisits = PenaltyForm(penalty, form, parameter, trajectory)
        result = evaluate(policy, config, episodes=args.episodes, seed=0, stream="validation")
        greedy = result.rewards if greedy is None else greedy
        gain = result.rewards - greedy
        error = gain.std(ddof=1) / math.sqrt(len(gain))
        print(
            f"| {form} | {'' if parameter is None else parameter} | {penalty:g} | {result.reward_mean:.3f} | "
            f"{gain.mean():+.3f} ({error:.3f}) | {100 * result.success_rate:.1f} | {result.steps_mean:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
