"""The robot install: plumeseek-runtime alone (pip install ./python/runtime) in a fresh virtual
environment plays a shipped policy.onnx exactly as the whole package does, and importing the
runtime loads none of torch, gymnasium, matplotlib or the compiled core."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import plumeseek
from plumeseek_runtime import OnnxPolicy

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "models" / "no_walls" / "policy.onnx"
HEAVY = ("torch", "gymnasium", "matplotlib", "tensorboard", "ray", "plumeseek", "plumeseek._core")
EPISODES = 3

# Run by the robot environment's Python: replays the recorded observations through the runtime.
REPLAY = """
import json, sys
import numpy as np
from plumeseek_runtime import OnnxPolicy
recorded = np.load(sys.argv[2])
policy = OnnxPolicy(sys.argv[1])
actions = []
for k in range(int(recorded["episodes"])):
    policy.reset(1)
    actions.append([policy.act(obs) for obs in recorded[f"obs{k}"]])
heavy = sorted(m for m in json.loads(sys.argv[3]) if m in sys.modules)
print(json.dumps({"actions": actions, "heavy_modules": heavy}))
"""


def test_importing_the_runtime_loads_nothing_heavy():
    code = f"import json, sys, plumeseek_runtime; print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert json.loads(out) == []


def record_episodes(path: Path) -> list[list[int]]:
    """Test episodes of no_walls played by the shipped policy in the simulator: each step's
    observation (saved to `path`) and the action the whole package's runtime chose."""
    env, policy = plumeseek.Env(plumeseek.EnvConfig.preset("no_walls")), OnnxPolicy(POLICY)
    observations, actions = {}, []
    for k in range(EPISODES):
        env.reset(plumeseek.stream_episode_seed("test", 0, k))
        policy.reset(1)
        seen, chosen = [], []
        while True:
            seen.append(np.array(env.obs))
            chosen.append(policy.act(seen[-1]))
            _, terminated, truncated, _ = env.step(chosen[-1])
            if terminated or truncated:
                break
        observations[f"obs{k}"] = np.stack(seen)
        actions.append(chosen)
    np.savez(path, episodes=EPISODES, **observations)
    return actions


@pytest.fixture(scope="module")
def robot_python(tmp_path_factory) -> Path:
    """A fresh virtual environment holding the robot install only."""
    env_dir = tmp_path_factory.mktemp("robot") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True)
    python = env_dir / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check", str(ROOT / "python" / "runtime")],
                   check=True)
    return python


def test_the_robot_install_brings_numpy_and_onnxruntime_only(robot_python):
    listed = subprocess.run([str(robot_python), "-m", "pip", "list", "--format=json", "--disable-pip-version-check"],
                            check=True, capture_output=True, text=True).stdout
    installed = {entry["name"].lower() for entry in json.loads(listed)}
    assert {"plumeseek-runtime", "numpy", "onnxruntime"} <= installed
    assert not installed & {"torch", "gymnasium", "matplotlib", "tensorboard", "ray", "plumeseek", "onnx"}


def test_the_robot_install_plays_a_shipped_policy_as_the_whole_package_does(robot_python, tmp_path):
    recorded = tmp_path / "episodes.npz"
    expected = record_episodes(recorded)
    assert sum(len(a) for a in expected) >= EPISODES  # an episode's worth of act calls each
    out = subprocess.run([str(robot_python), "-c", REPLAY, str(POLICY), str(recorded), json.dumps(HEAVY)],
                         check=True, capture_output=True, text=True).stdout
    result = json.loads(out)
    assert result["actions"] == expected
    assert result["heavy_modules"] == []
