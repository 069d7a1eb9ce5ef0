"""plumeseek's runtime for robots: run an exported policy.onnx with numpy and ONNX Runtime only.

The contract of a ``policy.onnx`` (docs/deploy.md):

======== ======== =================== =================================================
name     dtype    shape               meaning
======== ======== =================== =================================================
obs      float32  [batch, C, H, W]    the simulator's raw observation (trajectory,
                                      latest reading, wind in turns, walls; and for a
                                      belief policy, C = 5, the posterior over source
                                      cells that ``BeliefTracker`` computes; for a
                                      belief_distance policy, C = 6, also its
                                      ``expected_distances()``)
h, c     float32  [2, batch, 128]     LSTM state in (zeros at the start of an episode)
q        float32  [batch, 4]          Q-values of up, down, left, right; -inf for a
                                      move into a known wall or off the grid
h_out,   float32  [2, batch, 128]     LSTM state out: feed back as h, c next step
c_out
======== ======== =================== =================================================
"""

from __future__ import annotations

import json
import os
import warnings

import numpy as np
import onnxruntime as ort

from plumeseek_runtime import egocentric
from plumeseek_runtime.belief import BeliefTracker, check_model
from plumeseek_runtime.revisits import RevisitRule, check_escape_visits, check_revisit_penalty

__version__ = "0.1.0"
__all__ = ["BeliefTracker", "OnnxPolicy", "RevisitRule"]


def __getattr__(name: str):
    # RevisitPenalty, the rule's name in plumeseek_runtime 0.1.0: robot code written against it
    # still imports, with a warning.
    if name == "RevisitPenalty":
        warnings.warn("plumeseek_runtime.RevisitPenalty is named RevisitRule", DeprecationWarning, stacklevel=2)
        return RevisitRule
    raise AttributeError(f"module 'plumeseek_runtime' has no attribute {name!r}")


INPUTS = {"obs": 4, "h": 3, "c": 3}  # name -> rank
TRAJECTORIES = ("paper", "visits")  # the simulator's channel 0 encodings
KINDS = {int: "whole number", list: "list", dict: "object"}
OUTPUTS = ("q", "h_out", "c_out")


class OnnxPolicy:
    """A recurrent policy from a plumeseek ``policy.onnx``: ``reset(batch)`` at the start of
    an episode, then ``act(obs)`` once per sensor reading; (h, c) are kept between calls.

    revisit_penalty: act() lowers each move's Q-value by this much per earlier visit of the cell
    it leads to (``RevisitRule``); escape_visits: at a cell the robot stands on for this many
    times, a belief policy walks towards its posterior instead (0: never). None takes the
    file's metadata ``revisit_penalty`` and ``escape_visits`` (chosen on validation episodes by
    ``plumeseek revisit-penalty``; 0, greedy, where it has none)."""

    def __init__(
        self, path: str | os.PathLike, threads: int = 1, revisit_penalty: float | None = None, escape_visits: int | None = None
    ):
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ValueError(f"ONNX policy file {path!r} does not exist")
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])
        except Exception as error:
            raise ValueError(f"{path!r} is not a loadable ONNX model: {error}") from None
        self.path = path
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)
        self._check_contract()
        self.layers, self.hidden = self._state_shape
        if revisit_penalty is None:
            revisit_penalty = self._recorded("revisit_penalty", float)
        if escape_visits is None:
            escape_visits = self._recorded("escape_visits", int)
        self.trajectory = trajectory = self.metadata_entry("network_config", dict, default={}).get("trajectory", "paper")
        if trajectory not in TRAJECTORIES:
            raise ValueError(
                f"{self.path!r}: metadata network_config's trajectory must be one of {TRAJECTORIES}, got {trajectory!r}"
            )
        try:
            self.revisits = RevisitRule(
                check_revisit_penalty(revisit_penalty), trajectory, check_escape_visits(escape_visits, self.observation)
            )
        except ValueError as error:
            raise ValueError(f"{self.path!r}: {error}") from None
        self.reset(1)

    def _recorded(self, key: str, kind: type):
        """A decision rule's setting from the metadata (0 where the file has none)."""
        try:
            return kind(self.metadata.get(key, 0))
        except ValueError:
            raise ValueError(
                f"{self.path!r}: metadata {key} {self.metadata[key]!r} is not a {'number' if kind is float else 'whole number'}"
            ) from None

    def metadata_entry(self, key: str, kind: type, default=None):
        """The metadata entry `key` decoded from JSON, which must be of `kind` (int, list or dict);
        `default` where the file has none (None: the entry is required). A ValueError names the
        file and the entry otherwise."""
        if key not in self.metadata:
            if default is None:
                raise ValueError(f"{self.path!r}: metadata lacks {key} (not a plumeseek export?)")
            return default
        text = self.metadata[key]
        try:
            value = json.loads(text)
        except ValueError:
            value = None
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ValueError(f"{self.path!r}: metadata {key} must be a JSON {KINDS[kind]}, got {text[:80]!r}")
        return value

    def _check_contract(self) -> None:
        inputs = {i.name: i for i in self.session.get_inputs()}
        outputs = [o.name for o in self.session.get_outputs()]
        if set(inputs) != set(INPUTS) or any(len(inputs[n].shape) != r for n, r in INPUTS.items()):
            got = {n: i.shape for n, i in inputs.items()}
            raise ValueError(f"{self.path!r}: inputs must be obs [batch, C, H, W], h and c [layers, batch, hidden]; got {got}")
        if any(inputs[n].type != "tensor(float)" for n in INPUTS):
            raise ValueError(f"{self.path!r}: inputs must be float32 tensors")
        if tuple(outputs) != OUTPUTS:
            raise ValueError(f"{self.path!r}: outputs must be {OUTPUTS}, got {tuple(outputs)}")
        # Channels and actions come from the file: its metadata names them, its shapes count them.
        obs_shape, q_shape = inputs["obs"].shape, self.session.get_outputs()[0].shape
        self.height, self.width = (self.metadata_entry(key, int) for key in ("grid_height", "grid_width"))
        channel_texts, action_names = self.metadata_entry("channels", list), self.metadata_entry("actions", list)
        if not all(isinstance(text, str) for text in channel_texts + action_names):
            raise ValueError(f"{self.path!r}: metadata channels and actions must be lists of strings")
        self._channel_names = [text.split(":")[0] for text in channel_texts]
        channels = len(self._channel_names)
        # A size-free policy's graph takes the egocentric view of the observation the robot feeds.
        view = self.metadata_entry("view", dict, default={"name": "grid"})
        self.size_free = view.get("name") == "egocentric"
        if not self.size_free and (obs_shape[1] != channels or obs_shape[2:] != [self.height, self.width]):
            raise ValueError(
                f"{self.path!r}: obs shape {obs_shape} disagrees with the metadata's {channels} channels and grid "
                f"{self.height} x {self.width}"
            )
        self._input_shape = tuple(obs_shape[1:])
        actions = len(action_names)
        if len(q_shape) != 2 or q_shape[1] != actions:
            raise ValueError(f"{self.path!r}: q shape {q_shape} disagrees with the metadata's {actions} actions")
        self.channels, self.num_actions = channels, actions
        if "reading" not in self._channel_names:
            raise ValueError(f"{self.path!r}: metadata channels name no reading channel: {self._channel_names}")
        self._reading_channel = self._channel_names.index("reading")
        # A belief policy's channel 4 is the posterior, and a belief_distance policy's channel 5 its
        # expected walking distances, which the robot computes with belief_tracker().
        self.observation = (
            "belief_distance"
            if "expected_distance" in self._channel_names
            else "belief"
            if "belief" in self._channel_names
            else "paper"
        )
        if self.observation != "paper":
            if "env_config" not in self.metadata:
                raise ValueError(f"{self.path!r}: a belief policy's metadata must hold env_config, the plume model of its belief")
            try:
                check_model(self.metadata_entry("env_config", dict))
            except ValueError as error:
                raise ValueError(f"{self.path!r}: metadata env_config: {error}") from None
        if self.size_free:
            self._check_view(view, obs_shape)
        h_shape = inputs["h"].shape
        if not all(isinstance(d, int) for d in (h_shape[0], h_shape[2])):
            raise ValueError(f"{self.path!r}: h must have static layers and hidden sizes, got {h_shape}")
        self._state_shape = (h_shape[0], h_shape[2])

    def _check_view(self, view: dict, obs_shape: list) -> None:
        """A size-free file's view must be the one this runtime computes: its window, scales and
        planes, which the graph's input counts."""
        if self.observation == "paper":
            raise ValueError(
                f"{self.path!r}: a size-free policy reads the posterior, but its channels {self._channel_names} hold none"
            )
        ours = {
            "window": egocentric.WINDOW,
            "scales": list(egocentric.SCALES),
            "planes": list(egocentric.plane_names(self.observation)),
        }
        differing = [key for key, value in ours.items() if view.get(key) != value]
        if differing:
            raise ValueError(
                f"{self.path!r}: metadata view's {', '.join(differing)} differ from this runtime's egocentric view "
                f"({', '.join(f'{k} {ours[k]}' for k in differing)}): the file needs the plumeseek_runtime it was exported with"
            )
        if obs_shape[1:] != [len(ours["planes"]), egocentric.WINDOW, egocentric.WINDOW]:
            raise ValueError(f"{self.path!r}: obs shape {obs_shape} disagrees with the metadata's egocentric view")

    def belief_tracker(self, walls, start, wind_angle: float, other_world: bool = False) -> BeliefTracker:
        """The belief channels' tracker for one search on the robot's map, with the plume model
        and rules the policy was trained with. Refused for a model-free policy, for a map of
        another size, and (unless other_world) for a map other than a fixed-map policy's own."""
        if self.observation == "paper":
            raise ValueError(f"{self.path!r} is a model-free policy (channels {self._channel_names}): it takes no belief channel")
        model = self.metadata_entry("env_config", dict)
        shape = np.shape(walls)
        if self.size_free and len(shape) == 2:
            try:
                egocentric.check_grid(*shape)
            except ValueError as error:
                raise ValueError(f"walls of shape {shape} do not fit policy {self.path!r}: {error}") from None
        elif shape != (self.height, self.width):
            raise ValueError(
                f"walls of shape {shape} do not fit policy {self.path!r}, trained on a {self.height} x {self.width} grid"
            )
        if (
            model.get("wall_mode") == "fixed"
            and not other_world
            and not np.array_equal(np.asarray(walls) != 0, self._fixed_walls(model) != 0)
        ):
            raise ValueError(
                f"policy {self.path!r} was trained on a fixed wall map that these walls are not; "
                "pass other_world=True to run it on another map on purpose"
            )
        return BeliefTracker(model, walls, start, wind_angle)

    def _fixed_walls(self, model: dict) -> np.ndarray:
        try:
            trained = np.asarray(model.get("fixed_walls"), dtype=float)
        except (TypeError, ValueError):
            trained = np.zeros(0)
        if trained.shape != (self.height, self.width):
            raise ValueError(
                f"{self.path!r}: metadata env_config's fixed_walls must be the {self.height} x {self.width} wall map "
                f"of a fixed-map policy, got {str(model.get('fixed_walls'))[:80]}"
            )
        return trained

    @property
    def batch(self) -> int:
        return self._obs.shape[0]

    def reset(self, batch: int = 1) -> None:
        """Zero LSTM state for `batch` robots (or episodes) stepped together."""
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise ValueError(f"batch must be an integer >= 1, got {batch!r}")
        batch = int(batch)
        # A size-free policy takes the search's grid from its first observation.
        self._grid = None if self.size_free else (self.height, self.width)
        if self._grid is not None:
            self.revisits.reset(batch, *self._grid)
        # A step allocates nothing: ORT reads and writes these arrays in place (IOBinding; they
        # live as long as the bindings). Two (h, c) pairs alternate: a step reads one, writes the other.
        self._obs = np.zeros((batch, *self._input_shape), np.float32)
        self._q = np.zeros((batch, self.num_actions), np.float32)
        self._states = [tuple(np.zeros((self.layers, batch, self.hidden), np.float32) for _ in "hc") for _ in range(2)]
        wrap = ort.OrtValue.ortvalue_from_numpy
        obs, q = wrap(self._obs), wrap(self._q)
        states = [tuple(wrap(a) for a in pair) for pair in self._states]
        self._bindings = []
        for now, later in ((0, 1), (1, 0)):
            binding = self.session.io_binding()
            binding.bind_ortvalue_input("obs", obs)
            binding.bind_ortvalue_input("h", states[now][0])
            binding.bind_ortvalue_input("c", states[now][1])
            binding.bind_ortvalue_output("q", q)
            binding.bind_ortvalue_output("h_out", states[later][0])
            binding.bind_ortvalue_output("c_out", states[later][1])
            self._bindings.append(binding)
        self._turn = 0

    def _batched(self, obs) -> tuple[np.ndarray, bool]:
        if not isinstance(obs, np.ndarray):
            raise ValueError(f"obs must be a numpy float32 array, got {type(obs).__name__}")
        if obs.dtype != np.float32:
            raise ValueError(f"obs must have dtype float32, got {obs.dtype}")
        single = obs.ndim == 3
        batched = obs[None] if single else obs
        grid = self._grid
        if self.size_free and grid is None and batched.ndim == 4:
            try:
                egocentric.check_grid(*batched.shape[2:])
            except ValueError as error:
                raise ValueError(f"obs of shape {obs.shape} do not fit policy {self.path!r}: {error}") from None
            grid = batched.shape[2:]
        if batched.shape != (self.batch, self.channels, *(grid or batched.shape[2:])):
            expected = f"({self.batch}, {self.channels}, {', '.join(map(str, grid or ('H', 'W')))})"
            expected_single = expected.replace(f"({self.batch}, ", "(", 1)
            hint = {
                "belief": "; channel 4 of a belief policy is the posterior from belief_tracker()",
                "belief_distance": "; channels 4 and 5 of a belief_distance policy are the posterior and its "
                "expected_distances() from belief_tracker()",
            }.get(self.observation, "")
            hint = hint if batched.ndim == 4 and batched.shape[1] < self.channels else ""
            within = " (the grid of this search, since reset())" if self.size_free and self._grid is not None else ""
            raise ValueError(f"obs must have shape {expected}{within} (or {expected_single} with batch 1), got {obs.shape}{hint}")
        # A sensor fault must never become a move: refuse it, naming where it is.
        if not (np.isfinite(batched).all() and (batched[:, self._reading_channel] >= 0).all()):
            broken = ~np.isfinite(batched)
            broken[:, self._reading_channel] |= batched[:, self._reading_channel] < 0
            robot, channel, row, col = (int(i) for i in np.argwhere(broken)[0])
            value = float(batched[robot, channel, row, col])
            where = f"cell (row {row}, col {col})" + (f" of robot {robot}" if not single else "")
            raise ValueError(
                f"obs channel {channel} ({self._channel_names[channel]}) holds {value!r} at {where}: "
                + ("a reading must be a finite count >= 0" if channel == self._reading_channel else "values must be finite")
            )
        return batched, single

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values (batch, actions), advancing the recurrent state by one step."""
        batched, single = self._batched(obs)
        q = self._step(batched)
        return q[0] if single else q

    def _start_search(self, batched: np.ndarray) -> None:
        """A size-free policy's first observation of a search sets its grid."""
        if self._grid is None:
            self._grid = batched.shape[2:]
            self.revisits.reset(self.batch, *self._grid)

    def _step(self, batched: np.ndarray) -> np.ndarray:
        if self.size_free:
            self._start_search(batched)
            batched = egocentric.egocentric_view(batched, self.observation, self.trajectory)
        np.copyto(self._obs, batched)
        self.session.run_with_iobinding(self._bindings[self._turn])
        self._turn ^= 1
        return self._q.copy()

    def act(self, obs: np.ndarray):
        """The move(s) of the file's decision rule (``RevisitRule``): an int for one (C, H, W)
        observation, else an int64 array (batch,)."""
        batched, single = self._batched(obs)
        self._start_search(batched)
        self.revisits.visit(batched)  # checks the trajectory channel before the LSTM state advances
        moves = self.revisits.actions(self._step(batched))
        return int(moves[0]) if single else moves

    def describe(self) -> dict:
        """The metadata the file carries, with its JSON fields decoded."""
        out = {}
        for key, value in self.metadata.items():
            try:
                out[key] = json.loads(value)
            except ValueError:
                out[key] = value
        return out
