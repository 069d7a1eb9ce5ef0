"""Episodes of the single C++ Env: layouts, observations, the Eq. 1 rewards and termination,
cross-checked step by step against the numpy reference's episode rules."""

import math

import numpy as np
import pytest

import numpy_reference as ref
import plumeseek
from cases import fixed_wall_maps

PRESETS = plumeseek.PRESETS


def _manhattan(a, b):
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


@pytest.mark.parametrize("preset", PRESETS)
def test_layouts_follow_the_rules(preset):
    config = plumeseek.EnvConfig.preset(preset)
    env = plumeseek.Env(config)
    angles, wall_counts = [], []
    for seed in range(300):
        env.reset(seed)
        walls = env.walls
        assert walls.shape == (10, 10) and walls.dtype == bool
        source, start = env.source, env.start
        assert not walls[source] and not walls[start]
        assert _manhattan(source, start) >= 2
        assert env.position == start and env.steps == 0 and not env.done
        assert ref.bfs_distances(walls, start)[source] > 0
        assert 0.0 <= env.wind_angle < 2 * math.pi
        angles.append(env.wind_angle)
        wall_counts.append(int(walls.sum()))
        if preset == "fixed_start":
            assert start == (3, 3)
        if preset != "all_random":
            assert not walls.any()
        else:
            # 1 to 3 straight segments of 2 to 5 cells: at most 15 cells, each in a straight run
            # of at least 2 cells horizontally or vertically.
            assert 2 <= walls.sum() <= 15
            padded = np.pad(walls, 1)
            for r, c in np.argwhere(walls):
                r, c = r + 1, c + 1
                assert padded[r - 1, c] or padded[r + 1, c] or padded[r, c - 1] or padded[r, c + 1]
    # Wind uniform on [0, 2 pi): mean and quarter counts.
    angles = np.array(angles)
    assert abs(angles.mean() - math.pi) < 5 * (2 * math.pi / math.sqrt(12 * len(angles)))
    quarters = np.bincount((angles // (math.pi / 2)).astype(int), minlength=4)
    assert quarters.min() > 40
    if preset == "all_random":
        assert max(wall_counts) > 6  # several segments do occur


def test_random_walls_cover_segment_counts_and_lengths():
    """With one segment, the wall is exactly one straight run of 2..5 cells; lengths vary."""
    config = plumeseek.EnvConfig(wall_segments_min=1, wall_segments_max=1)
    env = plumeseek.Env(config)
    lengths = set()
    for seed in range(200):
        env.reset(seed)
        cells = np.argwhere(env.walls)
        rows, cols = set(cells[:, 0]), set(cells[:, 1])
        assert len(rows) == 1 or len(cols) == 1
        assert 2 <= len(cells) <= 5
        span = cells.max(axis=0) - cells.min(axis=0)
        assert span.max() == len(cells) - 1  # contiguous
        lengths.add(len(cells))
    assert lengths == {2, 3, 4, 5}


def test_source_and_start_cover_the_grid():
    env = plumeseek.Env(plumeseek.EnvConfig.preset("no_walls"))
    sources, starts = np.zeros((10, 10)), np.zeros((10, 10))
    for seed in range(3000):
        env.reset(seed)
        sources[env.source] += 1
        starts[env.start] += 1
    assert sources.min() > 5 and starts.min() > 5


def test_fixed_walls_are_used_and_unreachable_sources_redrawn():
    walls = fixed_wall_maps()["diagonal"]
    config = plumeseek.EnvConfig(wall_mode="fixed", fixed_walls=walls)
    env = plumeseek.Env(config)
    for seed in range(200):
        env.reset(seed)
        np.testing.assert_array_equal(env.walls, walls)
        # The diagonal cuts the grid in two: source and start are always on the same side.
        assert (env.source[0] > env.source[1]) == (env.start[0] > env.start[1])


def test_initial_observation():
    for preset in PRESETS:
        env = plumeseek.Env(plumeseek.EnvConfig.preset(preset))
        for seed in range(50):
            env.reset(seed)
            obs = env.obs
            assert obs.shape == (4, 10, 10) and obs.dtype == np.float32
            start = env.start
            expected_traj = np.zeros((10, 10), np.float32)
            expected_traj[start] = 1.0
            np.testing.assert_array_equal(obs[0], expected_traj)
            assert obs[1][start] == env.last_reading
            assert np.count_nonzero(obs[1]) == (env.last_reading > 0)
            turns = np.float32(env.wind_angle / (2 * math.pi))
            assert obs[2][start] == (turns if turns < 1 else 0)
            assert 0.0 <= obs[2][start] < 1.0
            assert np.count_nonzero(obs[2]) <= 1
            np.testing.assert_array_equal(obs[3], env.walls.astype(np.float32))


def test_obs_is_a_live_read_only_view():
    env = plumeseek.Env(plumeseek.EnvConfig.preset("no_walls"))
    env.reset(1)
    obs = env.obs
    assert not obs.flags.writeable
    with pytest.raises(ValueError):
        obs[0, 0, 0] = 5.0
    before = obs.copy()
    env.reset(2)
    assert np.shares_memory(obs, env.obs)
    assert not np.array_equal(before, obs)  # changed in place


def test_same_seed_same_episode():
    config = plumeseek.EnvConfig.preset("all_random")
    a, b = plumeseek.Env(config), plumeseek.Env(config)
    rng = np.random.default_rng(0)
    for seed in [0, 1, 2**40 + 3, 2**64 - 1]:
        a.reset(seed)
        b.reset(seed)
        assert a.episode_seed == seed
        while not a.done:
            np.testing.assert_array_equal(a.obs, b.obs)
            action = int(rng.integers(4))
            assert a.step(action) == b.step(action)
        np.testing.assert_array_equal(a.obs, b.obs)
    # A replay after other episodes is the same too.
    a.reset(5)
    first = a.obs.copy()
    a.reset(6)
    a.reset(5)
    np.testing.assert_array_equal(a.obs, first)


def _play_against_reference(config, episodes, seed, policy="random"):
    rng = np.random.default_rng(seed)
    env = plumeseek.Env(config)
    nenv = ref.NumpyEnv(config, seed=seed)
    outcomes = {"crash": 0, "success": 0, "truncated": 0}
    for episode in range(episodes):
        env.reset(episode + 1000 * seed)
        nobs = nenv.load_episode(env.walls, env.source, env.start, env.wind_angle)
        np.testing.assert_array_equal(env.obs[[0, 2, 3]], nobs[[0, 2, 3]])
        previous = env.obs.copy()
        while not env.done:
            if policy == "random":
                action = int(rng.integers(4))
            else:  # stay inside: pick a random free move
                moves = [
                    a
                    for a, (dr, dc) in enumerate(ref.ACTION_DELTAS)
                    if 0 <= env.position[0] + dr < config.height
                    and 0 <= env.position[1] + dc < config.width
                    and not env.walls[env.position[0] + dr, env.position[1] + dc]
                ]
                action = int(rng.choice(moves))
            reward, terminated, truncated, success = env.step(action)
            _, nreward, nterminated, ntruncated, nsuccess = nenv.step(action)
            assert (reward, terminated, truncated, success) == (nreward, nterminated, ntruncated, nsuccess)
            assert env.position == nenv.position and env.steps == nenv.steps
            obs = env.obs
            np.testing.assert_array_equal(obs[[0, 2, 3]], nenv.obs[[0, 2, 3]])
            # Readings: only at visited cells, the latest at the current one.
            assert np.all(obs[1][obs[0] == 0] == 0)
            if terminated and not success:
                np.testing.assert_array_equal(obs, previous)  # a crash changes nothing
            else:
                assert obs[1][env.position] == env.last_reading
            previous = obs.copy()
            assert env.done == (terminated or truncated)
            assert not (terminated and truncated)
            if success:
                assert _manhattan(env.position, env.source) <= config.success_distance
            if terminated and not success:
                outcomes["crash"] += 1
            elif success:
                outcomes["success"] += 1
            elif truncated:
                outcomes["truncated"] += 1
                assert env.steps == config.episode_length
            else:
                assert reward == config.reward_step
        with pytest.raises(RuntimeError):
            env.step(0)
    return outcomes


@pytest.mark.parametrize("preset", PRESETS)
def test_episode_rules_match_reference(preset):
    outcomes = _play_against_reference(plumeseek.EnvConfig.preset(preset), episodes=200, seed=1)
    assert outcomes["crash"] > 0 and outcomes["success"] > 0


def test_truncation_and_custom_rewards_match_reference():
    config = plumeseek.EnvConfig(
        episode_length=6, reward_success=3.5, reward_failure=-2.0, reward_step=-0.25, success_distance=0, min_start_distance=3
    )
    outcomes = _play_against_reference(config, episodes=150, seed=2, policy="inside")
    assert outcomes["truncated"] > 0 and outcomes["success"] > 0 and outcomes["crash"] == 0


def test_episode_rules_with_fixed_walls_and_other_grids():
    walls = fixed_wall_maps()["comb"]
    for config in [
        plumeseek.EnvConfig(wall_mode="fixed", fixed_walls=walls),
        plumeseek.EnvConfig(height=7, width=13, start_mode="fixed", start_row=6, start_col=12),
    ]:
        outcomes = _play_against_reference(config, episodes=80, seed=3)
        assert outcomes["crash"] > 0


def test_crash_rewards_and_success_reward():
    env = plumeseek.Env(plumeseek.EnvConfig.preset("fixed_start"))
    env.reset(0)
    # Walk up from (3, 3): the fourth move leaves the grid unless the source is met first.
    results = []
    while not env.done:
        results.append(env.step(0))
    reward, terminated, truncated, success = results[-1]
    assert terminated and not truncated
    assert reward == (20.0 if success else -10.0)
    assert all(r == (-0.5, False, False, False) for r in results[:-1])


def test_step_before_reset_and_lambda_before_reset():
    env = plumeseek.Env(plumeseek.EnvConfig())
    with pytest.raises(RuntimeError):
        env.step(0)
    with pytest.raises(RuntimeError):
        env.expected_reading_field()
    with pytest.raises(RuntimeError):
        env.expected_reading(0, 0)


def test_numpy_env_follows_the_rules():
    """The reference env's own draws obey the layout rules (it is also the benchmark baseline)."""
    for preset in PRESETS:
        nenv = ref.NumpyEnv(preset, seed=4)
        rng = np.random.default_rng(4)
        lengths = []
        for _ in range(100):
            obs = nenv.reset()
            assert obs.shape == (4, 10, 10) and obs.dtype == np.float32
            assert not nenv.walls[nenv.source] and not nenv.walls[nenv.start]
            assert _manhattan(nenv.source, nenv.start) >= 2
            assert ref.bfs_distances(nenv.walls, nenv.start)[nenv.source] > 0
            if preset == "fixed_start":
                assert nenv.start == (3, 3)
            if preset != "all_random":
                assert not nenv.walls.any()
            done = False
            while not done:
                _, reward, terminated, truncated, _ = nenv.step(int(rng.integers(4)))
                done = terminated or truncated
            lengths.append(nenv.steps)
        assert 3 < np.mean(lengths) < 40
    nenv = ref.NumpyEnv("no_walls", seed=1)
    first = nenv.reset(seed=9).copy()
    np.testing.assert_array_equal(nenv.reset(seed=9), first)
