"""The ``plumeseek`` command line."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from plumeseek._core import OBSERVATIONS, PRESETS, SITE_PRESETS
from plumeseek.evaluation import BASELINES, MARGINAL, MARGINALISING, evaluate, play_one
from plumeseek.prior import DEFAULT_PRIOR, PRIOR_POINTS, marginal_prior
from plumeseek.reproduce import MAKE_RUN_UPDATES
from plumeseek.revisit_rule import ESCAPE_VISITS, REVISIT_PENALTIES
from plumeseek.stats import paired_difference
from plumeseek.gym_env import GasSourceEnv
from plumeseek.tables import format_paired, format_tables
from plumeseek.worlds import World, field_range, load_world, movie_world_text, path_name, ranges_of, sized_preset, world_from_args


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def seed_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if not 0 <= value < 2**30:
        raise argparse.ArgumentTypeError(f"seed must be in 0..{2**30 - 1}, got {value}")
    return value


def add_randomize_option(parser: argparse.ArgumentParser, help: str) -> None:
    parser.add_argument("--randomize", nargs="+", type=field_range, metavar="FIELD=LOW:HIGH", default=None, help=help)


def preset_name(text: str) -> str:
    """--config's value: a preset, or a preset at a size (refused here, so argparse names the option)."""
    try:
        sized_preset(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def add_world_options(parser: argparse.ArgumentParser, config_help: str, repeat: bool = False) -> None:
    """--config PRESET (repeatable where a command runs several), or --world FILE.toml; then --set."""
    parser.add_argument(
        "--config",
        type=preset_name,
        metavar="PRESET[@N]",
        action="append" if repeat else "store",
        default=None,
        help=f"{config_help}; one of {', '.join(PRESETS + SITE_PRESETS)}, or PRESET@N / PRESET@HxW: that preset as a site of N x N (H x W) cells",
    )
    parser.add_argument(
        "--world",
        dest="world_file",
        metavar="FILE.toml",
        default=None,
        help="a world file: a preset and the fields it changes, walls as text or a ROS map (docs/worlds.md)",
    )
    parser.add_argument(
        "--set",
        dest="sets",
        metavar="FIELD=VALUE",
        action="append",
        default=None,
        help="set one EnvConfig field of the world (repeatable), e.g. --set a_s=2.0",
    )


def add_prior_options(parser: argparse.ArgumentParser) -> None:
    """--prior and --prior-points of the MARGINAL searchers (marginal_prior)."""
    parser.add_argument(
        "--prior",
        nargs="+",
        type=field_range,
        metavar="FIELD=LOW:HIGH",
        default=None,
        help=f"the {MARGINAL} searchers' uniform prior (a_s, wind_offset_deg, sensor_background; default: "
        + " ".join(f"{f}={lo:g}:{hi:g}" for f, (lo, hi) in DEFAULT_PRIOR.items())
        + ")",
    )
    parser.add_argument(
        "--prior-points",
        type=positive_int,
        default=None,
        help=f"points per prior field (midpoints of equal bins; default: {PRIOR_POINTS})",
    )


def worlds_of(args: argparse.Namespace, default: tuple = ("all_random",)) -> list[World]:
    configs = args.config if isinstance(args.config, list) or args.config is None else [args.config]
    if args.world_file is not None:
        if configs:
            raise ValueError("give --config or --world, not both (a world file names its own preset)")
        return [world_from_args(None, args.world_file, args.sets)]
    return [world_from_args(config, None, args.sets) for config in configs or default]


def cmd_demo(args: argparse.Namespace) -> int:
    """One baseline episode, printed as a grid at its start and end (or after every step)."""
    from plumeseek._core import make_policy, policy_seed, stream_episode_seed

    [world] = worlds_of(args)
    env = GasSourceEnv(world.env_config(), render_mode="ansi")
    env.reset(options={"episode_seed": stream_episode_seed("test", args.seed, 0)})
    policy = make_policy(args.policy)
    policy.begin_episode(env.core, policy_seed(env.core.episode_seed))
    print(f"plumeseek demo: {args.policy} on {world.name} (S source, R robot, # wall, digits readings)\n")
    print(env.render())
    outcome = play_one(env.core, lambda: policy.act(env.core), lambda: print(env.render()) if args.every_step else None)
    if not args.every_step:
        print(env.render())
    ending = "found the source" if outcome.success else ("crashed" if outcome.crashed else "ran out of steps")
    print(f"{ending} after {outcome.steps} steps, reward {outcome.reward:.1f}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    [world] = worlds_of(args)
    hypotheses = None
    if args.policy in MARGINALISING:
        hypotheses = marginal_prior(world.env_config(), ranges_of(args.prior, "--prior"), args.prior_points)
    elif args.prior is not None or args.prior_points is not None:
        raise ValueError(
            f"--prior and --prior-points: only a {MARGINAL} searcher ({', '.join(MARGINALISING)}) takes a prior, not {args.policy!r}"
        )
    result = evaluate(
        args.policy,
        world,
        episodes=args.episodes,
        seed=args.seed,
        other_world=args.other_world,
        randomize=ranges_of(args.randomize),
        hypotheses=hypotheses,
        revisit_penalty=args.revisit_penalty,
        escape_visits=args.escape_visits,
    )
    if args.json:
        print(json.dumps(result.summary()))
        return 0
    print(f"{result.policy} on {world.name}: {result.episodes} test episodes, seed {result.seed} ({result.wall_seconds:.2f} s)\n")
    print(format_tables({(result.policy, world.name): result}, [world.name], [result.policy]))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    if args.paired_with is not None and args.paired_with not in args.policies:
        raise ValueError(f"--paired-with: {args.paired_with!r} is not one of --policies ({', '.join(args.policies)})")
    if args.paired_with is not None and args.episodes < 2:
        raise ValueError(f"--paired-with needs --episodes of at least 2 for a standard error, got {args.episodes}")
    worlds = worlds_of(args, default=PRESETS)
    results = {}
    for world in worlds:
        for policy in args.policies:
            results[(policy, world.name)] = evaluate(
                policy, world, episodes=args.episodes, seed=args.seed, other_world=args.other_world
            )
    # Each policy's steps against the reference's on the same episodes of its world.
    paired = (
        {}
        if args.paired_with is None
        else {
            (policy, world): paired_difference(result.steps, results[(args.paired_with, world)].steps)
            for (policy, world), result in results.items()
        }
    )
    if args.json:
        rows = []
        for key, result in results.items():
            row = result.summary()
            if paired:
                row["paired_with"] = {"policy": args.paired_with, **paired[key]}
            rows.append(row)
        print(json.dumps(rows))
        return 0
    print(f"{args.episodes} test episodes per world, seed {args.seed}; paper rows from Kulbaka et al., Tables II-IV\n")
    print(format_tables(results, [w.name for w in worlds], args.policies))
    if paired:
        print(format_paired(paired, [w.name for w in worlds], args.policies, args.paired_with))
    return 0


def add_train_settings(parser: argparse.ArgumentParser) -> None:
    """One --option per TrainConfig field, so every setting is overridable."""
    from plumeseek.train import TrainConfig

    shown = {"config", "recipe", "updates", "minutes", "seed", "world", "randomize", "mix"}
    group = parser.add_argument_group("training settings (defaults from the recipe)")
    for f in dataclasses.fields(TrainConfig):
        if f.name in shown:
            continue
        flag = "--" + f.name.replace("_", "-")
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        text = f"{f.metadata['help']} (default: {default})"
        if isinstance(default, bool):
            group.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=None, help=text)
        else:
            group.add_argument(
                flag, dest=f.name, type=type(default), default=None, metavar=type(default).__name__.upper(), help=text
            )


def setting_help(name: str) -> str:
    from plumeseek.train import TrainConfig

    return next(f for f in dataclasses.fields(TrainConfig) if f.name == name).metadata["help"]


def cmd_train(args: argparse.Namespace) -> int:
    from plumeseek.train import TrainConfig, load_run_config, recipe_config, train, world_settings

    args.randomize = ranges_of(args.randomize)
    overrides = {
        f.name: getattr(args, f.name)
        for f in dataclasses.fields(TrainConfig)
        if f.name not in ("config", "recipe", "world") and getattr(args, f.name, None) is not None
    }
    if args.resume:
        budget = {"updates", "minutes"}  # a resumed run may be given a longer budget or another cap
        changed = sorted(set(overrides) - budget) + [
            option
            for dest, option in (("config", "config"), ("recipe", "recipe"), ("world_file", "world"), ("sets", "set"))
            if getattr(args, dest) is not None
        ]
        if changed or args.out:
            raise ValueError(
                "--resume continues a run with its saved settings; only --updates and --minutes may change, got "
                + ", ".join("--" + n.replace("_", "-") for n in changed + (["out"] if args.out else []))
            )
        cfg = load_run_config(args.resume)
        cfg = dataclasses.replace(cfg, **{k: v for k, v in overrides.items() if k in budget})
        out = train(cfg, args.resume, resume=True, progress=not args.quiet)
    else:
        [world] = worlds_of(args)
        if "mix" in overrides:  # a world file of the mix, wherever --resume runs later
            overrides["mix"] = [str(Path(w).resolve()) if w.endswith(".toml") else w for w in overrides["mix"]]
        cfg = recipe_config(args.recipe or "fast", **{**world_settings(world), **overrides})
        out = args.out or f"runs/{path_name(cfg.world_name)}-{cfg.recipe}-seed{cfg.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
        out = train(cfg, out, progress=not args.quiet)
    print(f"run directory: {out}  (policy: {out}/policy.pt)")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from plumeseek.export import export_onnx

    path = export_onnx(args.source, args.output, test_episodes=args.test_episodes, test_seed=args.seed)
    print(f"wrote {path} (checked, verified against PyTorch, {args.test_episodes} test episodes in its metadata)")
    return 0


def cmd_revisit_penalty(args: argparse.Namespace) -> int:
    from plumeseek.revisit_rule import set_revisit_rule
    from plumeseek.worlds import mix_world

    if args.set is None and args.escape_visits is not None:
        raise ValueError(
            f"--escape-visits {args.escape_visits} is recorded with --set PENALTY; to choose one, give --escape-candidates"
        )
    if args.set is not None and args.worlds is not None:
        raise ValueError("--worlds: the worlds a rule is chosen on; --set records one without choosing")
    entries = set_revisit_rule(
        args.policy,
        args.set,
        episodes=args.episodes,
        candidates=tuple(args.candidates),
        escape_visits=args.escape_visits or 0,
        escapes=None if args.escape_candidates is None else tuple(args.escape_candidates),
        worlds=None if args.worlds is None else {entry: mix_world(entry) for entry in args.worlds},
    )
    if "revisit_penalty_validation" in entries:
        table = json.loads(entries["revisit_penalty_validation"])
        names = [w["world"] for w in table[0]["worlds"]]
        print(
            f"{'penalty':>8} {'escape':>7} {'return':>8} {'gain (s.e.)':>16} {'success %':>10} {'steps':>7}   "
            f"({args.episodes} validation episodes of each of {', '.join(names)}; the mean over them)"
        )
        for row in table:
            gain = f"{row['gain']:+.3f} ({row['gain_standard_error']:.3f})"
            print(
                f"{row['revisit_penalty']:>8g} {row['escape_visits']:>7} {row['reward_mean']:>8.2f} {gain:>16} "
                f"{100 * row['success_rate']:>10.1f} {row['steps_mean']:>7.2f}"
            )
            if len(row["worlds"]) > 1:
                for world in row["worlds"]:
                    gain = f"{world['gain']:+.3f} ({world['gain_standard_error']:.3f})"
                    print(
                        f"{'':>8} {'':>7} {world['reward_mean']:>8.2f} {gain:>16} {100 * world['success_rate']:>10.1f} "
                        f"{world['steps_mean']:>7.2f}   {world['world']}"
                    )
    line = f"wrote revisit_penalty {entries['revisit_penalty']} and escape_visits {entries['escape_visits']} into {args.policy}"
    if "test_results" in entries:
        test = json.loads(entries["test_results"])
        line += f"; its test_results: {100 * test['success_rate']:.1f} % / {test['steps_mean']:.2f} steps on {test['episodes']} episodes"
    print(line)
    return 0


def reproduce_overrides(args: argparse.Namespace) -> dict | None:
    from plumeseek.sweep import check_overrides

    overrides = {"observation": args.observation, "randomize": ranges_of(args.randomize)}
    settings = dict(setting_pair(text) for text in args.train_set or ())
    for name in settings.keys() & {"config", "world", "updates", "seed", *overrides}:
        option = {"seed": "seeds", "world": "world"}.get(name, name)
        raise ValueError(f"--train-set {name}: give it as --{option}")
    return {**{k: v for k, v in overrides.items() if v is not None}, **check_overrides(settings)} or None


def setting_pair(text: str) -> tuple[str, str]:
    """FIELD=VALUE of --train-set; dashes in FIELD read as underscores, as in plumeseek train's options."""
    name, _, value = text.partition("=")
    if not name.strip() or not value:
        raise ValueError(f"--train-set takes FIELD=VALUE, got {text!r}")
    return name.strip().replace("-", "_"), value


def cmd_reproduce(args: argparse.Namespace) -> int:
    from plumeseek.reproduce import reproduce

    reproduce(
        args.out,
        updates=args.updates,
        skip_training=args.skip_training,
        episodes=args.episodes,
        seed=args.seed,
        configs=tuple(worlds_of(args, default=PRESETS)),
        ship_to=args.ship,
        models=args.models,
        training_seeds=tuple(args.seeds),
        overrides=reproduce_overrides(args),
    )
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from plumeseek.sweep import parse_set_option, summary_markdown, sweep

    settings = {}
    for text in args.settings:
        name, values = parse_set_option(text)
        if name in settings:
            raise ValueError(f"--set {name} is given twice")
        settings[name] = values
    configs = args.config + [load_world(path) for path in args.world_files]
    if not configs:
        raise ValueError("give --config, --world or both: the configurations to sweep")
    summary = sweep(
        configs,
        args.seeds,
        settings,
        args.updates,
        args.out,
        address=args.address,
        cpus_per_trial=args.cpus_per_trial,
        gpus_per_trial=args.gpus_per_trial,
        episodes=args.episodes,
        test_seed=args.test_seed,
    )
    print(summary_markdown(summary))
    unfinished = [trial["name"] for trial in summary["trials"] if trial["error"] is not None]
    out = Path(args.out)
    print(f"wrote {out / 'summary.json'}, {out / 'summary.md'} and {out / 'curves.png'}")
    if unfinished:
        print(
            f"{len(unfinished)} of {len(summary['trials'])} trials have no test result (their errors are in the summary): "
            f"{', '.join(unfinished)}"
        )
        return 1
    return 0


def cmd_robustness(args: argparse.Namespace) -> int:
    from plumeseek.robustness import render, robustness

    report = robustness(
        args.config,
        args.policies,
        episodes=args.episodes,
        seed=args.seed,
        out=args.out,
        prior=ranges_of(args.prior, "--prior"),
        prior_points=PRIOR_POINTS if args.prior_points is None else args.prior_points,
        movie=args.movie,
    )
    print(render(report))
    print(f"wrote {Path(args.out) / 'robustness.json'}, robustness.md and robustness.png")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from plumeseek.episodes import save_episode

    [world] = worlds_of(args)
    path = save_episode(args.policy, world, args.seed, args.index, args.out, other_world=args.other_world)
    print(f"wrote {path}")
    return 0


def cmd_movie(args: argparse.Namespace) -> int:
    """A puff world's test episode written out as a movie file, and a world file that plays it."""
    from plumeseek._core import Env, stream_episode_seed
    from plumeseek.movies import write_movie

    [world] = worlds_of(args, default=("no_walls",))
    config = world.env_config()
    if config.plume != "puff":
        raise ValueError(f"--config/--world: the world's plume is {config.plume!r}; add --set plume=puff")
    frames = args.frames if args.frames is not None else config.episode_length + 1
    env = Env(config)
    env.reset(stream_episode_seed("test", args.seed, args.index))
    path = write_movie(args.out, env, frames)
    world_file = path.with_suffix(".toml")
    world_file.write_text(movie_world_text(world, path.name), encoding="utf-8")
    print(
        f"wrote {path}: {frames} frames of {config.height} x {config.width} cells ({config.cell_m:g} m, {config.step_s:g} s a frame), "
        f"source {env.source}, test episode {args.index} of seed {args.seed}"
    )
    print(f"wrote {world_file}, the world that plays it: --world {world_file}")
    return 0


def versions() -> str:
    """plumeseek's version and those of the libraries that compute its numbers, one a line."""
    import numpy
    import onnxruntime
    import torch

    from plumeseek import __version__, _core

    return "\n".join(
        [
            f"plumeseek {__version__}",
            f"compiled core {_core.__version__} ({_core.BUILD_INFO})",
            f"torch {torch.__version__}",
            f"numpy {numpy.__version__}",
            f"onnxruntime {onnxruntime.__version__}",
            f"python {sys.version.split()[0]}",
        ]
    )


class VersionAction(argparse.Action):
    """--version: imports torch only when asked."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(
            option_strings, dest, nargs=0, default=argparse.SUPPRESS, help="print the versions of plumeseek and its libraries"
        )

    def __call__(self, parser, namespace, values, option_string=None):
        print(versions())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="plumeseek", description="Robotic gas source localization: simulator, baselines, learner."
    )
    parser.add_argument("--version", action=VersionAction)
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="print one baseline episode as a grid")
    add_world_options(demo, "an environment preset (default: all_random)")
    demo.add_argument("--policy", choices=BASELINES, default="space_aware_infotaxis")
    demo.add_argument("--seed", type=seed_int, default=0)
    demo.add_argument("--every-step", action="store_true", help="print the grid after every step")
    demo.set_defaults(run=cmd_demo)

    ev = sub.add_parser("evaluate", help="evaluate a policy on seeded test episodes")
    ev.add_argument(
        "--policy", required=True, help=f"a baseline ({', '.join(BASELINES + MARGINALISING)}) or a policy file (.pt, .onnx)"
    )
    add_world_options(ev, "an environment preset (default: all_random)")
    ev.add_argument(
        "--other-world", action="store_true", help="evaluate a policy file on a wall map other than its own, on purpose"
    )
    ev.add_argument("--episodes", type=positive_int, default=1000)
    ev.add_argument("--seed", type=seed_int, default=0)
    add_randomize_option(ev, "play test episodes whose world fields are drawn per episode (domain randomization, docs/worlds.md)")
    add_prior_options(ev)
    ev.add_argument(
        "--revisit-penalty",
        type=float,
        default=None,
        help="a policy file's Q-value penalty per earlier visit of a move's cell (default: the file's own, an .onnx "
        "file's metadata or a .pt file's training setting; docs/deploy.md)",
    )
    ev.add_argument(
        "--escape-visits",
        type=int,
        default=None,
        help="a belief policy walks towards its posterior at a cell it stands on for this many times (0: never; "
        "default: the file's own, an .onnx file's metadata, else 0; docs/deploy.md)",
    )
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.set_defaults(run=cmd_evaluate)

    cmp_ = sub.add_parser("compare", help="Tables II-IV for the baselines beside the paper's")
    add_world_options(cmp_, "repeatable; default: all three presets", repeat=True)
    cmp_.add_argument(
        "--other-world", action="store_true", help="evaluate policy files on wall maps other than their own, on purpose"
    )
    cmp_.add_argument("--episodes", type=positive_int, default=1000)
    cmp_.add_argument("--seed", type=seed_int, default=0)
    cmp_.add_argument(
        "--policies",
        nargs="+",
        default=list(BASELINES),
        help=f"baselines ({', '.join(BASELINES + MARGINALISING)}) or policy files",
    )
    cmp_.add_argument(
        "--paired-with",
        metavar="POLICY",
        default=None,
        help="one of --policies: also print every policy's steps minus its steps, paired episode by episode, "
        "with the standard error of the mean difference",
    )
    cmp_.add_argument(
        "--json",
        action="store_true",
        help="print a JSON list, one object per policy and world (with --paired-with, each holds paired_with)",
    )
    cmp_.set_defaults(run=cmd_compare)

    tr = sub.add_parser("train", help="train the CNN-LSTM deep recurrent Q-network")
    add_world_options(tr, "an environment preset (default: all_random)")
    # --preset: the option's name in plumeseek 0.1.0, still accepted; recipe_config checks the name
    tr.add_argument("--recipe", "--preset", dest="recipe", default=None, help=setting_help("recipe") + " (default: fast)")
    tr.add_argument("--updates", type=positive_int, default=None, help=setting_help("updates") + " (default: the recipe's)")
    tr.add_argument("--minutes", type=float, default=None, help=setting_help("minutes") + " (default: 0)")
    tr.add_argument("--seed", type=seed_int, default=None, help=setting_help("seed") + " (default: 0)")
    tr.add_argument("--out", default=None, help="run directory (default: runs/CONFIG-PRESET-seedS-TIME)")
    tr.add_argument("--resume", metavar="DIR", default=None, help="continue the run in DIR from its last checkpoint")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    add_randomize_option(tr, setting_help("randomize"))
    tr.add_argument("--mix", nargs="+", metavar="WORLD", default=None, help=setting_help("mix"))
    add_train_settings(tr)
    tr.set_defaults(run=cmd_train)

    ex = sub.add_parser("export", help="export a trained policy to ONNX for robots")
    ex.add_argument("source", help="a run directory or its policy.pt")
    ex.add_argument("-o", "--output", required=True, help="the .onnx file to write")
    ex.add_argument("--test-episodes", type=int, default=1000, help="test episodes whose results go into the metadata (0: none)")
    ex.add_argument("--seed", type=seed_int, default=0, help="test seed")
    ex.set_defaults(run=cmd_export)

    rv = sub.add_parser(
        "revisit-penalty",
        help="choose a policy.onnx's revisit rule (penalty and escape) on validation episodes and record it in the file",
    )
    rv.add_argument("policy", help="an exported .onnx file (rewritten in place: its metadata only)")
    rv.add_argument("--set", type=float, default=None, metavar="PENALTY", help="record this penalty instead of choosing one")
    rv.add_argument("--episodes", type=positive_int, default=1000, help="validation episodes per candidate and world")
    rv.add_argument(
        "--worlds",
        nargs="+",
        default=None,
        metavar="WORLD",
        help="the worlds the rule is chosen on (PRESET, PRESET@N or FILE.toml, as train --mix; default: those the file "
        "was trained on, its --mix included)",
    )
    rv.add_argument("--candidates", type=float, nargs="+", default=list(REVISIT_PENALTIES), help="the penalties tried")
    rv.add_argument(
        "--escape-visits", type=int, default=None, metavar="VISITS", help="with --set: record this escape too (default: 0, never)"
    )
    rv.add_argument(
        "--escape-candidates",
        type=int,
        nargs="+",
        default=None,
        help=f"the escape_visits tried beside each penalty (default: {' '.join(map(str, ESCAPE_VISITS))} for a belief policy, "
        "0 for a model-free one)",
    )
    rv.set_defaults(run=cmd_revisit_penalty)

    rp = sub.add_parser("reproduce", help="train, export and evaluate every configuration; write the paper's tables and figures")
    rp.add_argument("--out", default="runs/latest")
    rp.add_argument(
        "--updates", type=positive_int, default=MAKE_RUN_UPDATES, help="training budget per configuration, in gradient updates"
    )
    rp.add_argument("--skip-training", action="store_true", help="use the shipped models/*/policy.onnx")
    rp.add_argument("--episodes", type=positive_int, default=1000, help="test episodes per configuration")
    rp.add_argument("--seed", type=seed_int, default=0, help="seed of the test episodes")
    rp.add_argument(
        "--seeds",
        type=seed_int,
        nargs="+",
        default=[0],
        help="training seeds per configuration (default: 0); the one best on validation is shipped",
    )
    add_world_options(rp, "repeatable; default: all three presets", repeat=True)
    rp.add_argument("--observation", choices=OBSERVATIONS, default=None, help=setting_help("observation") + " (default: paper)")
    add_randomize_option(rp, setting_help("randomize") + "; the test episodes stay the world's own")
    rp.add_argument(
        "--train-set",
        nargs="+",
        metavar="FIELD=VALUE",
        default=None,
        help="any other training setting of plumeseek train --help, for every configuration and seed (e.g. td_target=expected n_step=1)",
    )
    rp.add_argument("--models", default="models", help="where --skip-training finds the shipped policies")
    rp.add_argument("--ship", metavar="DIR", default=None, help="copy the trained policies and their cards into DIR (models/)")
    rp.set_defaults(run=cmd_reproduce)

    sw = sub.add_parser(
        "sweep",
        help="train every configuration x setting x seed on Ray Tune and test each (docs/sweeps.md)",
        description="One training run per trial (configs x combinations of --set values x seeds) on Ray Tune, each "
        "tested on seeded test episodes; writes DIR/summary.json, summary.md and curves.png. Run it "
        "again with the same --out to finish an interrupted sweep or to add trials.",
    )
    sw.add_argument(
        "--config",
        nargs="+",
        default=[],
        type=preset_name,
        metavar="CONFIG",
        help=f"one or more of {', '.join(PRESETS + SITE_PRESETS)}, or PRESET@N / PRESET@HxW (that preset as a site of N x N cells)",
    )
    sw.add_argument(
        "--world",
        dest="world_files",
        nargs="+",
        default=[],
        metavar="FILE.toml",
        help="one or more world files (docs/worlds.md), each a configuration of the sweep",
    )
    sw.add_argument("--seeds", nargs="+", type=seed_int, required=True, help="training seeds, each a trial")
    sw.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="FIELD=V1,V2",
        help="sweep a training setting (a field of plumeseek train --help; bools as true/false); repeatable",
    )
    sw.add_argument("--updates", type=positive_int, required=True, help="gradient updates per trial")
    sw.add_argument("--out", required=True, metavar="DIR", help="the sweep directory (on a cluster: storage every node sees)")
    sw.add_argument("--address", default=None, help="a running Ray cluster's head HOST:PORT, or auto (default: start Ray here)")
    sw.add_argument("--cpus-per-trial", type=positive_int, default=1, help="CPUs of each trial, also its torch threads")
    sw.add_argument("--gpus-per-trial", type=float, default=0, help="GPUs of each trial (a fraction shares one)")
    sw.add_argument("--episodes", type=positive_int, default=1000, help="test episodes per trial")
    sw.add_argument("--test-seed", type=seed_int, default=0)
    sw.set_defaults(run=cmd_sweep)

    rb = sub.add_parser(
        "robustness",
        help="every policy on worlds that differ from the model, axis by axis",
        description="Every policy on the same seeded test episodes of worlds that differ from the model, one "
        "perturbation axis at a time from none to strong, plus a few combined (docs/robustness.md).",
    )
    rb.add_argument("--config", choices=PRESETS + SITE_PRESETS, default="all_random")
    rb.add_argument(
        "--policies",
        nargs="+",
        default=list(BASELINES),
        help=f"baselines ({', '.join(BASELINES + MARGINALISING)}), policy files (.pt, .onnx) or folders of "
        "training seeds (reproduce's OUT/CONFIG: every seed*/policy.pt, and their mean and 95 %% interval)",
    )
    add_prior_options(rb)
    rb.add_argument("--episodes", type=positive_int, default=1000, help="test episodes per cell")
    rb.add_argument("--seed", type=seed_int, default=0, help="seed of the test episodes")
    rb.add_argument(
        "--movie",
        default=None,
        metavar="WORLD.toml",
        help="a world file that plays a concentration movie (movie = FILE): a column of the plume section",
    )
    rb.add_argument("--out", default="runs/robustness")
    rb.set_defaults(run=cmd_robustness)

    mv = sub.add_parser(
        "movie",
        help="write a puff world's test episode as a movie file",
        description="The puff plume of one seeded test episode, from its first reading, as a movie file (.npz: "
        "concentration (time, y, x), the wind at every cell, source, walls, cell and frame sizes) that a world file "
        "plays with movie = FILE (docs/worlds.md), and beside it FILE.toml, that world file: the world's preset and "
        "the fields it changes, less those the movie gives (plume, source, grid, cell size, walls).",
    )
    add_world_options(mv, "a world with plume = puff (default: no_walls; add --set plume=puff)")
    mv.add_argument("--seed", type=seed_int, default=0, help="seed of the test episode")
    mv.add_argument("--index", type=int, default=0, help="which test episode of the seed")
    mv.add_argument("--frames", type=positive_int, default=None, help="frames to write (default: episode_length + 1)")
    mv.add_argument("--out", required=True, help="the movie file, FILE.npz (FILE.toml is written beside it)")
    mv.set_defaults(run=cmd_movie)

    rd = sub.add_parser("render", help="draw one test episode step by step (.gif) or its whole path (.png)")
    rd.add_argument("--policy", required=True, help="a baseline name or a policy file (.pt, .onnx)")
    add_world_options(rd, "an environment preset (default: all_random)")
    rd.add_argument("--other-world", action="store_true", help="draw a policy file on a wall map other than its own, on purpose")
    rd.add_argument("--seed", type=seed_int, default=0)
    rd.add_argument("--index", type=int, default=0, help="which test episode of the seed")
    rd.add_argument("--out", required=True, help="episode.gif or episode.png")
    rd.set_defaults(run=cmd_render)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except ValueError as error:
        print(f"plumeseek {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
