"""The egocentric view: the same planes as a cell-by-cell reference on any grid, the robot at its
centre, the whole grid in its coarsest scale, and bad observations refused by name."""

import math

import numpy as np
import pytest

from plumeseek_runtime.egocentric import CENTRE, MAX_SIDE, MIN_SIDE, SCALES, WINDOW, egocentric_view, plane_names, view_channels


def random_observation(rng, height, width, observation="belief", trajectory="visits"):
    """A belief observation with a robot cell, some visited cells, walls and a posterior."""
    channels = 6 if observation == "belief_distance" else 5
    obs = np.zeros((channels, height, width), np.float32)
    visited = rng.random((height, width)) < 0.2
    counts = rng.integers(1, 5, (height, width))
    obs[0] = np.where(visited, counts if trajectory == "visits" else 0.5, 0.0)
    row, col = rng.integers(height), rng.integers(width)
    obs[0, row, col] = -counts[row, col] if trajectory == "visits" else 1.0
    seen = obs[0] != 0
    obs[1] = np.where(seen, rng.poisson(3.0, (height, width)), 0)
    obs[2] = np.where(seen, rng.random((height, width)), 0)
    obs[3] = (rng.random((height, width)) < 0.15) & ~seen
    posterior = rng.random((height, width)) * (obs[3] == 0)
    obs[4] = posterior / posterior.sum()
    if channels == 6:
        obs[5] = rng.random((height, width)) * 20
    return obs


def reference_view(obs, observation, trajectory):
    """The planes of one observation, view cell by view cell, from their definition."""
    _, height, width = obs.shape
    path = obs[0]
    current = path > 0.75 if trajectory == "paper" else path < -0.5
    row, col = np.argwhere(current)[0]
    planes = []
    for scale in SCALES:
        view = np.zeros((8 if observation == "belief_distance" else 7, WINDOW, WINDOW))
        for i in range(WINDOW):
            for j in range(WINDOW):
                top = row - CENTRE * scale - scale // 2 + i * scale
                left = col - CENTRE * scale - scale // 2 + j * scale
                cells = [
                    (r, c)
                    for r in range(top, top + scale)
                    for c in range(left, left + scale)
                    if 0 <= r < height and 0 <= c < width
                ]
                seen = [(r, c) for r, c in cells if path[r, c] != 0]
                visits = [1.0 if trajectory == "paper" else math.log1p(abs(path[r, c])) for r, c in seen]
                mean = lambda values, over: sum(values) / len(over) if over else 0.0
                mass = sum(float(obs[4, r, c]) for r, c in cells)
                view[0, i, j] = mean(visits, cells)
                view[1, i, j] = mean([math.log1p(obs[1, r, c]) for r, c in seen], seen)
                view[2, i, j] = mean([math.cos(2 * math.pi * obs[2, r, c]) for r, c in seen], seen)
                view[3, i, j] = mean([math.sin(2 * math.pi * obs[2, r, c]) for r, c in seen], seen)
                view[4, i, j] = (sum(float(obs[3, r, c]) for r, c in cells) + scale * scale - len(cells)) / scale**2
                view[5, i, j] = math.log1p(mass / len(cells) * height * width) if cells else 0.0
                view[6, i, j] = mass
                if observation == "belief_distance":
                    view[7, i, j] = mean([1.0 / (1.0 + obs[5, r, c]) for r, c in cells], cells)
        planes.append(view)
    return np.concatenate(planes)


@pytest.mark.parametrize(
    "height,width,observation,trajectory",
    [
        (8, 8, "belief", "visits"),
        (13, 21, "belief_distance", "visits"),
        (10, 10, "belief", "paper"),
        (40, 17, "belief", "visits"),
    ],
)
def test_the_view_matches_its_definition_cell_by_cell(height, width, observation, trajectory):
    rng = np.random.default_rng(height * width)
    obs = np.stack([random_observation(rng, height, width, observation, trajectory) for _ in range(3)])
    view = egocentric_view(obs, observation, trajectory)
    assert view.shape == (3, view_channels(observation), WINDOW, WINDOW) and view.dtype == np.float32
    assert len(plane_names(observation)) == view.shape[1]
    for k in range(3):
        np.testing.assert_allclose(view[k], reference_view(obs[k], observation, trajectory), atol=1e-5)


@pytest.mark.parametrize("side", [MIN_SIDE, 20, 40, 80, MAX_SIDE])
def test_the_coarsest_scale_holds_the_whole_posterior_from_every_corner(side):
    rng = np.random.default_rng(side)
    obs = random_observation(rng, side, side)
    for row, col in ((0, 0), (0, side - 1), (side - 1, 0), (side - 1, side - 1)):
        placed = obs.copy()
        placed[0] = np.abs(placed[0])
        placed[0, row, col] = -1.0
        view = egocentric_view(placed[None], "belief", "visits")[0]
        mass = view[plane_names("belief").index(f"mass@{SCALES[-1]}")]
        assert mass.sum() == pytest.approx(1.0, abs=1e-5)


def test_a_neighbourhood_reads_the_same_wherever_it_lies_on_whatever_grid():
    """The finest scale depends on the robot's surroundings only: the same 11 x 11 patch of a
    10 x 10 room and of a 60 x 60 hall, placed anywhere, gives the same planes."""
    rng = np.random.default_rng(7)
    patch = random_observation(rng, WINDOW, WINDOW)
    patch[0] = np.abs(patch[0])
    patch[0, CENTRE, CENTRE] = -2.0
    fine = [f"{name}@1" for name in ("visits", "reading", "wind_cos", "wind_sin", "walls")]
    views = []
    for side, row, col in ((11, 0, 0), (60, 3, 40), (60, 49, 0)):
        obs = np.zeros((5, side, side), np.float32)
        obs[:, row : row + WINDOW, col : col + WINDOW] = patch
        obs[4] = 1.0 / (side * side)
        view = egocentric_view(obs[None], "belief", "visits")[0]
        views.append(view[[plane_names("belief").index(name) for name in fine]])
    np.testing.assert_array_equal(views[1], views[2])
    np.testing.assert_allclose(views[0], views[1], atol=1e-6)


def test_cells_beyond_the_grid_are_walls_and_the_robot_is_at_the_centre():
    obs = np.zeros((5, 8, 8), np.float32)
    obs[0, 0, 0] = -1.0
    obs[4] = 1.0 / 64
    view = egocentric_view(obs[None], "belief", "visits")[0]
    names = plane_names("belief")
    walls, visits = view[names.index("walls@1")], view[names.index("visits@1")]
    assert walls[:CENTRE].min() == 1.0 and walls[:, :CENTRE].min() == 1.0  # above and left of the corner
    assert walls[CENTRE:, CENTRE:].max() == 0.0  # the free 8 x 8 grid below and right of it
    assert visits[CENTRE, CENTRE] == pytest.approx(math.log1p(1.0))
    assert view[names.index("belief@1"), CENTRE, CENTRE] == pytest.approx(math.log(2.0))


def test_a_wider_view_holds_the_policies_view_at_its_centre():
    """A view of another reach (a probe's network) reads the same planes: the 11 x 11 centre of
    a 21-cell window at each scale is the policies' view."""
    rng = np.random.default_rng(3)
    obs = np.stack([random_observation(rng, 40, 33, "belief", "visits") for _ in range(2)])
    wide = egocentric_view(obs, "belief", "visits", window=21)
    assert wide.shape == (2, view_channels("belief"), 21, 21)
    centre = slice(10 - CENTRE, 10 + CENTRE + 1)
    np.testing.assert_allclose(wide[:, :, centre, centre], egocentric_view(obs, "belief", "visits"), atol=1e-6)
    fine = egocentric_view(obs, "belief", "visits", window=21, scales=(1,))
    np.testing.assert_array_equal(fine, wide[:, : len(plane_names("belief")) // len(SCALES)])


@pytest.mark.parametrize(
    "options,message",
    [
        ({"window": 10}, r"window must be an odd .*got 10"),
        ({"window": 0}, "got 0"),
        ({"scales": ()}, r"scales .*got \(\)"),
        ({"scales": (1, 0)}, r"got \(1, 0\)"),
    ],
)
def test_a_view_of_no_reach_is_refused_by_name(options, message):
    obs = np.zeros((1, 5, 10, 10), np.float32)
    obs[0, 0, 0, 0] = -1.0
    with pytest.raises(ValueError, match=message):
        egocentric_view(obs, "belief", "visits", **options)


@pytest.mark.parametrize(
    "shape,message",
    [
        ((1, 5, 7, 7), r"8 to 83 cells a side, got 7 x 7"),
        ((1, 5, 84, 20), r"got 84 x 20"),
        ((1, 4, 10, 10), r"\(batch, 5, H, W\)"),
        ((5, 10, 10), r"\(batch, 5, H, W\)"),
    ],
)
def test_an_observation_the_view_cannot_read_is_refused_by_name(shape, message):
    obs = np.zeros(shape, np.float32)
    if len(shape) == 4:
        obs[:, 0, 0, 0] = -1.0
    with pytest.raises(ValueError, match=message):
        egocentric_view(obs, "belief", "visits")


def test_a_trajectory_without_exactly_one_robot_cell_is_refused():
    obs = np.zeros((2, 5, 10, 10), np.float32)
    obs[0, 0, 2, 2] = -1.0
    with pytest.raises(ValueError, match="observation 1: .* exactly one robot cell, it marks 0"):
        egocentric_view(obs, "belief", "visits")
    with pytest.raises(ValueError, match="observation must be one of"):
        egocentric_view(obs, "paper", "visits")
