"""ONNX export and the torch-free runtime: contract, metadata, equivalence with PyTorch, bad input."""

import json
import subprocess
import sys

import numpy as np
import onnx
import pytest
import torch

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.export import OPSET, export_onnx, float32_difference
from plumeseek.policy_files import TorchPolicy

from cases import export_random_policy


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A policy.pt with a slightly trained-looking (random, seeded) network, and its export; its
    Q-values spread so that argmax ties cannot hide disagreements."""
    return export_random_policy(
        tmp_path_factory.mktemp("export"), seed=3, test_episodes=100, head_scale=20.0, validation={"success_rate": 0.5}
    )


def test_the_file_passes_the_full_checker_and_carries_its_contract(exported):
    _, path, _ = exported
    graph = onnx.load(path)
    onnx.checker.check_model(graph, full_check=True)
    inputs = {i.name: [d.dim_param or d.dim_value for d in i.type.tensor_type.shape.dim] for i in graph.graph.input}
    outputs = {o.name: [d.dim_param or d.dim_value for d in o.type.tensor_type.shape.dim] for o in graph.graph.output}
    assert inputs == {"obs": ["batch", 4, 10, 10], "h": [2, "batch", 128], "c": [2, "batch", 128]}
    assert outputs["q"] == ["batch", 4]
    meta = {p.key: p.value for p in graph.metadata_props}
    assert meta["grid_height"] == "10" and meta["grid_width"] == "10"
    assert meta["plumeseek_version"] == plumeseek.__version__
    assert len(json.loads(meta["actions"])) == 4 and len(json.loads(meta["channels"])) == 4
    assert json.loads(meta["train_config"])["config"] == "all_random"
    results = json.loads(meta["test_results"])
    assert results["episodes"] == 100 and 0.0 <= results["success_rate"] <= 1.0
    assert meta["masked_q"] == "-inf"


def test_onnx_runtime_matches_pytorch_on_every_step_of_200_test_episodes(exported):
    """Step by step on the same observation and the same LSTM state: q, h_out and c_out within
    1e-4 (relative above 1) and the same action; and the two runtimes left to run free choose the
    same actions."""
    import onnxruntime as ort

    from plumeseek_runtime import OnnxPolicy

    _, path, model = exported
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    config = plumeseek.EnvConfig.preset("all_random")
    envs = plumeseek.VecEnv(config, 200, seed=0, stream="test")
    envs.reset()
    free_torch, free_onnx = TorchPolicy(model), OnnxPolicy(path)
    free_torch.reset(200)
    free_onnx.reset(200)
    h, c = model.initial_state(200)
    active = np.ones(200, bool)
    worst, steps = 0.0, 0
    while active.any():
        obs = np.array(envs.obs)
        with torch.inference_mode():
            q_t, h_t, c_t = (t.numpy() for t in model.step(torch.from_numpy(obs), h, c))
        q_o, h_o, c_o = session.run(None, {"obs": obs, "h": h.numpy(), "c": c.numpy()})
        finite = np.isfinite(q_t)
        assert np.array_equal(finite, np.isfinite(q_o))
        assert np.array_equal(q_t.argmax(1)[active], q_o.argmax(1)[active])
        keep = finite & active[:, None]
        worst = max(worst, float32_difference(q_t[keep], q_o[keep]), float32_difference(h_t, h_o), float32_difference(c_t, c_o))
        assert np.array_equal(free_torch.act(obs)[active], free_onnx.act(obs)[active])
        envs.step(q_t.argmax(1))
        h, c = torch.from_numpy(h_t), torch.from_numpy(c_t)
        active &= ~(envs.terminated | envs.truncated)
        steps += int(active.sum())
    assert worst <= 1e-4 and steps > 1000


def test_float32_difference_is_absolute_below_one_and_relative_above():
    assert float32_difference(np.array([0.5, -0.2]), np.array([0.5001, -0.2])) == pytest.approx(1e-4)
    assert float32_difference(np.array([100.0, 1.0]), np.array([100.02, 1.0])) == pytest.approx(2e-4)
    assert float32_difference(np.array([-100.0]), np.array([-100.005])) == pytest.approx(5e-5)
    assert float32_difference(np.zeros(0), np.zeros(0)) == 0.0


def test_the_same_success_count_through_pytorch_and_onnx_runtime(exported):
    folder, path, _ = exported
    via_torch = evaluate(folder / "policy.pt", "all_random", episodes=1000, seed=0)
    via_onnx = evaluate(path, "all_random", episodes=1000, seed=0)
    assert via_torch.successes.sum() == via_onnx.successes.sum()
    np.testing.assert_array_equal(via_torch.steps, via_onnx.steps)


def test_batch_is_dynamic_and_state_is_carried(exported):
    from plumeseek_runtime import OnnxPolicy

    _, path, _ = exported
    policy = OnnxPolicy(path)
    env = plumeseek.Env(plumeseek.EnvConfig.preset("all_random"))
    env.reset(plumeseek.stream_episode_seed("test", 0, 5))
    obs = np.array(env.obs)
    policy.reset(1)
    first = policy.q_values(obs)
    second = policy.q_values(obs)  # same observation, advanced state
    assert first.shape == (4,) and not np.allclose(first[np.isfinite(first)], second[np.isfinite(second)])
    policy.reset(7)
    q = policy.q_values(np.repeat(obs[None], 7, axis=0))
    assert q.shape == (7, 4) and np.allclose(q, first[None], atol=1e-5, equal_nan=True)
    assert isinstance(OnnxPolicy(path).act(obs), int)


def test_the_runtime_never_imports_torch(exported):
    _, path, _ = exported
    script = f"""
import sys
import numpy as np
import plumeseek
from plumeseek_runtime import OnnxPolicy
policy = OnnxPolicy({str(path)!r})
env = plumeseek.Env(plumeseek.EnvConfig.preset("all_random"))
env.reset(plumeseek.stream_episode_seed("test", 0, 1))
policy.reset(1)
while True:
    _, terminated, truncated, _ = env.step(policy.act(np.array(env.obs)))
    if terminated or truncated:
        break
assert "torch" not in sys.modules, "torch was imported"
print("ok", env.steps)
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd="/")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_bad_files_and_observations_raise_clear_value_errors(exported, tmp_path):
    from plumeseek_runtime import OnnxPolicy

    _, path, _ = exported
    with pytest.raises(ValueError, match="does not exist"):
        OnnxPolicy(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_text("not a model")
    with pytest.raises(ValueError, match="not a loadable ONNX model"):
        OnnxPolicy(junk)
    # a valid ONNX model with another contract
    x = onnx.helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [1, 3])
    y = onnx.helper.make_tensor_value_info("y", onnx.TensorProto.FLOAT, [1, 3])
    # stamped with the export's opset: make_model's default is the installed onnx's newest, which
    # an older ONNX Runtime refuses before it reads the inputs
    graph = onnx.helper.make_graph([onnx.helper.make_node("Relu", ["x"], ["y"])], "g", [x], [y])
    other = onnx.helper.make_model(graph, opset_imports=[onnx.helper.make_opsetid("", OPSET)])
    onnx.save(other, tmp_path / "other.onnx")
    with pytest.raises(ValueError, match="inputs must be obs"):
        OnnxPolicy(tmp_path / "other.onnx")
    policy = OnnxPolicy(path)
    with pytest.raises(ValueError, match="float32"):
        policy.act(np.zeros((1, 4, 10, 10), np.float64))
    with pytest.raises(ValueError, match=r"shape \(1, 4, 10, 10\)"):
        policy.act(np.zeros((1, 4, 9, 10), np.float32))
    with pytest.raises(ValueError, match=r"shape \(1, 4, 10, 10\)"):
        policy.act(np.zeros((3, 4, 10, 10), np.float32))  # batch differs from reset(1)
    with pytest.raises(ValueError, match="numpy"):
        policy.act([[0.0]])
    with pytest.raises(ValueError, match="batch"):
        policy.reset(0)
    small = plumeseek.EnvConfig.preset("all_random").replace(height=8, width=8)
    with pytest.raises(ValueError, match="10 x 10 grid, not the 8 x 8"):
        evaluate(path, small, episodes=5)


def test_export_refuses_what_is_not_a_policy(tmp_path):
    with pytest.raises(ValueError, match="neither a run directory"):
        export_onnx(tmp_path, tmp_path / "p.onnx")
    (tmp_path / "policy.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="unreadable as a plumeseek policy file"):
        export_onnx(tmp_path, tmp_path / "p.onnx")


@pytest.mark.parametrize(
    "channel, value, message",
    [
        (1, np.nan, r"obs channel 1 \(reading\) holds nan at cell \(row 4, col 7\): a reading must be a finite count >= 0"),
        (1, np.inf, r"obs channel 1 \(reading\) holds inf at cell \(row 4, col 7\)"),
        (1, -1.0, r"obs channel 1 \(reading\) holds -1\.0 at cell \(row 4, col 7\)"),
        (2, np.nan, r"obs channel 2 \(wind\) holds nan at cell \(row 4, col 7\): values must be finite"),
        (0, -np.inf, r"obs channel 0 \(trajectory\) holds -inf"),
    ],
)
def test_a_broken_sensor_value_is_refused_never_acted_on(exported, channel, value, message):
    from plumeseek_runtime import OnnxPolicy

    _, path, _ = exported
    policy = OnnxPolicy(path)
    env = plumeseek.Env(plumeseek.EnvConfig.preset("all_random"))
    env.reset(5)
    policy.reset(1)
    good = np.array(env.obs)
    policy.act(good)
    broken = good.copy()
    broken[channel, 4, 7] = value
    with pytest.raises(ValueError, match=message):
        policy.act(broken)
    batch = np.stack([good, broken])
    policy.reset(2)
    with pytest.raises(ValueError, match=r"of robot 1"):
        policy.act(batch)
