"""The robot install: plumeseek-runtime alone (pip install ./python/runtime) in a fresh virtual
environment plays policies exactly as the whole package does: the shipped belief policies with
the belief channel its own BeliefTracker computes from the map, wind and readings, and a
model-free export; and importing the runtime loads none of torch, gymnasium, matplotlib or the
compiled core."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import plumeseek
from plumeseek_runtime import OnnxPolicy

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "gymnasium", "matplotlib", "tensorboard", "ray", "plumeseek", "plumeseek._core")
EPISODES = 3

# Run by the robot environment's Python: replays the recorded observations through the runtime;
# for a belief policy, channel 4 comes from the robot's own tracker, not from the recording.
REPLAY = """
import json, sys
import numpy as np
from plumeseek_runtime import OnnxPolicy
recorded = np.load(sys.argv[2])
policy = OnnxPolicy(sys.argv[1])
actions = []
for k in range(int(recorded["episodes"])):
    policy.reset(1)
    chosen = []
    if policy.observation != "paper":
        start = tuple(int(v) for v in recorded[f"cells{k}"][0])
        tracker = policy.belief_tracker(recorded[f"walls{k}"], start, float(recorded[f"wind{k}"]))
    for obs, cell, reading in zip(recorded[f"obs{k}"], recorded[f"cells{k}"], recorded[f"readings{k}"]):
        if policy.observation != "paper":
            planes = [tracker.observe(tuple(int(v) for v in cell), int(reading))]
            if policy.observation == "belief_distance":
                planes.append(tracker.expected_distances())
            obs = np.concatenate([obs, np.stack(planes).astype(np.float32)])
        chosen.append(policy.act(obs))
    actions.append(chosen)
heavy = sorted(m for m in json.loads(sys.argv[3]) if m in sys.modules)
print(json.dumps({"actions": actions, "heavy_modules": heavy}))
"""


def test_importing_the_runtime_loads_nothing_heavy():
    code = f"import json, sys, plumeseek_runtime; print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert json.loads(out) == []


def record_episodes(policy_path: Path, path: Path) -> list[list[int]]:
    """Test episodes of the policy's configuration played by the whole package: what the robot
    measures at each step (saved to `path`: the paper's four channels, the cell, the reading,
    and the map and wind) and the action chosen on the simulator's observation."""
    policy = OnnxPolicy(policy_path)
    config = plumeseek.EnvConfig.from_dict(json.loads(policy.metadata["env_config"]))
    env = plumeseek.Env(config)
    recorded, actions = {}, []
    for k in range(EPISODES):
        env.reset(plumeseek.stream_episode_seed("test", 0, k))
        policy.reset(1)
        seen, cells, readings, chosen = [], [], [], []
        while True:
            seen.append(np.array(env.obs[:4]))
            cells.append(env.position)
            readings.append(env.last_reading)
            chosen.append(policy.act(np.array(env.obs)))
            _, terminated, truncated, _ = env.step(chosen[-1])
            if terminated or truncated:
                break
        recorded.update(
            {
                f"obs{k}": np.stack(seen),
                f"cells{k}": np.array(cells),
                f"readings{k}": np.array(readings),
                f"walls{k}": env.walls.astype(np.uint8),
                f"wind{k}": env.measured_wind_angle,
            }
        )
        actions.append(chosen)
    np.savez(path, episodes=EPISODES, **recorded)
    return actions


@pytest.fixture(scope="module")
def robot_python(tmp_path_factory) -> Path:
    """A fresh virtual environment holding the robot install only."""
    env_dir = tmp_path_factory.mktemp("robot") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True)
    python = env_dir / "bin" / "python"
    subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check", str(ROOT / "python" / "runtime")], check=True
    )
    return python


def test_the_robot_install_brings_numpy_and_onnxruntime_only(robot_python):
    listed = subprocess.run(
        [str(robot_python), "-m", "pip", "list", "--format=json", "--disable-pip-version-check"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    installed = {entry["name"].lower() for entry in json.loads(listed)}
    assert {"plumeseek-runtime", "numpy", "onnxruntime"} <= installed
    assert not installed & {"torch", "gymnasium", "matplotlib", "tensorboard", "ray", "plumeseek", "onnx"}


@pytest.fixture(scope="module")
def model_free_export(tmp_path_factory) -> Path:
    """A model-free (four-channel) policy.onnx of seeded random weights."""
    import dataclasses

    import torch

    from plumeseek.export import export_onnx
    from plumeseek.model import DRQN
    from plumeseek.policy_files import save_policy
    from plumeseek.train import recipe_config

    torch.manual_seed(11)
    cfg = recipe_config("fast", config="no_walls")
    folder = tmp_path_factory.mktemp("model_free")
    save_policy(folder / "policy.pt", DRQN(cfg.network(cfg.env_config())), cfg.env_config(), dataclasses.asdict(cfg), {})
    return export_onnx(folder, folder / "policy.onnx", test_episodes=0)


@pytest.mark.parametrize("which", ["models/all_random", "models/no_walls", "model-free export"])
def test_the_robot_install_plays_a_policy_as_the_whole_package_does(robot_python, model_free_export, tmp_path, which):
    policy = model_free_export if which == "model-free export" else ROOT / which / "policy.onnx"
    assert OnnxPolicy(policy).observation == ("paper" if which == "model-free export" else "belief")
    recorded = tmp_path / "episodes.npz"
    expected = record_episodes(policy, recorded)
    assert sum(len(a) for a in expected) >= EPISODES  # an episode's worth of act calls each
    out = subprocess.run(
        [str(robot_python), "-c", REPLAY, str(policy), str(recorded), json.dumps(HEAVY)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    result = json.loads(out)
    assert result["actions"] == expected
    assert result["heavy_modules"] == []
