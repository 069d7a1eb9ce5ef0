"""The world apart from the model: wind-measurement error and drift, sensor background, gain and
dropouts in the simulator, a model of its own for the infotaxis searchers, and unperturbed
episodes exactly as they were."""

import hashlib
import math

import numpy as np
import pytest

import plumeseek
from plumeseek._core import make_policy, policy_seed
from plumeseek.evaluation import evaluate

# The digest of 120 episodes (40 per preset, greedy and space-aware infotaxis, every observation
# and step result) recorded before the perturbations existed: an unperturbed world must give
# these very episodes, bit for bit.
UNPERTURBED_DIGEST = "11a0fbc2347c1a95a823d0c533db75eed4da9b115cca52c4fa096c3f655478cc"


def test_an_unperturbed_world_gives_the_episodes_it_always_gave():
    digest = hashlib.sha256()
    for preset in plumeseek.PRESETS:
        env = plumeseek.Env(plumeseek.EnvConfig.preset(preset))
        for k in range(40):
            env.reset(plumeseek.stream_episode_seed("test", 0, k))
            policy = make_policy("space_aware_infotaxis" if k % 2 else "greedy")
            policy.begin_episode(env, policy_seed(env.episode_seed))
            digest.update(np.asarray(env.obs).tobytes())
            while not env.done:
                result = env.step(policy.act(env))
                digest.update(np.asarray(env.obs).tobytes())
                digest.update(repr(result).encode())
    assert digest.hexdigest() == UNPERTURBED_DIGEST


def readings(config, episodes=60, moves=(1, 3) * 8):
    env, out = plumeseek.Env(config), []
    for k in range(episodes):
        env.reset(k)
        out.append(env.last_reading)
        for move in moves:
            _, terminated, truncated, _ = env.step(move)
            if terminated or truncated:
                break
            out.append(env.last_reading)
    return np.array(out)


def test_sensor_background_gain_and_dropouts_change_the_counts_and_only_them():
    base = plumeseek.EnvConfig.preset("no_walls")
    plain = readings(base)
    assert readings(base.replace(sensor_background=2.0)).mean() > plain.mean() + 1.5
    assert (readings(base.replace(sensor_gain=0.0)) == 0).all()
    assert (readings(base.replace(sensor_dropout=1.0)) == 0).all()
    half = readings(base.replace(sensor_dropout=0.5, sensor_background=3.0))
    assert 0.35 < (half == 0).mean() < 0.65
    # The layout is the world's whatever the sensor: same walls, source, start, wind.
    a, b = plumeseek.Env(base), plumeseek.Env(base.replace(sensor_gain=2.0, sensor_dropout=0.3))
    for seed in range(20):
        a.reset(seed), b.reset(seed)
        assert (a.source, a.position, a.wind_angle) == (b.source, b.position, b.wind_angle)


def test_the_measured_wind_is_off_by_the_offset_and_noisy_but_the_plume_follows_the_true_wind():
    base = plumeseek.EnvConfig.preset("no_walls")
    env = plumeseek.Env(base.replace(wind_offset_deg=90.0))
    env.reset(3)
    assert math.isclose((env.measured_wind_angle - env.wind_angle) % (2 * math.pi), math.pi / 2, abs_tol=1e-12)
    row, col = env.position
    assert math.isclose(np.asarray(env.obs)[2, row, col], env.measured_wind_angle / (2 * math.pi), rel_tol=1e-6)
    true = plumeseek.Env(base)
    true.reset(3)
    np.testing.assert_array_equal(env.expected_reading_field(), true.expected_reading_field())
    noisy = plumeseek.Env(base.replace(wind_noise_deg=10.0))
    errors = []
    for seed in range(200):
        noisy.reset(seed)
        errors.append((noisy.measured_wind_angle - noisy.wind_angle + math.pi) % (2 * math.pi) - math.pi)
    assert 8.0 < math.degrees(np.std(errors)) < 12.0 and abs(math.degrees(np.mean(errors))) < 2.0


def test_wind_drift_turns_the_true_wind_and_the_plume_every_step_reproducibly():
    config = plumeseek.EnvConfig.preset("no_walls").replace(wind_drift_deg=15.0)
    runs = []
    for _ in range(2):
        env = plumeseek.Env(config)
        env.reset(9)
        angles, fields = [env.wind_angle], [env.expected_reading_field()]
        for move in (1, 3, 1, 3):
            _, terminated, truncated, _ = env.step(move)
            angles.append(env.wind_angle)
            fields.append(env.expected_reading_field())
            if terminated or truncated:
                break
        runs.append((angles, fields))
    angles, fields = runs[0]
    assert len(set(angles)) == len(angles) and not np.array_equal(fields[0], fields[1])
    assert runs[0][0] == runs[1][0]  # the same seed, the same drift


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("sensor_background", -1.0, r"EnvConfig\.sensor_background must be finite and >= 0, got -1"),
        ("sensor_dropout", 1.5, r"EnvConfig\.sensor_dropout must be a probability in \[0, 1\], got 1\.5"),
        ("wind_offset_deg", math.inf, r"EnvConfig\.wind_offset_deg must be finite, got inf"),
        ("wind_noise_deg", -3.0, r"EnvConfig\.wind_noise_deg must be finite and >= 0, got -3"),
        ("wind_drift_deg", math.nan, r"EnvConfig\.wind_drift_deg must be finite and >= 0, got nan"),
        ("sensor_gain", 1e9, r"EnvConfig\.sensor_gain must keep the peak expected reading"),
    ],
)
def test_a_perturbation_outside_its_range_is_refused_naming_it(field, value, pattern):
    with pytest.raises(ValueError, match=pattern):
        plumeseek.EnvConfig.preset("no_walls").replace(**{field: value})


def test_a_model_of_its_own_for_the_infotaxis_searchers():
    world = plumeseek.EnvConfig.preset("no_walls")
    right = evaluate("space_aware_infotaxis", world, episodes=200)
    wrong = evaluate("space_aware_infotaxis", world, episodes=200, model=world.replace(a_s=8.0))
    assert right.success_rate == 1.0 and wrong.steps_mean > right.steps_mean + 1.0
    same = evaluate("space_aware_infotaxis", world, episodes=200, model=world)
    np.testing.assert_array_equal(same.steps, right.steps)
    with pytest.raises(ValueError, match=r"walls must be height x width = 8 x 10"):
        evaluate("space_aware_infotaxis", world, episodes=5, model=world.replace(height=8))
