"""A size-free policy (view egocentric): one file, exported once, runs on grids of any size its
view holds, in PyTorch and ONNX Runtime alike; it trains and resumes like any other run, and a
grid it cannot read is refused by name."""

import json

import numpy as np
import pytest

import plumeseek
from plumeseek.cli import main
from plumeseek.evaluation import evaluate
from plumeseek.export import verify_equivalence
from plumeseek.model import NetworkConfig
from plumeseek.policy_files import load_policy_file
from plumeseek.train import recipe_config, train
from plumeseek_runtime import OnnxPolicy
from plumeseek_runtime.egocentric import MAX_SIDE, MIN_SIDE, SCALES, WINDOW, plane_names

from cases import TINY_TRAIN_SETTINGS, export_random_policy

# Three grid sizes beside the 10 x 10 one the file was made on: the smallest the view holds, a
# site-sized one, and one that is not square.
SIZES = ((MIN_SIDE, MIN_SIDE), (24, 24), (13, 40))


def world_at(height: int, width: int) -> plumeseek.EnvConfig:
    return plumeseek.EnvConfig.preset("all_random").replace(observation="belief").at_size(height, width, 1.0)


@pytest.fixture(scope="module")
def size_free(tmp_path_factory):
    return export_random_policy(
        tmp_path_factory.mktemp("size_free"), seed=3, test_episodes=20, observation="belief", view="egocentric", head_scale=30.0
    )


def test_the_file_says_what_it_reads_and_where_it_was_trained(size_free):
    _, path, _ = size_free
    policy = OnnxPolicy(path)
    view = policy.describe()["view"]
    assert policy.size_free and view["name"] == "egocentric"
    assert view["window"] == WINDOW and view["scales"] == list(SCALES) and view["planes"] == list(plane_names("belief"))
    assert view["grid_sides"] == [MIN_SIDE, MAX_SIDE] and view["trained_grids"] == [[10, 10]]


@pytest.mark.parametrize("height,width", SIZES)
def test_onnx_runtime_matches_pytorch_step_by_step_on_other_grids(size_free, height, width):
    folder, path, model = size_free
    _, payload = load_policy_file(folder / "policy.pt")
    assert verify_equivalence(model, path, payload, episodes=8, config=world_at(height, width)) <= 1e-4


@pytest.mark.parametrize("height,width", SIZES)
def test_the_pt_and_onnx_files_play_the_same_episodes_on_other_grids(size_free, height, width):
    folder, path, _ = size_free
    world = world_at(height, width)
    torch_result = evaluate(folder / "policy.pt", world, episodes=12, seed=4)
    onnx_result = evaluate(path, world, episodes=12, seed=4)
    np.testing.assert_array_equal(torch_result.steps, onnx_result.steps)
    np.testing.assert_array_equal(torch_result.rewards, onnx_result.rewards)


def test_a_robot_loop_runs_on_its_own_map_of_any_size(size_free):
    """OnnxPolicy and BeliefTracker alone, as on a robot, on a grid the file never saw: the
    robot's own belief channel gives the moves the simulator's observation gives."""
    _, path, _ = size_free
    robot, simulated = OnnxPolicy(path), OnnxPolicy(path)
    env = plumeseek.Env(world_at(17, 29))
    for index in range(3):
        env.reset(plumeseek.stream_episode_seed("test", 0, index))
        robot.reset(1)
        simulated.reset(1)
        tracker = robot.belief_tracker(env.walls, env.position, env.measured_wind_angle)
        while True:
            obs = np.array(env.obs[:4])
            belief = tracker.observe(env.position, env.last_reading).astype(np.float32)
            move = robot.act(np.concatenate([obs, belief[None]]))
            assert move == simulated.act(np.array(env.obs))
            _, terminated, truncated, _ = env.step(move)
            if terminated or truncated:
                break


def test_a_grid_the_view_cannot_read_is_refused_naming_both_sizes(size_free):
    folder, path, _ = size_free
    policy = OnnxPolicy(path)
    too_small = np.zeros((5, 7, 7), np.float32)
    too_small[0, 3, 3] = 1.0
    with pytest.raises(ValueError, match=rf"{MIN_SIDE} to {MAX_SIDE} cells a side, got 7 x 7"):
        policy.act(too_small)
    with pytest.raises(ValueError, match=rf"{MIN_SIDE} to {MAX_SIDE} cells a side, got 7 x 90"):
        policy.belief_tracker(np.zeros((7, 90)), (0, 0), 0.0)
    for file in (path, folder / "policy.pt"):
        with pytest.raises(ValueError, match=rf"got {MAX_SIDE + 1} x {MAX_SIDE + 1}"):
            evaluate(file, world_at(MAX_SIDE + 1, MAX_SIDE + 1), episodes=1)


def test_a_search_keeps_its_grid_until_reset(size_free):
    _, path, _ = size_free
    policy = OnnxPolicy(path)
    policy.reset(1)
    for side in (12, 20):
        env = plumeseek.Env(world_at(side, side))
        env.reset(1)
        if side == 20:
            with pytest.raises(ValueError, match=r"\(1, 5, 12, 12\) \(the grid of this search"):
                policy.act(np.asarray(env.obs, np.float32))
            policy.reset(1)
        policy.act(np.asarray(env.obs, np.float32))


def test_a_tiny_size_free_run_trains_resumes_and_plays_another_size(tmp_path):
    run = tmp_path / "run"
    common = ["--observation", "belief", "--view", "egocentric", "--trajectory", "visits"]
    # on a site preset, which the paper's tables do not name
    assert main(["train", "--config", "room", *common, *TINY_TRAIN_SETTINGS, "--out", str(run)]) == 0
    assert json.loads((run / "config.json").read_text())["network"]["view"] == "egocentric"
    assert main(["train", "--resume", str(run), "--updates", "60", "--quiet"]) == 0
    assert json.loads((run / "summary.json").read_text())["counters"]["updates"] == 60
    result = evaluate(run / "policy.pt", plumeseek.EnvConfig.preset("warehouse").replace(trajectory="visits"), episodes=5)
    assert result.episodes == 5
    onnx_path = tmp_path / "policy.onnx"
    assert main(["export", str(run), "-o", str(onnx_path), "--test-episodes", "5"]) == 0
    assert OnnxPolicy(onnx_path).size_free


def mixed_settings(**overrides):
    """A size-free run on two grids (10 x 10, and 12 x 9 at 0.5 m cells), with a teacher and the
    revisit rule; one update per step, so a run stopped at its budget resumes on the same step."""
    settings = dict(
        config="all_random",
        mix=["room@12x9"],
        observation="belief",
        view="egocentric",
        trajectory="visits",
        num_envs=8,
        batch_size=8,
        learning_starts=150,
        replay_ratio=0.125,
        warmup_episodes=4,
        eval_episodes=6,
        eval_updates=30,
        checkpoint_updates=30,
        replay_size=5000,
        revisit_penalty=1.0,
        threads=1,
    )
    return recipe_config("fast", **{**settings, **overrides})


def test_a_run_on_two_grid_sizes_checks_each_and_resumes_to_the_uninterrupted_weights(tmp_path):
    from test_train import assert_same_run

    straight = train(mixed_settings(updates=60), tmp_path / "straight", progress=False)
    stopped = train(mixed_settings(updates=30), tmp_path / "stopped", progress=False)
    train(mixed_settings(updates=60), stopped, resume=True, progress=False)
    assert_same_run(straight, stopped)
    config = json.loads((straight / "config.json").read_text())
    assert config["train"]["mix"] == ["room@12x9"] and config["env"]["height"] == 10
    rows = (straight / "validation_worlds.csv").read_text().splitlines()
    assert rows[0] == "updates,world,success_rate,steps_mean,reward_mean"
    assert [row.split(",")[:2] for row in rows[1:]] == [
        ["30", "all_random"],
        ["30", "room@12x9"],
        ["60", "all_random"],
        ["60", "room@12x9"],
    ]
    onnx_path = tmp_path / "policy.onnx"
    assert main(["export", str(straight), "-o", str(onnx_path), "--test-episodes", "4"]) == 0
    assert OnnxPolicy(onnx_path).describe()["view"]["trained_grids"] == [[10, 10], [12, 9]]


def test_a_preset_trains_on_its_own_grid():
    assert recipe_config("fast", config="hall").env_config().height == 40
    assert recipe_config("fast", config="hall", height=20).env_config().height == 20


@pytest.mark.parametrize(
    "settings,message",
    [
        ({"mix": ["hall@12"]}, r"view 'grid' reads one grid size; .* \[\(10, 10\), \(12, 12\)\]"),
        ({"mix": ["attic"]}, r"world 'attic' must be a preset \(all_random, .*\), PRESET@N or PRESET@HxW"),
        ({"mix": ["room@2x2"]}, "height"),
        ({"mix": ["room", "hall"], "num_envs": 2}, "num_envs 2 is fewer than the 3 worlds"),
        ({"mix": "room"}, "mix must be a list of worlds"),
        (
            {"mix": ["no_walls"], "observation": "belief", "td_target": "expected", "n_step": 1},
            r"td_target 'expected' trains on one world: no mix, got \['no_walls'\]",
        ),
        ({"view": "egocentric", "observation": "belief", "mix": ["hall@90"]}, r"8 to 83 cells a side, got 90 x 90"),
        ({"view": "egocentric"}, "observation must be one of .* for the egocentric view"),
        ({"view": "egocentric", "observation": "belief", "td_target": "expected", "n_step": 1}, "td_target must be 'sampled'"),
        ({"view": "sideways"}, "view must be one of"),
        ({"view": "egocentric", "observation": "belief", "height": 6, "width": 6}, r"8 to 83 cells a side, got 6 x 6"),
    ],
)
def test_settings_a_size_free_run_cannot_have_are_refused_by_name(settings, message):
    with pytest.raises(ValueError, match=message):
        recipe_config("fast", **settings).validate()


def test_a_size_free_network_refuses_the_grid_network_s_options():
    with pytest.raises(ValueError, match="height and width must be 11"):
        NetworkConfig(height=10, width=10, observation="belief", view="egocentric")
    with pytest.raises(ValueError, match="needs centred=False"):
        NetworkConfig(height=11, width=11, conv="padded", edge_walls=False, centred=True, observation="belief", view="egocentric")


def test_a_file_whose_view_this_runtime_does_not_compute_is_refused(size_free, tmp_path):
    import onnx

    from plumeseek.export import write_metadata

    _, path, _ = size_free
    view = OnnxPolicy(path).describe()["view"]
    other = tmp_path / "other_view.onnx"
    write_metadata(onnx.load(path), {"view": json.dumps({**view, "scales": [1, 3, 9]})}, other)
    with pytest.raises(
        ValueError, match=r"metadata view's scales differ from this runtime's egocentric view \(scales \[1, 4, 15\]\)"
    ):
        OnnxPolicy(other)


def test_a_size_free_file_plays_any_wall_map_without_other_world(size_free):
    folder, path, _ = size_free
    for file in (path, folder / "policy.pt"):
        for world in ("no_walls", "hall", "fixed_start"):
            assert evaluate(file, world, episodes=2).episodes == 2
