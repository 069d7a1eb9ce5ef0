"""The belief observation: the simulator's belief channel, the torch-free BeliefTracker that a
robot runs instead, and a belief policy end to end (train, export, evaluate, run on a robot)."""

import dataclasses

import numpy as np
import pytest

import plumeseek
from plumeseek import EnvConfig, Env, ReadingSearcher, VecEnv
from plumeseek._core import make_policy, policy_seed
from plumeseek.evaluation import evaluate
from plumeseek.export import export_onnx
from plumeseek.model import DRQN
from plumeseek.policy_files import load_policy, save_policy
from plumeseek.train import recipe_config
from plumeseek_runtime import BeliefTracker, OnnxPolicy
from plumeseek_runtime.belief import SightLines, bfs_distances, offset_index

from cases import export_random_policy


def recorded_steps(config: EnvConfig, episodes: int, policy: str = "space_aware_infotaxis"):
    """Per step of `episodes` test episodes played by `policy`: the env (after the reading), the
    C++ posterior of a ReadingSearcher fed what the robot measured, and the episode's tracker."""
    env = Env(config)
    for index in range(episodes):
        env.reset(plumeseek.stream_episode_seed("test", 0, index))
        player = make_policy(policy)
        player.begin_episode(env, policy_seed(env.episode_seed))
        searcher = ReadingSearcher("space_aware_infotaxis")
        searcher.begin(config, env.walls, env.position, env.measured_wind_angle)
        tracker = BeliefTracker(config.to_dict(), env.walls, env.position, env.measured_wind_angle)
        while True:
            searcher.next_move(env.position, env.last_reading)
            tracker.observe(env.position, env.last_reading)
            yield env, searcher, tracker
            _, terminated, truncated, _ = env.step(player.act(env))
            if terminated or truncated:
                break


@pytest.mark.parametrize("preset", plumeseek.PRESETS)
def test_the_tracker_is_the_cpp_belief_to_1e_9_on_recorded_episodes(preset):
    config = EnvConfig.preset(preset).replace(observation="belief")
    steps = 0
    for env, searcher, tracker in recorded_steps(config, 25):
        assert np.abs(tracker.probabilities - searcher.posterior).max() <= 1e-9
        np.testing.assert_array_equal(tracker.probabilities.astype(np.float32), env.obs[4])
        assert abs(tracker.entropy_bits() - searcher.entropy_bits()) <= 1e-9
        steps += 1
    assert steps > 200


SITES = {
    "room": (EnvConfig.preset("room"), 6),
    "hall": (EnvConfig.preset("hall"), 2),
    "warehouse": (EnvConfig.preset("warehouse"), 2),
    "all_random_80x80": (EnvConfig.preset("all_random").at_size(80, 80, 1.0), 1),
    "all_random_24x56_at_0.5m": (EnvConfig.preset("all_random").at_size(24, 56, 0.5), 1),
}


@pytest.mark.parametrize("site", SITES)
def test_the_tracker_is_the_cpp_belief_to_1e_9_at_a_sites_size(site):
    """The site presets and larger, non-square grids at other cell sizes: the plume in metres and
    the walls' shadows the same in numpy as in C++, over whole searches."""
    config, episodes = SITES[site]
    steps = 0
    for _env, searcher, tracker in recorded_steps(config.replace(observation="belief"), episodes):
        assert np.abs(tracker.probabilities - searcher.posterior).max() <= 1e-9
        steps += 1
    assert steps > 25 * episodes


def test_a_map_too_large_to_precompute_computes_each_cell_on_first_use(monkeypatch):
    """Above PRECOMPUTE_CELLS the tracker computes a cell's expected readings (and their lines of
    sight) when the robot first reads there: the same posterior, the walls' shadows included."""
    import plumeseek_runtime.belief as belief

    monkeypatch.setattr(belief, "PRECOMPUTE_CELLS", 0)
    config = EnvConfig.preset("all_random").replace(observation="belief")
    for env, searcher, tracker in recorded_steps(config, 10):
        assert len(tracker.columns) < env.walls.size
        assert np.abs(tracker.probabilities - searcher.posterior).max() <= 1e-9
    # ... and keeps only the CACHED_TARGETS cells used last, recomputing the others.
    monkeypatch.setattr(belief, "CACHED_TARGETS", 4)
    steps = 0
    for _env, searcher, tracker in recorded_steps(config, 10, policy="random"):
        assert len(tracker.columns) <= 4
        assert np.abs(tracker.probabilities - searcher.posterior).max() <= 1e-9
        steps += 1
    assert steps > 40


def test_random_moves_and_a_perturbed_world_agree_too():
    """Off the searcher's path (random moves, revisits) and with a measured wind that is off and
    noisy: the channel uses the wind measured at the start, as the robot would."""
    config = EnvConfig.preset("all_random").replace(
        observation="belief", wind_offset_deg=20.0, wind_noise_deg=5.0, sensor_background=0.2
    )
    for env, searcher, tracker in recorded_steps(config, 15, policy="random"):
        assert np.abs(tracker.probabilities - searcher.posterior).max() <= 1e-9
        np.testing.assert_array_equal(tracker.probabilities.astype(np.float32), env.obs[4])


@pytest.mark.parametrize("preset", plumeseek.PRESETS)
def test_the_trackers_expected_distances_are_the_simulators_channel(preset):
    """The belief_distance channel: the tracker's mean walk to the source matches the simulator's
    channel and a reference summed over one breadth-first search per cell, on the searcher's path
    and on random moves (revisits, crashes)."""
    config = EnvConfig.preset(preset).replace(observation="belief_distance")
    cells, steps, table = config.height * config.width, 0, None
    for policy in ("space_aware_infotaxis", "random"):
        for env, _, tracker in recorded_steps(config, 12, policy=policy):
            if env.steps == 0:
                region = bfs_distances(env.walls, env.position).ravel() >= 0
                table = np.array([bfs_distances(env.walls, divmod(c, config.width)).ravel() for c in range(cells)], float)
            reference = np.where(region, np.where(region[None], table, 0.0) @ tracker.belief, float(cells))
            distances = tracker.expected_distances().ravel()
            assert np.abs(distances - reference).max() <= 1e-9 * cells
            np.testing.assert_allclose(distances.astype(np.float32), env.obs[5].ravel(), rtol=1e-6)
            assert (distances[env.walls.ravel() != 0] == cells).all()
            steps += 1
    assert steps > 150


def line_of_sight_blocked(walls: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether the segment from each cell a to each cell b crosses a wall, as the tracker tests it."""
    height, width = walls.shape
    dr, dc = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    lines = SightLines(height, width, offset_index(dr, dc, height, width), dr * width + dc)
    return lines.blocked(walls.ravel() != 0, b[:, 0] * width + b[:, 1], np.arange(len(a)))


def test_line_of_sight_is_the_cpp_segment_test_for_every_pair_of_a_walled_map():
    env = Env(EnvConfig.preset("all_random"))
    for index in range(5):
        env.reset(plumeseek.stream_episode_seed("test", 1, index))
        walls = env.walls.astype(np.uint8)
        cells = np.argwhere(np.ones_like(walls))
        a = np.repeat(cells, len(cells), axis=0)
        b = np.tile(cells, (len(cells), 1))
        ours = line_of_sight_blocked(walls, a, b)
        theirs = [plumeseek.segment_blocked(walls, tuple(p), tuple(q)) for p, q in zip(a, b)]
        np.testing.assert_array_equal(ours, theirs)


def test_line_of_sight_is_the_cpp_segment_test_on_a_large_map_that_is_not_square():
    # The segments' table is indexed by the offset along rows and columns of the grid it was
    # made for; a map of another shape must get its own.
    rng = np.random.default_rng(3)
    for height, width in ((9, 47), (47, 9), (40, 40)):
        walls = (rng.random((height, width)) < 0.04).astype(np.uint8)
        a = np.column_stack([rng.integers(0, height, 3000), rng.integers(0, width, 3000)])
        b = np.column_stack([rng.integers(0, height, 3000), rng.integers(0, width, 3000)])
        ours = line_of_sight_blocked(walls, a, b)
        theirs = [plumeseek.segment_blocked(walls, tuple(p), tuple(q)) for p, q in zip(a, b)]
        np.testing.assert_array_equal(ours, theirs)
        assert 0.1 < ours.mean() < 0.9  # both kinds of pair are tested


def test_the_belief_channel_leaves_the_paper_channels_as_they_were():
    paper = EnvConfig.preset("all_random")
    belief = paper.replace(observation="belief")
    assert paper.obs_shape == (4, 10, 10) and belief.obs_shape == (5, 10, 10) and belief.channels == 5
    a, b = VecEnv(paper, 4, seed=2, stream="test"), VecEnv(belief, 4, seed=2, stream="test")
    a.reset()
    b.reset()
    rng = np.random.default_rng(0)
    for _ in range(60):
        np.testing.assert_array_equal(a.obs, b.obs[:, :4])
        np.testing.assert_allclose(b.obs[:, 4].sum(axis=(1, 2)), 1.0, atol=1e-5)
        actions = rng.integers(0, 4, 4)
        a.step(actions)
        b.step(actions)
        np.testing.assert_array_equal(a.rewards, b.rewards)
        np.testing.assert_array_equal(a.final_obs, b.final_obs[:, :4])


def test_the_channel_reasons_with_the_model_when_one_is_given():
    """A world with 4 x the release rate: the channel of a VecEnv given the unperturbed model is
    the posterior under the model, not under the world's true rate."""
    model = EnvConfig.preset("no_walls").replace(observation="belief")
    world = model.replace(a_s=4 * model.a_s)
    envs = VecEnv(world, 1, seed=0, stream="test", model=model)
    envs.reset()
    env = envs.env(0)
    under_model = BeliefTracker(model.to_dict(), env.walls, env.position, env.measured_wind_angle)
    under_world = BeliefTracker(world.to_dict(), env.walls, env.position, env.measured_wind_angle)
    under_model.observe(env.position, env.last_reading)
    under_world.observe(env.position, env.last_reading)
    np.testing.assert_array_equal(under_model.probabilities.astype(np.float32), envs.obs[0, 4])
    assert np.abs(under_world.probabilities - under_model.probabilities).max() > 1e-6
    with pytest.raises(ValueError, match="model's grid must be the world's 10 x 10, got 8 x 10"):
        VecEnv(world, 1, model=model.replace(height=8))


@pytest.mark.parametrize(
    "reading, message",
    [
        (-1, "reading must be a whole count"),
        (float("nan"), "reading must be a whole count"),
        (float("inf"), "reading must be a whole count"),
        (2.5, "reading must be a whole count"),
        (True, "reading must be a whole count"),
        ("3", "reading must be a whole count"),
    ],
)
def test_a_reading_that_is_not_a_count_is_refused_and_changes_nothing(reading, message):
    tracker = BeliefTracker(EnvConfig.preset("no_walls").to_dict(), np.zeros((10, 10), np.uint8), (3, 3), 0.5)
    before = tracker.probabilities.copy()
    with pytest.raises(ValueError, match=message):
        tracker.observe((3, 3), reading)
    np.testing.assert_array_equal(tracker.probabilities, before)


def test_a_bad_map_start_position_wind_or_model_is_refused_by_name():
    model = EnvConfig.preset("no_walls").to_dict()
    free = np.zeros((10, 10), np.uint8)
    walled = free.copy()
    walled[2, 2] = 1
    with pytest.raises(ValueError, match="walls must be a 2-D"):
        BeliefTracker(model, np.zeros(10), (0, 0), 0.0)
    with pytest.raises(ValueError, match="walls must hold only 0"):
        BeliefTracker(model, free + 2, (0, 0), 0.0)
    with pytest.raises(ValueError, match=r"start \(2, 2\) is a wall cell"):
        BeliefTracker(model, walled, (2, 2), 0.0)
    with pytest.raises(ValueError, match=r"start \(10, 0\) is off the 10 x 10 map"):
        BeliefTracker(model, free, (10, 0), 0.0)
    with pytest.raises(ValueError, match="wind_angle must be a finite number"):
        BeliefTracker(model, free, (0, 0), float("nan"))
    with pytest.raises(ValueError, match="model lacks"):
        BeliefTracker({"a_s": 1.0}, free, (0, 0), 0.0)
    tracker = BeliefTracker(model, walled, (0, 0), 0.0)
    with pytest.raises(ValueError, match=r"position \(2, 2\) is a wall cell"):
        tracker.observe((2, 2), 1)
    with pytest.raises(ValueError, match=r"position \(-1, 0\) is off"):
        tracker.observe((-1, 0), 1)


@pytest.fixture(
    scope="module",
    params=[
        ("belief", {}),
        ("belief_distance", {}),
        ("belief", {"centred": True}),
        ("belief", {"centred": True, "channels": 8, "pool": 2}),
        ("belief", {"centred": True, "channels": 8, "crop": 5}),
    ],
    ids=["belief", "belief_distance", "belief-centred", "belief-centred-pooled", "belief-centred-cropped"],
)
def belief_policy(request, tmp_path_factory):
    """A network of each belief observation (seeded random weights), and those that see the planes
    centred on the robot (one with a pooled first convolution, one cropped), saved as policy.pt and exported
    (the export checks ONNX Runtime against PyTorch)."""
    observation, network = request.param
    folder, path, _ = export_random_policy(
        tmp_path_factory.mktemp("belief"), seed=5, test_episodes=50, observation=observation, **network
    )
    return folder, path


def test_a_belief_policy_is_shown_the_belief_channel_on_any_config(belief_policy):
    folder, onnx_path = belief_policy
    policy = OnnxPolicy(onnx_path)
    observation = load_policy(folder / "policy.pt", EnvConfig.preset("all_random")).observation
    assert policy.observation == observation and policy.channels == EnvConfig(observation=observation).channels
    with pytest.raises(ValueError, match=rf"shape \(batch, {policy.channels}, H, W\) for this {observation}-observation policy"):
        load_policy(folder / "policy.pt", EnvConfig.preset("all_random")).act(np.zeros((2, 4, 10, 10), np.float32))
    # The preset's config has no belief channel: evaluation gives the policy the one it takes.
    torch_result = evaluate(folder / "policy.pt", "all_random", episodes=50)
    onnx_result = evaluate(onnx_path, "all_random", episodes=50)
    assert torch_result.success_rate == onnx_result.success_rate
    np.testing.assert_array_equal(torch_result.steps, onnx_result.steps)


def test_a_robot_with_the_tracker_makes_the_simulators_moves(belief_policy):
    """The robot's loop: its own tracker fills the belief channel of the observation it builds;
    the moves are those the policy makes on the simulator's observation."""
    _, onnx_path = belief_policy
    robot, simulated = OnnxPolicy(onnx_path), OnnxPolicy(onnx_path)
    env = Env(EnvConfig.preset("all_random").replace(observation=robot.observation))
    for index in range(5):
        env.reset(plumeseek.stream_episode_seed("test", 0, index))
        robot.reset(1)
        simulated.reset(1)
        tracker = robot.belief_tracker(env.walls, env.position, env.measured_wind_angle)
        while True:
            obs = np.array(env.obs[:4])  # what the robot writes itself: path, readings, wind, map
            planes = [tracker.observe(env.position, env.last_reading)]
            if robot.observation == "belief_distance":
                planes.append(tracker.expected_distances())
            move = robot.act(np.concatenate([obs, np.stack(planes).astype(np.float32)]))
            assert move == simulated.act(np.array(env.obs))
            _, terminated, truncated, _ = env.step(move)
            if terminated or truncated:
                break


def test_the_tracker_refuses_a_model_free_policy_and_a_map_of_another_size(belief_policy, tmp_path):
    _, onnx_path = belief_policy
    policy = OnnxPolicy(onnx_path)
    with pytest.raises(ValueError, match=r"walls of shape \(8, 10\) do not fit policy .* 10 x 10 grid"):
        policy.belief_tracker(np.zeros((8, 10), np.uint8), (0, 0), 0.0)
    cfg = recipe_config("fast", config="no_walls")
    env = cfg.env_config()
    save_policy(tmp_path / "policy.pt", DRQN(cfg.network(env)), env, dataclasses.asdict(cfg), {"success_rate": 0.0})
    model_free = OnnxPolicy(export_onnx(tmp_path, tmp_path / "policy.onnx", test_episodes=0))
    assert model_free.observation == "paper"
    with pytest.raises(ValueError, match="model-free policy"):
        model_free.belief_tracker(np.zeros((10, 10), np.uint8), (0, 0), 0.0)
    with pytest.raises(
        ValueError, match=rf"obs must have shape \(1, {policy.channels}, 10, 10\).*the posterior .*from belief_tracker"
    ):
        policy.act(np.zeros((4, 10, 10), np.float32))


def test_the_tracker_takes_the_cell_sizes_the_simulator_takes():
    """The runtime knows nothing of the compiled core, so it keeps its own copy of the bounds."""
    import plumeseek_runtime.belief as belief

    assert (belief.MIN_CELL_M, belief.MAX_CELL_M) == (plumeseek._core.MIN_CELL_M, plumeseek._core.MAX_CELL_M)
    model = EnvConfig.preset("no_walls").to_dict()
    for bad in (0.0, 1e-4, 1e4, float("nan"), True):
        with pytest.raises(ValueError, match=r"model field cell_m must be a cell size in metres in 0\.001\.\.1000"):
            BeliefTracker({**model, "cell_m": bad}, np.zeros((10, 10)), (0, 0), 0.0)
