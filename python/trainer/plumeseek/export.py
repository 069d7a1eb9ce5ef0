"""Export a trained policy to ONNX with the recurrent state as explicit inputs and outputs.

Exporter: torch's TorchScript-based ``torch.onnx.export(dynamo=False)`` at opset 17. It turns
``nn.LSTM`` into one ONNX ``LSTM`` node (which ONNX Runtime runs as a fused kernel) and needs no
package beyond torch and onnx; opset 17 is supported by every ONNX Runtime since 1.11, so the
file also loads on older robot images.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import onnx
import torch

import plumeseek
from plumeseek.evaluation import play_first_episodes
from plumeseek.model import DRQN
from plumeseek_runtime import egocentric
from plumeseek.policy_files import load_policy_file, trained_revisit_rule
from plumeseek.worlds import mix_world

OPSET = 17
EQUIVALENCE_TOLERANCE = 1e-4


def float32_difference(expected: np.ndarray, actual: np.ndarray) -> float:
    """The largest difference, relative to the value where it exceeds 1: the LSTM cell state of a
    barely trained network reaches |c| ~ 100, where float32 rounding alone differs by ~1e-4."""
    return float((np.abs(expected - actual) / np.maximum(1.0, np.abs(expected))).max(initial=0.0))


TRAJECTORY_TEXT = {
    "paper": "trajectory: 1 current cell, 0.5 visited, 0 elsewhere",
    "visits": "trajectory (visit counts): -n at the current cell on its n-th visit, +n at other cells visited n times, 0 elsewhere",
}


BELIEF_TEXT = (
    "belief: P(source at cell) from the readings so far, under env_config's plume model "
    "(plumeseek_runtime.BeliefTracker computes it from the robot's map, start, wind and readings)"
)
DISTANCE_TEXT = (
    "expected_distance: the belief's mean walking distance in moves from each cell to the source, "
    "around the walls; H x W where no walk reaches a candidate (BeliefTracker.expected_distances())"
)
OBSERVATION_TEXTS = {"paper": [], "belief": [BELIEF_TEXT], "belief_distance": [BELIEF_TEXT, DISTANCE_TEXT]}


class _StepGraph(torch.nn.Module):
    def __init__(self, model: DRQN):
        super().__init__()
        self.model = model

    def forward(self, obs, h, c):
        return self.model.step(obs, h, c)


def resolve_policy_path(source: str | os.PathLike) -> Path:
    """A run directory or a policy.pt file -> the policy.pt path."""
    path = Path(source)
    if path.is_dir():
        path = path / "policy.pt"
    if not path.is_file():
        raise ValueError(f"{os.fspath(source)!r} is neither a run directory with a policy.pt nor a policy.pt file")
    return path


def export_onnx(source: str | os.PathLike, output: str | os.PathLike, test_episodes: int = 1000, test_seed: int = 0) -> Path:
    """Writes `output` from a run directory or policy.pt, checks it with the ONNX checker,
    verifies ONNX Runtime against PyTorch on seeded validation episodes, and records the
    policy's results on `test_episodes` test episodes (through ONNX Runtime) in its metadata. The
    file decides with the revisit rule the run was trained and kept with (greedy unless set)."""
    model, payload = load_policy_file(resolve_policy_path(source))
    net = model.config
    rule = trained_revisit_rule(payload)
    batch = 2
    obs = torch.zeros(batch, net.obs_channels, net.height, net.width)
    h, c = model.initial_state(batch)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_suffix(".onnx.tmp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and LSTM batch notes
        torch.onnx.export(
            _StepGraph(model),
            (obs, h, c),
            tmp,
            dynamo=False,
            opset_version=OPSET,
            input_names=["obs", "h", "c"],
            output_names=["q", "h_out", "c_out"],
            dynamic_axes={
                "obs": {0: "batch"},
                "h": {1: "batch"},
                "c": {1: "batch"},
                "q": {0: "batch"},
                "h_out": {1: "batch"},
                "c_out": {1: "batch"},
            },
        )
    graph = onnx.load(tmp)
    trained = payload["env_config"]
    metadata = {
        "plumeseek_version": plumeseek.__version__,
        # the grid the policy trained on; a size-free policy's graph takes its view of any grid
        "grid_height": str(trained["height"]),
        "grid_width": str(trained["width"]),
        "channels": json.dumps(
            [
                TRAJECTORY_TEXT[net.trajectory],
                "reading: latest Poisson count at each visited cell (raw)",
                "wind: direction at each visited cell in turns (angle / 2 pi, counter-clockwise from +column)",
                "walls: 1 wall, 0 free",
            ]
            + OBSERVATION_TEXTS[net.observation]
        ),
        "actions": json.dumps(["up (row - 1)", "down (row + 1)", "left (col - 1)", "right (col + 1)"]),
        "masked_q": "-inf" if net.mask_illegal else "none (no mask)",
        "state": json.dumps({"layers": net.lstm_layers, "hidden": net.lstm_hidden, "reset": "zeros at each episode start"}),
        "network_config": json.dumps(net.to_dict()),
        "env_config": json.dumps(payload["env_config"]),
        "train_config": json.dumps(payload["train_config"]),
        "validation": json.dumps(payload["validation"]),
        "revisit_penalty": repr(rule["revisit_penalty"]),
        "escape_visits": str(rule["escape_visits"]),
    }
    if net.view == "egocentric":
        metadata["view"] = json.dumps(
            {
                "name": "egocentric",
                "window": egocentric.WINDOW,
                "scales": list(egocentric.SCALES),
                "planes": list(egocentric.plane_names(net.observation)),
                "grid_sides": [egocentric.MIN_SIDE, egocentric.MAX_SIDE],
                "trained_grids": [[trained["height"], trained["width"]]]
                + [[world.height, world.width] for world in map(mix_world, payload["train_config"].get("mix", []))],
            }
        )
    graph.producer_name = "plumeseek"
    graph.doc_string = "plumeseek CNN-LSTM DRQN policy: one call per sensor reading; feed h_out, c_out back as h, c."
    write_metadata(graph, metadata, tmp)
    verify_equivalence(model, tmp, payload)
    if test_episodes:
        from plumeseek_runtime import OnnxPolicy
        from plumeseek.evaluation import evaluate

        config = plumeseek.EnvConfig.from_dict(payload["env_config"])
        result = evaluate(OnnxPolicy(tmp), config, episodes=test_episodes, seed=test_seed).summary()
        result["config"] = payload["train_config"]["config"]
        result.update(rule)
        write_metadata(graph, {"test_results": json.dumps(result)}, tmp)
    os.replace(tmp, output)
    return output


def write_metadata(graph: onnx.ModelProto, entries: dict, path: Path) -> None:
    """Sets `entries` in the graph's metadata (replacing those keys) and saves it to `path`."""
    kept = [(e.key, e.value) for e in graph.metadata_props if e.key not in entries]
    del graph.metadata_props[:]
    for key, value in kept + list(entries.items()):
        entry = graph.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(graph, full_check=True)
    onnx.save(graph, path)


def recorded_test_results(policy) -> dict:
    """The metadata test_results: the test episodes (a count >= 1) and seed they were played on."""
    recorded = policy.metadata_entry("test_results", dict)
    if not (
        all(type(recorded.get(key)) is int for key in ("episodes", "seed"))
        and recorded["episodes"] >= 1
        and 0 <= recorded["seed"] <= plumeseek.MAX_STREAM_SEED
    ):
        raise ValueError(
            f"{policy.path!r}: metadata test_results must say the episodes (>= 1) and seed of the test, "
            f"got {policy.metadata['test_results'][:80]!r}"
        )
    return recorded


def verify_equivalence(
    model: DRQN, onnx_path: str | os.PathLike, payload: dict, episodes: int = 20, config: plumeseek.EnvConfig | None = None
) -> float:
    """Plays the first episode of each of `episodes` validation envs with the PyTorch policy and,
    on every step, runs the ONNX graph on the same observation and the same LSTM state; raises if
    q, h_out or c_out differ by more than 1e-4 (relative where |value| > 1: `float32_difference`)
    or a chosen action differs. Returns the largest difference. (Two float32 runtimes left to run
    free drift apart slowly through the recurrence, by a few 1e-4 after 100 steps: the graph is
    checked step by step, the end result by comparing whole evaluations, as `plumeseek reproduce`
    does.) config: the world to play (default: the one it trained on), for a size-free policy
    any grid its view holds."""
    import onnxruntime as ort

    config = config or plumeseek.EnvConfig.from_dict(payload["env_config"])
    network = model.config
    envs = plumeseek.VecEnv(config, episodes, seed=0, stream="validation")
    envs.reset()
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    h, c = model.initial_state(episodes)  # each env's first episode: the LSTM state starts from zeros
    worst = 0.0

    def act(obs_view: np.ndarray, active: np.ndarray) -> np.ndarray:
        nonlocal h, c, worst
        obs = np.array(obs_view)
        if network.view == "egocentric":
            obs = egocentric.egocentric_view(obs, network.observation, network.trajectory)
        with torch.inference_mode():
            q_torch, h_next, c_next = (t.numpy() for t in model.step(torch.from_numpy(obs), h, c))
        q_onnx, h_onnx, c_onnx = session.run(None, {"obs": obs, "h": h.numpy(), "c": c.numpy()})
        q_torch, q_onnx = q_torch[active], q_onnx[active]
        finite = np.isfinite(q_torch)
        if (finite != np.isfinite(q_onnx)).any() or not np.array_equal(q_torch.argmax(1), q_onnx.argmax(1)):
            raise RuntimeError("ONNX export disagrees with PyTorch on a masked move or a chosen action")
        worst = max(
            worst,
            float32_difference(q_torch[finite], q_onnx[finite]),
            float32_difference(h_next, h_onnx),
            float32_difference(c_next, c_onnx),
        )
        h, c = torch.from_numpy(h_next), torch.from_numpy(c_next)
        actions = np.zeros(episodes, np.int64)
        actions[active] = q_torch.argmax(1)
        return actions

    play_first_episodes(envs, act)
    if worst > EQUIVALENCE_TOLERANCE:
        raise RuntimeError(f"ONNX export differs from PyTorch by {worst:.2e} > {EQUIVALENCE_TOLERANCE:g}")
    return worst
