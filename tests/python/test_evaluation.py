"""The paired evaluation harness: the same seeds give the same episodes whatever the policy, its
statistics on policies with a known outcome, batch and single policies, bad input and the CLI."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

import plumeseek
from plumeseek import Env, EnvConfig, bfs_distances, stream_episode_seed
from plumeseek._core import evaluate_baseline, make_policy, policy_seed
from plumeseek.evaluation import BASELINES, EvaluationResult, episode_seeds, evaluate
from plumeseek.stats import paired_difference
from plumeseek.tables import paper_tables

MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))


def position(obs):
    cells = np.argwhere(obs[0] == 1.0)
    assert len(cells) == 1
    return tuple(int(x) for x in cells[0])


def nearest_edge(obs):
    """Toward the nearest edge of the grid (ties in action order up, down, left, right)."""
    height, width = obs.shape[1:]
    r, c = position(obs)
    return int(np.argmin([r, height - 1 - r, c, width - 1 - c]))


def edge_walk_outcome(config, seed):
    """Where nearest_edge ends, worked out from the layout alone: (steps, success)."""
    env = Env(config)
    env.reset(int(seed))
    (r, c), source, walls = env.start, env.source, env.walls
    h, w = walls.shape
    dr, dc = MOVES[int(np.argmin([r, h - 1 - r, c, w - 1 - c]))]
    steps = 0
    while True:
        steps += 1
        r, c = r + dr, c + dc
        if not (0 <= r < h and 0 <= c < w) or walls[r, c]:
            return steps, False
        if abs(r - source[0]) + abs(c - source[1]) <= 1:
            return steps, True


def layouts(config, seeds):
    env = Env(config)
    out = []
    for seed in seeds:
        env.reset(int(seed))
        out.append((env.start, env.source, env.walls.tobytes(), env.wind_angle, env.last_reading))
    return out


class BatchEdgeWalker:
    def __init__(self):
        self.resets = []

    def reset(self, batch):
        self.resets.append(batch)

    def act(self, obs):
        assert obs.ndim == 4 and obs.shape[1:] == (4, 10, 10)
        return np.array([nearest_edge(o) for o in obs], dtype=np.int64)


class AlwaysUp:
    def reset(self, batch):
        self.batch = batch

    def act(self, obs):
        return np.zeros(self.batch, dtype=np.int32)


def assert_same_outcomes(a: EvaluationResult, b: EvaluationResult):
    np.testing.assert_array_equal(a.rewards, b.rewards)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.successes, b.successes)
    np.testing.assert_array_equal(a.crashes, b.crashes)


# ----------------------------------------------------------------------------------- paired episodes


def test_episode_seeds_are_the_test_stream():
    seeds = episode_seeds(5, 50)
    assert seeds.dtype == np.uint64 and seeds.shape == (50,)
    assert list(seeds) == [stream_episode_seed("test", 5, i) for i in range(50)]
    assert {plumeseek.seed_stream_of(int(s)) for s in seeds} == {"test"}
    validation = episode_seeds(5, 50, stream="validation")
    assert {plumeseek.seed_stream_of(int(s)) for s in validation} == {"validation"}
    assert not set(seeds.tolist()) & set(validation.tolist())
    assert not set(seeds.tolist()) & set(episode_seeds(6, 50).tolist())
    np.testing.assert_array_equal(episode_seeds(5, 20), seeds[:20])


@pytest.mark.parametrize("preset", plumeseek.PRESETS)
def test_two_policies_with_one_seed_meet_the_same_episodes(preset):
    config = EnvConfig.preset(preset)
    seeds = episode_seeds(3, 120)
    expected = layouts(config, seeds)

    # a Python callable sees the first observation of each of those episodes, in order
    first_obs = []

    def recorder(obs):
        if obs[0].sum() == 1.0 and (obs[0] == 1.0).sum() == 1 and not (obs[0] == 0.5).any():
            first_obs.append(obs.copy())
        return nearest_edge(obs)

    evaluate(recorder, preset, episodes=120, seed=3)
    assert len(first_obs) == 120
    for obs, (start, _, walls, wind, reading) in zip(first_obs, expected):
        assert position(obs) == start
        assert obs[3].astype(bool).tobytes() == walls
        assert obs[1][start] == reading
        assert obs[2][start] == pytest.approx(wind / (2 * np.pi), abs=1e-6)

    # the oracle's steps are the BFS distance of those same layouts
    oracle = evaluate("oracle", preset, episodes=120, seed=3)
    env = Env(config)
    for seed, steps in zip(seeds, oracle.steps):
        env.reset(int(seed))
        assert steps == bfs_distances(env.walls, env.start)[env.source] - 1

    # and greedy's outcomes are those of replaying each seed by hand
    greedy = evaluate("greedy", preset, episodes=120, seed=3)
    policy = make_policy("greedy")
    for i, seed in enumerate(seeds):
        env.reset(int(seed))
        policy.begin_episode(env, policy_seed(int(seed)))
        total = 0.0
        while not env.done:
            reward, terminated, truncated, success = env.step(policy.act(env))
            total += reward
        assert (env.steps, success, total) == (greedy.steps[i], greedy.successes[i], greedy.rewards[i])


@pytest.mark.parametrize("policy", ["random", "greedy", "infotaxis", "space_aware_infotaxis"])
def test_results_are_reproducible_and_depend_on_the_seed(policy):
    a = evaluate(policy, "all_random", episodes=60, seed=11)
    b = evaluate(policy, "all_random", episodes=60, seed=11)
    assert_same_outcomes(a, b)
    assert a.summary()["steps_mean"] == b.summary()["steps_mean"]
    c = evaluate(policy, "all_random", episodes=60, seed=12)
    assert not np.array_equal(a.steps, c.steps) or not np.array_equal(a.rewards, c.rewards)


def test_different_seeds_and_streams_give_different_episodes():
    config = EnvConfig.preset("all_random")
    base = layouts(config, episode_seeds(0, 40))
    other = layouts(config, episode_seeds(1, 40))
    validation = layouts(config, episode_seeds(0, 40, stream="validation"))
    differs = lambda x, y: sum(p[:3] != q[:3] for p, q in zip(x, y))  # noqa: E731
    assert differs(base, other) >= 35 and differs(base, validation) >= 35
    oracle0 = evaluate("oracle", config, episodes=200, seed=0)
    oracle1 = evaluate("oracle", config, episodes=200, seed=1)
    assert not np.array_equal(oracle0.steps, oracle1.steps)
    val = evaluate("oracle", config, episodes=200, seed=0, stream="validation")
    assert val.stream == "validation" and not np.array_equal(oracle0.steps, val.steps)


def test_evaluate_matches_evaluate_baseline():
    seeds = episode_seeds(2, 100)
    for name in BASELINES:
        raw = evaluate_baseline(name, EnvConfig.preset("no_walls"), seeds)
        result = evaluate(name, "no_walls", episodes=100, seed=2)
        np.testing.assert_array_equal(result.rewards, raw["reward"])
        np.testing.assert_array_equal(result.steps, raw["steps"])
        np.testing.assert_array_equal(result.successes, raw["success"])
        np.testing.assert_array_equal(result.crashes, raw["crashed"])


# --------------------------------------------------------------------------------------- statistics


def assert_statistics(result: EvaluationResult):
    n = result.episodes
    assert result.rewards.shape == result.steps.shape == result.successes.shape == result.crashes.shape == (n,)
    steps, rewards = result.steps.astype(float), result.rewards
    assert result.success_rate == pytest.approx(result.successes.sum() / n, abs=1e-15)
    assert result.crash_rate == pytest.approx(result.crashes.sum() / n, abs=1e-15)
    assert result.steps_mean == pytest.approx(steps.sum() / n, rel=1e-12)
    assert result.steps_std == pytest.approx(np.sqrt(((steps - steps.mean()) ** 2).mean()), rel=1e-12, abs=1e-12)
    assert result.steps_std == pytest.approx(np.std(steps), abs=1e-12)
    assert result.reward_mean == pytest.approx(rewards.sum() / n, rel=1e-12, abs=1e-12)
    assert result.reward_std == pytest.approx(np.sqrt(((rewards - rewards.mean()) ** 2).mean()), rel=1e-12, abs=1e-12)
    summary = result.summary()
    for key in ["success_rate", "crash_rate", "steps_mean", "steps_std", "reward_mean", "reward_std"]:
        assert summary[key] == getattr(result, key)
    assert not (result.successes & result.crashes).any()
    json.dumps(summary)


def test_statistics_of_a_policy_that_always_crashes():
    # from (1, 5) the nearest edge is up: (0, 5) then off the grid; no source can be on the way
    config = EnvConfig.preset("no_walls").replace(start_mode="fixed", start_row=1, start_col=5, min_start_distance=5)
    result = evaluate(nearest_edge, config, episodes=80, seed=9)
    assert result.policy == "nearest_edge" and result.config == "custom"
    assert result.success_rate == 0.0 and result.crash_rate == 1.0
    np.testing.assert_array_equal(result.steps, 2)
    np.testing.assert_array_equal(result.rewards, -0.5 - 10.0)
    assert result.steps_mean == 2 and result.steps_std == 0
    assert result.reward_mean == -10.5 and result.reward_std == 0
    assert_statistics(result)


@pytest.mark.parametrize("preset", plumeseek.PRESETS)
def test_statistics_of_an_edge_walker_worked_out_by_hand(preset):
    config = EnvConfig.preset(preset)
    result = evaluate(nearest_edge, preset, episodes=300, seed=1)
    outcomes = [edge_walk_outcome(config, s) for s in episode_seeds(1, 300)]
    steps = np.array([s for s, _ in outcomes])
    success = np.array([ok for _, ok in outcomes])
    reward = -0.5 * (steps - 1) + np.where(success, 20.0, -10.0)
    np.testing.assert_array_equal(result.steps, steps)
    np.testing.assert_array_equal(result.successes, success)
    np.testing.assert_array_equal(result.crashes, ~success)
    np.testing.assert_array_equal(result.rewards, reward)
    assert result.success_rate == pytest.approx(success.mean())
    assert result.crash_rate == pytest.approx(1 - success.mean())
    assert result.reward_mean == pytest.approx(reward.mean()) and result.reward_std == pytest.approx(reward.std())
    assert result.steps_mean == pytest.approx(steps.mean()) and result.steps_std == pytest.approx(steps.std())
    assert 0 < result.crash_rate < 1  # both outcomes occur, so the check is not trivial
    assert_statistics(result)


@pytest.mark.parametrize("name", BASELINES)
def test_statistics_of_the_baselines(name):
    result = evaluate(name, "all_random", episodes=200, seed=0)
    assert result.policy == name and result.config == "all_random" and result.episodes == 200 and result.seed == 0
    assert_statistics(result)
    truncated = ~result.successes & ~result.crashes
    np.testing.assert_array_equal(result.steps[truncated], 100)
    # Eq. 1 rewards: -0.5 per step before the last, then +20 or -10
    last = np.where(result.successes, 20.0, -10.0)
    np.testing.assert_array_equal(result.rewards, -0.5 * (result.steps - 1) + last)
    if name == "oracle":
        assert result.success_rate == 1.0
        np.testing.assert_array_equal(result.rewards, 20.0 - 0.5 * (result.steps - 1))


# ----------------------------------------------------------------------------------- batch policies


def test_batch_policy_matches_the_single_observation_callable():
    for preset in plumeseek.PRESETS:
        walker = BatchEdgeWalker()
        batch = evaluate(walker, preset, episodes=150, seed=2)
        single = evaluate(nearest_edge, preset, episodes=150, seed=2)
        assert walker.resets == [150]
        assert batch.policy == "BatchEdgeWalker"
        assert_same_outcomes(batch, single)

        up_batch = evaluate(AlwaysUp(), preset, episodes=150, seed=2)
        up_single = evaluate(lambda obs: 0, preset, episodes=150, seed=2)
        assert_same_outcomes(up_batch, up_single)
        assert up_batch.crash_rate > 0.5


def test_numpy_integer_actions_are_accepted():
    a = evaluate(lambda obs: np.int64(nearest_edge(obs)), "no_walls", episodes=30)
    b = evaluate(lambda obs: np.uint8(nearest_edge(obs)), "no_walls", episodes=30)
    assert_same_outcomes(a, b)


# --------------------------------------------------------------------------------------- bad input


def test_unknown_policy_and_config_names():
    with pytest.raises(ValueError, match="'nope'.*neither a baseline"):
        evaluate("nope", "all_random", episodes=5)
    with pytest.raises(ValueError, match=r"world 'nowhere' must be a preset \(all_random, .*\), PRESET@N or PRESET@HxW"):
        evaluate("greedy", "nowhere", episodes=5)
    with pytest.raises(ValueError, match="got 42"):
        evaluate(42, "all_random", episodes=5)
    with pytest.raises(ValueError, match="config must be .* got 7"):
        evaluate("greedy", 7, episodes=5)


@pytest.mark.parametrize("episodes", [0, -3, 2.5, True, None, "10"])
def test_bad_episode_counts(episodes):
    with pytest.raises(ValueError, match="episodes must be an integer >= 1, got " + re.escape(repr(episodes))):
        evaluate("greedy", "all_random", episodes=episodes)
    with pytest.raises(ValueError, match=re.escape(repr(episodes))):
        evaluate(nearest_edge, "all_random", episodes=episodes)


@pytest.mark.parametrize("bad", [4, -1, "up", None, 1.5, True, np.float64(2.0), [0]])
def test_callable_returning_a_non_action(bad):
    with pytest.raises(ValueError, match=r"policy returned " + re.escape(repr(bad)) + r" at step 0 of episode 0.*0\.\.3"):
        evaluate(lambda obs: bad, "all_random", episodes=3)


def test_callable_returning_a_non_action_later():
    def late(obs):
        return 7 if (obs[0] == 0.5).any() else 1

    with pytest.raises(ValueError, match=r"policy returned 7 at step 1 of episode 0"):
        evaluate(late, "no_walls", episodes=3)


@pytest.mark.parametrize("actions,match", [(4, "returned 4"), (-1, "returned -1"), (1.0, "float64"), ("shape", r"shape \(2,\)")])
def test_batch_policy_returning_non_actions(actions, match):
    class Bad:
        def reset(self, batch):
            self.batch = batch

        def act(self, obs):
            if actions == "shape":
                return np.zeros(2, np.int64)
            return np.full(self.batch, actions)

    with pytest.raises(ValueError, match=match):
        evaluate(Bad(), "all_random", episodes=5)


def test_episode_seeds_bad_input():
    with pytest.raises(ValueError, match="got 0"):
        episode_seeds(0, 0)
    with pytest.raises(ValueError, match="'train'"):
        episode_seeds(0, 5, stream="train")


# --------------------------------------------------------------------------------------------- CLI


def cli(*args):
    return subprocess.run([sys.executable, "-m", "plumeseek", *args], cwd="/tmp", capture_output=True, text=True, timeout=120)


def test_cli_unknown_policy_is_one_error_line():
    out = cli("evaluate", "--policy", "nope")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "error:" in lines[0] and "'nope'" in lines[0]
    assert "Traceback" not in out.stderr and out.stdout == ""


@pytest.mark.parametrize("args", [["--episodes", "0"], ["--config", "nowhere"], ["--seed", "-1"]])
def test_cli_bad_arguments_exit_2_without_traceback(args):
    out = cli("evaluate", "--policy", "greedy", *args)
    assert out.returncode == 2
    assert "error:" in out.stderr and "Traceback" not in out.stderr


def test_cli_evaluate_json():
    out = cli("evaluate", "--policy", "greedy", "--config", "no_walls", "--episodes", "50", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in ["policy", "config", "episodes", "seed", "success_rate", "steps_mean", "steps_std", "reward_mean", "reward_std"]:
        assert key in data
    assert (data["policy"], data["config"], data["episodes"], data["seed"]) == ("greedy", "no_walls", 50, 0)
    assert 0.0 <= data["success_rate"] <= 1.0
    expected = evaluate("greedy", "no_walls", episodes=50, seed=0)
    for key in ["success_rate", "steps_mean", "steps_std", "reward_mean", "reward_std"]:
        assert data[key] == pytest.approx(getattr(expected, key), rel=1e-12, abs=1e-12), key


def test_paired_difference_of_known_samples():
    difference = paired_difference([3, 5, 7, 9], [3, 4, 5, 6])  # differences 0, 1, 2, 3
    assert difference == {"mean": 1.5, "standard_error": pytest.approx(np.std([0, 1, 2, 3], ddof=1) / 2), "differ": 3, "pairs": 4}
    assert paired_difference([4, 4], [4, 4]) == {"mean": 0.0, "standard_error": 0.0, "differ": 0, "pairs": 2}
    for values, reference in [([1, 2], [1, 2, 3]), ([1], [1]), ([[1, 2]], [[1, 2]])]:
        with pytest.raises(ValueError, match="shapes"):
            paired_difference(values, reference)


def test_cli_compare_pairs_every_policy_with_the_reference_episode_by_episode():
    out = cli(
        "compare",
        "--config",
        "no_walls",
        "--episodes",
        "30",
        "--policies",
        "greedy",
        "space_aware_infotaxis",
        "--paired-with",
        "space_aware_infotaxis",
    )
    assert out.returncode == 0, out.stderr
    paired = out.stdout[out.stdout.index("PAIRED WITH space_aware_infotaxis") :].splitlines()
    greedy, searcher = (evaluate(p, "no_walls", episodes=30, seed=0).steps for p in ["greedy", "space_aware_infotaxis"])
    expected = paired_difference(greedy, searcher)
    assert expected["differ"] > 0
    assert (
        next(line for line in paired if line.startswith("greedy (ours)")).split("  ")[-1].strip()
        == f"{expected['mean']:+.2f} (s.e. {expected['standard_error']:.2f}; {expected['differ']} differ)"
    )
    assert next(line for line in paired if line.startswith("space_aware_infotaxis (ours)")).endswith(
        "+0.00 (s.e. 0.00; 0 differ)"
    )


def test_cli_compare_json_carries_each_policys_paired_difference():
    out = cli(
        "compare",
        "--config",
        "no_walls",
        "--episodes",
        "30",
        "--policies",
        "greedy",
        "space_aware_infotaxis",
        "--paired-with",
        "space_aware_infotaxis",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    rows = {row["policy"]: row for row in json.loads(out.stdout)}
    greedy, searcher = (evaluate(p, "no_walls", episodes=30, seed=0).steps for p in ["greedy", "space_aware_infotaxis"])
    assert rows["greedy"]["paired_with"] == {"policy": "space_aware_infotaxis", **paired_difference(greedy, searcher)}
    assert rows["space_aware_infotaxis"]["paired_with"]["differ"] == 0
    plain = json.loads(cli("compare", "--config", "no_walls", "--episodes", "5", "--policies", "greedy", "--json").stdout)
    assert "paired_with" not in plain[0]


def test_cli_compare_refuses_a_paired_comparison_it_cannot_make():
    out = cli("compare", "--config", "no_walls", "--episodes", "5", "--policies", "greedy", "--paired-with", "oracle")
    assert out.returncode == 2 and out.stdout == ""
    assert "--paired-with" in out.stderr and "'oracle'" in out.stderr and "Traceback" not in out.stderr
    out = cli("compare", "--config", "no_walls", "--episodes", "1", "--policies", "greedy", "--paired-with", "greedy")
    assert out.returncode == 2 and out.stdout == ""
    assert "--episodes" in out.stderr and "got 1" in out.stderr and "Traceback" not in out.stderr


def test_cli_compare_prints_tables_with_the_paper_rows():
    out = cli("compare", "--config", "no_walls", "--episodes", "50")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    positions = [text.index(f"TABLE {n}:") for n in ["II", "III", "IV"]]
    assert positions == sorted(positions)
    tables = paper_tables()
    sections = [text[positions[0] : positions[1]], text[positions[1] : positions[2]], text[positions[2] :]]
    keys = ["table_II_reward_mean_std", "table_III_steps_mean_std", "table_IV_success_percent"]
    labels = {"random": "Random (paper)", "greedy": "Greedy (paper)", "drqn": "Ours (DRQN) (paper)"}
    for section, key in zip(sections, keys):
        assert "No Walls" in section
        for row, label in labels.items():
            value = tables[key][row]["no_walls"]
            cell = f"{value:g}" if key.endswith("percent") else f"{value[0]:g} ± {value[1]:.2f}"
            line = next(line for line in section.splitlines() if line.startswith(label))
            assert line[len(label) :].strip() == cell, (line, cell)
        for name in BASELINES:
            assert any(line.startswith(f"{name} (ours)") for line in section.splitlines()), name
    oracle_line = next(line for line in sections[2].splitlines() if line.startswith("oracle (ours)"))
    assert oracle_line.split()[-1] == "100.0"
    assert "-12 ± 14.00" in sections[0] and "63 ± 42.68" in sections[1]
