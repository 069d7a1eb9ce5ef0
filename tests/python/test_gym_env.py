"""GasSourceEnv: the gymnasium checker, rendering, replays and the gymnasium step semantics."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import plumeseek
from plumeseek import GasSourceEnv


@pytest.mark.parametrize("preset", plumeseek.PRESETS)
def test_check_env(preset):
    env = GasSourceEnv(preset)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning but these fails the test:
        # the reading channel is a raw count, so the Box is unbounded above on purpose;
        warnings.filterwarnings("ignore", message=".*infinity.*", category=UserWarning)
        # alternative render modes are only tried for envs made by gymnasium.make.
        warnings.filterwarnings("ignore", message=".*not having a spec.*", category=UserWarning)
        check_env(env, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("render_mode", ["ansi", "rgb_array"])
def test_check_env_with_render_modes(render_mode):
    env = GasSourceEnv("all_random", render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*infinity.*", category=UserWarning)
        warnings.filterwarnings("ignore", message=".*not having a spec.*", category=UserWarning)
        check_env(env, skip_render_check=False)


def test_spaces():
    env = GasSourceEnv("all_random")
    assert env.action_space == gym.spaces.Discrete(4)
    assert env.observation_space.shape == (4, 10, 10)
    assert env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) >= {"success", "episode_seed", "position", "steps", "reading"}
    small = GasSourceEnv(plumeseek.EnvConfig(height=7, width=13))
    assert small.observation_space.shape == (4, 7, 13)
    assert small.reset(seed=1)[0].shape == (4, 7, 13)


def test_render_ansi():
    env = GasSourceEnv("all_random", render_mode="ansi")
    env.reset(seed=3)
    for _ in range(3):
        text = env.render()
        assert isinstance(text, str)
        lines = text.rstrip("\n").split("\n")
        core = env.core
        grid = [line.split(" ") for line in lines[-10:]]
        assert len(lines) == 11 and "wind" in lines[0]  # header, then H lines
        assert all(len(row) == 10 for row in grid)
        walls = core.walls
        for r in range(10):
            for c in range(10):
                cell = grid[r][c]
                if (r, c) == core.position:
                    assert cell == "R"
                elif (r, c) == core.source:
                    assert cell == "S"
                elif walls[r, c]:
                    assert cell == "#"
                else:
                    assert cell == "." or cell == "+" or cell.isdigit()
        _, _, terminated, truncated, _ = env.step(int(env.action_space.sample()))
        if terminated or truncated:
            break


def test_render_rgb_array():
    env = GasSourceEnv("all_random", render_mode="rgb_array")
    env.reset(seed=4)
    image = env.render()
    assert image.dtype == np.uint8 and image.shape == (240, 240, 3)
    r, c = env.core.position
    centre = image[r * 24 + 12, c * 24 + 12]
    sr, sc = env.core.source
    assert not np.array_equal(centre, image[sr * 24 + 12, sc * 24 + 12])  # robot and source differ
    walls = env.core.walls
    if walls.any():
        wr, wc = np.argwhere(walls)[0]
        assert image[wr * 24 + 12, wc * 24 + 12].max() < 100  # dark
    other = GasSourceEnv(plumeseek.EnvConfig(height=7, width=13), render_mode="rgb_array", cell_pixels=5)
    other.reset(seed=0)
    assert other.render().shape == (35, 65, 3)
    assert GasSourceEnv("no_walls").render() is None


def test_episode_seed_option_replays_the_episode():
    env = GasSourceEnv("all_random")
    rng = np.random.default_rng(0)
    for episode_seed in [0, 12345, 2**63 + 5]:
        obs, info = env.reset(options={"episode_seed": episode_seed})
        assert info["episode_seed"] == episode_seed
        actions = rng.integers(4, size=40)
        trace = [obs]
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(int(a))
            trace.append((obs, reward, terminated, truncated, info["success"], info["reading"]))
            if terminated or truncated:
                break
        env.reset(seed=99)  # something else in between
        obs, _ = env.reset(options={"episode_seed": np.uint64(episode_seed)})
        np.testing.assert_array_equal(obs, trace[0])
        for a, expected in zip(actions, trace[1:]):
            obs, reward, terminated, truncated, info = env.step(int(a))
            np.testing.assert_array_equal(obs, expected[0])
            assert (reward, terminated, truncated, info["success"], info["reading"]) == expected[1:]
        # The same episode from a fresh env, and the core Env agrees.
        fresh = GasSourceEnv("all_random")
        np.testing.assert_array_equal(fresh.reset(options={"episode_seed": episode_seed})[0], trace[0])
        core = plumeseek.Env(plumeseek.EnvConfig.preset("all_random"))
        core.reset(episode_seed)
        np.testing.assert_array_equal(core.obs, trace[0])


def test_seeded_resets_are_reproducible():
    a, b = GasSourceEnv("no_walls"), GasSourceEnv("no_walls")
    obs_a, info_a = a.reset(seed=7)
    obs_b, info_b = b.reset(seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert info_a["episode_seed"] == info_b["episode_seed"]
    # Unseeded resets continue the generator: new episodes, the same in both.
    for _ in range(5):
        np.testing.assert_array_equal(a.reset()[0], b.reset()[0])
    seeds = {a.reset()[1]["episode_seed"] for _ in range(20)}
    assert len(seeds) == 20
    assert all(plumeseek.seed_stream_of(s) == "train" for s in seeds)


def test_observations_are_copies():
    env = GasSourceEnv("no_walls")
    obs, _ = env.reset(seed=1)
    assert not np.shares_memory(obs, env.core.obs)
    obs[:] = -1  # the caller may scribble on it
    obs2, *_ = env.step(0 if env.core.position[0] > 0 else 1)
    assert (obs2 >= 0).all()


def test_gym_semantics_of_endings():
    config = plumeseek.EnvConfig(wall_mode="none", episode_length=3, min_start_distance=5)
    env = GasSourceEnv(config)
    truncated_seen = crashed_seen = False
    for seed in range(40):
        env.reset(seed=seed)
        r, c = env.core.position
        back_and_forth = (3, 2) if c < 9 else (2, 3)
        for t in range(3):
            obs, reward, terminated, truncated, info = env.step(back_and_forth[t % 2])
        assert truncated and not terminated and reward == -10.0 and not info["success"]
        truncated_seen = True
        env.reset(seed=seed)
        while True:  # walk up until leaving the grid
            obs, reward, terminated, truncated, info = env.step(0)
            if terminated or truncated:
                break
        if not info["success"] and terminated:
            assert reward == -10.0 and info["position"][0] == 0
            crashed_seen = True
    assert truncated_seen and crashed_seen


def test_success_reward_and_info():
    env = GasSourceEnv("fixed_start")
    for seed in range(200):
        env.reset(seed=seed)
        sr, sc = env.core.source
        r, c = env.core.position
        # Greedy walk toward the source: no walls, so it succeeds.
        while True:
            r, c = env.core.position
            action = 1 if sr > r else 0 if sr < r else 3 if sc > c else 2
            obs, reward, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        assert terminated and info["success"] and reward == 20.0
        assert abs(info["position"][0] - sr) + abs(info["position"][1] - sc) == 1
        assert info["steps"] == abs(3 - sr) + abs(3 - sc) - 1
        assert obs[0][info["position"]] == 1.0
        assert obs[1][info["position"]] == info["reading"]
        turns = env.core.wind_angle / (2 * math.pi)
        assert obs[2][info["position"]] == pytest.approx(turns, abs=1e-6)


def test_registered_with_gymnasium_make():
    import gymnasium

    env = gymnasium.make("plumeseek/GasSource-v0", config="no_walls", render_mode="ansi")
    obs, info = env.reset(seed=1)
    assert obs.shape == (4, 10, 10) and "episode_seed" in info
    assert env.unwrapped.config.wall_mode == "none"
