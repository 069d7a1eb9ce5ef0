"""Worlds: a preset plus the fields a user changes, from a TOML world file and ``--set``.

A world file (docs/worlds.md) names a preset, then any EnvConfig field; its walls may be drawn
as text (``#`` wall, ``.`` free, ``R`` fixed start, ``G`` fixed source) or read from a ROS
``map_server`` map (a YAML file and its occupancy image). Every command that takes ``--config``
also takes ``--world FILE.toml`` and ``--set FIELD=VALUE``. A :class:`World` is what runs,
reports and trained policies record: its name, where it came from, and the fields it changes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plumeseek._core import EnvConfig
from plumeseek.movies import MOVIE_FIELDS, SETTINGS, MovieSettings, load_movie

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

MAP_CHARS = {"#": "wall", ".": "free", "R": "fixed start", "G": "fixed source"}
# Fields a text map or a ROS map sets, so a world file may not also give them.
MAP_FIELDS = ("wall_mode", "fixed_walls")
TEXT_MAP_FIELDS = MAP_FIELDS + ("height", "width")
FIELD_DEFAULTS = EnvConfig().to_dict()


@dataclass
class World:
    """A preset and the EnvConfig fields that differ from it (JSON-ready: walls as lists)."""

    name: str
    preset: str
    fields: dict = field(default_factory=dict)
    source: str = ""  # the world file, or "" for a preset with --set only
    map: dict = field(default_factory=dict)  # the ROS map it was reduced from, if any
    movie: dict = field(default_factory=dict)  # the movie it plays (movies.MovieSettings), if any

    def env_config(self) -> EnvConfig:
        if not self.movie:
            return EnvConfig.preset(self.preset).replace(**self.fields) if self.fields else EnvConfig.preset(self.preset)
        config = EnvConfig.preset(self.preset)
        for name, value in self.fields.items():  # validated once, with the movie in place
            setattr(config, name, value)
        config.movie = load_movie(MovieSettings.from_dict(self.movie), self.preset, self.fields)[0]
        config.validate()
        return config

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "preset": self.preset,
            "fields": self.fields,
            "source": self.source,
            "map": self.map,
            "movie": self.movie,
        }

    @classmethod
    def from_dict(cls, data: dict) -> World:
        return cls(
            data["name"],
            data["preset"],
            dict(data.get("fields", {})),
            data.get("source", ""),
            dict(data.get("map", {})),
            dict(data.get("movie", {})),
        )

    def with_fields(self, **fields) -> World:
        """The same world with more fields set (validated), named as changed."""
        merged = {**self.fields, **fields}
        changed = ", ".join(f"{k}={v}" for k, v in fields.items())
        world = World(f"{self.name} ({changed})" if fields else self.name, self.preset, merged, self.source, self.map, self.movie)
        world.env_config()
        return world


def path_name(name: str) -> str:
    """A world's name as a file or directory name."""
    return re.sub(r"[^\w.=-]+", "_", name).strip("_")


SIZED_PRESET = re.compile(r"(?P<preset>\w+?)(?:@(?P<height>\d+)(?:x(?P<width>\d+))?)?")


def sized_preset(text: str) -> EnvConfig:
    """``PRESET``, or ``PRESET@N`` / ``PRESET@HxW``: that preset as a site of N x N (H x W) cells
    of its own cell size (EnvConfig.at_size: the same plume in metres, walls as often)."""
    match = SIZED_PRESET.fullmatch(text) if isinstance(text, str) else None
    names = EnvConfig.preset_names()
    if match is None or match["preset"] not in names:
        raise ValueError(f"world {text!r} must be a preset ({', '.join(names)}), PRESET@N or PRESET@HxW, e.g. hall@80")
    config = EnvConfig.preset(match["preset"])
    if match["height"] is None:
        return config
    height = int(match["height"])
    return config.at_size(height, int(match["width"] or height), config.cell_m)


def mix_world(entry: str) -> EnvConfig:
    """One world of train --mix: PRESET, PRESET@N or PRESET@HxW (sized_preset), or a world file
    (FILE.toml: any world, a puff plume or a movie included)."""
    if isinstance(entry, str) and entry.endswith(".toml"):
        return load_world(entry).env_config()
    try:
        return sized_preset(entry)
    except ValueError as error:
        raise ValueError(f"{error}, or a world file FILE.toml") from None


def preset_world(preset: str) -> World:
    """A preset by name, or PRESET@N / PRESET@HxW (sized_preset) with the fields its size changes."""
    config = sized_preset(preset)  # refuses an unknown name
    base = SIZED_PRESET.fullmatch(preset)["preset"]
    if base == preset:
        return World(preset, preset)
    defaults = EnvConfig.preset(base).to_dict()
    return World(preset, base, {name: value for name, value in config.to_dict().items() if value != defaults[name]})


# --------------------------------------------------------------------------- the command line
def parse_set(text: str) -> tuple[str, object]:
    """``FIELD=VALUE`` for one EnvConfig field, VALUE typed as the field."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ValueError(f"--set expects FIELD=VALUE, got {text!r}")
    if name not in FIELD_DEFAULTS:
        raise ValueError(f"--set {text}: EnvConfig has no field {name!r} (fields: {', '.join(FIELD_DEFAULTS)})")
    if name == "fixed_walls":
        raise ValueError("--set fixed_walls: draw walls in a world file (walls = ... or map = ...), see docs/worlds.md")
    kind = type(FIELD_DEFAULTS[name])
    if kind is bool:
        if value.lower() not in ("true", "false"):
            raise ValueError(f"--set {text}: {name} takes true or false, got {value!r}")
        return name, value.lower() == "true"
    try:
        typed = kind(value) if kind is str else (int(value) if kind is int else float(value))
    except ValueError:
        raise ValueError(f"--set {text}: {name} takes {'an integer' if kind is int else 'a number'}, got {value!r}") from None
    return name, typed


def field_range(text: str) -> tuple[str, list[float]]:
    """FIELD=LOW:HIGH, one item of --randomize or --prior; the C++ core checks the field and the range."""
    name, _, bounds = text.partition("=")
    try:
        low, high = (float(p) for p in bounds.split(":"))
    except ValueError:
        low = None
    if not name or low is None:
        raise argparse.ArgumentTypeError(f"expected FIELD=LOW:HIGH (for example a_s=0.25:4), got {text!r}")
    return name, [low, high]


def ranges_of(items: list | None, option: str = "--randomize") -> dict | None:
    """The items of --randomize or --prior as {field: [low, high]} (TrainConfig.randomize); each field once."""
    if items is None:
        return None
    names = [name for name, _ in items]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"{option}: each field once, got {', '.join(repeated)} more than once")
    return dict(items)


def world_from_args(config: str | None, world_file: str | None, sets: list[str] | None) -> World:
    """The world of a command: --config or --world (not both), then each --set."""
    if config is not None and world_file is not None:
        raise ValueError("give --config or --world, not both (a world file names its own preset)")
    world = load_world(world_file) if world_file is not None else preset_world(config or "all_random")
    overrides = dict(parse_set(text) for text in sets or ())
    return world.with_fields(**overrides) if overrides else world


# --------------------------------------------------------------------------- world files
def movie_world_text(world: World, movie_name: str) -> str:
    """A world file that plays the movie ``movie_name`` (beside it) recorded in ``world``: its
    preset and the fields it changes, less those the movie gives (plume, source, grid, cell size, walls)."""
    given = set(MOVIE_FIELDS) | set(MAP_FIELDS) | {"height", "width", "cell_m"}
    lines = [f"preset = {_toml_value(world.preset)}", f"movie = {_toml_value(movie_name)}"]
    lines += [f"{name} = {_toml_value(value)}" for name, value in world.fields.items() if name not in given]
    return "\n".join(lines) + "\n"


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    return repr(value)


def load_world(path: str | os.PathLike) -> World:
    """Reads a TOML world file; every error names the file, the line or field, and what is wrong."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"world file {str(path)!r} cannot be read: {error}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not a TOML file: {error}") from None
    where = _Locator(path, text)
    preset = data.pop("preset", None)
    if preset is None:
        raise ValueError(f'{path}: names no preset to start from (add preset = "all_random", "no_walls" or "fixed_start")')
    if preset not in EnvConfig.preset_names():
        raise ValueError(f"{where('preset')}: preset must be one of {', '.join(EnvConfig.preset_names())}, got {preset!r}")
    walls_text, map_file, movie_file = data.pop("walls", None), data.pop("map", None), data.pop("movie", None)
    movie_settings = {name: data.pop(f"movie_{name}") for name in SETTINGS if f"movie_{name}" in data}
    if movie_settings and movie_file is None:
        raise ValueError(f"{where('movie_' + next(iter(movie_settings)))}: movie_ settings need a movie = FILE")
    fields = {}
    for name, value in data.items():
        if name not in FIELD_DEFAULTS:
            raise ValueError(
                f"{where(name)}: unknown field {name!r} (a world file takes preset, walls, map, movie, the movie_ "
                f"settings ({', '.join('movie_' + n for n in SETTINGS)}) and the EnvConfig "
                f"fields: {', '.join(FIELD_DEFAULTS)})"
            )
        fields[name] = _checked_value(where(name), name, value)
    map_info = {}
    if walls_text is not None and map_file is not None:
        raise ValueError(f"{where('map')}: give walls or map, not both")
    if walls_text is not None:
        fields.update(_text_map(where, walls_text, fields))
    if map_file is not None:
        if not isinstance(map_file, str):
            raise ValueError(f"{where('map')}: map must be the path of a ROS map YAML file, got {map_file!r}")
        for name in MAP_FIELDS:
            if name in fields:
                raise ValueError(f"{where(name)}: {name} comes from the map; give one or the other")
        walls, map_info = read_ros_map(path.parent / map_file, fields, where)
        fields.update(wall_mode="fixed", fixed_walls=walls, cell_m=_map_cell_m(where, map_info, fields))
    movie = {}
    if movie_file is not None:
        movie = _movie_settings(where, path, movie_file, movie_settings, fields)
        try:
            fields.update(load_movie(MovieSettings.from_dict(movie), preset, fields)[1])
        except ValueError as error:
            raise ValueError(f"{where('movie')}: {error}") from None
    world = World(path.stem, preset, fields, str(path), map_info, movie)
    try:
        world.env_config()
    except ValueError as error:
        named = re.match(r"EnvConfig\.(\w+)", str(error))
        key = named.group(1) if named else ""
        if key not in data:  # a field the walls or the map set
            key = "walls" if walls_text is not None else "map" if map_file is not None else key
        raise ValueError(f"{where(key) if key else path}: {error}") from None
    return world


def _movie_settings(where: _Locator, path: Path, movie_file, settings: dict, fields: dict) -> dict:
    """A world file's movie = FILE and movie_ settings, checked, as MovieSettings.to_dict()."""
    if not isinstance(movie_file, str):
        raise ValueError(f"{where('movie')}: movie must be the path of a movie file (.npy, .npz, .h5), got {movie_file!r}")
    for name in MOVIE_FIELDS:
        if name in fields:
            raise ValueError(f"{where(name)}: {name} comes from the movie; give one or the other")
    checked = {}
    for name, value in settings.items():
        line = where(f"movie_{name}")
        if name == "source":
            ok = (
                isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
            )
            if not ok:
                raise ValueError(f"{line}: movie_source must be [row, column] of the source's pixel, got {value!r}")
            value = tuple(value)
        elif name == "dataset":
            if not isinstance(value, str):
                raise ValueError(f"{line}: movie_dataset must be the name of an array in the file, got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{line}: movie_{name} must be a finite number, got {value!r}")
        checked[name] = value
    return MovieSettings(str((path.parent / movie_file).resolve()), **checked).to_dict()


def _map_cell_m(where: _Locator, map_info: dict, fields: dict) -> float:
    """The cell size a ROS map gives its world: square cells only, and the world file's cell_m,
    if it gives one, must agree with it."""
    tall, wide = map_info["cell_m"]
    rows, cols = map_info["pixels"]
    if not math.isclose(tall, wide, rel_tol=1e-6):
        raise ValueError(
            f"{where('map')}: the map's cells would be {tall:g} m tall and {wide:g} m wide ({rows} x {cols} pixels "
            f"on a {fields['height']} x {fields['width']} grid): cells must be square, so give height and width "
            f"in the image's proportions"
        )
    given = fields.get("cell_m")
    if given is not None and not math.isclose(given, tall, rel_tol=1e-6):
        raise ValueError(
            f"{where('cell_m')}: cell_m = {given:g} disagrees with the map's cells of {tall:g} m "
            f"(resolution {map_info['resolution_m']:g} m, {rows / int(fields['height']):g} pixels per cell)"
        )
    return tall


class _Locator:
    """'file:line' of a key, for error messages (TOML parsers do not keep line numbers)."""

    def __init__(self, path: Path, text: str):
        self.path, self.lines = path, text.splitlines()

    def line_of(self, key: str) -> int | None:
        pattern = re.compile(rf"^\s*{re.escape(key)}\s*=")
        return next((i + 1 for i, line in enumerate(self.lines) if pattern.match(line)), None)

    def __call__(self, key: str, offset: int = 0) -> str:
        line = self.line_of(key)
        return f"{self.path}:{line + offset}" if line is not None else f"{self.path} ({key})"


def _checked_value(where: str, name: str, value):
    if name == "fixed_walls":
        return value  # fixed_walls as an array of 0/1 rows: EnvConfig checks it
    kind = type(FIELD_DEFAULTS[name])
    ok = (
        isinstance(value, str)
        if kind is str
        else isinstance(value, bool)
        if kind is bool
        else isinstance(value, int) and not isinstance(value, bool)
        if kind is int
        else isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    )
    if not ok:
        expected = {str: "a string", bool: "true or false", int: "an integer", float: "a finite number"}[kind]
        raise ValueError(f"{where}: {name} must be {expected}, got {value!r}")
    return float(value) if kind is float else value


def _text_map(where: _Locator, text, fields: dict) -> dict:
    """The fields a text map sets: its size, its walls, and R / G as a fixed start / source."""
    if not isinstance(text, str):
        raise ValueError(f"{where('walls')}: walls must be a string of rows ('#' wall, '.' free, 'R' start, 'G' source)")
    for name in TEXT_MAP_FIELDS:
        if name in fields:
            raise ValueError(f"{where(name)}: {name} comes from the walls map; give one or the other")
    # A newline right after the opening quotes is not part of a TOML multi-line string: row 1 is the next line.
    first_line = 1 if re.search(r"^\s*walls\s*=\s*('''|\"\"\")\s*$", "\n".join(where.lines), re.M) else 0
    rows = text.strip("\n").split("\n")
    width = len(rows[0])
    out = {"height": len(rows), "width": width, "wall_mode": "fixed"}
    walls = np.zeros((len(rows), width), np.uint8)
    marks = {}
    for r, row in enumerate(rows):
        line = where("walls", first_line + r)
        if len(row) != width:
            raise ValueError(
                f"{line}: row {r} has {len(row)} cells, row 0 has {width}: every row of the map needs the same length"
            )
        for c, char in enumerate(row):
            if char not in MAP_CHARS:
                raise ValueError(
                    f"{line}: {char!r} at column {c} is not a map cell: use "
                    + ", ".join(f"'{k}' ({v})" for k, v in MAP_CHARS.items())
                )
            if char == "#":
                walls[r, c] = 1
            elif char in "RG":
                if char in marks:
                    raise ValueError(f"{line}: a second {char!r} at column {c}; the map may mark one {MAP_CHARS[char]}")
                marks[char] = (r, c)
    out["fixed_walls"] = walls.tolist()
    for char, (mode, row, col) in {
        "R": ("start_mode", "start_row", "start_col"),
        "G": ("source_mode", "source_row", "source_col"),
    }.items():
        if char in marks:
            for name in (mode, row, col):
                if name in fields:
                    raise ValueError(f"{where(name)}: {name} comes from the {char!r} of the walls map; give one or the other")
            out[mode], (out[row], out[col]) = "fixed", marks[char]
    return out


# --------------------------------------------------------------------------- ROS maps
ROS_MODES = ("trinary", "scale")


def read_ros_map(yaml_path: Path, fields: dict, where: _Locator) -> tuple[list, dict]:
    """A ROS map_server map reduced to the grid (height x width of the world file): a cell is a
    wall if any pixel in it is occupied or unknown (between the thresholds, or transparent)."""
    import yaml
    from PIL import Image, UnidentifiedImageError

    if "height" not in fields or "width" not in fields:
        raise ValueError(f"{where('map')}: a map needs the grid size: give height and width in the world file")
    try:
        meta = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise ValueError(f"ROS map {str(yaml_path)!r} cannot be read: {error}") from None
    if not isinstance(meta, dict):
        raise ValueError(
            f"{yaml_path}: not a ROS map YAML file (expected keys image, resolution, occupied_thresh, free_thresh, negate)"
        )
    for key in ("image", "resolution", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise ValueError(f"{yaml_path}: missing {key!r}")
    mode = meta.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise ValueError(
            f"{yaml_path}: mode must be one of {', '.join(ROS_MODES)} (raw maps hold occupancy values, not an image), got {mode!r}"
        )
    for key in ("resolution", "occupied_thresh", "free_thresh"):
        value = meta[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{yaml_path}: {key} must be a number, got {value!r}")
    if meta["resolution"] <= 0:
        raise ValueError(f"{yaml_path}: resolution must be > 0 (metres per pixel), got {meta['resolution']!r}")
    occupied, free = float(meta["occupied_thresh"]), float(meta["free_thresh"])
    if not 0 <= free <= 1 or not 0 <= occupied <= 1:
        raise ValueError(f"{yaml_path}: occupied_thresh and free_thresh must be in 0..1, got {occupied!r} and {free!r}")
    if free > occupied:
        raise ValueError(f"{yaml_path}: free_thresh ({free!r}) must not exceed occupied_thresh ({occupied!r})")
    negate = meta.get("negate", 0)
    if negate not in (0, 1):
        raise ValueError(f"{yaml_path}: negate must be 0 or 1, got {negate!r}")
    image_path = yaml_path.parent / str(meta["image"])
    try:
        with Image.open(image_path) as image:
            image.load()
            has_alpha = "A" in image.getbands()
            rgba = np.asarray(image.convert("RGBA"), dtype=np.float64)
    except (OSError, UnidentifiedImageError) as error:
        raise ValueError(f"{yaml_path}: its image {str(image_path)!r} cannot be read: {error}") from None
    height, width = int(fields["height"]), int(fields["width"])
    pixels_h, pixels_w = rgba.shape[:2]
    if pixels_h < height or pixels_w < width:
        raise ValueError(f"{yaml_path}: its image is {pixels_w} x {pixels_h} pixels, too small for a {height} x {width} grid")
    # map_server: the mean of the colour channels, p = (255 - mean) / 255 (or mean / 255 with negate).
    mean = rgba[..., :3].mean(axis=2)
    p = mean / 255.0 if negate else (255.0 - mean) / 255.0
    # Only free pixels are free: occupied (p > occupied_thresh) and unknown ones are walls alike.
    blocked = ~(p < free) | ((rgba[..., 3] < 255) if has_alpha else False)
    rows = np.arange(pixels_h) * height // pixels_h
    cols = np.arange(pixels_w) * width // pixels_w
    walls = np.zeros((height, width), bool)
    np.logical_or.at(walls, (rows[:, None], cols[None, :]), blocked)
    info = {
        "yaml": str(yaml_path),
        "image": str(image_path),
        "pixels": [pixels_h, pixels_w],
        "resolution_m": float(meta["resolution"]),
        "cell_m": [pixels_h / height * float(meta["resolution"]), pixels_w / width * float(meta["resolution"])],
    }
    return walls.astype(np.uint8).tolist(), info
