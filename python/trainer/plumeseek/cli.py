"""The ``plumeseek`` command line."""

from __future__ import annotations

import argparse
import json
import sys

from plumeseek._core import EnvConfig
from plumeseek.evaluation import BASELINES, evaluate
from plumeseek.gym_env import GasSourceEnv
from plumeseek.tables import format_tables

PRESETS = tuple(EnvConfig.preset_names())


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


def cmd_demo(args: argparse.Namespace) -> int:
    """One baseline episode, printed as a grid at its start and end (or after every step)."""
    from plumeseek._core import make_policy, policy_seed, stream_episode_seed

    env = GasSourceEnv(args.config, render_mode="ansi")
    env.reset(options={"episode_seed": stream_episode_seed("test", args.seed, 0)})
    policy = make_policy(args.policy)
    policy.begin_episode(env.core, policy_seed(env.core.episode_seed))
    print(f"plumeseek demo: {args.policy} on {args.config} (S source, R robot, # wall, digits readings)\n")
    print(env.render())
    total = 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(policy.act(env.core))
        total += reward
        if terminated or truncated or args.every_step:
            print(env.render())
        if terminated or truncated:
            break
    outcome = "found the source" if info["success"] else ("crashed" if terminated else "ran out of steps")
    print(f"{outcome} after {info['steps']} steps, reward {total:.1f}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    result = evaluate(args.policy, args.config, episodes=args.episodes, seed=args.seed)
    if args.json:
        print(json.dumps(result.summary()))
        return 0
    print(f"{result.policy} on {args.config}: {result.episodes} test episodes, seed {result.seed} ({result.wall_seconds:.2f} s)\n")
    print(format_tables({(result.policy, args.config): result}, [args.config], [result.policy]))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    configs = args.config or list(PRESETS)
    results = {}
    for config in configs:
        for policy in args.policies:
            results[(policy, config)] = evaluate(policy, config, episodes=args.episodes, seed=args.seed)
    if args.json:
        print(json.dumps([r.summary() for r in results.values()]))
        return 0
    print(f"{args.episodes} test episodes per configuration, seed {args.seed}; paper rows from Kulbaka et al., Tables II-IV\n")
    print(format_tables(results, configs, args.policies))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="plumeseek", description="Robotic gas source localization: simulator, baselines, learner.")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="print one baseline episode as a grid")
    demo.add_argument("--config", choices=PRESETS, default="all_random")
    demo.add_argument("--policy", choices=BASELINES, default="space_aware_infotaxis")
    demo.add_argument("--seed", type=seed_int, default=0)
    demo.add_argument("--every-step", action="store_true", help="print the grid after every step")
    demo.set_defaults(run=cmd_demo)

    ev = sub.add_parser("evaluate", help="evaluate a policy on seeded test episodes")
    ev.add_argument("--policy", required=True, help=f"a baseline ({', '.join(BASELINES)}) or a policy file (.pt, .onnx)")
    ev.add_argument("--config", choices=PRESETS, default="all_random")
    ev.add_argument("--episodes", type=positive_int, default=1000)
    ev.add_argument("--seed", type=seed_int, default=0)
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.set_defaults(run=cmd_evaluate)

    cmp_ = sub.add_parser("compare", help="Tables II-IV for the baselines beside the paper's")
    cmp_.add_argument("--config", choices=PRESETS, action="append", help="repeatable; default: all three")
    cmp_.add_argument("--episodes", type=positive_int, default=1000)
    cmp_.add_argument("--seed", type=seed_int, default=0)
    cmp_.add_argument("--policies", nargs="+", default=list(BASELINES), help="baselines or policy files")
    cmp_.add_argument("--json", action="store_true")
    cmp_.set_defaults(run=cmd_compare)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except ValueError as error:
        print(f"plumeseek {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
