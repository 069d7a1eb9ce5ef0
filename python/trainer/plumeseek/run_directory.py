"""A training run's directory: its settings (config.json) and the per-episode and per-check CSV
files (plumeseek.figures draws its curves from them). The checkpoint and policy.pt are written
by the trainer and policy_files."""

from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path


METRIC_FIELDS = (
    "episode",
    "env_steps",
    "updates",
    "wall_seconds",
    "steps",
    "reward",
    "success",
    "epsilon",
    "loss",
    "updates_per_s",
)
EVAL_FIELDS = ("episode", "env_steps", "updates", "wall_seconds", "success_rate", "steps_mean", "reward_mean")
# A check's result on each world the run trains on (validation.csv holds their mean).
WORLD_EVAL_FIELDS = ("updates", "world", "success_rate", "steps_mean", "reward_mean")
CSV_HEADERS = {"metrics.csv": METRIC_FIELDS, "validation.csv": EVAL_FIELDS, "validation_worlds.csv": WORLD_EVAL_FIELDS}
# The columns that depend on the host's speed; every other column is the same for the same seed.
WALL_CLOCK_FIELDS = ("wall_seconds", "updates_per_s")


def write_json(path: Path, value) -> None:
    """Written whole or not at all: summary.json marks a finished run, test.json a tested trial."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=2) + "\n")
    os.replace(tmp, path)


def read_json(path: Path, *keys: str):
    """A JSON file written by plumeseek, and the entries `keys` lead to; a damaged or foreign
    file is a ValueError naming it and what is wrong."""
    try:
        value = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{str(path)!r} is not a readable JSON file: {error}") from None
    for key in keys:
        if not isinstance(value, dict) or key not in value:
            raise ValueError(f"{str(path)!r} has no {key!r} entry: not the file plumeseek wrote there")
        value = value[key]
    return value


class RunDirectory:
    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def file(self, name: str) -> Path:
        return self.path / name

    def create(self, description: dict, over_unfinished_start: bool = False) -> None:
        """A new run: config.json holds `description`, and the CSV files their headers.
        over_unfinished_start: the directory holds a start of this very run that was killed
        before its first checkpoint, whose files are replaced (the same seed gives the same run)."""
        if not over_unfinished_start and self.path.exists() and any(self.path.iterdir()):
            raise ValueError(
                f"output directory {str(self.path)!r} already holds files (a different run?): choose another --out, or --resume it"
            )
        self.path.mkdir(parents=True, exist_ok=True)
        for name in ("policy.pt", "summary.json"):
            self.file(name).unlink(missing_ok=True)
        shutil.rmtree(self.file("tensorboard"), ignore_errors=True)
        write_json(self.file("config.json"), description)
        for name, fields in CSV_HEADERS.items():
            self._write_csv(name, [fields])

    def saved_settings(self) -> dict:
        """The training settings in config.json (a TrainConfig as a dict)."""
        if not self.path.is_dir():
            raise ValueError(f"--resume {str(self.path)!r}: no such run directory")
        path = self.file("config.json")
        if not path.exists():
            raise ValueError(f"--resume {str(self.path)!r}: no config.json there (not a plumeseek run directory)")
        settings = read_json(path, "train")
        if not isinstance(settings, dict):
            raise ValueError(f"{str(path)!r}: its 'train' entry is not a dict of training settings")
        if "preset" in settings and "recipe" not in settings:  # written by plumeseek 0.1.0
            settings["recipe"] = settings.pop("preset")
        return settings

    def record_budget(self, updates: int, minutes: float) -> None:
        """A resumed run given another budget: config.json says the budget it now trains to."""
        path = self.file("config.json")
        description = read_json(path)
        description["train"].update(updates=updates, minutes=minutes)
        write_json(path, description)

    def truncate_csv(self, name: str, column: str, keep_up_to: int) -> None:
        """Drops the rows whose `column` exceeds keep_up_to: what was written after the
        checkpoint, the part of the run a resume redoes."""
        if not self.file(name).exists():  # a run started before the file was written
            return
        with open(self.file(name), newline="") as f:
            rows = list(csv.reader(f))
        index = rows[0].index(column)
        kept = [rows[0]] + [r for r in rows[1:] if r and int(r[index]) <= keep_up_to]
        self._write_csv(name, kept)

    def append(self, name: str, rows: list) -> None:
        """Adds rows to a CSV file through a copy, so a kill mid-write leaves the old file whole."""
        tmp = self.file(name + ".tmp")
        if self.file(name).exists():
            shutil.copyfile(self.file(name), tmp)
        else:  # a run started before the file was written
            self._write_csv(name + ".tmp", [CSV_HEADERS[name]])
        with open(tmp, "a", newline="") as f:
            csv.writer(f).writerows(rows)
        os.replace(tmp, self.file(name))

    def _write_csv(self, name: str, rows: list) -> None:
        tmp = self.file(name + ".tmp")
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows(rows)
        os.replace(tmp, self.file(name))
