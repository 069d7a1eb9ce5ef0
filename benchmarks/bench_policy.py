"""Policy step latency (batch 1: p50, p99) and throughput (batch 256) of the exported DRQN:
PyTorch eager against ONNX Runtime, one thread each, on this CPU."""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import plumeseek
from plumeseek_runtime import OnnxPolicy
from plumeseek.export import export_onnx
from plumeseek.model import DRQN
from plumeseek.policy_files import TorchPolicy, save_policy
from plumeseek.train import recipe_config


def observations(batch: int) -> np.ndarray:
    envs = plumeseek.VecEnv(plumeseek.EnvConfig.preset("all_random"), batch, seed=0, stream="validation")
    envs.reset()
    for action in (1, 3, 1):
        envs.step(np.full(batch, action, np.int64))
    return np.array(envs.obs)


def latency_us(policy, obs: np.ndarray, calls: int) -> tuple[float, float]:
    policy.reset(1)
    for _ in range(50):
        policy.q_values(obs)
    times = np.empty(calls)
    for i in range(calls):
        start = time.perf_counter()
        policy.q_values(obs)
        times[i] = time.perf_counter() - start
    return float(np.percentile(times, 50) * 1e6), float(np.percentile(times, 99) * 1e6)


def throughput(policy, obs: np.ndarray, seconds: float) -> float:
    policy.reset(len(obs))
    policy.q_values(obs)
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        policy.q_values(obs)
        count += 1
    return count * len(obs) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--policy", help="a policy.pt (default: a freshly initialised network of the fast preset)")
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        source = Path(args.policy) if args.policy else folder / "policy.pt"
        if not args.policy:
            cfg = recipe_config("fast")
            save_policy(source, DRQN(cfg.network(cfg.env_config())), cfg.env_config(), dataclasses.asdict(cfg), {})
        from plumeseek.policy_files import load_policy_file

        model, _ = load_policy_file(source)
        onnx_path = export_onnx(source, folder / "policy.onnx", test_episodes=0)
        runners = {"PyTorch eager": TorchPolicy(model, threads=1), "ONNX Runtime": OnnxPolicy(onnx_path, threads=1)}
        one, many = observations(1), observations(256)
        print(
            f"torch {torch.__version__}, onnxruntime {__import__('onnxruntime').__version__}; one intra-op thread; conv={model.config.conv}"
        )
        print(f"{'runtime':14} {'batch-1 p50 us':>15} {'batch-1 p99 us':>15} {'batch-256 steps/s':>18}")
        for name, policy in runners.items():
            p50, p99 = latency_us(policy, one, args.calls)
            rate = throughput(policy, many, args.seconds)
            print(f"{name:14} {p50:>15.1f} {p99:>15.1f} {rate:>18,.0f}", flush=True)


if __name__ == "__main__":
    main()
