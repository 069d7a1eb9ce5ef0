"""Property tests (Hypothesis): generated configurations, action arrays and seeds against the
contract. Hypothesis runs derandomized with no deadline (conftest.py), so a run is the same on
every host and never depends on its speed."""

import math
import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import plumeseek
from plumeseek import Env, EnvConfig, VecEnv, stream_episode_seed

FIELDS = EnvConfig().to_dict()
ENUMS = {
    "wall_mode": ("random", "none", "fixed"),
    "start_mode": ("random", "fixed"),
    "source_mode": ("random", "fixed"),
    "trajectory": plumeseek._core.TRAJECTORY_ENCODINGS,
    "observation": plumeseek.OBSERVATIONS,
}
ints = st.one_of(st.integers(-3, 20), st.integers(-(2**31), 2**31 - 1), st.sampled_from([2**31 - 1, -(2**31)]))
floats = st.one_of(
    st.floats(-5, 60), st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1.8e308, 5e-324])
)
wrong_types = st.one_of(st.text(max_size=3), st.none(), st.lists(st.integers(), max_size=2), st.booleans())


def field_value(name):
    if name == "fixed_walls":
        return st.one_of(
            hnp.arrays(np.uint8, st.tuples(st.integers(1, 12), st.integers(1, 12)), elements=st.integers(0, 2)), wrong_types
        )
    if name in ENUMS:
        return st.one_of(st.sampled_from(ENUMS[name]), st.text(max_size=6), wrong_types)
    return st.one_of(ints if isinstance(FIELDS[name], int) else floats, wrong_types)


config_dicts = st.dictionaries(
    st.one_of(st.sampled_from(sorted(FIELDS)), st.text(min_size=1, max_size=8)), st.none(), max_size=6
).flatmap(lambda keys: st.fixed_dictionaries({k: field_value(k) if k in FIELDS else wrong_types for k in keys}))


def runs(config: EnvConfig) -> None:
    """An accepted config plays: reset draws an episode (or says random walls left too few
    layouts) and steps keep the observation invariants."""
    env = Env(config)
    try:
        env.reset(7)
    except RuntimeError as error:
        assert config.wall_mode == "random" and str(error).startswith("could not draw a valid episode")
        return
    check_observation(env)
    for action in (1, 3, 0, 2, 1, 3):
        _, terminated, truncated, _ = env.step(action)
        check_observation(env)
        if terminated or truncated:
            break


@settings(max_examples=400)
@given(config_dicts)
def test_from_dict_gives_a_config_that_runs_or_an_error_naming_the_field(values):
    try:
        config = EnvConfig.from_dict(values)
    except ValueError as error:
        message = str(error)
        assert names_a_field(values, message), (values, message)
        return
    runs(config)


def names_a_field(values: dict, message: str) -> bool:
    """The error names a field it was given (as EnvConfig.NAME, its repr, or the bare name a
    rule between two fields quotes), or the pair or rule a fixed cell broke."""
    named = [k for k in values if f"EnvConfig.{k}" in message or repr(k) in message or re.search(rf"\b{re.escape(k)}\b", message)]
    related = "start_row/start_col" in message or "source_row/source_col" in message or "min_start_distance" in message
    return bool(named) or related


@settings(max_examples=400)
@given(st.sampled_from(plumeseek.PRESETS), config_dicts)
def test_replace_gives_a_config_that_runs_or_an_error_naming_the_field(preset, values):
    base = EnvConfig.preset(preset)
    try:
        config = base.replace(**values)
    except (ValueError, TypeError) as error:
        message = str(error)
        assert names_a_field(values, message) or "/" in message, (values, message)
        assert base == EnvConfig.preset(preset)  # the original is untouched
        return
    runs(config)


DTYPES = [
    np.int8,
    np.int16,
    np.int32,
    np.int64,
    np.uint8,
    np.uint16,
    np.uint32,
    np.uint64,
    np.float32,
    np.float64,
    np.bool_,
    np.dtype(">i8"),
    np.dtype(">i4"),
]


@st.composite
def action_arrays(draw, n):
    dtype = draw(st.sampled_from(DTYPES))
    shape = draw(st.sampled_from([(n,), (n, 1), (), (n + 1,), (max(n - 1, 0),), (1, n)]))
    values = draw(hnp.arrays(np.int64, shape, elements=st.integers(-1, 4)))
    array = values.astype(dtype)
    layout = draw(st.sampled_from(["c", "strided", "fortran", "readonly", "offset"]))
    if layout == "strided" and array.ndim == 1:
        wide = np.zeros(2 * array.shape[0], dtype)
        wide[::2] = array
        array = wide[::2]
    elif layout == "fortran":
        array = np.asfortranarray(array)
    elif layout == "readonly":
        array.flags.writeable = False
    elif layout == "offset" and array.ndim == 1:
        buffer = np.zeros(array.shape[0] + 1, dtype)
        buffer[1:] = array
        array = buffer[1:]
    return array


@settings(max_examples=300)
@given(st.integers(1, 5), st.data())
def test_vec_step_accepts_exactly_int64_or_int32_c_contiguous_legal_actions(n, data):
    envs = VecEnv(EnvConfig.preset("all_random"), n, seed=3)
    envs.reset()
    before = np.array(envs.obs)
    actions = data.draw(action_arrays(n))
    acceptable = (
        actions.ndim == 1
        and actions.shape == (n,)
        and actions.flags.c_contiguous
        and actions.dtype in (np.dtype(np.int64), np.dtype(np.int32))
        and ((actions >= 0) & (actions <= 3)).all()
    )
    if acceptable:
        envs.step(actions)
        for i in range(n):
            check_observation(envs.env(i))
    else:
        with pytest.raises(ValueError, match="actions"):
            envs.step(actions)
        np.testing.assert_array_equal(envs.obs, before)  # nothing was played


@settings(max_examples=150)
@given(
    st.integers(1, 6),
    st.data(),
    st.sampled_from(["validation", "test"]),
    st.integers(0, 2**30 - 1),
    st.sampled_from(plumeseek.PRESETS),
)
def test_an_episode_seed_gives_the_same_episode_in_any_batch_at_any_position(n, data, stream, seed, preset):
    """VecEnv env i plays episode i (then i + n, ...) of the stream; the same episode alone in an
    Env, reset among other episodes in any order, is the same episode, step for step."""
    config = EnvConfig.preset(preset)
    position = data.draw(st.integers(0, n - 1))
    moves = data.draw(st.lists(st.integers(0, 3), min_size=1, max_size=30))
    envs = VecEnv(config, n, seed=seed, stream=stream)
    envs.reset()
    alone, other = Env(config), Env(config)
    episode_seed = stream_episode_seed(stream, seed, position)
    for interleave in data.draw(st.lists(st.integers(0, 10**6), max_size=3)):  # other episodes reset before it
        other.reset(stream_episode_seed(stream, seed, interleave))
        alone.reset(stream_episode_seed(stream, seed, interleave))
    alone.reset(episode_seed)
    assert int(envs.episode_seeds[position]) == episode_seed
    np.testing.assert_array_equal(envs.obs[position], alone.obs)
    for move in moves:
        actions = np.array([data.draw(st.integers(0, 3)) for _ in range(n)], np.int64)
        actions[position] = move
        envs.step(actions)
        _, terminated, truncated, _ = alone.step(move)
        if terminated or truncated:
            np.testing.assert_array_equal(envs.final_obs[position], alone.obs)
            break
        np.testing.assert_array_equal(envs.obs[position], alone.obs)
        assert envs.env(position).last_reading == alone.last_reading


def check_observation(env: Env) -> None:
    """The C++ fuzzers' invariants, from Python: finite; the paper's trajectory codes (one current
    cell, the robot's); readings whole counts >= 0, the latest at the robot's cell; wind in turns
    [0, 1); the wall channel the walls; the robot and the source on free cells; a belief channel
    a distribution over the free cells; an expected-distance channel a mean walk, no shorter than
    to the nearest candidate, and the cell count at walls."""
    obs, config = np.asarray(env.obs), env.config
    assert np.isfinite(obs).all()
    assert obs.shape == config.obs_shape
    trajectory, reading, wind, walls = obs[:4]
    if config.observation != "paper":
        belief = obs[4]
        assert (belief >= 0).all() and (belief[env.walls] == 0).all() and abs(float(belief.sum()) - 1.0) < 1e-4
    if (
        config.observation == "belief_distance"
    ):  # a mean walk around the walls, >= the Manhattan distance to the nearest candidate
        distance, cells = obs[5], config.height * config.width
        assert (distance[env.walls] == cells).all() and ((distance >= 0) & (distance <= cells)).all()
        rows, cols = np.nonzero(belief > 0)
        nearest = np.min(
            np.abs(np.arange(config.height)[:, None, None] - rows) + np.abs(np.arange(config.width)[None, :, None] - cols), axis=2
        )
        reached = distance < cells
        assert (distance[reached] >= nearest[reached] * (1 - 1e-6) - 1e-6).all()
    row, col = env.position
    if config.trajectory == "paper":
        assert set(np.unique(trajectory)) <= {0.0, plumeseek.TRAJECTORY_VISITED, plumeseek.TRAJECTORY_CURRENT}
        assert np.argwhere(trajectory == plumeseek.TRAJECTORY_CURRENT).tolist() == [[row, col]]
    assert (reading >= 0).all() and (reading == np.floor(reading)).all() and reading[row, col] == env.last_reading
    assert ((wind >= 0) & (wind < 1)).all()
    np.testing.assert_array_equal(walls, env.walls.astype(np.float32))
    assert not env.walls[row, col] and not env.walls[env.source]
    assert math.isfinite(env.expected_reading(row, col)) and env.expected_reading(row, col) >= 0


@settings(max_examples=200)
@given(
    st.sampled_from(plumeseek.PRESETS),
    st.integers(3, 14),
    st.integers(3, 14),
    st.integers(0, 2**62),
    st.lists(st.integers(0, 3), max_size=120),
    st.sampled_from(plumeseek._core.TRAJECTORY_ENCODINGS),
    st.sampled_from(plumeseek.OBSERVATIONS),
)
def test_every_step_keeps_the_observation_invariants(preset, height, width, seed, moves, trajectory, observation):
    assume(not (preset == "fixed_start" and (height < 4 or width < 4)))  # its start is cell (3, 3)
    env = Env(EnvConfig.preset(preset).replace(height=height, width=width, trajectory=trajectory, observation=observation))
    env.reset(seed)
    check_observation(env)
    for move in moves:
        _, terminated, truncated, success = env.step(move)
        check_observation(env)
        if terminated or truncated:
            assert success == (
                abs(env.position[0] - env.source[0]) + abs(env.position[1] - env.source[1]) <= env.config.success_distance
            )
            break
