"""Does a one-step search at decision time, with the learned value as its leaf, improve a belief policy?

A diagnostic behind research/learner-log.md ("Decision-time search"). For every legal move the search
takes, from the belief channel, the probability that the move finds the source, and from the
belief's plume model the distribution of the reading at the new cell (a Poisson mixture over the
candidate sources, cut where the remaining mass is below 1e-5). For each possible reading it
builds the observation the robot would see next (trajectory, reading, wind, the updated posterior)
and asks the network for its value there, max_a Q, from the LSTM state the current observation
left. The move's score is

    P(found) * r_success + (1 - P(found)) * (r_step + gamma * E_reading[V - shaping * E_belief[distance]])

(the learned Q carries the potential-based shaping's -Phi = shaping * distance to the source,
which the expectation over the next belief removes). Both ways play the same seeded test
episodes; the search's cost per decision is printed beside the greedy one's, and the mean number
of readings it weighs per move: the next observations that a model-based TD target (Loisy and
Eloy's expectation over readings) would put through the target network for every transition.

    python research/probes/probe_lookahead.py --policy runs/randomized/no_walls/seed0/policy.pt --config no_walls --episodes 1000
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch

from plumeseek._core import Env
from plumeseek.evaluation import episode_seeds
from plumeseek.policy_files import load_policy_file
from plumeseek.worlds import preset_world
from plumeseek_runtime.belief import MOVES, BeliefTracker, bfs_distances

TAIL_MASS = 1e-5  # readings less likely than this are left out of the expectation


def reading_outcomes(tracker: BeliefTracker, belief: np.ndarray, cell: tuple[int, int]):
    """P(found) at `cell`, then the readings there that the belief predicts if not found: their
    probabilities and the posterior each leaves, (K,) and (K, cells)."""
    target = cell[0] * tracker.width + cell[1]
    found = float(belief[target])
    rest = belief.copy()
    rest[target] = 0.0
    if rest.sum() <= 0.0:
        return found, np.zeros(0), np.zeros(0), np.zeros((0, belief.size))
    rest /= rest.sum()
    lam = tracker.lambda_at(*cell)
    top = float(lam[rest > 0].max())
    readings = np.arange(int(top + 6.0 * math.sqrt(top) + 6.0) + 1)
    log_factorial = np.array([math.lgamma(k + 1.0) for k in readings])
    with np.errstate(under="ignore"):
        likelihood = np.exp(readings[:, None] * np.log(lam)[None, :] - lam[None, :] - log_factorial[:, None])
    joint = likelihood * rest[None, :]
    predictive = joint.sum(1)
    likely = predictive > TAIL_MASS
    joint, predictive = joint[likely], predictive[likely]
    return found, readings[likely], predictive / predictive.sum(), joint / joint.sum(1, keepdims=True)


def play(model, env: Env, seeds, search: bool, reward: dict, shaping: float, gamma: float) -> dict:
    config = env.config
    steps, successes, decision_seconds, readings_per_move = [], [], [], []
    for episode_seed in seeds:
        env.reset(int(episode_seed))
        obs = np.array(env.obs)
        walls = (obs[3] > 0.5).astype(np.uint8)
        row, col = (int(v) for v in np.argwhere(obs[0] == 1.0)[0])
        tracker = BeliefTracker(config.to_dict(), walls, (row, col), float(obs[2, row, col]) * 2.0 * math.pi)
        h, c = model.initial_state(1)
        while True:
            started = time.perf_counter()
            with torch.inference_mode():
                q, h, c = model.step(torch.tensor(obs[None]), h, c)
            q = q[0].numpy()
            action = int(q.argmax())
            if search:
                action = searched_move(model, tracker, obs, q, (row, col), h, c, walls, reward, shaping, gamma, readings_per_move)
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
    }


def searched_move(model, tracker, obs, q, position, h, c, walls, reward, shaping, gamma, readings_per_move: list) -> int:
    belief = obs[4].ravel().astype(np.float64)
    moves, nexts, spans, outcomes = [], [], [], []
    for move, (dr, dc) in enumerate(MOVES):
        if not np.isfinite(q[move]):  # a known wall or the grid's edge
            continue
        cell = (position[0] + dr, position[1] + dc)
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
        with torch.inference_mode():
            batch = len(nexts)
            q_next, _, _ = model.step(torch.tensor(np.stack(nexts)), h.repeat(1, batch, 1), c.repeat(1, batch, 1))
        values = q_next.numpy().max(1)
    scores = []
    for (first, last), (found, predictive, expected_distance) in zip(spans, outcomes):
        if last == first:
            scores.append(reward["success"])
            continue
        leaf = values[first:last] - shaping * expected_distance
        scores.append(found * reward["success"] + (1.0 - found) * (reward["step"] + gamma * float(predictive @ leaf)))
    return moves[int(np.argmax(scores))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True, help="a belief policy.pt")
    parser.add_argument("--config", default="no_walls")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, payload = load_policy_file(args.policy)
    if model.config.observation != "belief":
        raise SystemExit(f"{args.policy}: a {model.config.observation}-observation policy has no belief channel to search with")
    env_config = preset_world(args.config).env_config().replace(observation="belief")
    env = Env(env_config)
    reward = {"success": env_config.reward_success, "step": env_config.reward_step}
    train = payload["train_config"]
    seeds = episode_seeds(args.seed, args.episodes, "test")
    print(f"{args.policy} on {args.config}, {args.episodes} test episodes (seed {args.seed}), one torch thread")
    for search in (False, True):
        result = play(model, env, seeds, search, reward, train["shaping"], train["gamma"])
        print(
            f"  {'one-step search' if search else 'greedy':16s} success {100 * result['success']:.1f} %  steps {result['steps']:.2f}  "
            f"decision p50 {result['decision_p50_ms']:.2f} ms"
            + (f"  readings per move {result['readings_per_move']:.1f}" if search else "")
        )


if __name__ == "__main__":
    main()
