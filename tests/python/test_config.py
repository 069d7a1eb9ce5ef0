"""EnvConfig: defaults, presets, dict and pickle round trips, replace()."""

import copy
import pickle

import numpy as np
import pytest

import plumeseek
from cases import field_configs
from plumeseek import EnvConfig

CONFIGS = field_configs()


def test_defaults_are_the_issue_numbers():
    c = EnvConfig()
    assert (c.height, c.width, c.episode_length) == (10, 10, 100)
    assert (c.a_w, c.a_d, c.a_c, c.a_r, c.a_s) == (1.0, 0.4, 0.01, 1.5, 1.0)
    assert (c.wall_mode, c.start_mode) == ("random", "random")
    assert (c.wall_segments_min, c.wall_segments_max, c.wall_length_min, c.wall_length_max) == (1, 3, 2, 5)
    assert (c.min_start_distance, c.success_distance) == (2, 1)
    assert (c.reward_success, c.reward_failure, c.reward_step) == (20.0, -10.0, -0.5)
    assert c.obs_shape == (4, 10, 10)
    assert EnvConfig(height=7, width=13).obs_shape == (4, 7, 13)


def test_preset_names():
    assert plumeseek.PRESETS == ("all_random", "no_walls", "fixed_start")
    assert plumeseek.SITE_PRESETS == ("room", "hall", "warehouse")
    assert tuple(EnvConfig.preset_names()) == plumeseek.PRESETS + plumeseek.SITE_PRESETS
    assert all(EnvConfig.preset(n).cell_m == 1.0 and not EnvConfig.preset(n).free_connected for n in plumeseek.PRESETS)
    all_random, no_walls, fixed_start = (EnvConfig.preset(n) for n in plumeseek.PRESETS)
    assert all_random == EnvConfig()
    assert no_walls.wall_mode == "none" and no_walls.start_mode == "random"
    assert fixed_start.wall_mode == "none" and fixed_start.start_mode == "fixed"
    assert (fixed_start.start_row, fixed_start.start_col) == (3, 3)
    assert no_walls == EnvConfig(wall_mode="none")
    assert fixed_start == EnvConfig(wall_mode="none", start_mode="fixed", start_row=3, start_col=3)
    assert all_random != no_walls != fixed_start


@pytest.mark.parametrize("name,config", CONFIGS, ids=[n for n, _ in CONFIGS])
def test_dict_and_pickle_round_trips(name, config):
    d = config.to_dict()
    assert set(d) == {
        "height",
        "width",
        "episode_length",
        "cell_m",
        "a_w",
        "a_d",
        "a_c",
        "a_r",
        "a_s",
        "plume",
        "step_s",
        "puff_substeps",
        "wind_speed_mps",
        "wind_node_m",
        "wind_diffusivity",
        "wind_meander_gain",
        "wind_meander_damping",
        "wind_meander_bandwidth",
        "puff_release_rate",
        "puff_amount",
        "puff_radius_m",
        "puff_spread_rate",
        "puff_diffusion",
        "wall_mode",
        "wall_segments_min",
        "wall_segments_max",
        "wall_length_min",
        "wall_length_max",
        "free_connected",
        "fixed_walls",
        "start_mode",
        "start_row",
        "start_col",
        "source_mode",
        "source_row",
        "source_col",
        "min_start_distance",
        "success_distance",
        "reward_success",
        "reward_failure",
        "reward_step",
        "trajectory",
        "observation",
        "wind_offset_deg",
        "wind_noise_deg",
        "wind_drift_deg",
        "sensor_background",
        "sensor_gain",
        "sensor_dropout",
    }
    again = EnvConfig.from_dict(d)
    assert again == config and again.to_dict() == d
    assert EnvConfig(**d) == config
    unpickled = pickle.loads(pickle.dumps(config))
    assert unpickled == config and unpickled.to_dict() == d
    assert copy.copy(config) == config and copy.deepcopy(config) == config
    if config.wall_mode == "fixed":
        np.testing.assert_array_equal(unpickled.fixed_walls, config.fixed_walls)
        assert unpickled.fixed_walls.dtype == bool
    # The round-tripped config drives identical episodes.
    a, b = plumeseek.Env(config), plumeseek.Env(unpickled)
    for seed in range(5):
        a.reset(seed)
        b.reset(seed)
        np.testing.assert_array_equal(a.obs, b.obs)


def test_repr_round_trip():
    config = EnvConfig(height=7, width=13, a_c=0.02, wall_mode="none")
    text = repr(config)
    assert text.startswith("EnvConfig(") and "a_c=0.02" in text and "wall_mode='none'" in text
    assert eval(text, {"EnvConfig": EnvConfig}) == config


def test_replace():
    base = EnvConfig.preset("no_walls")
    changed = base.replace(a_s=2.5, height=12, start_mode="fixed", start_row=11, start_col=0)
    assert changed.a_s == 2.5 and changed.height == 12 and changed.start_row == 11
    assert changed.wall_mode == "none"
    assert base == EnvConfig.preset("no_walls")  # the original is untouched
    assert base.replace() == base
    walls = np.zeros((10, 10), bool)
    walls[4, 2:7] = True
    fixed = base.replace(wall_mode="fixed", fixed_walls=walls)
    np.testing.assert_array_equal(fixed.fixed_walls, walls)
    env = plumeseek.Env(fixed)
    env.reset(0)
    np.testing.assert_array_equal(env.walls, walls)


def test_fixed_walls_accept_integer_maps_and_lists():
    walls = np.zeros((10, 10), np.int64)
    walls[2, 3:6] = 1
    a = EnvConfig(wall_mode="fixed", fixed_walls=walls)
    b = EnvConfig(wall_mode="fixed", fixed_walls=walls.astype(bool).tolist())
    c = EnvConfig(wall_mode="fixed", fixed_walls=walls.astype(np.uint8))
    assert a == b == c


def test_property_assignment():
    config = EnvConfig()
    config.a_w = 0.75
    config.wall_mode = "none"
    assert config.a_w == 0.75 and config.wall_mode == "none"
    assert config == EnvConfig(a_w=0.75, wall_mode="none")
    with pytest.raises(ValueError, match=r"EnvConfig\.wall_mode .*got 'x'"):
        config.wall_mode = "x"
    with pytest.raises(ValueError, match=r"EnvConfig\.a_w got 'wide'"):
        config.a_w = "wide"


def test_env_and_vec_env_keep_their_own_copy():
    config = EnvConfig()
    env = plumeseek.Env(config)
    vec = plumeseek.VecEnv(config, 2, 0)
    config.a_s = 5.0
    assert env.config.a_s == 1.0 and vec.config.a_s == 1.0
    assert env.config == EnvConfig() and vec.config == EnvConfig()


def test_equality_with_other_types_is_false_not_an_error():
    config = EnvConfig()
    assert (config == 3) is False and (config == None) is False  # noqa: E711
    assert config != "all_random"
    assert config in [None, EnvConfig()]


def test_at_size_makes_a_site_of_a_world():
    """The binding's at_size: the site presets are it, and bad sizes or a world fixed to its grid are refused."""
    assert EnvConfig.preset("room") == EnvConfig.preset("all_random").at_size(20, 20, 0.5)
    assert EnvConfig.preset("hall") == EnvConfig.preset("no_walls").at_size(40, 40, 1.0)
    strip = EnvConfig.preset("all_random").at_size(height=16, width=64, cell_m=0.25)
    assert (strip.height, strip.width, strip.cell_m, strip.free_connected) == (16, 64, 0.25, True)
    assert (strip.wall_length_min, strip.wall_length_max, strip.success_distance, strip.min_start_distance) == (8, 20, 4, 8)
    with pytest.raises(ValueError, match=r"EnvConfig\.cell_m must be a cell size in metres in 0\.001\.\.1000, got 0$"):
        EnvConfig.preset("all_random").at_size(20, 20, 0.0)
    with pytest.raises(ValueError, match=r"EnvConfig\.width must be in 3\.\.128, got 200"):
        EnvConfig.preset("all_random").at_size(20, 200, 1.0)
    with pytest.raises(ValueError, match=r"at_size: a world with fixed walls, start or source belongs to its grid"):
        EnvConfig.preset("fixed_start").at_size(20, 20, 1.0)
