"""Configurations shared by the tests: presets, other plume parameters, grid sizes, fixed maps."""

import numpy as np

import plumeseek


def fixed_wall_maps():
    """Hand-made wall maps (10 x 10) that stress the line-of-sight rule."""
    maps = {}
    diagonal = np.zeros((10, 10), bool)
    diagonal[np.arange(10), np.arange(10)] = True  # segments across it pass through corners
    maps["diagonal"] = diagonal
    staircase = np.zeros((10, 10), bool)
    for i in range(4):
        staircase[2 + i, 2 + i] = staircase[2 + i, 3 + i] = True
    maps["staircase"] = staircase
    box = np.zeros((10, 10), bool)
    box[3, 3:7] = box[6, 3:7] = True
    box[3:7, 3] = True  # a U open to the east
    maps["u_shape"] = box
    comb = np.zeros((10, 10), bool)
    comb[1:9:2, 2:8] = True  # parallel bars
    maps["comb"] = comb
    checker = np.zeros((10, 10), bool)
    checker[2:8, 2:8] = np.add.outer(np.arange(6), np.arange(6)) % 2 == 0  # walls touching at corners
    maps["checker"] = checker
    return maps


def field_configs():
    """(name, EnvConfig) pairs covering presets, other plume parameters, sizes and fixed maps."""
    EnvConfig = plumeseek.EnvConfig
    configs = [(name, EnvConfig.preset(name)) for name in plumeseek.PRESETS + ("room",)]
    configs += [
        ("cells_0.3m", EnvConfig(height=15, width=17, cell_m=0.3, wall_length_max=8)),
        ("other_a", EnvConfig(a_w=0.3, a_d=1.2, a_c=0.05, a_r=0.7, a_s=3.0)),
        ("zero_width", EnvConfig(a_w=0.0, a_d=0.0, a_c=0.002, a_r=2.5, a_s=0.5)),
        ("short_plume", EnvConfig(a_w=2.0, a_d=0.1, a_c=1.0, a_r=1.0, a_s=7.0)),
        (
            "grid_7x13",
            EnvConfig(height=7, width=13, wall_segments_min=2, wall_segments_max=5, wall_length_min=1, wall_length_max=6),
        ),
        ("grid_3x3", EnvConfig(height=3, width=3, wall_segments_min=0, wall_segments_max=1, wall_length_min=1)),
        ("grid_31x47", EnvConfig(height=31, width=47, wall_segments_min=5, wall_segments_max=12, wall_length_max=9, a_c=0.001)),
        (
            "grid_128x128",
            EnvConfig(height=128, width=128, wall_segments_min=2, wall_segments_max=4, wall_length_max=12, a_c=1e-4, a_d=0.05),
        ),
        ("grid_3x128", EnvConfig(height=3, width=128, wall_length_min=1, wall_length_max=3, wall_segments_max=12, a_c=1e-3)),
        ("fixed_start_7x13", EnvConfig(height=7, width=13, start_mode="fixed", start_row=6, start_col=0, a_d=0.8)),
        ("fixed_source_9x11", EnvConfig(height=9, width=11, source_mode="fixed", source_row=8, source_col=10, a_s=2.0)),
    ]
    for name, walls in fixed_wall_maps().items():
        configs.append((f"fixed_{name}", EnvConfig(wall_mode="fixed", fixed_walls=walls, a_c=0.004)))
    return configs


def export_random_policy(
    folder,
    seed: int,
    test_episodes: int,
    observation: str = "paper",
    head_scale: float = 1.0,
    validation: dict | None = None,
    **network,
):
    """A seeded random all_random network saved as folder/policy.pt and exported to
    folder/policy.onnx (test results on `test_episodes`); head_scale spreads its Q-values;
    `network`: training settings of its shape (centred, channels, pool). Returns (folder, onnx
    path, the network)."""
    import dataclasses

    import torch

    from plumeseek.export import export_onnx
    from plumeseek.model import DRQN
    from plumeseek.policy_files import save_policy
    from plumeseek.train import recipe_config

    torch.manual_seed(seed)
    cfg = recipe_config("fast", config="all_random", observation=observation, **network)
    env = cfg.env_config()
    model = DRQN(cfg.network(env))
    with torch.no_grad():
        model.head.weight.mul_(head_scale)
    save_policy(folder / "policy.pt", model, env, dataclasses.asdict(cfg), validation or {"success_rate": 0.0})
    return folder, export_onnx(folder, folder / "policy.onnx", test_episodes=test_episodes), model.eval()


# A training run of a few seconds, for tests of what a run writes (CLI options, no world).
TINY_TRAIN_SETTINGS = [
    "--updates",
    "40",
    "--eval-updates",
    "20",
    "--checkpoint-updates",
    "20",
    "--eval-episodes",
    "20",
    "--learning-starts",
    "150",
    "--num-envs",
    "8",
    "--batch-size",
    "8",
    "--threads",
    "1",
    "--quiet",
]
TINY_TRAIN = ["--config", "no_walls", *TINY_TRAIN_SETTINGS]
