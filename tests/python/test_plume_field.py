"""The C++ expected-reading field (Eq. 4-7) against the independent numpy reference, and the
Poisson readings (Eq. 8) against lambda."""

import math

import numpy as np
import pytest

import numpy_reference as ref
import plumeseek
from cases import field_configs

TOL = 1e-9
CONFIGS = field_configs()


# ---------------------------------------------------------------------------------------------
# The reference itself: hand-computed values and two independent clippers agreeing.
# ---------------------------------------------------------------------------------------------


def test_reference_hand_values():
    walls = np.zeros((10, 10), bool)
    p = dict(a_w=1.0, a_d=0.4, a_c=0.01, a_r=1.5, a_s=1.0)
    lam = ref.expected_field(walls, (5, 5), 0.0, **p)  # wind toward east (+col)
    # (5, 7): x = 2, y = 0: r_x = 0.96, r_y = 1, r_m = 1 / (1.5 * 5)
    assert lam[5, 7] == pytest.approx(0.96 + 1 / 7.5, abs=1e-15)
    # (5, 3): upwind, x = -2: only r_m
    assert lam[5, 3] == pytest.approx(1 / 7.5, abs=1e-15)
    # (4, 8): x = 3, y = 1 (north): r_x = 0.91, width 2.2
    expected = 0.91 * math.exp(-2 * (1 / 2.2) ** 2) + 1 / (1.5 * 11)
    assert lam[4, 8] == pytest.approx(expected, abs=1e-15)
    # Wind toward north (pi/2): (3, 5) is 2 cells downwind.
    lam = ref.expected_field(walls, (5, 5), math.pi / 2, **p)
    assert lam[3, 5] == pytest.approx(0.96 + 1 / 7.5, abs=1e-12)
    assert lam[7, 5] == pytest.approx(1 / 7.5, abs=1e-12)
    # Source cell: x = y = 0, r_x = r_y = 1, r_m = 1 / 1.5
    assert lam[5, 5] == pytest.approx(1 + 1 / 1.5, abs=1e-15)
    # Beyond a_c^(-1/2) = 10 cells downwind r_x is 0.
    big = np.zeros((3, 30), bool)
    lam = ref.expected_field(big, (1, 0), 0.0, **p)
    assert lam[1, 10] == pytest.approx(1 / (1.5 * 101), abs=1e-15)
    assert lam[1, 11] == pytest.approx(1 / (1.5 * 122), abs=1e-15)


def test_reference_wall_indicators_by_hand():
    walls = np.zeros((5, 7), bool)
    walls[1:4, 3] = True  # a vertical bar east of the source
    source = (2, 1)
    a_b = ref.airflow_field(walls, source)
    # Straight through the bar, or clipping its top cell (1, 3):
    for cell in [(2, 4), (2, 5), (1, 4), (0, 4), (0, 5), (1, 5), (2, 6), (4, 6)]:
        assert not a_b[cell], cell
    # (0, 3) and (4, 3): the segment passes the bar's corner point (0.5, 2.5) / (3.5, 2.5) only.
    for cell in [(0, 3), (4, 3), (2, 2), (2, 0), (0, 0), (4, 0)]:
        assert a_b[cell], cell
    a_o = ref.around_edge_field(walls, a_b)
    assert a_o[0, 4]  # free neighbour (0, 3) has airflow
    assert not a_o[1, 4] and not a_o[2, 5] and not a_o[0, 3]
    lam = ref.expected_field(walls, source, 0.0, 1.0, 0.4, 0.01, 1.5, 1.0)  # wind toward east
    assert lam[1, 3] == 0.0 and lam[2, 3] == 0.0
    # (2, 5): x = 4, y = 0, blocked, no way around: r_m only.
    assert lam[2, 5] == pytest.approx(1 / (1.5 * 17), abs=1e-15)
    # (0, 4): x = 3, y = 2, blocked but around the edge: r_x / 2 + r_m.
    assert lam[0, 4] == pytest.approx((1 - 0.09) / 2 + 1 / (1.5 * 14), abs=1e-15)
    # (0, 3): x = 2, y = 2, direct airflow.
    assert lam[0, 3] == pytest.approx(0.96 * math.exp(-2 * (2 / 1.8) ** 2) + 1 / (1.5 * 9), abs=1e-15)


def test_reference_corner_grazing():
    walls = np.zeros((4, 4), bool)
    walls[1, 1] = walls[2, 2] = True
    # (2, 1) -> (1, 2) passes exactly through the corner (1.5, 1.5) shared by both walls.
    assert ref.airflow(walls, (2, 1), [(1, 2)])[0]
    assert not ref.airflow(walls, (0, 0), [(3, 3)])[0]
    assert not ref.segment_enters_cell_fraction((2, 1), (1, 2), (1, 1))
    assert ref.segment_enters_cell_fraction((0, 0), (3, 3), (1, 1))
    # (0, 0) -> (2, 1) crosses the edge between (1, 0) and (1, 1) at (1, 0.5): enters both.
    assert ref.segment_enters_cell_fraction((0, 0), (2, 1), (1, 1))
    assert ref.segment_enters_cell_fraction((0, 0), (2, 1), (1, 0))
    assert not ref.airflow(walls, (0, 0), [(2, 1)])[0]
    # (0, 0) -> (0, 3) runs along row 0 only: the walls below it are not entered.
    assert ref.airflow(walls, (0, 0), [(0, 3)])[0]
    assert not ref.segment_enters_cell_fraction((0, 0), (0, 3), (1, 1))
    # (3, 0) -> (0, 3): the anti-diagonal passes only corner points of (1, 1) and (2, 2).
    assert ref.airflow(walls, (3, 0), [(0, 3)])[0]


def test_vectorised_clipping_matches_fraction_clipping(rng):
    for _ in range(40):
        h, w = rng.integers(2, 9, size=2)
        a = (int(rng.integers(h)), int(rng.integers(w)))
        targets = np.argwhere(np.ones((h, w), bool))
        cells = np.argwhere(np.ones((h, w), bool))
        fast = ref.segments_enter_cells(a, targets, cells)
        slow = np.array([[ref.segment_enters_cell_fraction(a, tuple(t), tuple(c)) for c in cells] for t in targets])
        np.testing.assert_array_equal(fast, slow)


def test_segment_blocked_matches_reference(rng):
    """plumeseek.segment_blocked (the C++ DDA) against exact clipping, on dense random maps."""
    for _ in range(60):
        h, w = rng.integers(3, 12, size=2)
        walls = rng.random((h, w)) < rng.uniform(0.1, 0.5)
        a = (int(rng.integers(h)), int(rng.integers(w)))
        targets = np.argwhere(np.ones((h, w), bool))
        expected = ~ref.airflow(walls, a, targets)
        got = np.array([plumeseek.segment_blocked(walls, a, tuple(map(int, t))) for t in targets])
        np.testing.assert_array_equal(got, expected, err_msg=f"walls\n{walls.astype(int)}\nfrom {a}")


# ---------------------------------------------------------------------------------------------
# The C++ field against the reference.
# ---------------------------------------------------------------------------------------------


def _episodes(config, count, first_seed=0):
    env = plumeseek.Env(config)
    for seed in range(first_seed, first_seed + count):
        env.reset(seed)
        yield seed, env


@pytest.mark.parametrize("name,config", CONFIGS, ids=[n for n, _ in CONFIGS])
def test_field_matches_reference(name, config):
    count = 300 if name in plumeseek.PRESETS else 100 if config.height * config.width <= 2000 else 15
    worst = 0.0
    walls_seen = 0
    for seed, env in _episodes(config, count, first_seed=1000):
        walls = env.walls
        walls_seen += walls.any()
        lam = env.expected_reading_field()
        assert lam.shape == (config.height, config.width) and lam.dtype == np.float64
        expected = ref.expected_field_for(env.config, walls, env.source, env.wind_angle)
        diff = float(np.max(np.abs(lam - expected)))
        assert diff <= TOL, f"{name} seed {seed}: max |C++ - numpy| = {diff}"
        worst = max(worst, diff)
        assert np.all(lam[walls] == 0.0)
        assert np.all(lam[~walls] > 0.0) or config.a_s == 0.0
    if config.wall_mode != "none" and name != "grid_3x3":
        assert walls_seen > 0


def test_field_cells_queried_one_by_one_match_reference():
    """The lazy per-cell path (the one episodes use) agrees with the whole-field path."""
    rng = np.random.default_rng(7)
    config = plumeseek.EnvConfig(height=9, width=11, wall_segments_min=2, wall_segments_max=4)
    for _seed, env in _episodes(config, 60):
        expected = ref.expected_field_for(config, env.walls, env.source, env.wind_angle)
        cells = rng.permutation(np.argwhere(np.ones((9, 11), bool)))[:40]
        for r, c in cells:
            assert abs(env.expected_reading(int(r), int(c)) - expected[r, c]) <= TOL
        np.testing.assert_allclose(env.expected_reading_field(), expected, rtol=0, atol=TOL)


def test_field_stays_put_during_an_episode_and_changes_with_it():
    env = plumeseek.Env(plumeseek.EnvConfig.preset("all_random"))
    env.reset(3)
    first = env.expected_reading_field()
    for action in (0, 1, 0, 1):
        if env.done:
            break
        env.step(action)
    np.testing.assert_array_equal(env.expected_reading_field(), first)
    env.reset(4)
    expected = ref.expected_field_for(env.config, env.walls, env.source, env.wind_angle)
    np.testing.assert_allclose(env.expected_reading_field(), expected, rtol=0, atol=TOL)


def test_gym_field_helpers():
    env = plumeseek.GasSourceEnv("all_random")
    env.reset(seed=11)
    core = env.core
    expected = ref.expected_field_for(env.config, env.wall_map(), core.source, core.wind_angle)
    np.testing.assert_allclose(env.expected_reading_field(), expected, rtol=0, atol=TOL)
    np.testing.assert_array_equal(env.wall_map(), core.walls)
    assert env.wall_map().dtype == bool


def test_numpy_env_lazy_lambda_matches_its_field():
    nenv = ref.NumpyEnv("all_random", seed=5)
    for _ in range(30):
        nenv.reset()
        field = nenv.expected_reading_field()
        for r in range(nenv.height):
            for c in range(nenv.width):
                assert abs(nenv.expected_reading((r, c)) - field[r, c]) <= 1e-12


# ---------------------------------------------------------------------------------------------
# Readings: C ~ Poisson(lambda), afresh at every visit.
# ---------------------------------------------------------------------------------------------


def _collect_readings(config, episodes, steps, seed):
    """(lambda, C) at the start cell of each episode and at every cell entered afterwards."""
    rng = np.random.default_rng(seed)
    env = plumeseek.Env(config)
    lams, counts = [], []
    for episode in range(episodes):
        env.reset(episode + 100_000 * seed)
        for t in range(steps + 1):
            if t:
                if env.done:
                    break
                _, terminated, _, success = env.step(int(rng.integers(4)))
                if terminated and not success:
                    break  # a crash reads nothing
            r, c = env.position
            assert env.last_reading == env.obs[1, r, c]
            lams.append(env.expected_reading(r, c))
            counts.append(float(env.obs[1, r, c]))
    return np.array(lams), np.array(counts)


def _assert_poisson(lams, counts, label, sigmas=5.0):
    n = len(lams)
    assert n >= 2000, f"{label}: only {n} readings"
    assert np.all(counts == np.round(counts)) and np.all(counts >= 0)
    # Mean: sum(C - lambda) ~ N(0, sum lambda).
    z_mean = np.sum(counts - lams) / math.sqrt(np.sum(lams))
    # Variance: E (C - lambda)^2 = lambda, Var (C - lambda)^2 = lambda + 2 lambda^2.
    sq = (counts - lams) ** 2
    z_var = np.sum(sq - lams) / math.sqrt(np.sum(lams + 2 * lams**2))
    # Zeros: P(C = 0) = exp(-lambda).
    p0 = np.exp(-lams)
    z_zero = np.sum((counts == 0) - p0) / math.sqrt(np.sum(p0 * (1 - p0)))
    for what, z in (("mean", z_mean), ("variance", z_var), ("P(C=0)", z_zero)):
        assert abs(z) < sigmas, f"{label}: {what} off by {z:.2f} sigma over {n} readings"


@pytest.mark.parametrize("preset", plumeseek.PRESETS)
def test_start_cell_reading_is_poisson(preset):
    """Channel 1 at the start cell right after reset, over many episode seeds."""
    config = plumeseek.EnvConfig.preset(preset)
    env = plumeseek.Env(config)
    lams, counts = [], []
    for seed in range(20_000):
        env.reset(seed)
        r, c = env.start
        lams.append(env.expected_reading(r, c))
        counts.append(float(env.obs[1, r, c]))
        assert env.last_reading == counts[-1]
    _assert_poisson(np.array(lams), np.array(counts), preset)


@pytest.mark.parametrize("a_s", [1.0, 8.0, 40.0])
def test_readings_along_trajectories_are_poisson(a_s):
    """Readings at every visited cell, revisits included; a_s = 40 puts many cells above
    lambda = 10 (the other sampler branch)."""
    config = plumeseek.EnvConfig(a_s=a_s)
    lams, counts = _collect_readings(config, episodes=3000, steps=12, seed=int(a_s))
    _assert_poisson(lams, counts, f"a_s={a_s}")
    # Per lambda band, standardized residuals (C - lambda) / sqrt(lambda): mean ~0, variance ~1.
    for lo, hi in ((0.0, 1.0), (1.0, 10.0), (10.0, np.inf)):
        band = (lams >= lo) & (lams < hi)
        if band.sum() < 2000:
            continue
        _assert_poisson(lams[band], counts[band], f"a_s={a_s}, lambda in [{lo}, {hi})")
        if lo >= 1.0:
            z = (counts[band] - lams[band]) / np.sqrt(lams[band])
            n = band.sum()
            assert abs(z.mean()) < 5 / math.sqrt(n)
            assert abs(z.var() - 1.0) < 5 * math.sqrt(3.0 / n)
    if a_s == 40.0:
        assert np.sum(lams >= 10.0) >= 2000


def test_readings_are_drawn_afresh_at_each_visit():
    """Going back and forth next to a strong source gives different readings at the same cell,
    and the reading stream is fixed by the episode seed."""
    config = plumeseek.EnvConfig(wall_mode="none", a_s=30.0, success_distance=0, min_start_distance=1, episode_length=100)
    env = plumeseek.Env(config)
    for seed in range(50):
        env.reset(seed)
        r, c = env.position
        moves = (3, 2) if c + 1 < config.width else (2, 3)
        target = (r, c + (1 if moves[0] == 3 else -1))
        if env.source in (target, (r, c)):
            continue
        readings = [env.last_reading]
        for i in range(20):
            env.step(moves[i % 2])
            if env.position == (r, c):
                readings.append(env.last_reading)
        assert len(readings) == 11
        lam = env.expected_reading(r, c)
        if lam > 3.0:
            assert len(set(readings)) > 1
        env.reset(seed)
        again = [env.last_reading]
        for i in range(20):
            env.step(moves[i % 2])
            if env.position == (r, c):
                again.append(env.last_reading)
        assert again == readings
