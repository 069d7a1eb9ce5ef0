"""How often does a learner's move agree with its teacher's, and with space-aware infotaxis's?

A diagnostic behind research/size-free.md ("Why the learner stays behind the sweep"). Each
policy file plays the validation episodes greedily (the network's own argmax, no revisit rule:
what the margin loss trains); at every decision the sweep (ReadingSearcher "sweep_infotaxis")
and space-aware infotaxis, both fed every reading along the learner's own walk, say what they
would do there. The share of moves that agree, before the first reading above 0 (the blind
phase) and after it, tells a network that copies its teacher from one that does not.

    python research/probes/probe_agreement.py --config room hall warehouse --episodes 100 --policy RUN/policy.onnx
"""

from __future__ import annotations

import argparse

import numpy as np

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.policy_files import observed_by
from plumeseek.worlds import preset_world
from plumeseek_runtime import OnnxPolicy

SEARCHERS = ("sweep_infotaxis", "space_aware_infotaxis")


class AgreementLog:
    """A policy file played greedily, as evaluate() plays it; counts, per phase, the moves that
    each of SEARCHERS would have made too, on each env's first search."""

    def __init__(self, path: str, config: plumeseek.EnvConfig):
        self.policy = OnnxPolicy(path, revisit_penalty=0.0, escape_visits=0)
        self.observation, self.config = self.policy.observation, config

    def reset(self, batch: int) -> None:
        self.policy.reset(batch)
        self.calls = 0
        self.searchers = [{name: plumeseek.ReadingSearcher(name) for name in SEARCHERS} for _ in range(batch)]
        self.first_episode = np.ones(batch, bool)
        self.seen_reading = np.zeros(batch, bool)
        # agree[phase][searcher], moves[phase]; phase 0: blind, 1: after the first reading above 0
        self.agree = [{name: 0 for name in SEARCHERS} for _ in range(2)]
        self.moves = [0, 0]

    def act(self, obs: np.ndarray) -> np.ndarray:
        here = obs[:, 0] == plumeseek.TRAJECTORY_CURRENT
        readings = obs[:, 1][here]
        actions = np.asarray(self.policy.act(obs))
        for i, searchers in enumerate(self.searchers):
            if self.calls > 0 and np.count_nonzero(obs[i, 0]) == 1:
                self.first_episode[i] = False  # evaluate() counts each env's first search only
            if not self.first_episode[i]:
                continue
            row, col = (int(v) for v in np.argwhere(here[i])[0])
            self.seen_reading[i] |= readings[i] > 0
            phase = int(self.seen_reading[i])
            self.moves[phase] += 1
            for name, searcher in searchers.items():
                if self.calls == 0:  # the map, the start, the wind measured there
                    searcher.begin(self.config, obs[i, 3].astype(np.uint8), (row, col), float(obs[i, 2, row, col]) * 2 * np.pi)
                self.agree[phase][name] += int(searcher.next_move((row, col), float(readings[i])) == actions[i])
        self.calls += 1
        return actions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", nargs="+", default=["hall"], help="presets, or PRESET@N")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--policy", nargs="+", required=True, help="policy files (.onnx)")
    args = parser.parse_args()
    for name in args.config:
        config = preset_world(name).env_config()
        for path in args.policy:
            log = AgreementLog(path, config)
            outcome = evaluate(log, observed_by(log, config), episodes=args.episodes, seed=args.seed, stream="validation")
            shares = "; ".join(
                f"{phase} ({log.moves[p]} moves): "
                + ", ".join(f"{searcher} {100 * log.agree[p][searcher] / max(log.moves[p], 1):.1f} %" for searcher in SEARCHERS)
                for p, phase in enumerate(("blind", "after a reading"))
            )
            print(
                f"{name}, {path}: greedy {100 * outcome.success_rate:.1f} % / {outcome.steps_mean:.1f}; agrees {shares}",
                flush=True,
            )


if __name__ == "__main__":
    main()
