"""
plumeseek's C++ gas-plume simulator
"""

# Hand-kept from pybind11-stubgen's output (pip install pybind11-stubgen; pybind11-stubgen
# plumeseek._core); tests/python/test_core_stub.py checks it against the compiled module.
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing

__all__: list[str] = [
    "ACTIONS",
    "CHANNELS",
    "Env",
    "EnvConfig",
    "MAX_GRID_SIZE",
    "MAX_STREAM_SEED",
    "MIN_GRID_SIZE",
    "Movie",
    "NUM_ACTIONS",
    "OBSERVATIONS",
    "PRESETS",
    "Policy",
    "PuffPlume",
    "RANDOMIZABLE_FIELDS",
    "ReadingSearcher",
    "SITE_PRESETS",
    "SourceBelief",
    "TRAJECTORY_CURRENT",
    "TRAJECTORY_ENCODINGS",
    "TRAJECTORY_VISITED",
    "VecEnv",
    "bfs_distances",
    "evaluate_baseline",
    "greedy_move",
    "make_policy",
    "policy_names",
    "policy_seed",
    "seed_stream_of",
    "segment_blocked",
    "stream_episode_seed",
    "train_episode_seed",
]

class EnvConfig:
    __hash__: typing.ClassVar[None] = None
    a_c: float
    a_d: float
    a_r: float
    a_s: float
    a_w: float
    cell_m: float
    episode_length: int
    fixed_walls: numpy.typing.NDArray[numpy.bool_]
    free_connected: bool
    height: int
    min_start_distance: int
    reward_failure: float
    reward_step: float
    reward_success: float
    source_col: int
    source_mode: str
    source_row: int
    start_col: int
    start_mode: str
    start_row: int
    sensor_background: float
    sensor_dropout: float
    sensor_gain: float
    success_distance: int
    trajectory: str
    observation: str
    plume: str
    puff_amount: float
    puff_diffusion: float
    puff_radius_m: float
    puff_release_rate: float
    puff_spread_rate: float
    puff_substeps: int
    step_s: float
    wall_length_max: int
    wall_length_min: int
    wall_mode: str
    wall_segments_max: int
    wall_segments_min: int
    width: int
    wind_diffusivity: float
    wind_drift_deg: float
    wind_meander_bandwidth: float
    wind_meander_damping: float
    wind_meander_gain: float
    wind_node_m: float
    wind_noise_deg: float
    wind_offset_deg: float
    wind_speed_mps: float
    @staticmethod
    def from_dict(arg0: dict) -> EnvConfig: ...
    def at_size(
        self,
        height: typing.SupportsInt | typing.SupportsIndex,
        width: typing.SupportsInt | typing.SupportsIndex,
        cell_m: typing.SupportsFloat | typing.SupportsIndex,
    ) -> EnvConfig:
        """
        This world as a site of height x width cells of cell_m metres: the same plume in metres, random walls as often and as long, never cutting a free cell off, the start and success distances in metres, an episode length in proportion to height + width, and at finer cells the puff sub-steps that keep a puff's move per sub-step within a cell.
        """
    @staticmethod
    def preset(name: str) -> EnvConfig: ...
    @staticmethod
    def preset_names() -> list[str]: ...
    def __copy__(self) -> EnvConfig: ...
    def __deepcopy__(self, arg0: dict) -> EnvConfig: ...
    def __eq__(self, arg0: EnvConfig) -> bool: ...
    def __getstate__(self) -> tuple: ...
    def __init__(self, **kwargs) -> None: ...
    def __repr__(self) -> str: ...
    def __setstate__(self, arg0: tuple) -> None: ...
    def replace(self, **kwargs) -> EnvConfig: ...
    def to_dict(self) -> dict: ...
    def validate(self) -> None: ...
    @property
    def channels(self) -> int:
        """
        Observation channels: 4, 5 with observation='belief', 6 with 'belief_distance'.
        """
    @property
    def movie(self) -> Movie | None:
        """
        The recorded plume of plume = 'movie' (a Movie on this grid), or None; not in to_dict.
        """
    @movie.setter
    def movie(self, arg1: Movie | None) -> None: ...
    @property
    def obs_shape(self) -> tuple[int, int, int]: ...
    @property
    def perturbed(self) -> bool:
        """
        Whether the world differs from the plume model the searchers reason with (a wind or sensor perturbation).
        """

class Movie:
    """
    A recorded plume on a world's grid, one frame per step (plumeseek.movies).
    """
    def __init__(self, concentration: numpy.typing.ArrayLike, wind_angle: numpy.typing.ArrayLike) -> None:
        """
        concentration: (time, y, x), finite and >= 0; wind_angle: radians, (time,) or (time, y, x).
        """
    def __getstate__(self) -> tuple: ...
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def concentration(self) -> numpy.typing.NDArray[numpy.float64]: ...
    @property
    def frames(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def peak(self) -> float: ...
    @property
    def width(self) -> int: ...
    @property
    def wind_angle(self) -> numpy.typing.NDArray[numpy.float64]: ...

class Env:
    def __init__(
        self,
        config: EnvConfig,
        model: EnvConfig | None = None,
        randomize: dict[str, tuple[typing.SupportsFloat, typing.SupportsFloat]] | None = None,
    ) -> None:
        """
        model: the EnvConfig the belief channel and the teachers reason with (default: config as given). randomize: {field: (low, high)} drawn uniformly per episode from its seed (RANDOMIZABLE_FIELDS).
        """
    def expected_reading(
        self, row: typing.SupportsInt | typing.SupportsIndex, col: typing.SupportsInt | typing.SupportsIndex
    ) -> float: ...
    def expected_reading_field(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]: ...
    def record_movie(self, frames: typing.SupportsInt | typing.SupportsIndex) -> Movie:
        """
        This episode's puff plume from its first reading, one frame per step with the wind at every cell: played as a movie world (source fixed at env.source), it gives this episode's readings.
        """
    def reset(self, episode_seed: typing.Any) -> None: ...
    def source_distance(self) -> int:
        """
        BFS moves from the robot to the source (for shaping and analysis).
        """
    def step(self, action: typing.Any) -> tuple[float, bool, bool, bool]:
        """
        Returns (reward, terminated, truncated, success).
        """
    @property
    def config(self) -> EnvConfig:
        """
        This episode's world (its randomized fields drawn).
        """
    @property
    def done(self) -> bool: ...
    @property
    def episode_seed(self) -> int: ...
    @property
    def last_reading(self) -> int: ...
    @property
    def obs(self) -> numpy.ndarray: ...
    @property
    def position(self) -> tuple[int, int]: ...
    @property
    def source(self) -> tuple[int, int]: ...
    @property
    def start(self) -> tuple[int, int]: ...
    @property
    def steps(self) -> int: ...
    @property
    def walls(self) -> numpy.typing.NDArray[numpy.bool]: ...
    @property
    def movie_frame(self) -> int:
        """
        The movie frame of this step (plume = 'movie').
        """
    @property
    def measured_wind_angle(self) -> float:
        """
        The wind direction measured at the latest reading (the true one unless perturbed).
        """
    @property
    def model(self) -> EnvConfig: ...
    @property
    def randomize(self) -> dict: ...
    @property
    def wind_angle(self) -> float: ...

class VecEnv:
    def __init__(
        self,
        config: EnvConfig,
        num_envs: typing.SupportsInt | typing.SupportsIndex,
        seed: typing.Any = 0,
        stream: str = "train",
        obs_buffer: typing.Any = None,
        track_distances: bool = False,
        model: EnvConfig | None = None,
        randomize: dict[str, tuple[typing.SupportsFloat, typing.SupportsFloat]] | None = None,
    ) -> None: ...
    def env(self, index: typing.SupportsInt | typing.SupportsIndex) -> Env: ...
    def episode_seed_of(self, env_index: typing.SupportsInt | typing.SupportsIndex, episode: typing.Any) -> int: ...
    def reset(self) -> None: ...
    def resume(self, episodes_started: typing.Any) -> None:
        """
        After a restart: with each env(i) reset to its episode episodes_started[i] - 1 and replayed, sets the episode counters and refreshes the per-env arrays.
        """
    def step(self, actions: typing.Any) -> None: ...
    @property
    def config(self) -> EnvConfig: ...
    @property
    def distances(self) -> numpy.ndarray: ...
    @property
    def episode_seeds(self) -> numpy.ndarray: ...
    @property
    def episode_steps(self) -> numpy.ndarray: ...
    @property
    def episodes_started(self) -> numpy.ndarray: ...
    @property
    def final_obs(self) -> numpy.ndarray: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs(self) -> numpy.ndarray: ...
    @property
    def rewards(self) -> numpy.ndarray: ...
    @property
    def randomize(self) -> dict: ...
    @property
    def seed(self) -> int: ...
    @property
    def step_distances(self) -> numpy.ndarray: ...
    @property
    def stream(self) -> str: ...
    @property
    def success(self) -> numpy.ndarray: ...
    @property
    def terminated(self) -> numpy.ndarray: ...
    @property
    def truncated(self) -> numpy.ndarray: ...

class PuffPlume:
    """
    The puff plume of plume = 'puff' alone, without a robot (plume/puff_plume.hpp).
    """
    def __init__(self, config: EnvConfig) -> None: ...
    def advance_step(self) -> None:
        """
        step_s seconds in puff_substeps sub-steps.
        """
    def concentration(
        self, row: typing.SupportsInt | typing.SupportsIndex, col: typing.SupportsInt | typing.SupportsIndex
    ) -> float: ...
    def concentration_field(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]: ...
    def reset(
        self,
        walls: typing.Any,
        source: tuple[typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex],
        wind_angle: typing.SupportsFloat | typing.SupportsIndex,
        seed: typing.Any,
    ) -> None:
        """
        A new plume from the seed: the wind at its mean, then grown for warmup_s before time 0.
        """
    def wind_angle_at(
        self, row: typing.SupportsInt | typing.SupportsIndex, col: typing.SupportsInt | typing.SupportsIndex
    ) -> float: ...
    @property
    def puffs(self) -> int: ...
    @property
    def time_s(self) -> float: ...
    @property
    def warmup_s(self) -> float: ...

class Policy:
    """
    A C++ baseline searcher: begin_episode(env, seed) after env.reset, then act(env).
    """
    def act(self, env: Env) -> int: ...
    def begin_episode(self, env: Env, seed: typing.SupportsInt | typing.SupportsIndex) -> None: ...

class ReadingSearcher:
    """
    Infotaxis, space-aware infotaxis, the sweep or the walk driven by a robot's own map, wind and readings.
    """
    def __init__(self, name: str) -> None: ...
    def begin(
        self,
        config: EnvConfig,
        walls: typing.Any,
        start: tuple[typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex],
        wind_angle: typing.SupportsFloat | typing.SupportsIndex,
        hypotheses: list[tuple[typing.SupportsFloat, typing.SupportsFloat, typing.SupportsFloat]] | None = None,
    ) -> None:
        """
        A new search from `start` on the map `walls` (H x W, 1 a wall) with the measured wind angle (radians).
        """
    def entropy_bits(self) -> float: ...
    def next_move(
        self,
        position: tuple[typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex],
        reading: typing.SupportsFloat | typing.SupportsIndex,
    ) -> int:
        """
        The reading measured at `position`: the next move (0 up, 1 down, 2 left, 3 right).
        """
    @property
    def posterior(self) -> numpy.typing.NDArray[numpy.float64]: ...

class SourceBelief:
    """
    The infotaxis posterior over source cells.
    """
    def __init__(self) -> None: ...
    def entropy_bits(self) -> float: ...
    def lambda_at(
        self, row: typing.SupportsInt | typing.SupportsIndex, col: typing.SupportsInt | typing.SupportsIndex
    ) -> numpy.typing.NDArray[numpy.float64]: ...
    def observe(
        self,
        row: typing.SupportsInt | typing.SupportsIndex,
        col: typing.SupportsInt | typing.SupportsIndex,
        reading: typing.SupportsInt | typing.SupportsIndex,
    ) -> None: ...
    def reset(
        self, env: Env, hypotheses: list[tuple[typing.SupportsFloat, typing.SupportsFloat, typing.SupportsFloat]] | None = None
    ) -> None:
        """
        The prior at the env's start (at any step of its episode), with its true wind; hypotheses: as make_policy's.
        """
    def score_move(
        self, row: typing.SupportsInt | typing.SupportsIndex, col: typing.SupportsInt | typing.SupportsIndex
    ) -> dict: ...
    def set_probabilities(self, probabilities: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None: ...
    @property
    def hypothesis_probabilities(self) -> list[float]: ...
    @property
    def probabilities(self) -> numpy.typing.NDArray[numpy.float64]: ...

def bfs_distances(
    walls: typing.Any, from_cell: tuple[typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex]
) -> numpy.typing.NDArray[numpy.int32]:
    """
    BFS distances in moves; -1 where unreachable.
    """

def evaluate_baseline(
    name: str,
    config: EnvConfig,
    episode_seeds: typing.Any,
    greedy_random_ties: bool = False,
    model: EnvConfig | None = None,
    randomize: dict[str, tuple[typing.SupportsFloat, typing.SupportsFloat]] | None = None,
    hypotheses: list[tuple[typing.SupportsFloat, typing.SupportsFloat, typing.SupportsFloat]] | None = None,
) -> dict:
    """
    Plays one episode per seed with a C++ baseline; returns per-episode reward, steps, success, crashed. randomize: as Env's; hypotheses: as make_policy's.
    """

def greedy_move(
    walls: typing.Any,
    position: tuple[typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex],
    readings: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(4)"],
) -> int:
    """
    The paper's greedy from a robot's readings at its free neighbours (readings[a]: the count at the cell move a leads to; ignored where that is a wall or off the map): the move to the highest, ties to the first.
    """

def make_policy(
    name: str,
    greedy_random_ties: bool = False,
    model: EnvConfig | None = None,
    hypotheses: list[tuple[typing.SupportsFloat, typing.SupportsFloat, typing.SupportsFloat]] | None = None,
) -> Policy:
    """
    A baseline; model: the EnvConfig the infotaxis searchers reason with (default: the Env's model); hypotheses: [(release_scale, wind_offset_deg, background), ...], a prior their belief marginalises over (default: the model as it is).
    """

def policy_names() -> list[str]: ...
def policy_seed(episode_seed: typing.SupportsInt | typing.SupportsIndex) -> int: ...
def seed_stream_of(episode_seed: typing.SupportsInt | typing.SupportsIndex) -> str: ...
def segment_blocked(
    walls: typing.Any,
    a: tuple[typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex],
    b: tuple[typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex],
) -> bool: ...
def stream_episode_seed(stream: str, seed: typing.Any, index: typing.Any) -> int: ...
def train_episode_seed(seed: typing.Any, env_index: typing.Any, episode: typing.Any) -> int: ...

ACTIONS: tuple[str, ...] = ("up", "down", "left", "right")
BUILD_INFO: str  # what this build was compiled with, e.g. "Eigen 3.4.0, GCC 12.2.0"
CHANNELS: tuple[str, ...] = ("trajectory", "reading", "wind_turns", "walls", "belief", "expected_distance")
MAX_CELL_M: float = 1000.0
MAX_GRID_SIZE: int = 128
MAX_STREAM_SEED: int = 1073741823
MIN_CELL_M: float = 0.001
MIN_GRID_SIZE: int = 3
NUM_ACTIONS: int = 4
OBSERVATIONS: tuple[str, ...] = ("belief", "belief_distance", "paper")
PRESETS: tuple[str, ...] = ("all_random", "no_walls", "fixed_start")
SITE_PRESETS: tuple[str, ...] = ("room", "hall", "warehouse")
RANDOMIZABLE_FIELDS: tuple[str, ...] = (
    "a_w",
    "a_d",
    "a_s",
    "wind_offset_deg",
    "wind_noise_deg",
    "wind_drift_deg",
    "sensor_background",
    "sensor_gain",
    "sensor_dropout",
)
TRAJECTORY_CURRENT: float = 1.0
TRAJECTORY_ENCODINGS: tuple[str, ...] = ("paper", "visits")
TRAJECTORY_VISITED: float = 0.5
__version__: str  # the compiled library's version, pyproject.toml's
