"""A robot's search loop on plumeseek's space-aware infotaxis, fed by what the robot measures.

    python examples/robot_loop.py examples/robot_log.txt            # replay a recorded search
    python examples/robot_loop.py --record examples/robot_log.txt   # record one from the simulator

The log (examples/robot_log.txt) is what a robot writes down: its grid size, its map, the
measured wind direction, its start cell, then one line per step with the cell it stands on and
the gas count read there, and `found` once it reached the source (`;` starts a comment; `#` is a
wall in the map, `.` free). The loop hands each reading
to plumeseek.ReadingSearcher and prints the move it chooses and the posterior's entropy; the C++
twin, examples/cpp/robot_loop.cpp, does the same on the installed C++ package.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import plumeseek

MOVES = {0: (-1, 0), 1: (1, 0), 2: (0, -1), 3: (0, 1)}


def read_log(path: str) -> dict:
    lines = [line.strip() for line in open(path, encoding="utf-8")]
    lines = [line for line in lines if line and not line.startswith(";")]  # ";" starts a comment
    height, width = (int(v) for v in lines[0].split()[1:3])
    walls = np.array([[1 if ch == "#" else 0 for ch in row] for row in lines[1 : 1 + height]], np.uint8)
    wind = float(lines[1 + height].split()[1])
    start = tuple(int(v) for v in lines[2 + height].split()[1:3])
    steps, found = [], False
    for line in lines[3 + height :]:
        fields = line.split()
        if fields[0] == "found":
            found = True
            break
        steps.append(((int(fields[1]), int(fields[2])), float(fields[3])))
    return {"height": height, "width": width, "walls": walls, "wind": wind, "start": start, "steps": steps, "found": found}


def record(path: str, seed: int = 0, index: int = 3) -> None:
    """One test episode of all_random played by the simulator's space-aware infotaxis, written as a
    robot's log: replaying it checks that ReadingSearcher makes the simulator's moves."""
    config = plumeseek.EnvConfig.preset("all_random")
    env = plumeseek.Env(config)
    env.reset(plumeseek.stream_episode_seed("test", seed, index))
    policy = plumeseek._core.make_policy("space_aware_infotaxis")  # the simulator's own searcher
    policy.begin_episode(env, plumeseek._core.policy_seed(env.episode_seed))
    out = [
        f"; all_random test episode {index} of seed {seed}, recorded by examples/robot_loop.py --record",
        f"size {config.height} {config.width}",
    ]
    out += ["".join("#" if w else "." for w in row) for row in env.walls]
    out += [f"wind {env.wind_angle!r}", f"start {env.position[0]} {env.position[1]}"]
    while True:
        out.append(f"at {env.position[0]} {env.position[1]} {env.last_reading}")
        _, terminated, truncated, success = env.step(policy.act(env))
        if terminated or truncated:
            out.append("found" if success else "; the episode ended without finding the source")
            break
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(out) + "\n")


def replay(path: str) -> int:
    log = read_log(path)
    # The robot's world: its grid and map; the plume parameters and rules are plumeseek's defaults.
    config = plumeseek.EnvConfig(height=log["height"], width=log["width"])
    searcher = plumeseek.ReadingSearcher("space_aware_infotaxis")
    searcher.begin(config, log["walls"], log["start"], log["wind"])
    for k, (cell, reading) in enumerate(log["steps"]):
        move = searcher.next_move(cell, reading)
        print(
            f"step {k}: at {cell} read {reading:g} -> move {plumeseek.ACTIONS[move]}, entropy {searcher.entropy_bits():.3f} bits"
        )
        if k + 1 < len(log["steps"]):
            expected = (cell[0] + MOVES[move][0], cell[1] + MOVES[move][1])
            if log["steps"][k + 1][0] != expected:
                print(f"the log's robot went to {log['steps'][k + 1][0]}, not {expected}: a different searcher recorded it")
                return 1
    print("source reached" if log["found"] else "the episode ended")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("log")
    parser.add_argument("--record", action="store_true", help="write a log from the simulator instead of replaying one")
    args = parser.parse_args()
    if args.record:
        record(args.log)
        return 0
    return replay(args.log)


if __name__ == "__main__":
    sys.exit(main())
