"""Does a one-step search at decision time, with the learned value as its leaf, improve a belief policy?

A diagnostic behind research/learner-log.md ("Decision-time search") and research/size-free.md.
For every legal move the search takes, from the belief channel, the probability that the move
finds the source (a source within success distance of the new cell), and from the belief's plume
model the distribution of the reading at the new cell (a Poisson mixture over the candidate
sources, cut where the remaining mass is below 1e-5). For each possible reading it builds the
observation the robot would see next (trajectory, reading, wind, the updated posterior) and asks
the network for its value there, max_a Q, from the LSTM state the current observation left. The
move's score is

    P(found) * r_success + (1 - P(found)) * (r_step + gamma * E_reading[V - shaping * E_belief[distance]])

(the learned Q carries the potential-based shaping's -Phi = shaping * distance to the source,
which the expectation over the next belief removes). Both ways play the same seeded episodes,
and with --revisit-penalty / --escape-visits both decide through that revisit rule (the search's
scores stand in for the Q-values). The search's cost per decision is printed beside the greedy
one's, and the mean number of readings it weighs per move.

The policy is a belief policy.pt (its torch network) or a policy.onnx (onnxruntime; a size-free
file reads the egocentric view of each observation, on any world):

    python research/probes/probe_lookahead.py --policy runs/randomized/no_walls/seed0/policy.pt --config no_walls --episodes 1000
    python research/probes/probe_lookahead.py --policy models/size_free/policy.onnx --config hall --stream validation \\
        --episodes 100 --revisit-penalty 1 --escape-visits 3
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from plumeseek._core import Env
from plumeseek.evaluation import episode_seeds
from plumeseek.stats import paired_difference
from plumeseek.worlds import preset_world
from plumeseek_runtime import egocentric
from plumeseek_runtime.belief import MOVES, BeliefTracker, bfs_distances
from plumeseek_runtime.revisits import RevisitRule

TAIL_MASS = 1e-5  # readings less likely than this are left out of the expectation


def state_for(obs, h, c):
    """One robot's LSTM state (layers, 1, hidden) repeated for each of the observations."""
    return (h, c) if h.shape[1] == obs.shape[0] else (np.repeat(h, obs.shape[0], axis=1), np.repeat(c, obs.shape[0], axis=1))


class TorchNetwork:
    """A policy.pt's network: step(obs (N, C, H, W), h, c) -> q (N, actions), h, c as numpy."""

    def __init__(self, path: str):
        import torch

        from plumeseek.policy_files import load_policy_file

        torch.set_num_threads(1)
        self.torch = torch
        self.model, payload = load_policy_file(path)
        if self.model.config.observation != "belief":
            raise SystemExit(f"{path}: a {self.model.config.observation}-observation policy has no belief channel to search with")
        self.train = payload["train_config"]

    def initial_state(self):
        return tuple(t.numpy() for t in self.model.initial_state(1))

    def step(self, obs, h, c):
        h, c = state_for(obs, h, c)
        with self.torch.inference_mode():
            q, h, c = self.model.step(self.torch.tensor(obs), self.torch.tensor(h), self.torch.tensor(c))
        return q.numpy(), h.numpy(), c.numpy()


class OnnxNetwork:
    """A policy.onnx's graph, one thread; a size-free file's input is the egocentric view."""

    def __init__(self, path: str):
        from plumeseek_runtime import OnnxPolicy

        policy = OnnxPolicy(path, revisit_penalty=0.0, escape_visits=0)
        if policy.observation != "belief":
            raise SystemExit(f"{path}: a {policy.observation}-observation policy is not searched by this probe")
        self.session, self.size_free, self.trajectory = policy.session, policy.size_free, policy.trajectory
        self.layers, self.hidden = policy.layers, policy.hidden
        self.train = policy.metadata_entry("train_config", dict)

    def initial_state(self):
        return tuple(np.zeros((self.layers, 1, self.hidden), np.float32) for _ in "hc")

    def step(self, obs, h, c):
        if self.size_free:
            obs = egocentric.egocentric_view(obs, "belief", self.trajectory)
        h, c = state_for(obs, h, c)
        return self.session.run(None, {"obs": np.ascontiguousarray(obs, np.float32), "h": h, "c": c})


def reading_outcomes(tracker: BeliefTracker, belief: np.ndarray, cell: tuple[int, int]):
    """P(found) at `cell`, then the readings there that the belief predicts if not found: their
    probabilities and the posterior each leaves, (K,) and (K, cells)."""
    lam, log_lam, outside = tracker.terms_at(*cell)
    found = float(belief @ (1.0 - outside))
    rest = belief * outside
    if rest.sum() <= 0.0:
        return found, np.zeros(0), np.zeros(0), np.zeros((0, belief.size))
    rest /= rest.sum()
    top = float(lam[rest > 0].max())
    readings = np.arange(int(top + 6.0 * math.sqrt(top) + 6.0) + 1)
    log_factorial = np.array([math.lgamma(k + 1.0) for k in readings])
    with np.errstate(under="ignore"):
        likelihood = np.exp(readings[:, None] * log_lam[None, :] - lam[None, :] - log_factorial[:, None])
    joint = likelihood * rest[None, :]
    predictive = joint.sum(1)
    likely = predictive > TAIL_MASS
    joint, predictive = joint[likely], predictive[likely]
    return found, readings[likely], predictive / predictive.sum(), joint / joint.sum(1, keepdims=True)


def play(network, env: Env, seeds, search: bool, rule: RevisitRule, reward: dict, shaping: float, gamma: float) -> dict:
    config = env.config
    steps, successes, decision_seconds, readings_per_move = [], [], [], []
    for episode_seed in seeds:
        env.reset(int(episode_seed))
        obs = np.array(env.obs)
        walls = (obs[3] > 0.5).astype(np.uint8)
        row, col = (int(v) for v in np.argwhere(obs[0] == 1.0)[0])
        tracker = BeliefTracker(config.to_dict(), walls, (row, col), float(obs[2, row, col]) * 2.0 * math.pi)
        rule.reset(1, *walls.shape)
        h, c = network.initial_state()
        while True:
            started = time.perf_counter()
            q, h, c = network.step(obs[None], h, c)
            scores = q
            if search:
                scores = search_scores(
                    network, tracker, obs, q[0], (row, col), h, c, walls, reward, shaping, gamma, readings_per_move
                )
            rule.visit(obs[None])
            action = int(rule.actions(scores)[0])
            decision_seconds.append(time.perf_counter() - started)
            _, terminated, truncated, success = env.step(action)
            if terminated or truncated:
                steps.append(env.steps)
                successes.append(success)
                break
            obs = np.array(env.obs)
            row, col = row + MOVES[action][0], col + MOVES[action][1]
    return {
        "success": float(np.mean(successes)),
        "steps": float(np.mean(steps)),
        "decision_p50_ms": 1e3 * float(np.median(decision_seconds)),
        "readings_per_move": float(np.mean(readings_per_move)) if readings_per_move else 0.0,
        "episode_steps": steps,
    }


def search_scores(network, tracker, obs, q, position, h, c, walls, reward, shaping, gamma, readings_per_move: list) -> np.ndarray:
    """(1, actions): each legal move's searched score, -inf where q is (a known wall, the edge)."""
    belief = obs[4].ravel().astype(np.float64)
    moves, nexts, spans, outcomes = [], [], [], []
    for move, (dr, dc) in enumerate(MOVES):
        if not np.isfinite(q[move]):
            continue
        cell = (position[0] + dr, position[1] + dc)
        if not (0 <= cell[0] < walls.shape[0] and 0 <= cell[1] < walls.shape[1]) or walls[cell]:
            continue  # a network that does not mask walls still never gets to search into one
        found, readings, predictive, posteriors = reading_outcomes(tracker, belief, cell)
        readings_per_move.append(len(readings))
        distance = bfs_distances(walls, cell).ravel().astype(np.float64)
        first = len(nexts)
        for reading, posterior in zip(readings, posteriors):
            following = obs.copy()
            following[0][following[0] == 1.0] = 0.5
            following[0][cell] = 1.0
            following[1][cell] = reading
            following[2][cell] = obs[2][position]  # the wind measured now stands in for the next one
            following[4] = posterior.reshape(obs[4].shape)
            nexts.append(following)
        moves.append(move)
        spans.append((first, len(nexts)))
        outcomes.append((found, predictive, posteriors @ np.maximum(distance, 0.0)))
    values = np.zeros(0)
    if nexts:
        q_next, _, _ = network.step(np.stack(nexts), h, c)
        values = q_next.max(1)
    scores = np.full((1, len(q)), -math.inf)
    for move, (first, last), (found, predictive, expected_distance) in zip(moves, spans, outcomes):
        if last == first:
            scores[0, move] = reward["success"]
            continue
        leaf = values[first:last] - shaping * expected_distance
        scores[0, move] = found * reward["success"] + (1.0 - found) * (reward["step"] + gamma * float(predictive @ leaf))
    return scores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True, help="a belief policy.pt or policy.onnx")
    parser.add_argument("--config", default="no_walls", help="a preset, or PRESET@N (e.g. hall@80)")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stream", choices=("test", "validation"), default="test")
    parser.add_argument("--revisit-penalty", type=float, default=0.0)
    parser.add_argument("--escape-visits", type=int, default=0)
    parser.add_argument("--json", help="also write the two results to this file")
    args = parser.parse_args()
    network = OnnxNetwork(args.policy) if args.policy.endswith(".onnx") else TorchNetwork(args.policy)
    env_config = preset_world(args.config).env_config().replace(observation="belief")
    env = Env(env_config)
    reward = {"success": env_config.reward_success, "step": env_config.reward_step}
    rule = RevisitRule(args.revisit_penalty, "paper", args.escape_visits)
    seeds = episode_seeds(args.seed, args.episodes, args.stream)
    print(
        f"{args.policy} on {args.config}, {args.episodes} {args.stream} episodes (seed {args.seed}), one thread, "
        f"revisit penalty {args.revisit_penalty:g}, escape {args.escape_visits}",
        flush=True,
    )
    results = {}
    for search in (False, True):
        result = play(network, env, seeds, search, rule, reward, network.train["shaping"], network.train["gamma"])
        name = "one-step search" if search else "greedy"
        results[name] = result
        print(
            f"  {name:16s} success {100 * result['success']:.1f} %  steps {result['steps']:.2f}  "
            f"decision p50 {result['decision_p50_ms']:.2f} ms"
            + (f"  readings per move {result['readings_per_move']:.1f}" if search else ""),
            flush=True,
        )
    paired = paired_difference(
        np.array(results["one-step search"]["episode_steps"]), np.array(results["greedy"]["episode_steps"])
    )
    print(f"  search minus greedy, paired: {paired['mean']:+.2f} steps (s.e. {paired['standard_error']:.2f})")
    results["paired"] = paired
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"args": vars(args), "results": results}, out, indent=1)


if __name__ == "__main__":
    main()
