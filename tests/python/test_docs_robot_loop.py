"""The robot loops of docs/deploy.md, run as written, code block for code block, on a robot
that the simulator plays: they must find the source as the simulator's own evaluation does."""

import re
from pathlib import Path

import numpy as np
import pytest

import plumeseek
from plumeseek.evaluation import episode_seeds, evaluate

DEPLOY = Path(__file__).resolve().parents[2] / "docs" / "deploy.md"
ROOT = DEPLOY.parents[1]
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1)]


def code_block(heading: str, starting: str) -> str:
    """The first python block under `heading` of deploy.md whose first line starts with `starting`."""
    text = DEPLOY.read_text(encoding="utf-8")
    section = text[text.index(heading) :]
    for block in re.findall(r"```python\n(.*?)```", section, re.S):
        if block.startswith(starting):
            return block
    raise AssertionError(f"no python block starting {starting!r} under {heading!r} in {DEPLOY}")


class SimulatedRobot:
    """The robot API the docs' loops call, played by a plumeseek.Env on one seeded episode."""

    def __init__(self, config: plumeseek.EnvConfig, seed: int):
        self.env = plumeseek.Env(config)
        self.env.reset(seed)
        self.found = False

    def cell(self):
        return self.env.position

    def read_gas(self):
        return self.env.last_reading

    def read_wind_angle(self):
        return self.env.measured_wind_angle

    def move_to(self, row, col):
        now = self.env.position
        self.move(MOVES.index((row - now[0], col - now[1])))

    def move(self, action):
        _, _, _, success = self.env.step(int(action))
        self.found = self.found or success

    def source_found(self):
        return self.found or self.env.done


def test_the_onnx_robot_loop_runs_as_written_with_a_float_wall_map(monkeypatch):
    monkeypatch.chdir(ROOT)  # the block opens models/all_random/policy.onnx
    namespace = {}
    exec(code_block("## A robot loop", "import numpy as np"), namespace)
    config = plumeseek.EnvConfig.preset("all_random")
    seeds = episode_seeds(0, 20)
    reference = evaluate(str(ROOT / "models" / "all_random" / "policy.onnx"), config, episodes=20, seed=0)
    for k, seed in enumerate(seeds):
        robot = SimulatedRobot(config, int(seed))
        wall_map = robot.env.walls.astype(np.float32)  # 1.0 where the map has a wall, as the docs say
        found = namespace["search"](robot, wall_map)
        assert found == bool(reference.successes[k]) and robot.env.steps == reference.steps[k], k


def test_the_searcher_loop_runs_as_written():
    config = plumeseek.EnvConfig(height=10, width=10)
    for seed in episode_seeds(0, 10):
        robot = SimulatedRobot(config, int(seed))
        namespace = {
            "robot": robot,
            "wall_map": robot.env.walls.astype(np.float64),
            "start_cell": robot.cell(),
            "wind_angle": robot.read_wind_angle(),
        }
        exec(code_block("## Space-aware infotaxis on a robot", "import plumeseek"), namespace)
        assert robot.found


def test_a_float_map_holding_anything_but_0_and_1_is_refused_by_value():
    from plumeseek_runtime import BeliefTracker

    model = plumeseek.EnvConfig.preset("no_walls").to_dict()
    walls = np.zeros((10, 10))
    BeliefTracker(model, walls, (0, 0), 0.0)
    for bad, text in ((0.5, r"0\.5"), (np.nan, "nan")):
        walls[4, 7] = bad
        with pytest.raises(ValueError, match=rf"walls must hold only 0 \(free\) and 1 \(wall\), got {text} at \(4, 7\)"):
            BeliefTracker(model, walls, (0, 0), 0.0)
        with pytest.raises(ValueError, match=rf"walls must hold only 0 and 1, got {text} at \(4, 7\)"):
            plumeseek.ReadingSearcher("space_aware_infotaxis").begin(plumeseek.EnvConfig(), walls, (0, 0), 0.0)
