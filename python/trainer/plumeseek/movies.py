"""Concentration movies: a recorded or simulated plume played as a world (docs/worlds.md).

A movie file holds concentrations over time on a grid, shaped (time, y, x) as the
``olfactory-navigation`` framework reads them, in ``.npy``, ``.npz`` or HDF5 (``.h5``,
``.hdf5``). Beside the concentrations a file, or the world file that names it, gives:

- ``source``: the source's pixel (row, column);
- ``cell_m``: the metres per pixel, and ``frame_s``: the seconds per frame;
- ``wind_angle``: the direction the wind blows (radians counter-clockwise from east, rows growing
  south, as ``Env.wind_angle``): one number, one per frame, or one per frame and pixel;
- ``walls``: optionally, the map's walls on the movie's grid (0/1, as ``plumeseek movie`` writes).

The movie is resampled to the world's grid and cell size (each cell the area-weighted mean of
the pixels it covers; the world's top-left corner is the movie's) and to one frame per step
(linear between frames). A movie is loaded once per process and shared by every environment.
``plumeseek movie`` writes a puff world's episode as a movie file (``write_movie``).
"""

from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plumeseek._core import Env, EnvConfig, Movie

SUFFIXES = (".npy", ".npz", ".h5", ".hdf5")
CONCENTRATION_KEY = "concentration"
# What a world file may say about its movie (key = "movie_" + name), when the file does not.
SETTINGS = ("source", "cell_m", "frame_s", "wind_deg", "dataset")
# The EnvConfig fields a movie sets, so a world file with a movie may not also give them.
MOVIE_FIELDS = ("plume", "source_mode", "source_row", "source_col")


@dataclass(frozen=True)
class MovieFile:
    """A movie file read lazily: its concentrations (a memory map or an HDF5 dataset) and what it says."""

    path: Path
    concentration: object  # an array-like of (time, y, x): np.memmap, np.ndarray or h5py.Dataset
    source: tuple[int, int] | None
    cell_m: float | None
    frame_s: float | None
    wind_angle: np.ndarray | None
    walls: np.ndarray | None


def _fail(path, what: str) -> ValueError:
    return ValueError(f"movie {str(path)!r}: {what}")


def _available_bytes() -> int:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not Linux
        return 1 << 62


def _size_text(size: int) -> str:
    return f"{size / 2**30:.1f} GiB" if size >= 2**30 else f"{size / 2**20:.1f} MiB"


def read_movie_file(path: str | os.PathLike, dataset: str | None = None) -> MovieFile:
    """Opens a movie file; every error names the file and what is wrong with it."""
    path = Path(path)
    if not path.is_file():
        raise _fail(path, "no such file")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise _fail(path, f"must be one of {', '.join(SUFFIXES)}, got {suffix or 'no suffix'}")
    extras: dict = {}
    try:
        if suffix == ".npy":
            concentration = np.load(path, mmap_mode="r", allow_pickle=False)
        elif suffix == ".npz":
            archive = np.load(path, allow_pickle=False)
            key = dataset or (CONCENTRATION_KEY if CONCENTRATION_KEY in archive.files else None)
            if key is None and len(archive.files) == 1:
                key = archive.files[0]
            if key is None or key not in archive.files:
                raise _fail(path, f"holds no array {key or CONCENTRATION_KEY!r} (it holds {', '.join(archive.files)})")
            with zipfile.ZipFile(path) as z:  # np.load reads a member whole: refuse one larger than memory
                size = z.getinfo(f"{key}.npy").file_size
            if size > _available_bytes():
                raise _fail(path, f"its {key!r} takes {_size_text(size)}, more than the memory available")
            concentration = archive[key]
            extras = {name: archive[name] for name in ("source", "cell_m", "frame_s", "wind_angle", "walls") if name in archive}
        else:
            import h5py

            handle = h5py.File(path, "r")
            names = [name for name, item in handle.items() if isinstance(item, h5py.Dataset)]
            key = dataset or (CONCENTRATION_KEY if CONCENTRATION_KEY in names else names[0] if len(names) == 1 else None)
            if key is None or key not in handle or not isinstance(handle[key], h5py.Dataset):
                raise _fail(path, f"holds no dataset {key or CONCENTRATION_KEY!r} (it holds {', '.join(names) or 'none'})")
            concentration = handle[key]  # read frame by frame
            extras = {name: handle[name][()] for name in ("source", "cell_m", "frame_s", "wind_angle", "walls") if name in handle}
    except ValueError:
        raise
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise _fail(path, f"cannot be read: {error}") from None
    if getattr(concentration, "ndim", None) != 3:
        shape = getattr(concentration, "shape", None)
        raise _fail(path, f"the concentration must be (time, y, x), got shape {shape}")
    if not np.issubdtype(concentration.dtype, np.number) or np.issubdtype(concentration.dtype, np.complexfloating):
        raise _fail(path, f"the concentration must be real numbers, got {concentration.dtype}")
    source = extras.get("source")
    return MovieFile(
        path,
        concentration,
        tuple(int(v) for v in np.asarray(source).ravel()) if source is not None else None,
        float(extras["cell_m"]) if "cell_m" in extras else None,
        float(extras["frame_s"]) if "frame_s" in extras else None,
        np.asarray(extras["wind_angle"], np.float64) if "wind_angle" in extras else None,
        np.asarray(extras["walls"]) if "walls" in extras else None,
    )


def _overlaps(cells: int, cell_m: float, pixels: int, pixel_m: float) -> np.ndarray:
    """(cells, pixels): the share of each world cell that each movie pixel covers (rows sum to 1)."""
    cell_edges = np.arange(cells + 1) * cell_m
    pixel_edges = np.arange(pixels + 1) * pixel_m
    low = np.maximum(cell_edges[:-1, None], pixel_edges[None, :-1])
    high = np.minimum(cell_edges[1:, None], pixel_edges[None, 1:])
    return np.clip(high - low, 0.0, None) / cell_m


@dataclass(frozen=True)
class MovieSettings:
    """What a world's movie is: its file and the values that the file may lack or the world file overrides."""

    path: str
    source: tuple[int, int] | None = None
    cell_m: float | None = None
    frame_s: float | None = None
    wind_deg: float | None = None
    dataset: str | None = None

    def to_dict(self) -> dict:
        """JSON-ready: what is set."""
        return {name: list(v) if isinstance(v, tuple) else v for name, v in self.__dict__.items() if v is not None}

    @classmethod
    def from_dict(cls, data: dict) -> MovieSettings:
        return cls(**{**data, **({"source": tuple(data["source"])} if "source" in data else {})})


def movie_fields(settings: MovieSettings, preset: str, fields: dict) -> tuple[Movie, dict]:
    """The Movie a world plays, resampled to its grid, and the fields it sets: plume, the fixed
    source, and (where the world file gives none) the grid, cell size and walls of the movie.
    `fields` are the world's changes to `preset`, whose values stand where they give none."""
    base = EnvConfig.preset(preset)
    movie = read_movie_file(settings.path, settings.dataset)
    path = movie.path
    frames, pixels_h, pixels_w = (int(n) for n in movie.concentration.shape)
    pixel_m = settings.cell_m if settings.cell_m is not None else movie.cell_m
    frame_s = settings.frame_s if settings.frame_s is not None else movie.frame_s
    source = settings.source if settings.source is not None else movie.source
    for name, value in (("cell_m", pixel_m), ("frame_s", frame_s)):
        if value is None:
            raise _fail(path, f"gives no {name}: add movie_{name} to the world file")
        if not (math.isfinite(value) and value > 0):
            raise _fail(path, f"{name} must be finite and > 0, got {value!r}")
    if source is None:
        raise _fail(path, "gives no source: add movie_source = [row, column] (the source's pixel) to the world file")
    if len(source) != 2 or not (0 <= source[0] < pixels_h and 0 <= source[1] < pixels_w):
        raise _fail(path, f"the source {list(source)} is outside the movie's {pixels_h} x {pixels_w} pixels")
    out = {"plume": "movie", "source_mode": "fixed"}
    same_grid = "height" not in fields and "width" not in fields and "cell_m" not in fields
    if same_grid:
        out.update(height=pixels_h, width=pixels_w, cell_m=pixel_m)
    height = int(fields.get("height", out.get("height", base.height)))
    width = int(fields.get("width", out.get("width", base.width)))
    cell_m = float(fields.get("cell_m", out.get("cell_m", base.cell_m)))
    if height * cell_m > pixels_h * pixel_m * (1 + 1e-9) or width * cell_m > pixels_w * pixel_m * (1 + 1e-9):
        raise _fail(
            path,
            f"covers {pixels_h * pixel_m:g} m x {pixels_w * pixel_m:g} m, less than the world's {height} x {width} cells "
            f"of {cell_m:g} m",
        )
    out["source_row"] = int((source[0] + 0.5) * pixel_m // cell_m)
    out["source_col"] = int((source[1] + 0.5) * pixel_m // cell_m)
    if movie.walls is not None and "fixed_walls" not in fields:
        if movie.walls.shape != (height, width):
            raise _fail(
                path, f"its walls are {movie.walls.shape[0]} x {movie.walls.shape[1]}, not the world's {height} x {width}"
            )
        out.update(wall_mode="fixed", fixed_walls=np.asarray(movie.walls, np.uint8).tolist())
    episode_length = int(fields.get("episode_length", base.episode_length))
    step_s = float(fields.get("step_s", base.step_s))
    steps = int(math.floor((frames - 1) * frame_s / step_s + 1e-9)) + 1
    if steps < episode_length + 1:
        raise _fail(
            path,
            f"{frames} frames of {frame_s:g} s make {steps} steps of {step_s:g} s, fewer than one episode needs "
            f"(episode_length + 1 = {episode_length + 1})",
        )
    needed = steps * height * width * 8 * 2  # the resampled movie, and the core's copy of it
    if needed > _available_bytes():
        raise _fail(
            path,
            f"resampled to {steps} steps of {height} x {width} cells it takes {_size_text(needed)}, "
            "more than the memory available",
        )
    rows = _overlaps(height, cell_m, pixels_h, pixel_m)
    cols = _overlaps(width, cell_m, pixels_w, pixel_m)
    same_cells = pixels_h == height and pixels_w == width and math.isclose(pixel_m, cell_m, rel_tol=1e-12)
    wind = _wind(path, settings.wind_deg, movie.wind_angle, frames, pixels_h, pixels_w)
    wind_u, wind_v = np.cos(wind), np.sin(wind)  # directions blend as unit vectors
    concentration = np.empty((steps, height, width))
    angles = np.empty((steps,) if wind.ndim == 1 else (steps, height, width))
    for k in range(steps):
        before, weight = _between_frames(k * step_s / frame_s, frames)
        frame = _blend(movie.concentration, before, weight)
        if not np.all(np.isfinite(frame)) or (frame < 0).any():
            bad = tuple(np.argwhere(~np.isfinite(frame) | (frame < 0))[0])
            raise _fail(
                path, f"frame {before}: the concentration at pixel {bad} is {frame[bad]!r}; every one must be finite and >= 0"
            )
        concentration[k] = frame if same_cells else rows @ frame @ cols.T
        if weight == 0.0 and (wind.ndim == 1 or same_cells):
            angles[k] = wind[before]  # exactly the file's
        else:
            u, v = _blend(wind_u, before, weight), _blend(wind_v, before, weight)
            angles[k] = np.arctan2(v, u) if wind.ndim == 1 else np.arctan2(rows @ v @ cols.T, rows @ u @ cols.T)
    try:
        return Movie(concentration, angles), out
    except ValueError as error:
        raise _fail(path, str(error).removeprefix("movie: ")) from None


def _between_frames(t: float, frames: int) -> tuple[int, float]:
    """The frame at or before time t (in frames) and the weight of the next one."""
    before = min(int(math.floor(t + 1e-9)), frames - 1)
    weight = t - before if before < frames - 1 else 0.0
    return before, (weight if weight > 1e-9 else 0.0)


def _blend(frames, before: int, weight: float) -> np.ndarray:
    frame = np.asarray(frames[before], np.float64)
    return frame if weight == 0.0 else (1 - weight) * frame + weight * np.asarray(frames[before + 1], np.float64)


def _wind(path, wind_deg: float | None, wind_angle, frames: int, pixels_h: int, pixels_w: int) -> np.ndarray:
    """The wind in radians, (frames,) or (frames, y, x): the world file's movie_wind_deg, else the file's wind_angle."""
    if wind_deg is not None:
        wind = np.full(frames, math.radians(wind_deg))
    elif wind_angle is not None:
        wind = np.asarray(wind_angle, np.float64)
        wind = np.full(frames, float(wind)) if wind.ndim == 0 else wind
    else:
        raise _fail(path, "gives no wind: add movie_wind_deg (the direction it blows, degrees from east) to the world file")
    if wind.shape not in ((frames,), (frames, pixels_h, pixels_w)):
        raise _fail(
            path, f"its wind_angle must be one number, ({frames},) or ({frames}, {pixels_h}, {pixels_w}), got {wind.shape}"
        )
    if not np.all(np.isfinite(wind)):
        raise _fail(path, "every wind angle must be finite")
    return wind


_LOADED: dict = {}


def load_movie(settings: MovieSettings, preset: str, fields: dict) -> tuple[Movie, dict]:
    """movie_fields, once per file version, settings, preset and grid in this process."""
    path = Path(settings.path)
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        stamp = None

    def key(given: dict) -> tuple:
        grid = tuple(given.get(name) for name in ("height", "width", "cell_m", "step_s", "episode_length"))
        return (str(path.resolve()), stamp, settings, preset, grid, "fixed_walls" in given)

    if key(fields) not in _LOADED:
        loaded = movie_fields(settings, preset, fields)
        _LOADED[key(fields)] = _LOADED[key({**fields, **loaded[1]})] = loaded  # the world's fields find it too
    return _LOADED[key(fields)]


def write_movie(path: str | os.PathLike, env: Env, frames: int) -> Path:
    """The current episode of a puff world as a movie file (.npz): its concentrations and the wind
    at every cell from its first reading, one frame per step, with its source, walls and scales."""
    path = Path(path)
    if path.suffix.lower() != ".npz":
        raise ValueError(f"movie {str(path)!r}: plumeseek writes .npz movies, give a file name ending in .npz")
    movie = env.record_movie(frames)
    config = env.config
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        concentration=movie.concentration,
        wind_angle=movie.wind_angle,
        source=np.array(env.source),
        cell_m=config.cell_m,
        frame_s=config.step_s,
        walls=env.walls.astype(np.uint8),
        start=np.array(env.start),
        episode_seed=np.uint64(env.episode_seed),
    )
    return path
