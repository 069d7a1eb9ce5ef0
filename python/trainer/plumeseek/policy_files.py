"""Trained policy files as batch policies for the evaluation harness: policy.pt through
PyTorch, policy.onnx through ONNX Runtime (no torch)."""

from __future__ import annotations

import os

from plumeseek._core import EnvConfig


def check_grid(path: str, height: int, width: int, config: EnvConfig) -> None:
    if (height, width) != (config.height, config.width):
        raise ValueError(
            f"policy {path!r} was trained on a {height} x {width} grid, not the {config.height} x {config.width} grid asked for"
        )


def load_policy(path: str | os.PathLike, config: EnvConfig):
    """A batch policy (reset(batch), act(obs)) for `config`, from a .pt or .onnx file."""
    path = os.fspath(path)
    if path.endswith(".onnx"):
        from plumeseek.deploy import OnnxPolicy

        policy = OnnxPolicy(path)
        check_grid(path, policy.height, policy.width, config)
        return policy
    if path.endswith(".pt"):
        from plumeseek.train import TorchPolicy, load_policy_file

        model, _ = load_policy_file(path)
        check_grid(path, model.config.height, model.config.width, config)
        return TorchPolicy(model)
    raise ValueError(f"policy file {path!r} must end in .pt (PyTorch) or .onnx (ONNX Runtime)")
