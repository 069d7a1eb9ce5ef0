"""`plumeseek sweep`: configurations x settings x seeds, one training run per trial on Ray Tune,
each tested on the same seeded test episodes, then summarized across seeds.

Read top to bottom: the grid (every trial built and checked before Ray starts), one trial
(train or resume, then the test episodes), the sweep on Ray Tune, the summary (a bootstrap
interval across seeds, tables and curves), and the command line.

A sweep directory DIR holds sweep.json (the settings every trial shares), trials/<name>/ (one
`plumeseek train` run directory per trial, plus its test.json once tested), ray/ (Tune's own
records), summary.json, summary.md and curves.png. Running the same sweep again keeps the
trials that have a test.json, resumes those that stopped after a checkpoint and starts the rest.

torch and Ray are imported where they are used, so that building the command line stays fast.
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import math
import os
import re
import shutil
import socket
import typing
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import plumeseek
from plumeseek.evaluation import check_episodes
from plumeseek.run_directory import read_json, write_json
from plumeseek.stats import bootstrap, interval_text
from plumeseek.worlds import preset_world

if typing.TYPE_CHECKING:
    from plumeseek.train import TrainConfig

SWEEP_FILE = "sweep.json"
TEST_FILE = "test.json"
# Training settings the sweep's own options set, so --set may not.
SET_BY_OPTIONS = {"config": "--config", "seed": "--seeds", "updates": "--updates", "threads": "--cpus-per-trial"}
CONNECT_TIMEOUT_S = 3.0


# --------------------------------------------------------------------------- the grid
@dataclass
class Trial:
    """One training run of the grid: a configuration, its swept settings and a seed."""

    name: str
    config: str
    settings: dict
    seed: int
    train_config: TrainConfig
    run_dir: Path

    @property
    def finished(self) -> bool:
        return (self.run_dir / TEST_FILE).is_file()


def setting_types() -> dict:
    """Every TrainConfig field and its type."""
    from plumeseek.train import TrainConfig

    return typing.get_type_hints(TrainConfig)


def setting_value(name: str, value, hint):
    """`value` (a command-line string or a Python value) as field `name`'s type; a list of
    worlds (mix) as a tuple, written W1+W2 on the command line."""
    if hint is list:
        worlds = value.split("+") if isinstance(value, str) else value
        if not (isinstance(worlds, (list, tuple)) and all(isinstance(w, str) and w for w in worlds)):
            raise ValueError(f"setting {name} takes worlds W1+W2+..., got {value!r}")
        return tuple(worlds)
    if hint not in (bool, int, float, str):
        raise ValueError(f"setting {name} (of type {hint}) cannot be swept")
    if isinstance(value, str) and hint is not str:
        return parse_text(name, value, hint)
    if hint is float and type(value) is int:
        return float(value)
    if type(value) is not hint:
        raise ValueError(f"setting {name} takes a {hint.__name__}, got {value!r}")
    return value


def parse_text(name: str, text: str, hint: type):
    if hint is bool:
        if text.lower() in ("true", "false"):
            return text.lower() == "true"
        raise ValueError(f"setting {name} takes true or false, got {text!r}")
    try:
        return hint(text)
    except ValueError:
        raise ValueError(f"setting {name} takes a{'n' if hint is int else ''} {hint.__name__}, got {text!r}") from None


def check_settings(settings: dict, types: dict) -> dict[str, list]:
    """Each named field's values in its type, fields in name order (the trial names depend on
    neither the order of --set nor the spelling of a value)."""
    checked = {}
    for name, values in settings.items():
        if name in SET_BY_OPTIONS:
            raise ValueError(f"setting {name} is given by the sweep's {SET_BY_OPTIONS[name]}, not by --set")
        if name not in types:
            raise ValueError(f"setting {name!r} is no training setting (plumeseek train --help lists them)")
        if isinstance(values, str) or not isinstance(values, (list, tuple)) or not values:
            raise ValueError(f"setting {name}: give a list of one value or more, got {values!r}")
        parsed = [setting_value(name, value, types[name]) for value in values]
        if len(set(parsed)) < len(parsed):
            raise ValueError(f"setting {name}: a value is given twice in {list(values)!r}")
        checked[name] = parsed
    return dict(sorted(checked.items()))


def check_overrides(overrides: dict) -> dict:
    """One value per field, in its type, for every trial."""
    single = check_settings({name: [value] for name, value in overrides.items()}, setting_types())
    return {name: values[0] for name, values in single.items()}


def settings_text(settings: dict, separator: str = ", ") -> str:
    """name=value pairs, bools written as on the command line (true, false)."""

    def text(value) -> str:
        if isinstance(value, bool):
            return str(value).lower()
        return "+".join(value) if isinstance(value, (tuple, list)) else str(value)

    return separator.join(f"{name}={text(value)}" for name, value in settings.items())


def trial_name(config: str, settings: dict, seed: int) -> str:
    """A deterministic directory name, e.g. no_walls-lr=0.001-seed3."""
    parts = (config, settings_text(settings, "-"), f"seed{seed}")
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", "-".join(part for part in parts if part))


def build_grid(configs, seeds, settings: dict, updates: int, out: Path, cpus_per_trial: int, fixed: dict) -> list[Trial]:
    """Every trial (configs x combinations of the settings' values x seeds), each one's
    TrainConfig built and validated, so bad input is refused before Ray starts. fixed: the
    settings of every trial, as check_overrides returns them."""
    from plumeseek.train import recipe_config, world_settings

    if not configs:
        raise ValueError("configs: give at least one configuration")
    try:
        worlds = [preset_world(config) if isinstance(config, str) else config for config in configs]
    except ValueError as error:
        raise ValueError(f"configs: {error}") from None
    names = [world.name for world in worlds]
    if len(set(names)) < len(names):
        raise ValueError(f"configs: a configuration is given twice in {names!r}")
    if not seeds:
        raise ValueError("seeds: give at least one seed")
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise ValueError(f"seeds: {seed!r} is not an integer")
    repeated = sorted({seed for seed in seeds if seeds.count(seed) > 1})
    if repeated:
        raise ValueError(f"seeds: {repeated} given more than once")
    if isinstance(updates, bool) or not isinstance(updates, int) or updates < 1:
        raise ValueError(f"updates must be an integer >= 1, got {updates!r}")
    swept = check_settings(settings, setting_types())
    both = sorted(set(swept) & set(fixed))
    if both:
        raise ValueError(f"settings {both} are both swept and fixed")
    combinations = [dict(zip(swept, values)) for values in itertools.product(*swept.values())]
    trials = []
    for world, combination, seed in itertools.product(worlds, combinations, seeds):
        name = trial_name(world.name, combination, seed)
        chosen = {**world_settings(world), **fixed, **combination}
        chosen = {key: list(value) if isinstance(value, tuple) else value for key, value in chosen.items()}
        try:
            train_config = recipe_config(
                chosen.pop("recipe", "fast"), **chosen, seed=seed, updates=updates, threads=cpus_per_trial
            )
        except ValueError as error:
            raise ValueError(f"trial {name}: {error}") from None
        trials.append(Trial(name, world.name, combination, seed, train_config, out / "trials" / name))
    return trials


def check_resources(cpus_per_trial, gpus_per_trial, episodes, test_seed) -> None:
    if isinstance(cpus_per_trial, bool) or not isinstance(cpus_per_trial, int) or cpus_per_trial < 1:
        raise ValueError(f"cpus_per_trial must be an integer >= 1 (the trial's torch threads), got {cpus_per_trial!r}")
    if (
        isinstance(gpus_per_trial, bool)
        or not isinstance(gpus_per_trial, (int, float))
        or not (math.isfinite(gpus_per_trial) and gpus_per_trial >= 0)
    ):
        raise ValueError(f"gpus_per_trial must be a number >= 0, got {gpus_per_trial!r}")
    check_episodes(episodes)
    if isinstance(test_seed, bool) or not isinstance(test_seed, int) or not 0 <= test_seed <= plumeseek.MAX_STREAM_SEED:
        raise ValueError(f"test_seed must be an integer in 0..{plumeseek.MAX_STREAM_SEED}, got {test_seed!r}")


def check_address(address: str | None) -> None:
    """A HOST:PORT must answer a TCP connection within seconds: ray.init would wait far longer.
    "auto" (a cluster started on this machine) is checked by ray.init itself."""
    if address is None or address == "auto":
        return
    if "://" in address:
        raise ValueError(f"address must be the head node's HOST:PORT (Ray Client's ray:// is not supported), got {address!r}")
    host, _, port = address.rpartition(":")
    host = host.strip("[]")  # an IPv6 address in brackets
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"address must be HOST:PORT (the port of `ray start --head --port`) or 'auto', got {address!r}")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as error:
        raise ValueError(f"address {address!r}: nothing answers there ({error}); is `ray start --head` running?") from None


def claim_directory(out: Path, shared: dict) -> None:
    """sweep.json records what every trial shares; a sweep run again into the same directory
    must share the same (it may add configurations, values or seeds)."""
    path = out / SWEEP_FILE
    if path.is_file():
        recorded = read_json(path)
        differing = [key for key in shared if recorded.get(key) != shared[key]]
        if differing:
            details = ", ".join(f"{key}={recorded.get(key)!r} there, {shared[key]!r} here" for key in differing)
            raise ValueError(f"{str(out)!r} holds a sweep with other shared settings ({details}): choose another out directory")
        return
    out.mkdir(parents=True, exist_ok=True)
    write_json(path, shared)


# --------------------------------------------------------------------------- one trial
def complete_trial(trial: Trial, episodes: int, test_seed: int) -> dict:
    """Trains the trial (resuming it if it stopped after a checkpoint), then plays the test
    episodes with its policy.pt (the best validation check) and writes test.json."""
    from plumeseek.evaluation import evaluate
    from plumeseek.train import train

    run = trial.run_dir
    if not (run / "summary.json").is_file():  # training is finished once summary.json is written
        resume = (run / "checkpoint.pt").is_file()
        if not resume and run.exists():
            shutil.rmtree(run)  # a start that stopped before its first checkpoint left nothing to resume
        train(trial.train_config, run, resume=resume, progress=False)
    result = evaluate(run / "policy.pt", trial.train_config.env_config(), episodes=episodes, seed=test_seed)
    counters = read_json(run / "summary.json", "counters")
    test = {**result.summary(), "config": trial.config, "world": trial.train_config.world or None, "updates": counters["updates"]}
    write_json(run / TEST_FILE, test)
    return test


def tune_trial(tune_config: dict, trials: dict, episodes: int, test_seed: int) -> None:
    """Ray Tune's function trainable: one trial, its final test numbers reported to Tune."""
    from ray import tune

    test = complete_trial(trials[tune_config["name"]], episodes, test_seed)
    tune.report({key: test[key] for key in ("success_rate", "steps_mean", "reward_mean", "updates")})


def tune_trial_dirname(trial) -> str:
    return trial.config["name"]


# --------------------------------------------------------------------------- the sweep on Ray Tune
def require_tune() -> None:
    """Ray is an extra: without it a sweep stops before it writes anything, saying what to install."""
    try:
        import ray.tune  # noqa: F401
    except ImportError:
        raise ValueError(
            "plumeseek sweep runs its trials on Ray Tune, which is not installed: "
            "pip install 'plumeseek[sweep]' (from a checkout: pip install '.[sweep]')"
        ) from None


def run_on_ray(
    trials: list[Trial], out: Path, address: str | None, cpus_per_trial: int, gpus_per_trial: float, episodes: int, test_seed: int
) -> dict[str, str]:
    """Runs the trials as one Tune experiment on a local Ray (address None) or a cluster's;
    returns the error of each trial that failed."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    os.environ["RAY_AIR_NEW_OUTPUT"] = "0"  # with verbose=0: no progress tables
    import ray
    from ray import tune

    quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
    try:
        if address is None:
            ray.init(address="local", include_dashboard=False, **quiet)  # "local": never join a running cluster
        else:
            ray.init(address=address, **quiet)
    except ConnectionError as error:
        raise ValueError(f"address {address!r}: {error}") from None
    try:
        check_fits(ray.nodes(), cpus_per_trial, gpus_per_trial)
        storage = out / "ray"
        experiment = f"run-{len(list(storage.glob('run-*'))) + 1:03d}"  # Tune's records of each time the sweep ran
        trainable = tune.with_parameters(
            tune_trial, trials={trial.name: trial for trial in trials}, episodes=episodes, test_seed=test_seed
        )
        tuner = tune.Tuner(
            tune.with_resources(trainable, {"cpu": cpus_per_trial, "gpu": gpus_per_trial}),
            param_space={"name": tune.grid_search([trial.name for trial in trials])},
            tune_config=tune.TuneConfig(trial_dirname_creator=tune_trial_dirname),
            run_config=tune.RunConfig(name=experiment, storage_path=str(storage), verbose=0),
        )
        results = tuner.fit()
    finally:
        ray.shutdown()  # stops a local Ray; on a cluster it only disconnects this driver
    return {result.config["name"]: describe_error(result.error) for result in results if result.error is not None}


def check_fits(nodes: list[dict], cpus_per_trial: int, gpus_per_trial: float) -> None:
    """Tune would wait forever for a trial that no node can hold. nodes: ray.nodes()."""
    resources = [node["Resources"] for node in nodes if node["Alive"]]
    if not any(r.get("CPU", 0) >= cpus_per_trial and r.get("GPU", 0) >= gpus_per_trial for r in resources):
        held = ", ".join(f"{r.get('CPU', 0):g} CPUs and {r.get('GPU', 0):g} GPUs" for r in resources)
        raise ValueError(
            f"cpus_per_trial={cpus_per_trial}, gpus_per_trial={gpus_per_trial}: no node of this Ray cluster "
            f"has as many (its nodes have {held})"
        )


def describe_error(error: BaseException) -> str:
    cause = getattr(error, "cause", None) or error  # Ray wraps the trial's own exception
    return f"{type(cause).__name__}: {cause}"


# --------------------------------------------------------------------------- the summary
def trial_entry(trial: Trial, error: str | None) -> dict:
    entry = {
        "name": trial.name,
        "config": trial.config,
        "settings": trial.settings,
        "seed": trial.seed,
        "updates": None,
        "success_rate": None,
        "steps_mean": None,
        "run_dir": str(trial.run_dir),
        "error": error,
    }
    if trial.finished:
        test = read_json(trial.run_dir / TEST_FILE)
        entry.update(updates=test["updates"], success_rate=test["success_rate"], steps_mean=test["steps_mean"], error=None)
    elif error is None:
        entry["error"] = "did not finish (the sweep was interrupted?): run the same sweep again to continue it"
    return entry


def group_trials(trials: list[dict]) -> dict[tuple, list[dict]]:
    """Trials by configuration and settings, in the grid's order."""
    groups: dict[tuple, list[dict]] = {}
    for trial in trials:
        groups.setdefault((trial["config"], json.dumps(trial["settings"], sort_keys=True)), []).append(trial)
    return groups


def aggregate(trials: list[dict]) -> list[dict]:
    """Per configuration and setting, across the seeds that finished: test success rate and
    mean steps, each as a mean with its bootstrap interval. A pure function of the trials."""
    rows = []
    for (config, _), members in group_trials(trials).items():
        done = [trial for trial in members if trial["error"] is None]
        rows.append(
            {
                "config": config,
                "settings": members[0]["settings"],
                "seeds": len(done),
                "failed": len(members) - len(done),
                "success_rate": bootstrap([trial["success_rate"] for trial in done]),
                "steps_mean": bootstrap([trial["steps_mean"] for trial in done]),
            }
        )
    return rows


def summary_markdown(summary: dict) -> str:
    """summary.json as two tables: per configuration and setting, then per trial."""
    shared = summary["sweep"]

    lines = [
        f"# Sweep: {len(summary['trials'])} trials, {shared['updates']} updates each",
        "",
        f"Test: {shared['episodes']} seeded test episodes per trial (test seed {shared['test_seed']}), played by each "
        "trial's policy.pt. Mean across seeds with a 95 % bootstrap interval over the seeds.",
        "",
        "| config | settings | seeds | failed | success % | steps |",
        "|---|---|---|---|---|---|",
    ]
    for row in summary["aggregate"]:
        lines.append(
            f"| {row['config']} | {settings_text(row['settings']) or '(preset)'} | {row['seeds']} | {row['failed']} | "
            f"{interval_text(row['success_rate'], 100)} | {interval_text(row['steps_mean'])} |"
        )
    lines += ["", "## Trials", "", "| trial | seed | updates | success % | steps | error |", "|---|---|---|---|---|---|"]
    for trial in summary["trials"]:
        if trial["error"] is None:
            numbers = f"{trial['updates']} | {100 * trial['success_rate']:.1f} | {trial['steps_mean']:.1f} | "
        else:
            numbers = "- | - | - | " + trial["error"].replace("|", "\\|").replace("\n", " ")
        lines.append(f"| {trial['name']} | {trial['seed']} | {numbers} |")
    return "\n".join(lines) + "\n"


def read_validation(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """The validation checks of a run: updates and success rate."""
    with open(run_dir / "validation.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return np.array([float(r["updates"]) for r in rows]), np.array([float(r["success_rate"]) for r in rows])


def plot_curves(path: Path, trials: list[dict]) -> None:
    """Validation success against updates: one panel per configuration and setting, a thin
    line per seed and their mean."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = list(group_trials(trials).values())
    columns = min(3, len(groups))
    rows = math.ceil(len(groups) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5 * columns, 3.8 * rows), squeeze=False)
    for ax in axes.flat[len(groups) :]:
        ax.set_visible(False)
    for ax, members in zip(axes.flat, groups):
        curves = [(trial["seed"], *read_validation(Path(trial["run_dir"]))) for trial in members if trial["error"] is None]
        for seed, updates, success in curves:
            ax.plot(updates, 100 * success, lw=1, alpha=0.5, label=f"seed {seed}")
        if curves:
            # The seeds' checks need not fall on the same updates: the mean is taken on all of
            # their update counts, each curve interpolated there.
            grid = np.unique(np.concatenate([updates for _, updates, _ in curves]))
            mean = np.mean([np.interp(grid, updates, success) for _, updates, success in curves], axis=0)
            ax.plot(grid, 100 * mean, color="black", lw=2, label="mean")
            ax.legend(loc="lower right", fontsize="small")
        ax.set_title(f"{members[0]['config']}: {settings_text(members[0]['settings']) or '(preset)'}", fontsize="medium")
        ax.set_xlabel("gradient updates")
        ax.set_ylabel("validation success (%)")
        ax.set_ylim(0, 101)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --------------------------------------------------------------------------- the sweep
def sweep(
    configs,
    seeds,
    settings: dict[str, list],
    updates: int,
    out,
    address: str | None = None,
    cpus_per_trial: int = 1,
    gpus_per_trial: float = 0,
    episodes: int = 1000,
    test_seed: int = 0,
    overrides: dict | None = None,
) -> dict:
    """Trains and tests every trial not finished yet in `out`, then writes summary.json (also
    returned), summary.md and curves.png there. settings: field -> values to sweep (strings are
    parsed as the field's type); overrides: field -> one value for every trial."""
    require_tune()
    out = Path(out).resolve()  # the trials run elsewhere (other processes, other nodes)
    check_resources(cpus_per_trial, gpus_per_trial, episodes, test_seed)
    fixed = check_overrides(overrides or {})
    trials = build_grid(list(configs), list(seeds), settings, updates, out, cpus_per_trial, fixed)
    check_address(address)
    shared = json.loads(
        json.dumps(
            {
                "updates": updates,
                "overrides": fixed,
                "cpus_per_trial": cpus_per_trial,
                "gpus_per_trial": gpus_per_trial,
                "episodes": episodes,
                "test_seed": test_seed,
            }
        )
    )
    claim_directory(out, shared)
    pending = [trial for trial in trials if not trial.finished]
    errors = run_on_ray(pending, out, address, cpus_per_trial, gpus_per_trial, episodes, test_seed) if pending else {}
    entries = [trial_entry(trial, errors.get(trial.name)) for trial in trials]
    summary = {"sweep": shared, "trials": entries, "aggregate": aggregate(entries)}
    write_json(out / "summary.json", summary)
    (out / "summary.md").write_text(summary_markdown(summary))
    plot_curves(out / "curves.png", entries)
    return summary


# --------------------------------------------------------------------------- command line
def parse_set_option(text: str) -> tuple[str, list[str]]:
    """FIELD=V1,V2; dashes in FIELD read as underscores (batch-size is batch_size, as in
    `plumeseek train --batch-size`)."""
    name, _, values = text.partition("=")
    if not name.strip() or not values:
        raise ValueError(f"--set takes FIELD=V1,V2,..., got {text!r}")
    return name.strip().replace("-", "_"), values.split(",")
