"""The expected TD target (plumeseek.expected_target) against independent computations: the
simulator's own posterior for the reading the step drew, the C++ SourceBelief for every other
reading, a per-source average of the shaped reward, and the networks run on whole sequences
ending in each next observation. Then a training run with it reproduces and resumes exactly."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from plumeseek import torch_files
from plumeseek._core import EnvConfig, SourceBelief, VecEnv, bfs_distances
from plumeseek.expected_target import (
    BELIEF,
    CRASHED,
    READING,
    ExpectedTargetInputs,
    expected_targets,
    next_observations,
    unrolled,
)
from plumeseek.model import DRQN, NetworkConfig
from plumeseek.replay import EpisodeReplay
from plumeseek.train import CHECKPOINT, recipe_config
from plumeseek_runtime.belief import MOVES

GAMMA, SHAPING = 0.9, 1.0


def record_transitions(config: EnvConfig, steps: int, seed: int = 3, crashes: bool = False):
    """Random moves (legal ones unless crashes) in a VecEnv of 4: per move the observation it
    starts from, the one it leads to, the expected target's inputs recorded for it and what the simulator did."""
    envs = VecEnv(config, 4, seed=seed, stream="train")
    envs.reset()
    target_inputs = ExpectedTargetInputs(envs, config, GAMMA, SHAPING)
    target_inputs.start(range(4))
    rng = np.random.default_rng(seed)
    moves = []
    for _ in range(steps):
        obs = np.array(envs.obs)
        positions = [envs.env(i).position for i in range(4)]
        steps_before = [envs.env(i).steps for i in range(4)]
        walls = [np.array(envs.env(i).walls) for i in range(4)]
        legal = [
            [
                a
                for a, (dr, dc) in enumerate(MOVES)
                if 0 <= p[0] + dr < config.height
                and 0 <= p[1] + dc < config.width
                and not envs.env(i).walls[p[0] + dr, p[1] + dc]
            ]
            for i, p in enumerate(positions)
        ]
        actions = np.array([rng.integers(4) if crashes else rng.choice(legal[i]) for i in range(4)], np.int64)
        recorded = target_inputs.record(obs, actions)
        cpp = [cpp_posteriors(envs.env(i), obs[i], recorded["next_cell"][i]) for i in range(4)]
        envs.step(actions)
        ended = np.flatnonzero(np.asarray(envs.terminated) | np.asarray(envs.truncated))
        for i in range(4):
            after = np.array(envs.final_obs[i] if i in ended else envs.obs[i])
            moves.append(
                {
                    "obs": obs[i],
                    "next_obs": after,
                    "position": positions[i],
                    "action": int(actions[i]),
                    "steps": steps_before[i],
                    "walls": walls[i],
                    "cpp_posteriors": cpp[i],
                    "env": i,
                    "success": bool(envs.success[i]),
                    "terminated": bool(envs.terminated[i]),
                    **{name: values[i] for name, values in recorded.items()},
                }
            )
        target_inputs.start(ended)
    return moves


def cpp_posteriors(env, obs: np.ndarray, next_cell: int, readings: int = 20) -> np.ndarray:
    """The C++ SourceBelief's posterior after each reading 0 .. readings - 1 at next_cell, from the
    belief obs holds; computed while env plays the episode (the belief reads its map)."""
    if next_cell == CRASHED:
        return np.zeros((0, obs[BELIEF].size))
    belief = obs[BELIEF].ravel().astype(np.float64)
    model, out = SourceBelief(), []
    model.reset(env)  # the episode's plume model, from any step of it
    for reading in range(readings):
        model.set_probabilities(belief)
        model.observe(next_cell // env.config.width, next_cell % env.config.width, reading)
        out.append(model.probabilities.ravel())
    return np.array(out)


@pytest.fixture(scope="module")
def transitions():
    return record_transitions(EnvConfig.preset("all_random").replace(observation="belief"), 60)


def test_the_reading_drawn_leaves_the_simulators_posterior_and_every_reading_the_cpp_beliefs(transitions):
    config = EnvConfig.preset("all_random").replace(observation="belief")
    checked = drawn_checked = 0
    for move in transitions:
        if move["next_cell"] == CRASHED or move["success"]:
            continue
        obs = torch.as_tensor(move["obs"])[None]
        pairs, readings, weights, posteriors, going_on = next_observations(
            obs, torch.as_tensor(move["lam"])[None], torch.as_tensor([move["next_cell"]]), config.success_distance, config.width
        )
        drawn = int(move["next_obs"][READING].ravel()[move["next_cell"]])
        near = np.abs(np.arange(100) // 10 - move["next_cell"] // 10) + np.abs(np.arange(100) % 10 - move["next_cell"] % 10) <= 1
        belief = move["obs"][BELIEF].ravel().astype(np.float64)
        belief /= belief.sum()
        assert float(going_on[0]) == pytest.approx(1.0 - belief[near].sum(), abs=1e-9)
        assert float(weights.sum()) == pytest.approx(float(going_on[0]), abs=1e-12)  # the tail's mass goes to the kept readings
        kept = readings.tolist()
        assert kept == sorted(kept)
        if drawn in kept:  # the reading drawn, unless the belief thought it less likely than the tail
            np.testing.assert_allclose(posteriors[kept.index(drawn)].numpy(), move["next_obs"][BELIEF].ravel(), atol=2e-6)
            drawn_checked += 1
        # every reading against the C++ update of the same belief (lambda kept as float32 in the replay)
        for reading, posterior in zip(kept, posteriors.numpy()):
            np.testing.assert_allclose(posterior, move["cpp_posteriors"][reading], atol=2e-7)
        checked += 1
    assert checked > 100 and drawn_checked > 0.95 * checked


def test_the_expected_reward_is_the_beliefs_average_of_the_shaped_reward(transitions):
    config = EnvConfig.preset("all_random")
    checked = 0
    for move in transitions:
        if move["next_cell"] == CRASHED:
            continue
        belief = move["obs"][BELIEF].ravel().astype(np.float64)
        belief /= belief.sum()
        here = bfs_distances(move["walls"], move["position"]).ravel()
        dr, dc = MOVES[move["action"]]
        cell = (move["position"][0] + dr, move["position"][1] + dc)
        there = bfs_distances(move["walls"], cell).ravel()
        last = move["steps"] + 1 >= config.episode_length
        total = 0.0
        for source in np.flatnonzero(belief):
            found = abs(source // 10 - cell[0]) + abs(source % 10 - cell[1]) <= config.success_distance
            reward = config.reward_success if found else (config.reward_failure if last else config.reward_step)
            potential_after = 0.0 if found else -SHAPING * there[source]
            total += belief[source] * (reward + GAMMA * potential_after + SHAPING * here[source])
        assert move["expected_reward"] == pytest.approx(total, rel=1e-5, abs=1e-5)
        checked += 1
    assert checked > 100


def test_a_move_into_a_wall_ends_the_episode_with_the_failure_reward():
    config = EnvConfig.preset("all_random").replace(observation="belief")
    moves = record_transitions(config, 30, crashes=True)
    crashed = [m for m in moves if m["next_cell"] == CRASHED]
    assert crashed and all(m["terminated"] and not m["success"] for m in crashed)
    for move in crashed:
        belief = move["obs"][BELIEF].ravel().astype(np.float64)
        here = bfs_distances(move["walls"], move["position"]).ravel()
        expected = config.reward_failure + SHAPING * float(belief @ here / belief.sum())
        assert move["expected_reward"] == pytest.approx(expected, rel=1e-5)
        assert not move["lam"].any()


def test_the_targets_are_the_networks_values_at_every_next_observation(transitions):
    """expected_targets against the slow way: each next observation appended to the sequence and
    the whole sequence run through the networks from the stored state."""
    config = EnvConfig.preset("all_random").replace(observation="belief")
    torch.manual_seed(0)
    network = NetworkConfig(height=10, width=10, conv="padded", edge_walls=False, observation="belief")
    online, target = DRQN(network), DRQN(network)
    replay = EpisodeReplay(2000, config.obs_shape, GAMMA, 1, None, np.random.default_rng(0), target_inputs=True)
    for i in range(4):  # whole episodes of each env, in order
        episode = []
        for move in (m for m in transitions if m["env"] == i):
            episode.append(move)
            if move["terminated"] or move["steps"] + 1 >= config.episode_length:
                replay.add(
                    np.stack([m["obs"] for m in episode] + [move["next_obs"]]),
                    np.array([m["action"] for m in episode]),
                    np.zeros(len(episode)),
                    move["terminated"],
                    None,
                    None,
                    {name: np.stack([m[name] for m in episode]) for name in ("lam", "expected_reward", "next_cell")},
                )
                episode = []
    batch = replay.sample(6, trace=4, burn_in=2)
    obs = torch.as_tensor(batch["obs"])
    mask = torch.as_tensor(batch["mask"])
    planes = online.encode(obs.flatten(0, 1))
    with torch.no_grad():
        _, h_on, c_on = unrolled(online, planes, obs.shape[0])
        _, h_tg, c_tg = unrolled(target, planes, obs.shape[0])
        y = expected_targets(
            online, target, obs, batch, mask, ((h_on, c_on), (h_tg, c_tg)), GAMMA, config.success_distance, "cpu"
        )
    for b, t in zip(*np.nonzero(batch["mask"])):
        slow = float(batch["expected_reward"][b, t])
        cell = int(batch["next_cell"][b, t])
        if cell != CRASHED:
            pairs, readings, weights, posteriors, _ = next_observations(
                obs[b, t][None], torch.as_tensor(batch["lam"][b, t])[None], torch.as_tensor([cell]), config.success_distance, 10
            )
            for reading, weight, posterior in zip(readings.tolist(), weights.tolist(), posteriors):
                frame = obs[b, t + 1].clone()
                frame[READING].view(-1)[cell] = reading
                frame[BELIEF] = posterior.float().view(10, 10)
                sequence = torch.cat((obs[b, : t + 1], frame[None]))[None]
                with torch.no_grad():
                    q_online, _ = online(sequence)
                    q_target, _ = target(sequence)
                slow += GAMMA * weight * float(q_target[0, -1, q_online[0, -1].argmax()])
        assert float(y[b, t]) == pytest.approx(slow, rel=1e-4, abs=1e-4)
    assert not y[~mask].any()


@pytest.mark.parametrize(
    "overrides,named",
    [
        (dict(td_target="mc"), "td_target"),
        (dict(td_target="expected", n_step=1), "observation"),
        (dict(td_target="expected", observation="belief"), "n_step"),
        (dict(td_target="expected", observation="belief", n_step=1, randomize={"a_s": [0.5, 2.0]}), "randomize"),
        (dict(td_target="expected", observation="belief_distance", n_step=1), "observation"),
    ],
)
def test_the_expected_target_refuses_what_it_cannot_take_the_expectation_over(overrides, named):
    with pytest.raises(ValueError, match=named):
        recipe_config("fast", **overrides)


def test_a_perturbed_world_is_refused_for_the_expected_target():
    world = {"name": "gusty", "preset": "no_walls", "fields": {"wind_noise_deg": 10.0}, "source": "", "map": {}}
    with pytest.raises(ValueError, match="world 'gusty' perturbs the wind or the sensor"):
        recipe_config("fast", config="no_walls", world=world, td_target="expected", observation="belief", n_step=1)


def test_a_puff_world_is_refused_for_the_expected_target():
    world = {"name": "puffy", "preset": "no_walls", "fields": {"plume": "puff"}, "source": "", "map": {}}
    with pytest.raises(ValueError, match="world 'puffy' has plume 'puff', not Eq. 4-7's 'model'"):
        recipe_config("fast", config="no_walls", world=world, td_target="expected", observation="belief", n_step=1)


EXPECTED = [
    "--observation",
    "belief",
    "--td-target",
    "expected",
    "--n-step",
    "1",
    "--updates",
    "150",
    "--eval-updates",
    "50",
    "--checkpoint-updates",
    "50",
    "--teacher",
    "space_aware_infotaxis",
]


def test_an_expected_target_run_is_reproducible_and_a_killed_one_resumes_to_the_same_weights(tmp_path):
    from test_train import SIGNAL_AT_WRITE, assert_same_run, cli_train

    uninterrupted = tmp_path / "uninterrupted"
    done = subprocess.run(cli_train(uninterrupted, *EXPECTED), cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((uninterrupted / "config.json").read_text())["train"]["td_target"] == "expected"
    run = tmp_path / "run"
    killed = subprocess.run(
        [sys.executable, "-c", SIGNAL_AT_WRITE, "checkpoint.pt", "1", "after", "SIGKILL", *cli_train(run, *EXPECTED)[3:]],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert killed.returncode == -9, killed.stderr[-2000:]
    assert 0 < torch_files.load(run / CHECKPOINT, "run file")["counters"]["updates"] < 150
    resumed = subprocess.run(
        [sys.executable, "-m", "plumeseek", "train", "--resume", str(run), "--quiet"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert_same_run(uninterrupted, run)
