"""The robot loop example: a search replayed from a robot's log through plumeseek.ReadingSearcher
makes the simulator's own moves (the C++ twin runs in make cpp-package)."""

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(EXAMPLES / "robot_loop.py"), *args], capture_output=True, text=True)


def test_the_shipped_log_replays_to_the_source():
    out = run(str(EXAMPLES / "robot_log.txt"))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[-1] == "source reached" and len(lines) == 18 and lines[0].startswith("step 0: at (2, 1) read 0 -> move")


def test_a_recorded_simulator_search_replays_with_the_same_moves(tmp_path):
    log = tmp_path / "log.txt"
    assert run("--record", str(log)).returncode == 0
    assert log.read_text() == (EXAMPLES / "robot_log.txt").read_text()  # the shipped log is this recording
    out = run(str(log))
    assert out.returncode == 0 and "went" not in out.stdout, out.stdout


def test_a_log_from_another_searcher_is_caught(tmp_path):
    lines = (EXAMPLES / "robot_log.txt").read_text().splitlines()
    at = [i for i, line in enumerate(lines) if line.startswith("at ")]
    row, col, reading = lines[at[3]].split()[1:]
    lines[at[3]] = f"at {int(row) + 1} {col} {reading}"  # the robot went somewhere else at step 3
    log = tmp_path / "other.txt"
    log.write_text("\n".join(lines) + "\n")
    out = run(str(log))
    assert out.returncode == 1 and "a different searcher recorded it" in out.stdout
