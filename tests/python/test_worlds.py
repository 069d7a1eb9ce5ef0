"""World files (text maps, ROS maps), --world and --set on the command line, and the world a
trained policy records."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import plumeseek
from plumeseek.cli import main
from plumeseek.evaluation import evaluate
from plumeseek.worlds import load_world, parse_set, world_from_args
from cases import TINY_TRAIN_SETTINGS

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def write(tmp_path: Path, text: str, name: str = "world.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


ROOM = '''preset = "no_walls"
a_s = 2.5
walls = """
.......
.R.#...
...#.G.
.......
"""
'''


def test_a_text_map_sets_size_walls_start_and_source(tmp_path):
    world = load_world(write(tmp_path, ROOM))
    config = world.env_config()
    assert (config.height, config.width, config.a_s) == (4, 7, 2.5)
    assert config.wall_mode == "fixed" and config.start_mode == "fixed" and config.source_mode == "fixed"
    assert (config.start_row, config.start_col, config.source_row, config.source_col) == (1, 1, 2, 5)
    assert np.argwhere(config.fixed_walls).tolist() == [[1, 3], [2, 3]]
    env = plumeseek.Env(config)
    for seed in range(20):
        env.reset(seed)
        assert env.position == (1, 1) and env.source == (2, 5)


def test_the_example_worlds_load_and_run():
    room = load_world(EXAMPLES / "room.toml")
    assert room.name == "room" and room.env_config().source_mode == "fixed"
    site = load_world(EXAMPLES / "site.toml")
    config = site.env_config()
    assert (config.height, config.width) == (8, 10) and site.map["cell_m"] == [1.0, 1.0]
    walls = config.fixed_walls
    assert walls[0, 7:].all() and walls[1, 7:].all()  # the unknown corner
    assert walls[3, 1:6].all() and not walls[3, 0] and not walls[3, 6]  # the shelf line
    assert walls[5:, 4].all() and not walls[4, 4]  # the partition
    assert not walls[2].any()
    fine = load_world(EXAMPLES / "site-fine.toml")
    fine_config = fine.env_config()
    assert (fine_config.height, fine_config.width, fine_config.cell_m) == (16, 20, 0.5)
    assert fine.map["cell_m"] == [0.5, 0.5]
    # The same floor: a 1 m cell is a wall where any of its four 0.5 m cells is.
    np.testing.assert_array_equal(fine_config.fixed_walls.reshape(8, 2, 10, 2).any(axis=(1, 3)), walls)
    for world in (room, site, fine):
        assert evaluate("space_aware_infotaxis", world, episodes=50).success_rate > 0.9


def ros_map(tmp_path: Path, pixels: np.ndarray, image_mode: str = "L", **meta) -> Path:
    Image.fromarray(pixels, image_mode).save(tmp_path / "map.png")
    entries = {
        "image": "map.png",
        "resolution": 0.1,
        "origin": [0, 0, 0],
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "negate": 0,
        **meta,
    }
    (tmp_path / "map.yaml").write_text("".join(f"{k}: {json.dumps(v)}\n" for k, v in entries.items()))
    return write(tmp_path, 'preset = "all_random"\nmap = "map.yaml"\nheight = 3\nwidth = 4\n')


def test_a_ros_map_is_reduced_to_the_grid_with_unknown_as_wall(tmp_path):
    pixels = np.full((6, 8), 254, np.uint8)  # 2 x 2 pixels per cell
    pixels[0, 1] = 0  # one occupied pixel: cell (0, 0)
    pixels[5, 7] = 205  # unknown (p = 0.196..): cell (2, 3)
    pixels[3, 4] = 100  # p = 0.61, between the thresholds: unknown, cell (1, 2)
    world = load_world(ros_map(tmp_path, pixels))
    walls = world.env_config().fixed_walls
    assert np.argwhere(walls).tolist() == [[0, 0], [1, 2], [2, 3]]
    assert world.map["pixels"] == [6, 8] and world.map["cell_m"] == pytest.approx([0.2, 0.2])
    # negate: dark is free
    world = load_world(ros_map(tmp_path, 255 - pixels, negate=1))
    assert np.argwhere(world.env_config().fixed_walls).tolist() == [[0, 0], [1, 2], [2, 3]]
    # a transparent pixel is unknown
    rgba = np.stack([np.full((6, 8), 254, np.uint8)] * 3 + [np.full((6, 8), 255, np.uint8)], axis=2)
    rgba[2, 2, 3] = 0
    assert np.argwhere(load_world(ros_map(tmp_path, rgba, "RGBA")).env_config().fixed_walls).tolist() == [[1, 1]]


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("a_s = 2.0\n", r"world\.toml: names no preset"),
        ('preset = "windy"\n', r"world\.toml:1: preset must be one of"),
        ('preset = "no_walls"\n\nspeed = 3\n', r"world\.toml:3: unknown field 'speed'"),
        ('preset = "no_walls"\nheight = 7.5\n', r"world\.toml:2: height must be an integer, got 7\.5"),
        ('preset = "no_walls"\na_s = "lots"\n', r"world\.toml:2: a_s must be a finite number, got 'lots'"),
        ('preset = "no_walls"\na_s = -1.0\n', r"world\.toml:2: EnvConfig\.a_s must be finite and >= 0, got -1"),
        ('preset = "no_walls"\nwalls = """\n....\n...\n....\n"""\n', r"world\.toml:4: row 1 has 3 cells, row 0 has 4"),
        ('preset = "no_walls"\nwalls = """\n....\n..x.\n"""\n', r"world\.toml:4: 'x' at column 2 is not a map cell"),
        ('preset = "no_walls"\nwalls = """\nR..\n..R\n"""\n', r"world\.toml:4: a second 'R'"),
        (
            'preset = "no_walls"\nwalls = """\n.#.\n###\n.#.\n"""\n',
            r"world\.toml:2: EnvConfig\.fixed_walls must leave two connected free cells",
        ),
        ('preset = "no_walls"\nheight = 4\nwalls = """\n...\n"""\n', r"world\.toml:2: height comes from the walls map"),
        ('preset = "no_walls"\nwalls = "..."\nmap = "m.yaml"\n', r"world\.toml:3: give walls or map, not both"),
        ('preset = "no_walls"\nmap = "m.yaml"\n', r"world\.toml:2: a map needs the grid size"),
        (
            'preset = "no_walls"\nheight = 5\nwidth = 5\nwall_mode = "random"\nmap = "m.yaml"\n',
            r"world\.toml:4: wall_mode comes from the map",
        ),
        ('preset = "no_walls"\nheight = 5\nwidth = 5\nmap = "missing.yaml"\n', r"ROS map '.*missing\.yaml' cannot be read"),
        ("preset = [\n", r"world\.toml: not a TOML file"),
    ],
)
def test_bad_world_files_name_the_file_the_line_and_the_problem(tmp_path, text, pattern):
    with pytest.raises(ValueError, match=pattern):
        load_world(write(tmp_path, text))


@pytest.mark.parametrize(
    "meta, pattern",
    [
        (dict(image="nowhere.png"), r"its image '.*nowhere\.png' cannot be read"),
        (dict(occupied_thresh=1.5), r"must be in 0\.\.1, got 1\.5"),
        (dict(free_thresh=0.9), r"free_thresh \(0\.9\) must not exceed occupied_thresh"),
        (dict(resolution=0), r"resolution must be > 0"),
        (dict(negate=2), r"negate must be 0 or 1, got 2"),
        (dict(mode="raw"), r"mode must be one of trinary, scale"),
    ],
)
def test_bad_ros_maps_are_refused(tmp_path, meta, pattern):
    world_file = ros_map(tmp_path, np.full((6, 8), 254, np.uint8), **meta)
    with pytest.raises(ValueError, match=pattern):
        load_world(world_file)


def test_a_ros_image_smaller_than_the_grid_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"image is 3 x 2 pixels, too small for a 3 x 4 grid"):
        load_world(ros_map(tmp_path, np.full((2, 3), 254, np.uint8)))


def test_set_overrides_typed_fields_and_refuses_unknown_ones():
    assert parse_set("a_s=2") == ("a_s", 2.0) and parse_set("height=8") == ("height", 8)
    world = world_from_args("no_walls", None, ["a_s=3", "episode_length=50"])
    assert world.name == "no_walls (a_s=3.0, episode_length=50)"
    assert world.env_config().a_s == 3.0 and world.env_config().episode_length == 50
    with pytest.raises(ValueError, match=r"--set speed=3: EnvConfig has no field 'speed'"):
        parse_set("speed=3")
    with pytest.raises(ValueError, match=r"--set height=tall: height takes an integer, got 'tall'"):
        parse_set("height=tall")
    with pytest.raises(ValueError, match=r"EnvConfig\.a_s must be finite and >= 0, got -2"):
        world_from_args("no_walls", None, ["a_s=-2"])


def test_the_command_line_refuses_a_bad_world_with_status_2(tmp_path, capsys):
    bad = write(tmp_path, 'preset = "no_walls"\nspeed = 3\n')
    assert main(["evaluate", "--policy", "greedy", "--world", str(bad)]) == 2
    assert "world.toml:2: unknown field 'speed'" in capsys.readouterr().err
    assert main(["evaluate", "--policy", "greedy", "--world", str(EXAMPLES / "room.toml"), "--config", "no_walls"]) == 2
    assert "give --config or --world, not both" in capsys.readouterr().err
    assert main(["train", "--set", "speed=1", "--updates", "5"]) == 2
    assert "EnvConfig has no field 'speed'" in capsys.readouterr().err


def test_evaluation_json_shows_the_world(capsys):
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "greedy",
                "--world",
                str(EXAMPLES / "room.toml"),
                "--set",
                "a_s=3",
                "--episodes",
                "20",
                "--json",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["config"] == "room (a_s=3.0)"
    assert summary["world"]["source"].endswith("room.toml") and summary["world"]["fields"]["a_s"] == 3.0
    assert summary["world"]["fields"]["source_mode"] == "fixed"


def test_a_policy_records_its_world_and_refuses_another_map(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--world", str(EXAMPLES / "room.toml"), *TINY_TRAIN_SETTINGS, "--out", str(run)]) == 0
    saved = json.loads((run / "config.json").read_text())
    assert saved["train"]["world"]["name"] == "room" and (saved["train"]["height"], saved["train"]["width"]) == (6, 8)
    assert saved["env"]["source_mode"] == "fixed" and saved["env"]["a_s"] == 2.0
    policy = str(run / "policy.pt")
    onnx_file = str(tmp_path / "room.onnx")
    assert main(["export", str(run), "-o", onnx_file, "--test-episodes", "0"]) == 0
    capsys.readouterr()
    for path in (policy, onnx_file):
        assert main(["evaluate", "--policy", path, "--world", str(EXAMPLES / "room.toml"), "--episodes", "10"]) == 0
        assert main(["evaluate", "--policy", path, "--config", "all_random", "--episodes", "10"]) == 2
        assert "trained on a 6 x 8 grid, not the 10 x 10 grid" in capsys.readouterr().err
        other_map = ["--config", "all_random", "--set", "height=6", "--set", "width=8", "--episodes", "10"]
        assert main(["evaluate", "--policy", path, *other_map]) == 2
        assert "trained on a fixed wall map, not on the random walls asked for; pass --other-world" in capsys.readouterr().err
        assert main(["evaluate", "--policy", path, *other_map, "--other-world"]) == 0
    # A resumed run keeps its world: --world may not change on --resume.
    assert main(["train", "--resume", str(run), "--world", str(EXAMPLES / "site.toml")]) == 2
    assert "only --updates and --minutes may change, got --world" in capsys.readouterr().err


def test_a_sweep_takes_world_files_as_configurations(tmp_path):
    from plumeseek.sweep import build_grid

    room = load_world(EXAMPLES / "room.toml")
    trials = build_grid([room, "no_walls"], [0, 1], {}, 10, tmp_path, 1, {})
    assert [t.name for t in trials] == ["room-seed0", "room-seed1", "no_walls-seed0", "no_walls-seed1"]
    assert trials[0].config == "room" and trials[0].train_config.env_config() == room.env_config()
    assert trials[2].train_config.world == {}


def test_a_ros_map_world_takes_its_cell_size_from_the_map(tmp_path):
    """0.1 m pixels, 2 per cell: 0.2 m cells, and the plume read in metres on them; a cell_m that
    says otherwise, or a grid whose cells would not be square, is refused naming both sizes."""
    pixels = np.full((6, 8), 254, np.uint8)
    world = load_world(ros_map(tmp_path, pixels))
    assert world.env_config().cell_m == pytest.approx(0.2)
    agreeing = (tmp_path / "world.toml").read_text() + "cell_m = 0.2\n"
    assert load_world(write(tmp_path, agreeing)).env_config().cell_m == pytest.approx(0.2)
    with pytest.raises(
        ValueError,
        match=r"world\.toml:5: cell_m = 0\.5 disagrees with the map's cells of 0\.2 m "
        r"\(resolution 0\.1 m, 2 pixels per cell\)",
    ):
        load_world(write(tmp_path, agreeing.replace("cell_m = 0.2", "cell_m = 0.5")))
    Image.fromarray(np.full((6, 12), 254, np.uint8), "L").save(tmp_path / "map.png")
    with pytest.raises(
        ValueError,
        match=r"world\.toml:2: the map's cells would be 0\.2 m tall and 0\.3 m wide \(6 x 12 "
        r"pixels on a 3 x 4 grid\): cells must be square",
    ):
        load_world(write(tmp_path, agreeing.replace("cell_m = 0.2\n", "")))


def test_bool_fields_from_set_and_world_files(tmp_path):
    world = world_from_args("all_random", None, ["free_connected=true"])
    assert world.env_config().free_connected is True
    with pytest.raises(ValueError, match=r"--set free_connected=yes: free_connected takes true or false, got 'yes'"):
        world_from_args("all_random", None, ["free_connected=yes"])
    assert load_world(write(tmp_path, 'preset = "all_random"\nfree_connected = true\n')).env_config().free_connected
    with pytest.raises(ValueError, match=r"world\.toml:2: free_connected must be true or false, got 1"):
        load_world(write(tmp_path, 'preset = "all_random"\nfree_connected = 1\n'))
    with pytest.raises(ValueError, match=r"EnvConfig\.cell_m must be a cell size in metres in 0\.001\.\.1000, got -1"):
        world_from_args("all_random", None, ["cell_m=-1"])


@pytest.mark.parametrize("name,size", [("hall@80", (80, 80)), ("room@13x40", (13, 40)), ("warehouse@12", (12, 12))])
def test_a_preset_at_a_size_is_the_preset_as_that_site(name, size, capsys):
    preset, _ = name.split("@")
    world = world_from_args(name, None, None)
    config = world.env_config()
    assert world.name == name and world.preset == preset and (config.height, config.width) == size
    assert config.to_dict() == plumeseek.EnvConfig.preset(preset).at_size(*size, config.cell_m).to_dict()
    assert main(["evaluate", "--policy", "oracle", "--config", name, "--episodes", "2", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["config"] == name and summary["world"]["fields"]["height"] == size[0]


@pytest.mark.parametrize("name", ["attic", "hall@", "hall@0", "hall@8x", "@40", "hall@200"])
def test_a_preset_at_a_size_that_is_not_one_is_refused_naming_it(name, capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["evaluate", "--policy", "oracle", "--config", name])
    assert stopped.value.code == 2
    assert "--config" in capsys.readouterr().err
