"""Trained policy files: policy.pt written and read here (PyTorch), and either it or an exported
policy.onnx (ONNX Runtime, no torch) loaded as a batch policy for the evaluation harness.
Evaluation, export and reproduce use this module without importing the trainer."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

import plumeseek
from plumeseek._core import EnvConfig
from plumeseek import torch_files
from plumeseek.model import DRQN, NetworkConfig
from plumeseek.torch_files import Fields
from plumeseek_runtime import egocentric
from plumeseek_runtime.revisits import RevisitRule, check_escape_visits

POLICY_FORMAT = "plumeseek-policy-v1"
POLICY_FIELDS = {"format", "plumeseek_version", "network_config", "state_dict", "env_config", "train_config", "validation"}


class TorchPolicy:
    """Recurrent policy over a batch: reset(batch), then act(obs) once per step; greedy on the
    Q-values less the revisit penalty, escaping after escape_visits (plumeseek_runtime.RevisitRule;
    0 and 0: greedy)."""

    def __init__(self, model: DRQN, device="cpu", threads: int | None = 1, revisit_penalty: float = 0.0, escape_visits: int = 0):
        # One thread: on a 2-core machine a second one mostly waits for the busy core.
        if threads is not None:
            torch.set_num_threads(threads)
        self.model, self.device = model.eval(), torch.device(device)
        network = model.config
        self.observation, self.channels, self.egocentric = network.observation, network.raw_channels, network.view == "egocentric"
        self.revisits = RevisitRule(revisit_penalty, network.trajectory, check_escape_visits(escape_visits, self.observation))
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        """Zero LSTM state for `batch` searches; a size-free policy takes its grid from the
        search's first observation."""
        self.h, self.c = self.model.initial_state(batch, self.device)
        self.batch, self.grid = batch, None if self.egocentric else (self.model.config.height, self.model.config.width)
        if self.grid is not None:
            self.revisits.reset(batch, *self.grid)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        if obs.ndim != 4 or obs.shape[1] != self.channels:
            raise ValueError(
                f"obs must have shape (batch, {self.channels}, H, W) for this {self.observation}-observation policy, got {obs.shape}"
            )
        if self.egocentric:
            obs = egocentric.egocentric_view(obs, self.observation, self.model.config.trajectory)
        with torch.inference_mode():
            q, self.h, self.c = self.model.step(torch.tensor(obs, device=self.device), self.h, self.c)
        return q.cpu().numpy()

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self.grid is None:
            self.grid = obs.shape[2:]
            self.revisits.reset(self.batch, *self.grid)
        elif obs.shape[2:] != self.grid:
            raise ValueError(
                f"obs of a {obs.shape[2]} x {obs.shape[3]} grid within a search on a {self.grid[0]} x {self.grid[1]} grid"
            )
        self.revisits.visit(obs)
        return self.revisits.actions(self.q_values(obs))


def save_policy(path: Path, model: DRQN, env: EnvConfig, train_config: dict, validation: dict) -> None:
    """policy.pt: the weights, the network, the environment and the training settings
    (train_config, a TrainConfig as a dict), and the validation check it was kept on."""
    payload = {
        "format": POLICY_FORMAT,
        "plumeseek_version": plumeseek.__version__,
        "network_config": model.config.to_dict(),
        "state_dict": model.state_dict(),
        "env_config": env.to_dict(),
        "train_config": train_config,
        "validation": validation,
    }
    torch_files.save(payload, path)


def load_policy_file(path: str | os.PathLike) -> tuple[DRQN, dict]:
    """A policy.pt written by training: the model (eval mode) and its metadata, every field
    checked before the model is built (a wrong one is a ValueError naming the file and field)."""
    where = repr(os.fspath(path))
    payload = torch_files.load(path, "plumeseek policy file")
    if not isinstance(payload, dict) or not isinstance(payload.get("format"), str) or payload["format"] != POLICY_FORMAT:
        raise ValueError(f"{where} is not a plumeseek policy file (no {POLICY_FORMAT!r} format tag)")
    fields = Fields(payload, where, known=POLICY_FIELDS)
    fields.text("plumeseek_version", default="")
    network = checked_network(fields, "network_config")
    payload["env_config"] = checked_env(fields, "env_config", network).to_dict()
    train = fields.sub("train_config")
    plain_json(train, "")
    train.text("config", choices=EnvConfig.preset_names())
    train.number("revisit_penalty", low=0.0, default=0.0)
    train.integer("escape_visits", low=0, default=0)
    validation = fields.sub("validation")
    plain_json(validation, "")
    for key in ("success_rate", "steps_mean", "reward_mean"):
        validation.number(key, low=0.0 if key != "reward_mean" else None, default=0.0)
    try:
        with torch.device("meta"):  # the shapes the weights must have, allocating nothing
            expected = DRQN(network).state_dict()
    except RuntimeError as error:  # sizes past what a tensor can hold
        raise fields.invalid(
            "network_config", f"describes a network that cannot be built ({str(error).splitlines()[0]})"
        ) from None
    weights = fields.state_dict("state_dict", expected, "the network that field 'network_config' describes")
    model = DRQN(network)
    model.load_state_dict(weights)
    return model.eval(), payload


def checked_network(fields: Fields, key: str) -> NetworkConfig:
    """A file's network_config, within the grids the simulator plays."""
    network = fields.sub(key)
    for name, value in network.data.items():
        if type(value) not in (str, int, float, bool):
            raise network.error(str(name), value, "must be a string, number or boolean")
    for side in ("height", "width"):
        network.integer(side, plumeseek.MIN_GRID_SIZE, plumeseek.MAX_GRID_SIZE, default=10)
    try:
        return NetworkConfig.from_dict(network.data)
    except ValueError as error:
        raise ValueError(f"{fields.where}: {fields.name(key)}: {error}") from None


def checked_env(fields: Fields, key: str, network: NetworkConfig) -> EnvConfig:
    """A file's env_config, which must be a valid world of the network's grid and observation."""
    try:
        env = EnvConfig.from_dict(fields.sub(key).data)
    except ValueError as error:
        raise ValueError(f"{fields.where}: {fields.name(key)}: {error}") from None
    # A size-free network's height and width are its view's, not the grid's.
    names = ("observation", "trajectory") if network.view == "egocentric" else ("height", "width", "observation", "trajectory")
    for name in names:
        if getattr(env, name) != getattr(network, name):
            raise ValueError(
                f"{fields.where}: {fields.name(key + '.' + name)} is {getattr(env, name)!r}, but the network's "
                f"network_config.{name} is {getattr(network, name)!r}"
            )
    return env


def plain_json(fields: Fields, key: str) -> None:
    """Only what JSON holds (the export writes it into the ONNX metadata): dicts with string
    keys, lists, strings, numbers, booleans and None."""
    value = fields.data if not key else fields.raw(key)
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            if not all(isinstance(k, str) for k in item):
                raise fields.error(key, value, "must be JSON data (dicts with string keys)")
            stack.extend(item.values())
        elif isinstance(item, (list, tuple)):
            stack.extend(item)
        elif not (item is None or isinstance(item, (str, int, float, bool))):
            raise fields.error(key, value, f"must be JSON data, not hold a {type(item).__name__}")


def trained_revisit_rule(payload: dict) -> dict:
    """The revisit rule a policy.pt's run trained and kept its check with: its revisit_penalty and
    escape_visits (0 and 0, greedy, for a run from before the settings)."""
    train = payload["train_config"]
    return {"revisit_penalty": float(train.get("revisit_penalty", 0.0)), "escape_visits": int(train.get("escape_visits", 0))}


def onnx_env_config(policy) -> EnvConfig:
    """The world an OnnxPolicy's metadata says it was trained on, a valid one of its grid."""
    try:
        env = EnvConfig.from_dict(policy.metadata_entry("env_config", dict))
    except ValueError as error:
        raise ValueError(f"{policy.path!r}: metadata env_config is not a valid world: {error}") from None
    if (env.height, env.width) != (policy.height, policy.width):
        raise ValueError(
            f"{policy.path!r}: metadata env_config's grid {env.height} x {env.width} is not the graph's "
            f"{policy.height} x {policy.width}"
        )
    return env


def describe_walls(env: dict) -> str:
    return {"random": "random walls", "none": "no walls"}.get(env["wall_mode"], "a fixed wall map")


def check_world(path: str, trained: dict, config: EnvConfig, other_world: bool = False, size_free: bool = False) -> None:
    """Refuses a grid size other than the policy's (its network's input), and another wall map
    unless `other_world`: a policy's results hold on the world it learned. A size_free policy is
    made for any map: it refuses only a size its view does not hold."""
    if size_free:
        try:
            egocentric.check_grid(config.height, config.width)
        except ValueError as error:
            raise ValueError(f"policy {path!r}: {error}") from None
        return
    if (trained["height"], trained["width"]) != (config.height, config.width):
        raise ValueError(
            f"policy {path!r} was trained on a {trained['height']} x {trained['width']} grid, not the "
            f"{config.height} x {config.width} grid asked for"
        )
    asked = config.to_dict()
    if not other_world and any(trained.get(k) != asked[k] for k in ("wall_mode", "fixed_walls")):
        kind = describe_walls(trained)
        other = describe_walls(asked)
        raise ValueError(
            f"policy {path!r} was trained on {kind}, not on the {'other fixed wall map' if kind == other else other} asked for; "
            "pass --other-world (other_world=True) to evaluate it there on purpose"
        )


def observed_by(policy, config: EnvConfig) -> EnvConfig:
    """`config` showing what a loaded policy file takes (its `observation`: the belief channel
    or not); a policy object without one takes the config as it is."""
    observation = getattr(policy, "observation", None)
    return config if observation in (None, config.observation) else config.replace(observation=observation)


def load_policy(
    path: str | os.PathLike,
    config: EnvConfig,
    other_world: bool = False,
    revisit_penalty: float | None = None,
    escape_visits: int | None = None,
):
    """A batch policy (reset(batch), act(obs)) for `config`, from a .pt or .onnx file; its
    `observation` says which observation it takes (observed_by). revisit_penalty, escape_visits:
    None takes the file's own: an .onnx file's metadata; a .pt file's training settings (0 unless
    it trained with them)."""
    path = os.fspath(path)
    if path.endswith(".onnx"):
        from plumeseek_runtime import OnnxPolicy

        policy = OnnxPolicy(path, revisit_penalty=revisit_penalty, escape_visits=escape_visits)
        check_world(path, onnx_env_config(policy).to_dict(), config, other_world, policy.size_free)
        return policy
    if path.endswith(".pt"):
        model, payload = load_policy_file(path)
        check_world(path, payload["env_config"], config, other_world, model.config.view == "egocentric")
        trained = trained_revisit_rule(payload)
        return TorchPolicy(
            model,
            revisit_penalty=trained["revisit_penalty"] if revisit_penalty is None else revisit_penalty,
            escape_visits=trained["escape_visits"] if escape_visits is None else escape_visits,
        )
    raise ValueError(f"policy file {path!r} must end in .pt (PyTorch) or .onnx (ONNX Runtime)")
