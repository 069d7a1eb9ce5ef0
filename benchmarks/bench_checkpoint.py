"""What checkpointing the replay costs: the size of a full `fast` replay in checkpoint.pt, the
seconds to write it (atomically, as training does every checkpoint_updates) and to read it back
on --resume. The replay is nearly all of a checkpoint's bytes (the networks and Adam's moments
are about 5 MB)."""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import plumeseek
from plumeseek import torch_files
from plumeseek.replay import EpisodeReplay
from plumeseek.train import recipe_config

from bench_train_step import filled_replay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--config", default="all_random", choices=plumeseek.EnvConfig.preset_names())
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--updates-per-s",
        type=float,
        default=20.0,
        help="the training loop's rate, to express the write as a share of the checkpoint interval",
    )
    args = parser.parse_args()
    cfg = recipe_config("fast", config=args.config)
    env_config = cfg.env_config()
    started = time.perf_counter()
    replay = filled_replay(cfg, env_config, np.random.default_rng(0), capacity=cfg.replay_size, episodes=cfg.replay_size // 4)
    print(
        f"{args.config}: replay of {cfg.replay_size:,} slots, {replay.filled:,} written, {replay.transitions:,} transitions "
        f"(filled in {time.perf_counter() - started:.1f} s)"
    )
    writes, reads = [], []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "checkpoint.pt"
        for _ in range(args.repeats):
            start = time.perf_counter()
            torch_files.save({"replay": replay.state_dict()}, path)
            writes.append(time.perf_counter() - start)
            start = time.perf_counter()
            restored = EpisodeReplay(
                cfg.replay_size, env_config.obs_shape, cfg.gamma, cfg.n_step, replay.state.shape[1:], replay.rng
            )
            restored.load_state_dict(torch_files.load(path, "replay")["replay"])
            reads.append(time.perf_counter() - start)
        size = path.stat().st_size
    write = statistics.median(writes)
    print(
        f"checkpointed replay: {size / 1e6:.0f} MB; write {write:.2f} s (median of {args.repeats}, min {min(writes):.2f}, "
        f"max {max(writes):.2f}) = {100 * write * args.updates_per_s / cfg.checkpoint_updates:.1f} % of the {cfg.checkpoint_updates:,}-update "
        f"checkpoint interval at {args.updates_per_s:g} updates/s; read on resume {statistics.median(reads):.2f} s"
    )


if __name__ == "__main__":
    main()
