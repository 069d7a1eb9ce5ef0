"""Puff worlds and movie worlds from Python: the movie round trip, resampling, the file formats,
sharing, and every refusal of a bad movie."""

import json
import pickle

import h5py
import numpy as np
import pytest

from plumeseek import cli
from plumeseek._core import Env, EnvConfig, Movie, VecEnv, make_policy, policy_seed, stream_episode_seed
from plumeseek.evaluation import evaluate
from plumeseek.movies import MovieSettings, load_movie
from plumeseek.train import recipe_config, train
from plumeseek.worlds import load_world, preset_world


def play(config: EnvConfig, episode_seed: int, policy: str) -> tuple[list[int], np.ndarray]:
    env = Env(config)
    env.reset(episode_seed)
    searcher = make_policy(policy)
    searcher.begin_episode(env, policy_seed(episode_seed))
    readings, observations = [env.last_reading], [env.obs.copy()]
    while not env.done:
        env.step(searcher.act(env))
        readings.append(env.last_reading)
        observations.append(env.obs.copy())
    return readings, np.array(observations)


def write_world(folder, text: str, name: str = "movie.toml"):
    path = folder / name
    path.write_text(text)
    return path


def test_a_written_movie_plays_the_puff_worlds_readings(tmp_path):
    # The same test episodes: the puff world's, then each one's movie (the start is fixed, so both start alike).
    puff = preset_world("fixed_start").with_fields(plume="puff").env_config()
    total = 0
    for index in range(4):
        movie = tmp_path / f"m{index}.npz"
        assert (
            cli.main(["movie", "--config", "fixed_start", "--set", "plume=puff", "--index", str(index), "--out", str(movie)]) == 0
        )
        movie_world = load_world(tmp_path / f"m{index}.toml")  # written beside the movie
        seed = stream_episode_seed("test", 0, index)
        for policy in ("oracle", "random", "greedy", "space_aware_infotaxis"):
            readings, observations = play(puff, seed, policy)
            again, movie_observations = play(movie_world.env_config(), seed, policy)
            assert readings == again, (index, policy)
            np.testing.assert_array_equal(observations, movie_observations)
            total += sum(readings)
    assert total > 0  # a round trip of real readings, not of zeros


def test_the_movies_world_file_keeps_the_worlds_fields_and_takes_the_rest_from_the_movie(tmp_path):
    # A sized preset with fields of its own and two more set: the world file keeps them, the
    # movie gives the plume, the source, the grid and the walls, and the episode plays alike.
    sets = ["--set", "plume=puff", "--set", "episode_length=80", "--set", "reward_step=-1.0"]
    assert cli.main(["movie", "--config", "hall@12", *sets, "--index", "2", "--out", str(tmp_path / "hall.npz")]) == 0
    text = (tmp_path / "hall.toml").read_text()
    assert text.startswith('preset = "hall"\nmovie = "hall.npz"\n') and "episode_length = 80\n" in text
    assert not any(line.split(" = ")[0] in ("plume", "height", "width", "fixed_walls") for line in text.splitlines())
    puff = preset_world("hall@12").with_fields(plume="puff", episode_length=80, reward_step=-1.0).env_config()
    movie_world = load_world(tmp_path / "hall.toml").env_config()
    given = {"plume", "source_mode", "source_row", "source_col", "wall_mode", "fixed_walls", "movie"}
    expected, got = puff.to_dict(), movie_world.to_dict()
    assert {name: got[name] for name in expected if name not in given} == {
        name: value for name, value in expected.items() if name not in given
    }
    seed = stream_episode_seed("test", 0, 2)
    env = Env(puff)
    env.reset(seed)
    moved = Env(movie_world)
    moved.reset(seed)
    np.testing.assert_array_equal(moved.walls, env.walls)
    assert tuple(moved.source) == tuple(env.source)


def test_a_movie_is_resampled_to_the_worlds_cells_and_steps(tmp_path):
    # 20 x 20 pixels of 0.5 m, a frame every 0.5 s; the world: 10 x 10 cells of 1 m, 1 s a step.
    rng = np.random.default_rng(0)
    frames = rng.uniform(0, 3, (203, 20, 20))
    wind = np.linspace(0.0, 1.0, 203)
    np.savez(tmp_path / "fine.npz", concentration=frames, wind_angle=wind, source=[9, 4], cell_m=0.5, frame_s=0.5)
    world = load_world(write_world(tmp_path, 'preset = "no_walls"\nmovie = "fine.npz"\nheight = 10\nwidth = 10\ncell_m = 1.0\n'))
    config = world.env_config()
    movie = config.movie
    assert (movie.frames, movie.height, movie.width) == (102, 10, 10)
    assert (config.source_row, config.source_col) == (4, 2) and config.plume == "movie"
    np.testing.assert_allclose(movie.concentration[3], frames[6].reshape(10, 2, 10, 2).mean(axis=(1, 3)))
    np.testing.assert_allclose(movie.wind_angle[3], wind[6])
    env = Env(config)
    env.reset(5)
    first = env.movie_frame
    np.testing.assert_allclose(env.expected_reading_field(), movie.concentration[first])


def test_a_grid_without_a_cell_size_takes_the_presets_cells_and_episode(tmp_path):
    # room: 0.5 m cells, 200-step searches; the movie: 1 m pixels. The world's 10 x 10 cells cover
    # 5 m x 5 m of it, each cell inside one pixel, and an episode needs 201 frames.
    rng = np.random.default_rng(1)
    frames = rng.uniform(0, 3, (201, 10, 10))
    np.savez(tmp_path / "coarse.npz", concentration=frames, wind_angle=0.0, source=[2, 1], cell_m=1.0, frame_s=1.0)
    config = load_world(write_world(tmp_path, 'preset = "room"\nmovie = "coarse.npz"\nheight = 10\nwidth = 10\n')).env_config()
    assert (config.cell_m, config.source_row, config.source_col) == (0.5, 5, 3)
    np.testing.assert_allclose(config.movie.concentration[7], np.kron(frames[7, :5, :5], np.ones((2, 2))))
    config = load_world(write_world(tmp_path, 'preset = "room"\nmovie = "coarse.npz"\nheight = 10\n', "rows.toml")).env_config()
    assert (config.height, config.width, config.movie.width) == (10, 20, 20)  # room's 20 columns, 10 m of the movie
    np.testing.assert_allclose(config.movie.concentration[7], np.kron(frames[7, :5, :], np.ones((2, 2))))
    np.savez(tmp_path / "short.npz", concentration=frames[:150], wind_angle=0.0, source=[2, 1], cell_m=1.0, frame_s=1.0)
    with pytest.raises(ValueError, match=r"150 frames .* \(episode_length \+ 1 = 201\)"):
        load_world(write_world(tmp_path, 'preset = "room"\nmovie = "short.npz"\nheight = 10\nwidth = 10\n', "short.toml"))


def test_a_world_file_completes_a_bare_numpy_movie(tmp_path):
    # olfactory-navigation's format: a (time, y, x) array alone; the world file says the rest.
    frames = np.zeros((150, 12, 16), np.float32)
    frames[:, 6, 2:] = 4.0
    np.save(tmp_path / "bare.npy", frames)
    base = 'preset = "no_walls"\nmovie = "bare.npy"\n'
    with pytest.raises(ValueError, match="gives no cell_m: add movie_cell_m"):
        load_world(write_world(tmp_path, base))
    world = load_world(
        write_world(tmp_path, base + "movie_cell_m = 1.0\nmovie_frame_s = 1.0\nmovie_wind_deg = 0.0\nmovie_source = [6, 1]\n")
    )
    config = world.env_config()
    assert (config.height, config.width, config.source_row, config.source_col) == (12, 16, 6, 1)
    env = Env(config)
    env.reset(0)
    assert env.expected_reading(6, 9) == 4.0 and env.expected_reading(5, 9) == 0.0
    assert env.measured_wind_angle == 0.0


def test_an_hdf5_movie_is_read_by_its_dataset(tmp_path):
    with h5py.File(tmp_path / "plume.h5", "w") as f:
        f["frames"] = np.full((120, 10, 10), 0.5)
        f["other"] = np.zeros(3)
    base = 'preset = "no_walls"\nmovie = "plume.h5"\nmovie_cell_m = 1.0\nmovie_frame_s = 1.0\nmovie_wind_deg = 90.0\nmovie_source = [2, 2]\n'
    with pytest.raises(ValueError, match="holds no dataset 'concentration'"):
        load_world(write_world(tmp_path, base))
    config = load_world(write_world(tmp_path, base + 'movie_dataset = "frames"\n')).env_config()
    assert config.movie.frames == 120 and config.movie.peak == 0.5
    np.testing.assert_allclose(config.movie.wind_angle, np.pi / 2)


def test_a_movie_is_loaded_once_and_shared(tmp_path):
    np.savez(tmp_path / "m.npz", concentration=np.ones((101, 10, 10)), wind_angle=0.0, source=[5, 5], cell_m=1.0, frame_s=1.0)
    world = load_world(write_world(tmp_path, 'preset = "no_walls"\nmovie = "m.npz"\n'))
    a, b = world.env_config(), world.env_config()
    assert a.movie is b.movie and a == b
    settings = MovieSettings.from_dict(world.movie)
    assert load_movie(settings, world.preset, world.fields)[0] is a.movie
    vec = VecEnv(a, 4, 0, stream="test")
    vec.reset()
    assert vec.config.movie is a.movie
    again = pickle.loads(pickle.dumps(a))  # a sweep's worker gets the movie with its config
    assert again.movie.frames == 101 and again.to_dict() == a.to_dict()


def test_puff_worlds_evaluate_alike_every_time():
    world = preset_world("all_random").with_fields(plume="puff")
    first = evaluate("space_aware_infotaxis", world.env_config(), episodes=20, seed=3)
    again = evaluate("space_aware_infotaxis", world.env_config(), episodes=20, seed=3)
    np.testing.assert_array_equal(first.steps, again.steps)
    np.testing.assert_array_equal(first.successes, again.successes)


def test_the_puff_field_is_zero_on_walls_and_never_negative():
    config = preset_world("all_random").with_fields(plume="puff").env_config()
    env = Env(config)
    for seed in range(5):
        env.reset(seed)
        for _ in range(5):
            field = env.expected_reading_field()
            assert (field >= 0).all() and (field[env.walls] == 0).all()
            if env.done:
                break
            env.step(0 if env.position[0] > 0 else 1)


@pytest.mark.parametrize(
    "make, text, message",
    [
        (None, 'movie = "absent.npz"', "'.*absent.npz': no such file"),
        (lambda d: np.save(d / "m.npy", np.zeros((5, 5))), 'movie = "m.npy"', r"must be \(time, y, x\), got shape \(5, 5\)"),
        (lambda d: (d / "m.txt").write_text("1"), 'movie = "m.txt"', "must be one of .npy, .npz, .h5, .hdf5"),
        (
            lambda d: np.save(d / "m.npy", np.full((150, 10, 10), np.nan)),
            'movie = "m.npy"',
            "frame 0: the concentration at pixel",
        ),
        (lambda d: np.save(d / "m.npy", np.full((150, 10, 10), -1.0)), 'movie = "m.npy"', "every one must be finite and >= 0"),
        (
            lambda d: np.save(d / "m.npy", np.zeros((150, 10, 10))),
            'movie = "m.npy"\nmovie_source = [10, 3]',
            r"the source \[10, 3\] is outside",
        ),
        (lambda d: np.save(d / "m.npy", np.zeros((50, 10, 10))), 'movie = "m.npy"', "fewer than one episode needs"),
        (
            lambda d: np.save(d / "m.npy", np.zeros((150, 10, 10))),
            'movie = "m.npy"\nheight = 20\nwidth = 20',
            "less than the world's 20 x 20",
        ),
        (
            lambda d: np.save(d / "m.npy", np.zeros((150, 10, 10))),
            'movie = "m.npy"\nsource_row = 3',
            "source_row comes from the movie",
        ),
        (
            lambda d: np.save(d / "m.npy", np.zeros((150, 10, 10))),
            'movie = "m.npy"\nmovie_frame_s = -1.0',
            "frame_s must be finite and > 0",
        ),
        (lambda d: np.save(d / "m.npy", np.zeros((150, 10, 10), complex)), 'movie = "m.npy"', "must be real numbers"),
    ],
)
def test_bad_movies_are_refused_naming_the_file(tmp_path, make, text, message):
    if make is not None:
        make(tmp_path)
    settings = "" if "movie_source" in text else "movie_source = [2, 2]\n"
    if "movie_frame_s" not in text:
        settings += "movie_frame_s = 1.0\n"
    path = write_world(tmp_path, f'preset = "no_walls"\n{text}\nmovie_cell_m = 1.0\nmovie_wind_deg = 0.0\n{settings}')
    with pytest.raises(ValueError, match=message) as error:
        load_world(path)
    assert str(path) in str(error.value)


def test_a_movie_needs_its_arrays_whole_and_finite():
    with pytest.raises(ValueError, match="every concentration must be finite and >= 0"):
        Movie(np.full((2, 3, 3), np.inf), np.zeros(2))
    with pytest.raises(ValueError, match=r"\(time,\) or \(time, y, x\)"):
        Movie(np.zeros((2, 3, 3)), np.zeros((2, 3)))
    config = EnvConfig(plume="puff")
    with pytest.raises(ValueError, match="EnvConfig.movie must be given"):
        config.replace(plume="movie", source_mode="fixed")


@pytest.mark.parametrize(
    "field, value",
    [
        ("puff_amount", float("nan")),
        ("puff_release_rate", 0.0),
        ("wind_speed_mps", float("inf")),
        ("puff_substeps", 1),
        ("step_s", -1.0),
    ],
)
def test_bad_puff_fields_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"EnvConfig.{field}"):
        EnvConfig(plume="puff", **{field: value})


def test_a_learner_trains_on_a_puff_world(tmp_path):
    world = {"name": "puffy", "preset": "no_walls", "fields": {"plume": "puff"}, "source": "", "map": {}}
    cfg = recipe_config(
        "fast", config="no_walls", world=world, num_envs=4, batch_size=4, trace=4, learning_starts=50, warmup_episodes=4,
        eval_episodes=10, eval_updates=10**9, checkpoint_updates=10**9, replay_size=2000, threads=1, updates=30,
    )  # fmt: skip
    train(cfg, tmp_path / "puffy", progress=False)
    saved = json.loads((tmp_path / "puffy" / "config.json").read_text())
    assert saved["env"]["plume"] == "puff"
    assert json.loads((tmp_path / "puffy" / "summary.json").read_text())["counters"]["updates"] >= 30


def test_a_movie_larger_than_memory_is_refused_with_its_size(tmp_path, monkeypatch):
    from plumeseek import movies

    np.savez(tmp_path / "m.npz", concentration=np.ones((101, 10, 10)), wind_angle=0.0, source=[5, 5], cell_m=1.0, frame_s=1.0)
    np.save(tmp_path / "m.npy", np.ones((101, 10, 10)))
    monkeypatch.setattr(movies, "_available_bytes", lambda: 10_000)
    with pytest.raises(ValueError, match=r"m.npz'.*takes 0.1 MiB, more than the memory available"):
        load_world(write_world(tmp_path, 'preset = "no_walls"\nmovie = "m.npz"\n'))
    settings = "movie_cell_m = 1.0\nmovie_frame_s = 1.0\nmovie_wind_deg = 0.0\nmovie_source = [5, 5]\n"
    with pytest.raises(ValueError, match=r"m.npy'.*resampled to 101 steps of 10 x 10 cells it takes"):
        load_world(write_world(tmp_path, f'preset = "no_walls"\nmovie = "m.npy"\n{settings}', "npy.toml"))


def test_a_mixture_trains_on_eq47_and_puff_worlds_at_once(tmp_path):
    import csv

    puffy = write_world(tmp_path, 'preset = "no_walls"\nplume = "puff"\n', "puffy.toml")
    cfg = recipe_config(
        "fast", config="all_random", mix=[str(puffy)], num_envs=4, batch_size=4, trace=4, learning_starts=50,
        warmup_episodes=4, eval_episodes=10, eval_updates=30, checkpoint_updates=10**9, replay_size=2000, threads=1,
        updates=30,
    )  # fmt: skip
    assert [c.plume for c in cfg.env_configs()] == ["model", "puff"]
    train(cfg, tmp_path / "mixed", progress=False)
    with open(tmp_path / "mixed" / "validation_worlds.csv") as f:
        worlds = [row["world"] for row in csv.DictReader(f)]
    assert worlds == ["all_random", str(puffy)]
    with pytest.raises(ValueError, match=r"world .attic. must be a preset .*, or a world file FILE.toml"):
        recipe_config("fast", config="all_random", mix=["attic"])


def test_the_example_puff_world_is_no_walls_with_puffs():
    from pathlib import Path

    world = load_world(Path(__file__).resolve().parents[2] / "examples" / "puff.toml")
    assert world.env_config() == EnvConfig.preset("no_walls").replace(plume="puff")
