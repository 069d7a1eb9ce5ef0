"""The C++ baselines (random, greedy, oracle, infotaxis, space-aware infotaxis) and the infotaxis
posterior (SourceBelief), checked step by step against hand-made cases and numpy."""

import math

import numpy as np
import pytest

import plumeseek
from plumeseek import Env, EnvConfig, bfs_distances
from plumeseek._core import SourceBelief, make_policy, policy_seed
from plumeseek.evaluation import episode_seeds, evaluate

from cases import fixed_wall_maps

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
MOVES = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1)}


def moved(cell, action):
    dr, dc = MOVES[action]
    return cell[0] + dr, cell[1] + dc


def is_free(walls, cell):
    r, c = cell
    return 0 <= r < walls.shape[0] and 0 <= c < walls.shape[1] and not walls[r, c]


def manhattan(a, b):
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def legal_actions(env):
    walls = env.walls
    return [a for a in range(4) if is_free(walls, moved(env.position, a))]


def start_episode(env, policy, seed):
    env.reset(int(seed))
    policy.begin_episode(env, policy_seed(int(seed)))


def play(env, policy, seed, on_step=None):
    """One episode step by step; returns (actions, positions, reward, success, terminated)."""
    start_episode(env, policy, seed)
    actions, positions, total = [], [env.position], 0.0
    while True:
        action = policy.act(env)
        if on_step is not None:
            on_step(env, action)
        reward, terminated, truncated, success = env.step(action)
        actions.append(action)
        positions.append(env.position)
        total += reward
        if terminated or truncated:
            return actions, positions, total, success, terminated


def layout(config, seed):
    env = Env(config)
    env.reset(int(seed))
    return env.start, env.source, env.walls


def zero_plume(config):
    """a_s = 0: every expected reading is 0, so every reading is 0."""
    return config.replace(a_s=0.0)


# --------------------------------------------------------------------------------------------- oracle

ORACLE_CONFIGS = [
    ("all_random", EnvConfig.preset("all_random")),
    ("no_walls", EnvConfig.preset("no_walls")),
    ("fixed_start", EnvConfig.preset("fixed_start")),
    ("grid_7x13", EnvConfig(height=7, width=13, wall_segments_min=2, wall_segments_max=5, wall_length_min=1, wall_length_max=6)),
    ("dense_walls", EnvConfig(wall_segments_min=4, wall_segments_max=8, wall_length_max=8)),
]
ORACLE_CONFIGS += [
    (f"fixed_{name}", EnvConfig(wall_mode="fixed", fixed_walls=walls)) for name, walls in fixed_wall_maps().items()
]


@pytest.mark.parametrize("name,config", ORACLE_CONFIGS, ids=[n for n, _ in ORACLE_CONFIGS])
def test_oracle_follows_a_bfs_shortest_path(name, config):
    env, oracle = Env(config), make_policy("oracle")
    for seed in range(60):
        actions, positions, reward, success, terminated = play(env, oracle, seed)
        distance = bfs_distances(env.walls, env.start)[env.source]
        assert success and terminated, (name, seed)
        assert len(actions) == env.steps == distance - 1, (name, seed)
        # every move is legal and one BFS step closer to the source
        to_source = bfs_distances(env.walls, env.source)
        for before, after in zip(positions, positions[1:]):
            assert is_free(env.walls, after)
            assert to_source[after] == to_source[before] - 1
        assert manhattan(positions[-1], env.source) == 1
        assert reward == 20.0 - 0.5 * (len(actions) - 1)


@pytest.mark.parametrize("preset", plumeseek.PRESETS)
def test_oracle_through_evaluate(preset):
    config = EnvConfig.preset(preset)
    result = evaluate("oracle", preset, episodes=300, seed=4)
    assert result.success_rate == 1.0 and result.crash_rate == 0.0
    expected = []
    for seed in episode_seeds(4, 300):
        start, source, walls = layout(config, seed)
        expected.append(bfs_distances(walls, start)[source] - 1)
    np.testing.assert_array_equal(result.steps, expected)
    np.testing.assert_array_equal(result.rewards, 20.0 - 0.5 * (result.steps - 1))


def test_oracle_act_before_begin_episode_raises_instead_of_crashing():
    env = Env(EnvConfig.preset("no_walls"))
    env.reset(1)
    with pytest.raises(RuntimeError, match="begin_episode"):
        make_policy("oracle").act(env)


# --------------------------------------------------------------------------------------------- greedy


def expected_tie_path(walls, start, source, episode_length=100):
    """The default greedy with all readings 0: the first legal move in order up, down, left, right."""
    pos, actions = start, []
    while True:
        action = next(a for a in range(4) if is_free(walls, moved(pos, a)))
        actions.append(action)
        pos = moved(pos, action)
        if manhattan(pos, source) <= 1:
            return actions, True
        if len(actions) == episode_length:
            return actions, False


def test_greedy_ties_take_the_first_legal_action_and_go_back_and_forth():
    config = zero_plume(EnvConfig.preset("no_walls").replace(start_mode="fixed", start_row=5, start_col=5))
    env, greedy = Env(config), make_policy("greedy")
    back_and_forth = 0
    for seed in range(40):
        actions, positions, _, success, _ = play(env, greedy, seed)
        assert env.last_reading == 0
        expected, expected_success = expected_tie_path(env.walls, env.start, env.source)
        assert actions == expected, seed
        assert success == expected_success
        if not success:
            # up to the top edge, then down/up between rows 1 and 0 until the episode runs out
            assert actions == [UP] * 5 + [DOWN, UP] * 47 + [DOWN]
            assert {p[1] for p in positions} == {5} and {p[0] for p in positions[5:]} == {0, 1}
            back_and_forth += 1
    assert back_and_forth >= 10  # most sources are away from column 5


@pytest.mark.parametrize("blocked,first", [([(4, 5)], DOWN), ([(4, 5), (6, 5)], LEFT), ([(4, 5), (6, 5), (5, 4)], RIGHT)])
def test_greedy_skips_walled_moves(blocked, first):
    walls = np.zeros((10, 10), bool)
    for cell in blocked:
        walls[cell] = True
    config = zero_plume(EnvConfig(wall_mode="fixed", fixed_walls=walls, start_mode="fixed", start_row=5, start_col=5))
    env, greedy = Env(config), make_policy("greedy")
    for seed in range(20):
        actions, _, _, _, terminated_by = play(env, greedy, seed)
        assert actions[0] == first
        assert actions == expected_tie_path(env.walls, env.start, env.source)[0]
    if first == DOWN:  # wall above: down, then back up to the start, and so on
        start_episode(env, greedy, 0)
        seen = []
        for _ in range(6):
            a = greedy.act(env)
            seen.append(a)
            env.step(a)
            if env.done:
                break
        assert seen[:2] == [DOWN, UP]


def test_greedy_random_ties_vary_and_stay_legal():
    config = zero_plume(EnvConfig.preset("no_walls").replace(start_mode="fixed", start_row=5, start_col=5))
    env = Env(config)
    first_actions, counts = [], np.zeros(4, int)
    for seed in range(200):
        greedy = make_policy("greedy", greedy_random_ties=True)
        start_episode(env, greedy, seed)
        a = greedy.act(env)
        first_actions.append(a)
        for _ in range(30):
            assert a in legal_actions(env)
            counts[a] += 1
            _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                break
            a = greedy.act(env)
    freq = np.bincount(first_actions, minlength=4) / len(first_actions)
    assert np.all(freq > 0.15), freq  # uniform over the 4 tied moves from the centre
    assert np.all(counts > 0.15 * counts.sum()), counts
    result = evaluate("greedy", config, episodes=200, greedy_random_ties=True)
    assert result.crash_rate == 0.0
    default = evaluate("greedy", config, episodes=200)
    assert not np.array_equal(result.steps, default.steps)


def test_greedy_never_crashes():
    for preset in plumeseek.PRESETS:
        result = evaluate("greedy", preset, episodes=300)
        assert result.crash_rate == 0.0
        assert np.all(result.successes | (result.steps == 100))


# --------------------------------------------------------------------------------------------- random


def test_random_walk_crashes_and_uses_every_action():
    config = EnvConfig.preset("all_random")
    env, policy = Env(config), make_policy("random")
    counts = np.zeros(4, int)
    off_grid = into_wall = successes = 0
    for seed in episode_seeds(0, 400):
        actions, positions, _, success, terminated = play(env, policy, seed)
        counts += np.bincount(actions, minlength=4)
        successes += success
        if terminated and not success:
            target = moved(positions[-1], actions[-1])
            assert positions[-1] == positions[-2]  # a crash leaves the robot where it was
            r, c = target
            if 0 <= r < 10 and 0 <= c < 10:
                assert env.walls[target]
                into_wall += 1
            else:
                off_grid += 1
    assert off_grid > 100 and into_wall > 10
    freq = counts / counts.sum()
    assert np.all(np.abs(freq - 0.25) < 0.03), freq
    assert off_grid + into_wall > 0.7 * 400


def test_random_walk_statistics():
    for preset in plumeseek.PRESETS:
        result = evaluate("random", preset, episodes=1000)
        assert result.crash_rate > 0.6, preset
        assert result.success_rate + result.crash_rate <= 1.0
        assert result.steps_mean < 30, preset


# ------------------------------------------------------------------------------------------ infotaxis


def poisson_pmf(k, lam):
    lam = np.asarray(lam, float)
    out = np.where(lam > 0, np.exp(k * np.log(np.where(lam > 0, lam, 1.0)) - lam - math.lgamma(k + 1)), 0.0)
    return np.where(lam > 0, out, 1.0 if k == 0 else 0.0)


def distance_grid(shape, cell):
    rows, cols = np.indices(shape)
    return np.abs(rows - cell[0]) + np.abs(cols - cell[1])


def reference_scores(belief, lam, cell, success_distance=1, walls=None):
    """score_move in numpy: expected entropy and space-aware score of moving to `cell`; D is the
    walking distance around `walls` (Manhattan without)."""
    d = distance_grid(belief.shape, cell)
    p_found = belief[d <= success_distance].sum()
    live = (belief > 0) & (d > success_distance)
    walk = d if walls is None or not walls.any() else bfs_distances(walls, cell)
    assert np.all(walk[live] >= 0)
    b, lam_live, dist = belief[live], lam[live], walk[live]
    entropy = space_aware = 0.0
    k_max = int(lam_live.max(initial=0.0) + 12 * math.sqrt(lam_live.max(initial=0.0)) + 40)
    for k in range(k_max):
        w = b * poisson_pmf(k, lam_live)
        p_k = w.sum()
        if p_k <= 0:
            continue
        q = w[w > 0] / p_k
        h = max(0.0, float(-(q * np.log2(q)).sum()))
        mean_d = float((w * dist).sum() / p_k)
        entropy += p_k * h
        space_aware += p_k * math.log2(mean_d + 2 ** (h - 1) - 0.5)
    return entropy, space_aware, p_found


def check_belief(env, belief, visited):
    """The invariants of the posterior at any point of an episode."""
    p = belief.probabilities
    walls = env.walls
    assert p.shape == walls.shape
    assert np.all(p >= 0) and abs(p.sum() - 1.0) < 1e-12
    assert np.all(p[walls] == 0)
    assert np.all(p[distance_grid(p.shape, env.start) < env.config.min_start_distance] == 0)
    assert np.all(p[bfs_distances(walls, env.start) < 0] == 0)
    for cell in visited:
        assert np.all(p[distance_grid(p.shape, cell) <= 1] == 0), cell
    assert p[env.source] > 0  # the true source is never ruled out while the search goes on


def belief_on(config: EnvConfig, seed: int = 0, probabilities: dict | None = None):
    """A reset Env and its SourceBelief; probabilities {cell: weight} replaces the posterior."""
    env, belief = Env(config), SourceBelief()
    env.reset(seed)
    belief.reset(env)
    if probabilities is not None:
        belief.set_probabilities(posterior(probabilities))
    return env, belief


def posterior(weights: dict) -> np.ndarray:
    p = np.zeros((10, 10))
    for cell, weight in weights.items():
        p[cell] = weight
    return p


def test_prior_is_uniform_over_reachable_cells_far_enough_from_the_start():
    walls = np.zeros((10, 10), bool)
    walls[1:4, 6:9] = True
    walls[2, 7] = False  # a free cell closed in by walls
    walls[7, :6] = True
    config = EnvConfig(wall_mode="fixed", fixed_walls=walls)
    env, belief = Env(config), SourceBelief()
    for seed in range(30):
        env.reset(seed)
        belief.reset(env)
        p = belief.probabilities
        candidates = (bfs_distances(walls, env.start) >= 0) & (distance_grid(walls.shape, env.start) >= 2)
        assert not candidates[2, 7]
        np.testing.assert_allclose(p, candidates / candidates.sum(), rtol=0, atol=1e-15)
        check_belief(env, belief, [])
        assert belief.entropy_bits() == pytest.approx(math.log2(candidates.sum()), abs=1e-12)


@pytest.mark.parametrize("preset", ["all_random", "no_walls"])
def test_lambda_at_matches_the_simulator_for_the_true_source(preset):
    env, belief = Env(EnvConfig.preset(preset)), SourceBelief()
    for seed in range(15):
        env.reset(seed)
        belief.reset(env)
        for r in range(10):
            for c in range(10):
                if not env.walls[r, c]:
                    assert belief.lambda_at(r, c)[env.source] == pytest.approx(env.expected_reading(r, c), rel=1e-12)


def test_observe_is_the_poisson_likelihood_update():
    env, belief = belief_on(EnvConfig.preset("all_random"), seed=7)
    rng = np.random.default_rng(3)
    free = np.argwhere(~env.walls)
    expected = belief.probabilities.copy()
    for k in [0, 2, 1, 5, 0, 3]:
        cell = tuple(int(x) for x in free[rng.integers(len(free))])
        lam = belief.lambda_at(*cell)
        assert np.all(lam[expected == 0] == 0)
        expected = expected * poisson_pmf(k, lam)
        expected[distance_grid(expected.shape, cell) <= 1] = 0
        expected /= expected.sum()
        belief.observe(cell[0], cell[1], k)
        np.testing.assert_allclose(belief.probabilities, expected, rtol=1e-10, atol=1e-15)
        assert abs(belief.probabilities.sum() - 1) < 1e-12


def test_score_move_on_hand_built_beliefs():
    config = EnvConfig.preset("no_walls")
    _, belief = belief_on(config, probabilities={(4, 7): 1.0})
    s = belief.score_move(4, 6)  # next to the only candidate: the move ends the search
    assert s == {"p_found": 1.0, "expected_entropy": 0.0, "expected_space_aware": 0.0}
    s = belief.score_move(2, 2)  # a known source: entropy 0 anyway, distance 7 -> log2(7 + 2^-1 - 1/2)
    assert s["p_found"] == 0 and s["expected_entropy"] == pytest.approx(0, abs=1e-12)
    assert s["expected_space_aware"] == pytest.approx(math.log2(7))

    # readings that reveal nothing (a_s = 0): the posterior stays 1/2, 1/2 -> 1 bit
    _, belief0 = belief_on(zero_plume(config), probabilities={(0, 0): 3.0, (9, 9): 3.0})  # normalised by set_probabilities
    np.testing.assert_allclose(belief0.probabilities, posterior({(0, 0): 0.5, (9, 9): 0.5}))
    assert belief0.entropy_bits() == pytest.approx(1.0)
    s = belief0.score_move(5, 5)
    assert s["p_found"] == 0
    assert s["expected_entropy"] == pytest.approx(1.0, abs=1e-12)
    assert s["expected_space_aware"] == pytest.approx(math.log2(9 + 0.5), abs=1e-12)  # D = (10 + 8) / 2
    s = belief0.score_move(1, 0)  # finds (0, 0) half the time, then (9, 9) is certain
    assert s["p_found"] == pytest.approx(0.5)
    assert s["expected_entropy"] == pytest.approx(0.0, abs=1e-12)
    assert s["expected_space_aware"] == pytest.approx(0.5 * math.log2(17))

    # the same split with a real plume: readings are informative, checked against numpy
    for cells in [((0, 0), (9, 9)), ((2, 8), (7, 1)), ((5, 8), (5, 2))]:
        belief.set_probabilities(posterior({cell: 0.5 for cell in cells}))
        for move in [(5, 5), (4, 4), (0, 1), (9, 8)]:
            s = belief.score_move(*move)
            e, sa, found = reference_scores(belief.probabilities, belief.lambda_at(*move), move)
            assert s["p_found"] == pytest.approx(found, abs=1e-15)
            assert s["expected_entropy"] == pytest.approx(e, rel=1e-9, abs=1e-12)
            assert s["expected_space_aware"] == pytest.approx(sa, rel=1e-9, abs=1e-12)
            if found == 0:
                assert s["expected_entropy"] <= 1.0 + 1e-12  # a reading never adds uncertainty on average


def test_score_move_matches_numpy_on_a_real_posterior():
    env, belief = Env(EnvConfig.preset("all_random")), SourceBelief()
    for seed in range(3):
        env.reset(seed)
        belief.reset(env)
        policy = make_policy("random")
        policy.begin_episode(env, 1)
        for _ in range(6):
            belief.observe(*env.position, env.last_reading)
            for a in legal_actions(env):
                move = moved(env.position, a)
                s = belief.score_move(*move)
                e, sa, found = reference_scores(belief.probabilities, belief.lambda_at(*move), move, walls=env.walls)
                assert s["p_found"] == pytest.approx(found, rel=1e-12, abs=1e-15)
                assert s["expected_entropy"] == pytest.approx(e, rel=1e-9)
                assert s["expected_space_aware"] == pytest.approx(sa, rel=1e-9)
            legal = legal_actions(env)
            _, terminated, truncated, _ = env.step(legal[seed % len(legal)])
            if terminated or truncated:
                break


def test_space_aware_distance_is_the_walk_around_the_walls():
    # a wall across column 5 with one gap at row 9: from (0, 4) the cell (0, 6) is 2 apart as the
    # crow flies but 20 moves away on foot
    walls = np.zeros((10, 10), bool)
    walls[:9, 5] = True
    config = zero_plume(EnvConfig(wall_mode="fixed", fixed_walls=walls, start_mode="fixed", start_row=0, start_col=0))
    _, belief = belief_on(config, probabilities={(0, 6): 1.0})
    assert bfs_distances(walls, (0, 4))[0, 6] == 20
    assert belief.score_move(0, 4)["expected_space_aware"] == pytest.approx(math.log2(20))  # H = 0: log2(D)
    belief.set_probabilities(posterior({(0, 6): 0.5, (4, 2): 0.5}))
    _, sa, _ = reference_scores(belief.probabilities, belief.lambda_at(0, 4), (0, 4), walls=walls)
    assert belief.score_move(0, 4)["expected_space_aware"] == pytest.approx(sa, rel=1e-12)
    assert sa == pytest.approx(math.log2((20 + 6) / 2 + 0.5))  # D = (20 + 6) / 2, H = 1 bit


def test_hand_built_belief_to_the_right_gives_a_move_right():
    _, belief = belief_on(zero_plume(EnvConfig.preset("no_walls")), probabilities={(5, 7): 0.5, (0, 0): 0.5})
    scores = {a: belief.score_move(*moved((5, 5), a)) for a in range(4)}
    entropy = [scores[a]["expected_entropy"] for a in range(4)]
    space_aware = [scores[a]["expected_space_aware"] for a in range(4)]
    assert int(np.argmin(entropy)) == RIGHT and int(np.argmin(space_aware)) == RIGHT
    np.testing.assert_allclose(entropy, [1, 1, 1, 0], atol=1e-12)
    # D after up (4, 5): (3 + 9) / 2; left (5, 4): (3 + 9) / 2; down (6, 5): (3 + 11) / 2; right: 11 half the time
    np.testing.assert_allclose(space_aware, [math.log2(6.5), math.log2(7.5), math.log2(6.5), 0.5 * math.log2(11)], atol=1e-12)


@pytest.mark.parametrize("name", ["infotaxis", "space_aware_infotaxis"])
def test_infotaxis_in_a_corridor_moves_toward_the_only_candidates(name):
    # a cross at (5, 1): three dead ends within Manhattan 1 of the start, every candidate to the right
    walls = np.ones((10, 10), bool)
    walls[5, :] = False
    walls[4, 1] = walls[6, 1] = False
    config = zero_plume(EnvConfig(wall_mode="fixed", fixed_walls=walls, start_mode="fixed", start_row=5, start_col=1))
    env, policy = Env(config), make_policy(name)
    for seed in range(20):
        actions, _, _, success, _ = play(env, policy, seed)
        if name == "infotaxis" and env.source == (5, 9):
            # At (5, 7) the only candidate left is (5, 9): the posterior is certain, every move
            # scores entropy 0, and plain infotaxis (indifferent between them) takes the first
            # legal one, left. Up to there it must have gone right.
            assert actions[:6] == [RIGHT] * 6, seed
            continue
        assert success and actions == [RIGHT] * (env.source[1] - 2), (seed, env.source)


@pytest.mark.parametrize("name", ["infotaxis", "space_aware_infotaxis"])
@pytest.mark.parametrize("preset", ["all_random", "no_walls"])
def test_infotaxis_policy_minimises_its_score_over_a_mirrored_belief(name, preset):
    env, policy = Env(EnvConfig.preset(preset)), make_policy(name)
    key = "expected_space_aware" if name == "space_aware_infotaxis" else "expected_entropy"
    for seed in episode_seeds(1, 6):
        start_episode(env, policy, seed)
        belief = SourceBelief()
        belief.reset(env)
        visited = []
        while True:
            belief.observe(*env.position, env.last_reading)
            visited.append(env.position)
            check_belief(env, belief, visited)
            legal = legal_actions(env)
            scores = [belief.score_move(*moved(env.position, a))[key] for a in legal]
            expected = legal[int(np.argmin(scores))]
            action = policy.act(env)
            assert action == expected
            _, terminated, truncated, success = env.step(action)
            assert not (terminated and not success)  # never into a wall or off the grid
            if terminated or truncated:
                break


def test_both_infotaxis_variants_beat_greedy():
    greedy = evaluate("greedy", "all_random", episodes=200, seed=0)
    for name in ["infotaxis", "space_aware_infotaxis"]:
        result = evaluate(name, "all_random", episodes=200, seed=0)
        assert result.crash_rate == 0.0
        assert result.success_rate > greedy.success_rate + 0.2, (name, result.success_rate, greedy.success_rate)
        assert result.steps_mean < greedy.steps_mean


def test_source_belief_bad_input():
    belief = SourceBelief()
    with pytest.raises(RuntimeError, match="reset"):
        belief.lambda_at(0, 0)
    env = Env(EnvConfig.preset("no_walls"))
    env.reset(0)
    belief.reset(env)
    with pytest.raises(ValueError, match=r"\(10, 3\)"):
        belief.lambda_at(10, 3)
    with pytest.raises(ValueError, match="100 entries, got 99"):
        belief.set_probabilities(np.ones(99))
    with pytest.raises(ValueError, match=">= 0"):
        belief.set_probabilities(-np.ones((10, 10)))
    with pytest.raises(ValueError, match="positive sum"):
        belief.set_probabilities(np.zeros((10, 10)))
    with pytest.raises(ValueError, match="unknown policy 'nope'"):
        make_policy("nope")


def test_greedy_move_from_a_robots_neighbour_readings():
    walls = np.zeros((5, 5), np.uint8)
    walls[1, 2] = 1
    assert plumeseek._core.greedy_move(walls, (2, 2), [float("nan"), 1, 3, 2]) == 2  # up is a wall: ignored
    assert plumeseek._core.greedy_move(walls, (2, 2), [0, 4, 4, 4]) == 1  # ties: the first move
    with pytest.raises(ValueError, match=r"readings\[1\].*got -1"):
        plumeseek._core.greedy_move(walls, (2, 2), [0, -1, 0, 0])
    with pytest.raises(ValueError, match=r"position \(1, 2\) is off the map or on a wall"):
        plumeseek._core.greedy_move(walls, (1, 2), [0, 0, 0, 0])


@pytest.mark.parametrize("preset", ["all_random", "room", "warehouse"])
def test_score_move_is_the_same_with_one_hypothesis_and_two_copies_of_it(preset):
    """One hypothesis takes score_move's running sums (no logarithm per cell and reading); two
    equal hypotheses split every cell into two pairs and take the per-cell logarithms. Along
    searches at the paper's size and a site's, both give the same scores."""
    env = Env(EnvConfig.preset(preset))
    one, two = SourceBelief(), SourceBelief()
    scored = 0
    for seed in range(4):
        env.reset(plumeseek.stream_episode_seed("test", 0, seed))
        one.reset(env)
        two.reset(env, hypotheses=[(1.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
        player = make_policy("space_aware_infotaxis")
        player.begin_episode(env, policy_seed(env.episode_seed))
        while not env.done and env.steps < 60:
            for belief in (one, two):
                belief.observe(*env.position, env.last_reading)
            row, col = env.position
            for move in ((row - 1, col), (row + 1, col), (row, col - 1), (row, col + 1)):
                if 0 <= move[0] < env.config.height and 0 <= move[1] < env.config.width and not env.walls[move]:
                    a, b = one.score_move(*move), two.score_move(*move)
                    for key in a:
                        assert a[key] == pytest.approx(b[key], rel=1e-11, abs=1e-12), (key, seed, env.steps)
                    scored += 1
            env.step(player.act(env))
    assert scored > 150


def planned_walk_reference(belief, walls, position, success_distance, length, beam=None, weight=0.0):
    """BlindSweep's and BlindWalk's programme written again with numpy: the moves of the walk of
    `length` moves of least S_1 + ... + S_length (S_j the chance of no reading above 0 and no source
    found on its first j cells) plus `weight` times the expected walking distance from where the
    first event comes to the source, of the walks kept best per end cell at each length and, with
    `beam`, only that many of the cheapest."""
    rows, cols = (index.ravel() for index in np.indices(walls.shape))
    silent, tracking = {}, {}

    def silent_at(cell):
        if cell not in silent:
            far = np.abs(rows - cell[0]) + np.abs(cols - cell[1]) > success_distance
            silent[cell] = np.exp(-np.asarray(belief.lambda_at(*cell)).ravel()) * far
        return silent[cell]

    def tracking_at(cell):
        if cell not in tracking:
            distance = np.maximum(np.asarray(bfs_distances(walls, cell)).ravel(), 0)
            tracking[cell] = (1.0 - silent_at(cell)) * distance
        return tracking[cell]

    walks = [((position,), (), 0.0, belief.probabilities.ravel())]
    for _ in range(length):
        children = []
        for cells, moves, cost, survival in walks:
            for action in range(4):
                cell = moved(cells[-1], action)
                if is_free(walls, cell):
                    grown = survival * silent_at(cell)
                    tracked = weight * (survival @ tracking_at(cell)) if weight else 0.0
                    children.append((cells + (cell,), moves + (action,), cost + grown.sum() + tracked, grown))
        kept = {}
        for child in sorted(children, key=lambda walk: walk[2]):
            kept.setdefault(child[0][-1], child)
        walks = list(kept.values())[:beam]
    return list(walks[0][1])


@pytest.mark.parametrize("preset", ["all_random", "room"])
def test_the_sweep_plans_its_blind_moves_as_a_numpy_rewrite_does(preset):
    env, policy = Env(EnvConfig.preset(preset)), make_policy("sweep_infotaxis")
    compared = differs_from_space_aware = 0
    for seed in episode_seeds(3, 4):
        start_episode(env, policy, seed)
        belief = SourceBelief()
        belief.reset(env)
        met = False
        while not env.done:
            belief.observe(*env.position, env.last_reading)
            met = met or env.last_reading > 0
            action = policy.act(env)
            if not met:
                assert action == planned_walk_reference(belief, env.walls, env.position, env.config.success_distance, 10)[0]
                scores = {a: belief.score_move(*moved(env.position, a))["expected_space_aware"] for a in legal_actions(env)}
                differs_from_space_aware += action != min(scores, key=scores.get)
                compared += 1
            env.step(action)
    assert compared >= 25 and differs_from_space_aware >= 4, (compared, differs_from_space_aware)


def test_the_walk_follows_its_plan_as_a_numpy_rewrite_plans_it():
    """On an open 24 x 24 map (576 cells, so the beam of 400 binds), every blind move of a search
    is the next move of the walk planned at its start, until the walk is used up."""
    config = EnvConfig.preset("no_walls").at_size(24, 24, 0.5)
    env, policy = Env(config), make_policy("walk_infotaxis")
    compared = 0
    for seed in episode_seeds(5, 8):
        start_episode(env, policy, seed)
        belief = SourceBelief()
        belief.reset(env)
        belief.observe(*env.position, env.last_reading)
        planned = planned_walk_reference(belief, env.walls, env.position, config.success_distance, 100, beam=400, weight=0.5)
        for expected in planned:
            if env.done or env.last_reading > 0:
                break
            assert policy.act(env) == expected, (seed, env.steps)
            compared += 1
            env.step(expected)
    assert compared >= 40, compared


def test_the_sweep_over_two_copies_of_one_hypothesis_plays_as_over_one():
    """Two equal hypotheses split every cell's chance into two pairs; the walks' waits, and so the moves, stay."""
    seeds = episode_seeds(4, 12)
    one = plumeseek._core.evaluate_baseline("sweep_infotaxis", EnvConfig.preset("all_random"), seeds)
    two = plumeseek._core.evaluate_baseline(
        "sweep_infotaxis", EnvConfig.preset("all_random"), seeds, hypotheses=[(1.0, 0.0, 0.0), (1.0, 0.0, 0.0)]
    )
    np.testing.assert_array_equal(one["steps"], two["steps"])
    np.testing.assert_array_equal(one["success"], two["success"])
