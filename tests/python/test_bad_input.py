"""Every invalid value raises ValueError naming the parameter and the value: nothing crashes,
nothing is silently clamped."""

import re

import numpy as np
import pytest

import plumeseek
from plumeseek import EnvConfig, GasSourceEnv, VecEnv

NAN, INF = float("nan"), float("inf")


def _walls(shape, cells=()):
    walls = np.zeros(shape, dtype=bool)
    for cell in cells:
        walls[cell] = True
    return walls


BAD_CONFIGS = [
    # grid outside 3..128
    (dict(height=2), r"EnvConfig\.height .*3\.\.128.*got 2$"),
    (dict(height=0), r"EnvConfig\.height .*got 0$"),
    (dict(height=-4), r"EnvConfig\.height .*got -4$"),
    (dict(height=129), r"EnvConfig\.height .*got 129$"),
    (dict(width=2), r"EnvConfig\.width .*got 2$"),
    (dict(width=129), r"EnvConfig\.width .*got 129$"),
    (dict(width=10**6), r"EnvConfig\.width .*got 1000000$"),
    (dict(height=2**40), r"EnvConfig\.height.*1099511627776"),
    # cell_m: finite and > 0
    (dict(cell_m=0.0), r"EnvConfig\.cell_m must be a cell size in metres in 0\.001\.\.1000, got 0$"),
    (dict(cell_m=-0.5), r"EnvConfig\.cell_m must be a cell size in metres in 0\.001\.\.1000, got -0\.5$"),
    (dict(cell_m=1e300), r"EnvConfig\.cell_m .*0\.001\.\.1000, got 1\.0000000000000001e\+300$"),
    (dict(cell_m=NAN), r"EnvConfig\.cell_m .*got nan$"),
    (dict(cell_m=INF), r"EnvConfig\.cell_m .*got inf$"),
    # a_c, a_r: finite and > 0
    (dict(a_c=NAN), r"EnvConfig\.a_c .*got nan$"),
    (dict(a_c=INF), r"EnvConfig\.a_c .*got inf$"),
    (dict(a_c=-INF), r"EnvConfig\.a_c .*got -inf$"),
    (dict(a_c=0.0), r"EnvConfig\.a_c .*> 0.*got 0$"),
    (dict(a_c=-0.01), r"EnvConfig\.a_c .*got -0\.01"),
    (dict(a_r=NAN), r"EnvConfig\.a_r .*got nan$"),
    (dict(a_r=INF), r"EnvConfig\.a_r .*got inf$"),
    (dict(a_r=0.0), r"EnvConfig\.a_r .*got 0$"),
    (dict(a_r=-1.5), r"EnvConfig\.a_r .*got -1\.5$"),
    # a_w, a_d, a_s: >= 0 (and finite)
    (dict(a_w=-0.5), r"EnvConfig\.a_w .*>= 0.*got -0\.5$"),
    (dict(a_w=-1e-300), r"EnvConfig\.a_w .*got -1e-300$"),
    (dict(a_w=NAN), r"EnvConfig\.a_w .*got nan$"),
    (dict(a_d=-0.25), r"EnvConfig\.a_d .*got -0\.25$"),
    (dict(a_d=INF), r"EnvConfig\.a_d .*got inf$"),
    (dict(a_s=-2.0), r"EnvConfig\.a_s .*got -2$"),
    (dict(a_s=NAN), r"EnvConfig\.a_s .*got nan$"),
    (
        dict(a_s=1.7976931348623157e308),
        r"EnvConfig\.a_s must keep the peak expected reading a_s \(1 \+ 1 / a_r\) at most 1000000 \(a_r = 1\.5\), got 1\.79.*e\+308$",
    ),
    (dict(a_s=1.0, a_r=1e-300), r"EnvConfig\.a_s must keep the peak expected reading .*a_r = 1e-300"),
    # episode length
    (dict(episode_length=0), r"EnvConfig\.episode_length .*>= 1.*got 0$"),
    (dict(episode_length=-10), r"EnvConfig\.episode_length .*got -10$"),
    # fixed start off the grid or on a wall
    (dict(start_mode="fixed", start_row=10), r"EnvConfig\.start_row .*0\.\.9.*got 10$"),
    (dict(start_mode="fixed", start_row=-1), r"EnvConfig\.start_row .*got -1$"),
    (dict(start_mode="fixed", start_col=10), r"EnvConfig\.start_col .*got 10$"),
    (dict(height=7, width=13, start_mode="fixed", start_row=3, start_col=13), r"EnvConfig\.start_col .*0\.\.12.*got 13$"),
    (
        dict(wall_mode="fixed", fixed_walls=_walls((10, 10), [(3, 3)]), start_mode="fixed", start_row=3, start_col=3),
        r"EnvConfig\.start_row/start_col .*wall.*got \(3, 3\)$",
    ),
    (
        dict(wall_mode="fixed", fixed_walls=_walls((10, 10), [(0, 9)]), start_mode="fixed", start_row=0, start_col=9),
        r"EnvConfig\.start_row/start_col .*got \(0, 9\)$",
    ),
    # wall maps of the wrong shape, dtype or values
    (dict(wall_mode="fixed", fixed_walls=_walls((5, 5))), r"EnvConfig\.fixed_walls .*10 x 10.*got 5 x 5$"),
    (dict(wall_mode="fixed", fixed_walls=_walls((10, 11))), r"EnvConfig\.fixed_walls .*got 10 x 11$"),
    (dict(wall_mode="fixed", fixed_walls=_walls((11, 10))), r"EnvConfig\.fixed_walls .*got 11 x 10$"),
    (dict(height=7, width=13, wall_mode="fixed", fixed_walls=_walls((13, 7))), r"EnvConfig\.fixed_walls .*7 x 13.*got 13 x 7$"),
    (dict(wall_mode="fixed", fixed_walls=np.zeros(100, bool)), r"EnvConfig\.fixed_walls .*2-D.*1 dimensions"),
    (dict(wall_mode="fixed", fixed_walls=np.zeros((1, 10, 10), bool)), r"EnvConfig\.fixed_walls .*2-D.*3 dimensions"),
    (
        dict(wall_mode="fixed", fixed_walls=np.full((10, 10), 0.5)),
        r"EnvConfig\.fixed_walls must hold only 0 and 1, got 0\.5 at \(0, 0\)",
    ),
    (dict(wall_mode="fixed", fixed_walls=np.zeros((10, 10), complex)), r"EnvConfig\.fixed_walls .*dtype complex128"),
    (dict(wall_mode="fixed", fixed_walls=np.full((10, 10), 2)), r"EnvConfig\.fixed_walls .*0 and 1.*got 2 at \(0, 0\)$"),
    (dict(wall_mode="fixed", fixed_walls=np.full((10, 10), -1)), r"EnvConfig\.fixed_walls .*got -1 at \(0, 0\)$"),
    (dict(wall_mode="fixed", fixed_walls="walls"), r"EnvConfig\.fixed_walls .*2-D"),
    (dict(wall_mode="fixed"), r"EnvConfig\.fixed_walls .*10 x 10.*got 0 x 0$"),
    (dict(wall_mode="fixed", fixed_walls=np.ones((10, 10), bool)), r"EnvConfig\.fixed_walls"),
    # enums, unknown fields, wrong types
    (dict(wall_mode="bogus"), r"EnvConfig\.wall_mode .*got 'bogus'$"),
    (dict(start_mode="sometimes"), r"EnvConfig\.start_mode .*got 'sometimes'$"),
    (dict(foo=1), r"EnvConfig has no field 'foo'$"),
    (dict(A_w=1.0), r"EnvConfig has no field 'A_w'$"),
    (dict(height="10"), r"EnvConfig\.height got '10'"),
    (dict(height=10.5), r"EnvConfig\.height got 10\.5"),
    (dict(a_w="wide"), r"EnvConfig\.a_w got 'wide'"),
    (dict(wall_mode=3), r"EnvConfig\.wall_mode got 3"),
    # the other counts and rewards
    (dict(wall_segments_min=-1), r"EnvConfig\.wall_segments_min .*got -1$"),
    (dict(wall_segments_min=3, wall_segments_max=2), r"EnvConfig\.wall_segments_max .*got 2$"),
    (dict(wall_length_min=0), r"EnvConfig\.wall_length_min .*got 0$"),
    (dict(wall_length_min=11), r"EnvConfig\.wall_length_min .*got 11$"),
    (dict(wall_length_min=4, wall_length_max=3), r"EnvConfig\.wall_length_max .*got 3$"),
    (dict(success_distance=-1), r"EnvConfig\.success_distance .*got -1$"),
    (dict(min_start_distance=1), r"EnvConfig\.min_start_distance .*got 1$"),
    (dict(min_start_distance=19), r"EnvConfig\.min_start_distance .*got 19$"),
    (dict(reward_step=NAN), r"EnvConfig\.reward_step .*got nan$"),
    (dict(reward_success=INF), r"EnvConfig\.reward_success .*got inf$"),
    (dict(reward_failure=-INF), r"EnvConfig\.reward_failure .*got -inf$"),
]


def _id(case):
    kwargs = case[0]
    return ",".join(f"{k}={v!r}"[:30] for k, v in kwargs.items() if k != "fixed_walls") or "fixed_walls"


@pytest.mark.parametrize("kwargs,pattern", BAD_CONFIGS, ids=[_id(c) for c in BAD_CONFIGS])
def test_bad_config_keyword(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        EnvConfig(**kwargs)


@pytest.mark.parametrize("kwargs,pattern", BAD_CONFIGS[::4], ids=[_id(c) for c in BAD_CONFIGS[::4]])
def test_bad_config_through_replace_and_from_dict(kwargs, pattern):
    base = EnvConfig.preset("all_random")
    with pytest.raises(ValueError, match=pattern):
        base.replace(**kwargs)
    assert base == EnvConfig.preset("all_random")  # unchanged
    with pytest.raises(ValueError, match=pattern):
        EnvConfig.from_dict(dict(kwargs))


@pytest.mark.parametrize(
    "field,value,pattern",
    [
        ("height", 2, r"EnvConfig\.height .*got 2$"),
        ("a_c", 0.0, r"EnvConfig\.a_c .*got 0$"),
        ("a_s", -1.0, r"EnvConfig\.a_s .*got -1$"),
        ("episode_length", 0, r"EnvConfig\.episode_length .*got 0$"),
    ],
)
def test_a_config_made_invalid_by_assignment_is_refused_by_every_env(field, value, pattern):
    config = EnvConfig()
    setattr(config, field, value)
    with pytest.raises(ValueError, match=pattern):
        config.validate()
    with pytest.raises(ValueError, match=pattern):
        plumeseek.Env(config)
    with pytest.raises(ValueError, match=pattern):
        VecEnv(config, 2, 0)
    with pytest.raises(ValueError, match=pattern):
        GasSourceEnv(config)


def test_unknown_names():
    with pytest.raises(ValueError, match=r"unknown preset 'nope'"):
        EnvConfig.preset("nope")
    with pytest.raises(ValueError, match=r"unknown preset 'All_Random'"):
        EnvConfig.preset("All_Random")
    with pytest.raises(ValueError, match=r"unknown preset 'nope'"):
        GasSourceEnv("nope")
    with pytest.raises(ValueError, match=r"config must be an EnvConfig or a preset name, got 3"):
        GasSourceEnv(3)
    with pytest.raises(ValueError, match=r"EnvConfig has no field 'bar'"):
        EnvConfig().replace(bar=2)
    with pytest.raises(ValueError, match=r"EnvConfig has no field 'baz'"):
        EnvConfig.from_dict({"baz": 1})
    with pytest.raises(ValueError, match=r"stream .*got 'bogus'"):
        VecEnv(EnvConfig(), 2, 0, stream="bogus")
    with pytest.raises(ValueError, match=r"stream .*got 'Test'"):
        VecEnv(EnvConfig(), 2, 0, stream="Test")
    with pytest.raises(ValueError, match=r"stream .*got 'bogus'"):
        plumeseek.stream_episode_seed("bogus", 0, 0)
    with pytest.raises(ValueError, match=r"train"):
        plumeseek.stream_episode_seed("train", 0, 0)


def test_bad_seeds_and_indices():
    limit = plumeseek.MAX_STREAM_SEED
    with pytest.raises(ValueError, match=rf"seed .*got {limit + 1}"):
        VecEnv(EnvConfig(), 2, limit + 1, stream="test")
    with pytest.raises(ValueError, match=rf"seed .*got {limit + 1}"):
        plumeseek.stream_episode_seed("validation", limit + 1, 0)
    with pytest.raises(ValueError, match=rf"index .*got {2**32}"):
        plumeseek.stream_episode_seed("test", 0, 2**32)
    VecEnv(EnvConfig(), 2, limit, stream="test")  # the largest is fine
    with pytest.raises(ValueError, match=r"num_envs .*got 0"):
        VecEnv(EnvConfig(), 0, 0)
    with pytest.raises(ValueError, match=r"num_envs .*got -3"):
        VecEnv(EnvConfig(), -3, 0)
    vec = VecEnv(EnvConfig(), 2, 0)
    with pytest.raises(ValueError, match=r"env index .*got 2"):
        vec.env(2)
    with pytest.raises(ValueError, match=r"env index .*got -1"):
        vec.env(-1)


# ---------------------------------------------------------------------------------------------
# Actions
# ---------------------------------------------------------------------------------------------

BAD_ACTIONS = [
    (-1, r"action .*0\.\.3.*got -1$"),
    (4, r"action .*got 4$"),
    (2**40, r"action .*got 1099511627776$"),
    (np.int64(7), r"action .*got 7$"),
    (1.5, r"action .*got 1\.5$"),
    (np.float64(1.0), r"action .*got np\.float64\(1\.0\)$|action .*got 1\.0$"),
    (True, r"action .*got True$"),
    (None, r"action .*got None$"),
    ("1", r"action .*got '1'$"),
]


@pytest.mark.parametrize("action,pattern", BAD_ACTIONS, ids=[repr(a) for a, _ in BAD_ACTIONS])
def test_env_step_bad_action(action, pattern):
    env = plumeseek.Env(EnvConfig())
    env.reset(0)
    before = env.obs.copy()
    with pytest.raises(ValueError, match=pattern):
        env.step(action)
    assert env.steps == 0 and env.position == env.start
    np.testing.assert_array_equal(env.obs, before)


@pytest.mark.parametrize("action", [-1, 4, 9, 1.5, "1", None, np.array([1]), 2.0])
def test_gym_step_bad_action(action):
    env = GasSourceEnv("no_walls")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be an integer in 0\.\.3, got " + re.escape(repr(action))):
        env.step(action)
    assert env.core.steps == 0


N = 4
BAD_ACTION_ARRAYS = [
    (np.array([0, 1, 2, 4]), r"actions\[3\] must be in 0\.\.3, got 4$"),
    (np.array([-1, 1, 2, 3]), r"actions\[0\] must be in 0\.\.3, got -1$"),
    (np.array([0, 99, 2, 3], dtype=np.int32), r"actions\[1\] must be in 0\.\.3, got 99$"),
    (np.array([0, 1, 2, -(2**40)]), r"actions\[3\] .*got -1099511627776$"),
    (np.zeros(N), r"actions must have dtype int64 or int32, got float64$"),
    (np.zeros(N, np.float32), r"actions .*dtype .*got float32$"),
    (np.zeros(N, bool), r"actions .*dtype .*got bool$"),
    (np.zeros(N, np.uint8), r"actions .*dtype .*got uint8$"),
    (np.zeros(N, np.int16), r"actions .*dtype .*got int16$"),
    (np.zeros(N, np.uint64), r"actions .*dtype .*got uint64$"),
    (np.zeros(N, np.dtype(">i8")), r"actions .*dtype .*got >i8$"),
    ([0.0, 1.0, 2.0, 3.0], r"actions .*dtype .*got float64$"),
    (np.zeros(N + 1, np.int64), r"actions must have shape \(4,\), got \(5,\)$"),
    (np.zeros(N - 1, np.int64), r"actions must have shape \(4,\), got \(3,\)$"),
    (np.zeros((N, 1), np.int64), r"actions must have shape \(4,\), got \(4, 1\)$"),
    (np.zeros((1, N), np.int64), r"actions must have shape \(4,\), got \(1, 4\)$"),
    (np.int64(0), r"actions must have shape \(4,\), got \(\)$"),
    (np.zeros(2 * N, np.int64)[::2], r"actions must be C-contiguous$"),
    (np.zeros((N, 2), np.int64)[:, 0], r"actions must be C-contiguous$"),
]


@pytest.mark.parametrize("actions,pattern", BAD_ACTION_ARRAYS, ids=[p[:40] for _, p in BAD_ACTION_ARRAYS])
def test_vec_step_bad_actions(actions, pattern):
    vec = VecEnv(EnvConfig(), N, 0)
    vec.reset()
    before = vec.obs.copy()
    with pytest.raises(ValueError, match=pattern):
        vec.step(actions)
    np.testing.assert_array_equal(vec.obs, before)
    assert not vec.episode_steps.any() and all(vec.env(i).steps == 0 for i in range(N))


# ---------------------------------------------------------------------------------------------
# Caller buffers
# ---------------------------------------------------------------------------------------------


def _read_only(shape):
    array = np.zeros(shape, np.float32)
    array.flags.writeable = False
    return array


BAD_BUFFERS = [
    (np.zeros((N, 4, 10, 10)), r"obs_buffer must have dtype float32, got float64$"),
    (np.zeros((N, 4, 10, 10), np.float16), r"obs_buffer .*dtype float32, got float16$"),
    (np.zeros((N, 4, 10, 10), np.int32), r"obs_buffer .*dtype float32, got int32$"),
    (np.zeros((N, 4, 10, 10), np.dtype(">f4")), r"obs_buffer .*dtype float32, got >f4$"),
    (np.zeros((N, 4, 10, 11), np.float32), r"obs_buffer must have shape \(4, 4, 10, 10\), got \(4, 4, 10, 11\)$"),
    (np.zeros((N + 1, 4, 10, 10), np.float32), r"obs_buffer .*shape .*got \(5, 4, 10, 10\)$"),
    (np.zeros((4, 10, 10), np.float32), r"obs_buffer .*shape .*got \(4, 10, 10\)$"),
    (np.zeros(N * 400, np.float32), r"obs_buffer .*shape .*got \(1600,\)$"),
    (np.zeros((N, 3, 10, 10), np.float32), r"obs_buffer .*shape .*got \(4, 3, 10, 10\)$"),
    (np.zeros((N, 4, 10, 20), np.float32)[..., ::2], r"obs_buffer must be C-contiguous$"),
    (np.zeros((N, 4, 10, 10), np.float32, order="F"), r"obs_buffer must be C-contiguous$"),
    (np.zeros((2 * N, 4, 10, 10), np.float32)[::2], r"obs_buffer must be C-contiguous$"),
    (_read_only((N, 4, 10, 10)), r"obs_buffer must be writable$"),
    ([[0.0]], r"obs_buffer must be a numpy array, got <class 'list'>$"),
    (memoryview(bytearray(N * 1600)), r"obs_buffer must be a numpy array"),
]


@pytest.mark.parametrize("buffer,pattern", BAD_BUFFERS, ids=[p[:40] for _, p in BAD_BUFFERS])
def test_vec_env_bad_obs_buffer(buffer, pattern):
    with pytest.raises(ValueError, match=pattern):
        VecEnv(EnvConfig(), N, 0, obs_buffer=buffer)


def test_broadcast_view_is_refused_as_obs_buffer():
    scalar = np.zeros((), np.float32)
    view = np.broadcast_to(scalar, (N, 4, 10, 10))
    with pytest.raises(ValueError, match=r"obs_buffer must be (C-contiguous|writable)$"):
        VecEnv(EnvConfig(), N, 0, obs_buffer=view)


# ---------------------------------------------------------------------------------------------
# Helpers and the gymnasium wrapper
# ---------------------------------------------------------------------------------------------


def test_bad_cells_for_helpers():
    env = plumeseek.Env(EnvConfig())
    env.reset(0)
    with pytest.raises(ValueError, match=r"cell \(10, 0\) is off the 10 x 10 grid"):
        env.expected_reading(10, 0)
    with pytest.raises(ValueError, match=r"cell \(0, -1\) is off the 10 x 10 grid"):
        env.expected_reading(0, -1)
    walls = np.zeros((5, 5), bool)
    walls[2, 2] = True
    with pytest.raises(ValueError, match=r"b \(5, 0\) is off the 5 x 5 grid"):
        plumeseek.segment_blocked(walls, (0, 0), (5, 0))
    with pytest.raises(ValueError, match=r"from \(-1, 0\) is off the 5 x 5 grid"):
        plumeseek.bfs_distances(walls, (-1, 0))
    with pytest.raises(ValueError, match=r"from must be a free cell"):
        plumeseek.bfs_distances(walls, (2, 2))
    with pytest.raises(ValueError, match=r"fixed_walls .*0 and 1.*got 3"):
        plumeseek.segment_blocked(np.full((5, 5), 3), (0, 0), (1, 1))


@pytest.mark.parametrize(
    "options,pattern",
    [
        ({"episode_seed": -1}, r"episode_seed must be an integer in \[0, 2\*\*64\), got -1$"),
        ({"episode_seed": 2**64}, r"episode_seed .*got 18446744073709551616$"),
        ({"episode_seed": 1.5}, r"episode_seed .*got 1\.5$"),
        ({"episode_seed": True}, r"episode_seed .*got True$"),
        ({"episode_seed": "7"}, r"episode_seed .*got '7'$"),
        ({"seed": 3}, r"unknown reset option\(s\) \['seed'\]"),
    ],
)
def test_gym_reset_bad_options(options, pattern):
    env = GasSourceEnv("all_random")
    with pytest.raises(ValueError, match=pattern):
        env.reset(options=options)


def test_gym_bad_construction():
    with pytest.raises(ValueError, match=r"render_mode .*got 'human'"):
        GasSourceEnv(render_mode="human")
    with pytest.raises(ValueError, match=r"cell_pixels .*got 1$"):
        GasSourceEnv(cell_pixels=1)
    with pytest.raises(ValueError, match=r"cell_pixels .*got 2\.5$"):
        GasSourceEnv(cell_pixels=2.5)


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, True, "7"])
def test_seeds_must_be_non_negative_64_bit_integers(seed):
    config = plumeseek.EnvConfig.preset("no_walls")
    with pytest.raises(ValueError, match="episode_seed must be an integer"):
        plumeseek.Env(config).reset(seed)
    with pytest.raises(ValueError, match="seed must be an integer"):
        plumeseek.VecEnv(config, 2, seed=seed)
    with pytest.raises(ValueError, match="seed must be an integer"):
        plumeseek.stream_episode_seed("test", seed, 0)
