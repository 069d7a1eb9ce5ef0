"""Paired evaluation: every policy meets the same seeded test episodes.

Episode seeds come from ``plumeseek.stream_episode_seed(stream, seed, index)``: the top two bits
of a 64-bit episode seed name its stream (00 training, 01 validation, 10 test), so training,
validation and test episodes never overlap. ``evaluate(..., seed=S)`` plays test episodes
0 .. episodes-1 of seed S; the trainer's periodic checks use the validation stream.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Callable

import numpy as np

from plumeseek._core import ACTIONS, NUM_ACTIONS, EnvConfig, Env, VecEnv, evaluate_baseline, policy_names, stream_episode_seed
from plumeseek.gym_env import resolve_config
from plumeseek.prior import marginal_prior
from plumeseek.worlds import World, preset_world

BASELINES = tuple(policy_names())
# The baselines that keep a belief, which `hypotheses` can make marginalise.
BELIEF_SEARCHERS = ("infotaxis", "space_aware_infotaxis", "sweep_infotaxis", "walk_infotaxis")
# A belief searcher named with MARGINAL marginalises over DEFAULT_PRIOR unless given `hypotheses`.
MARGINAL = "+marginal"
MARGINALISING = tuple(name + MARGINAL for name in BELIEF_SEARCHERS)
ACTION_RANGE = f"an action in 0..{NUM_ACTIONS - 1} ({', '.join(ACTIONS)})"
STREAMS = ("validation", "test")


def episode_seeds(seed: int, episodes: int, stream: str = "test") -> np.ndarray:
    """Seeds of episodes 0 .. episodes-1 of `stream` for `seed`, as uint64."""
    check_episodes(episodes)
    if stream not in STREAMS:
        raise ValueError(f"stream must be one of {STREAMS}, got {stream!r}")
    return np.array([stream_episode_seed(stream, seed, i) for i in range(episodes)], dtype=np.uint64)


def check_episodes(episodes: Any) -> None:
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")


@dataclass
class EvaluationResult:
    """Tables II-IV statistics (population std) plus the per-episode arrays behind them."""

    policy: str
    config: str
    episodes: int
    seed: int
    rewards: np.ndarray
    steps: np.ndarray
    successes: np.ndarray
    crashes: np.ndarray
    stream: str = "test"
    wall_seconds: float = 0.0
    world: dict | None = None  # the World it ran on (None: an EnvConfig given directly)
    extra: dict = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes))

    @property
    def crash_rate(self) -> float:
        return float(np.mean(self.crashes))

    @property
    def steps_mean(self) -> float:
        return float(np.mean(self.steps))

    @property
    def steps_std(self) -> float:
        return float(np.std(self.steps))

    @property
    def reward_mean(self) -> float:
        return float(np.mean(self.rewards))

    @property
    def reward_std(self) -> float:
        return float(np.std(self.rewards))

    @property
    def success_steps_mean(self) -> float:
        """Mean steps of the successful episodes only (nan if none)."""
        return float(np.mean(self.steps[self.successes])) if self.successes.any() else math.nan

    def summary(self) -> dict:
        """The JSON-ready numbers (no per-episode arrays)."""
        return {
            "policy": self.policy,
            "config": self.config,
            "episodes": self.episodes,
            "seed": self.seed,
            "stream": self.stream,
            "success_rate": self.success_rate,
            "steps_mean": self.steps_mean,
            "steps_std": self.steps_std,
            "reward_mean": self.reward_mean,
            "reward_std": self.reward_std,
            "crash_rate": self.crash_rate,
            "success_steps_mean": self.success_steps_mean,
            "wall_seconds": self.wall_seconds,
            "world": self.world,
            **self.extra,
        }


def evaluate(
    policy: str | os.PathLike | Callable | Any,
    config: World | EnvConfig | str = "all_random",
    episodes: int = 1000,
    seed: int = 0,
    *,
    stream: str = "test",
    greedy_random_ties: bool = False,
    other_world: bool = False,
    model: EnvConfig | None = None,
    randomize: dict | None = None,
    hypotheses: list | None = None,
    revisit_penalty: float | None = None,
    escape_visits: int | None = None,
) -> EvaluationResult:
    """Plays `episodes` seeded episodes of `config` (a World, an EnvConfig or a preset name) with `policy`.

    policy: a baseline name (see BASELINES); a trained policy file (``.pt`` or ``.onnx``); an
    object with ``reset(batch)`` and ``act(obs) -> actions`` acting on a (batch, C, H, W) array
    (the recurrent policies); or any callable ``f(obs) -> action`` for one (C, H, W) observation.
    A policy file trained on another wall map is refused unless `other_world` is set. model: the
    EnvConfig the infotaxis baselines and a belief policy's belief channel reason with when the
    world (`config`, perturbations and all) is not the model (default: the world's own). A
    policy file trained with observation="belief" is shown the belief channel whatever
    `config.observation` says. randomize: {field: (low, high)}, world fields drawn per episode
    from its seed (domain randomization; the model stays `config` as given, or `model`).
    hypotheses: for the infotaxis baselines, a prior their belief marginalises over
    ([(release_scale, wind_offset_deg, background), ...], see marginal_prior); a searcher named
    with MARGINAL ("space_aware_infotaxis+marginal") takes marginal_prior(model, DEFAULT_PRIOR)
    when none is given. revisit_penalty, escape_visits: a policy file's decision rule (None: the
    file's own, an .onnx file's metadata or a .pt file's training setting; see load_policy).
    """
    check_episodes(episodes)
    world = preset_world(config) if isinstance(config, str) else config if isinstance(config, World) else None
    env_config = world.env_config() if world is not None else resolve_config(config)
    seeds = episode_seeds(seed, episodes, stream)
    started = time.perf_counter()
    searcher = policy
    if isinstance(policy, str) and policy in MARGINALISING:
        searcher = policy.removesuffix(MARGINAL)
        if hypotheses is None:
            hypotheses = marginal_prior(model or env_config)
    elif hypotheses is not None and policy not in BELIEF_SEARCHERS:
        raise ValueError(f"hypotheses: only the infotaxis baselines keep a belief to marginalise, not {policy!r}")
    is_file = isinstance(policy, (str, os.PathLike)) and os.fspath(policy).endswith((".pt", ".onnx"))
    for name, value in (("revisit_penalty", revisit_penalty), ("escape_visits", escape_visits)):
        if value is not None and not is_file:
            raise ValueError(f"{name}: only a policy file (.pt, .onnx) takes a revisit rule, not {policy!r}")
    name, outcome = _play(
        searcher,
        env_config,
        seeds,
        seed,
        stream,
        greedy_random_ties,
        other_world,
        model,
        randomize,
        hypotheses,
        (revisit_penalty, escape_visits),
    )
    name = policy if searcher is not policy else name
    elapsed = time.perf_counter() - started
    return EvaluationResult(
        policy=name,
        config=world.name if world is not None else "custom",
        episodes=int(episodes),
        seed=int(seed),
        stream=stream,
        rewards=np.asarray(outcome["reward"], dtype=np.float64),
        steps=np.asarray(outcome["steps"], dtype=np.int32),
        successes=np.asarray(outcome["success"], dtype=bool),
        crashes=np.asarray(outcome["crashed"], dtype=bool),
        wall_seconds=elapsed,
        world=world.to_dict() if world is not None else None,
        extra={"randomize": {k: list(v) for k, v in randomize.items()}} if randomize else {},
    )


def _play(policy, config, seeds, seed, stream, greedy_random_ties, other_world, model, randomize, hypotheses, rule):
    if isinstance(policy, str) and policy in BASELINES:
        return policy, evaluate_baseline(policy, config, seeds, greedy_random_ties, model, randomize, hypotheses)
    if isinstance(policy, (str, os.PathLike)):
        path = os.fspath(policy)
        if not os.path.exists(path):
            raise ValueError(
                f"policy {path!r} is neither a baseline ({', '.join(BASELINES + MARGINALISING)}) nor an existing policy file"
            )
        from plumeseek.policy_files import load_policy, observed_by

        loaded = load_policy(path, config, other_world, *rule)
        return os.path.basename(path), _play_batched(
            loaded, observed_by(loaded, config), seed, stream, len(seeds), model, randomize
        )
    if hasattr(policy, "reset") and hasattr(policy, "act"):
        return type(policy).__name__, _play_batched(policy, config, seed, stream, len(seeds), model, randomize)
    if callable(policy):
        return getattr(policy, "__name__", type(policy).__name__), _play_single(policy, config, seeds, model, randomize)
    raise ValueError(f"policy must be a baseline name, a policy file or a callable, got {policy!r}")


def _checked_action(action, where: str) -> int:
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < NUM_ACTIONS:
        raise ValueError(f"policy returned {action!r} {where}; expected {ACTION_RANGE}")
    return int(action)


# --------------------------------------------------------------------------- rollouts
@dataclass
class Outcome:
    """How one episode ended."""

    reward: float
    steps: int
    success: bool
    crashed: bool  # a move into a wall or off the grid


def play_one(env: Env, choose: Callable[[], int], after_step: Callable[[], None] | None = None) -> Outcome:
    """Steps `env` from its reset until the episode ends: choose() gives each move, after_step()
    (if given) sees the env after each one."""
    total = 0.0
    while True:
        reward, terminated, truncated, success = env.step(choose())
        total += reward
        if after_step is not None:
            after_step()
        if terminated or truncated:
            return Outcome(total, env.steps, success, terminated and not success)


def play_first_episodes(envs: VecEnv, act: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> dict:
    """Steps a reset VecEnv until each env's first episode has ended; later (autoreset) episodes
    are ignored, so a recurrent policy needs only one reset. act(obs, active) gives the int64
    actions of all envs (those of inactive envs are played but not counted). Returns per-env
    arrays: reward, steps, success, crashed."""
    n = envs.num_envs
    active = np.ones(n, bool)
    out = {"reward": np.zeros(n), "steps": np.zeros(n, np.int32), "success": np.zeros(n, bool), "crashed": np.zeros(n, bool)}
    while active.any():
        envs.step(act(envs.obs, active))
        out["reward"][active] += envs.rewards[active]
        ended = active & (envs.terminated | envs.truncated)
        out["steps"][ended] = envs.episode_steps[ended]
        out["success"][ended] = envs.success[ended]
        out["crashed"][ended] = envs.terminated[ended] & ~envs.success[ended]
        active &= ~ended
    return out


def _play_single(
    policy: Callable, config: EnvConfig, seeds: np.ndarray, model: EnvConfig | None = None, randomize: dict | None = None
) -> dict:
    env = Env(config, model=model, randomize=randomize)
    outcomes = []
    for i, episode_seed in enumerate(seeds):
        env.reset(int(episode_seed))
        outcomes.append(play_one(env, lambda i=i: _checked_action(policy(env.obs), f"at step {env.steps} of episode {i}")))
    return {
        "reward": [o.reward for o in outcomes],
        "steps": [o.steps for o in outcomes],
        "success": [o.success for o in outcomes],
        "crashed": [o.crashed for o in outcomes],
    }


def _play_batched(
    policy,
    config: EnvConfig,
    seed: int,
    stream: str,
    episodes: int,
    model: EnvConfig | None = None,
    randomize: dict | None = None,
) -> dict:
    """All episodes side by side in one VecEnv: env i plays episode i of the stream (the belief
    channel, if observed, reasons with `model`)."""
    envs = VecEnv(config, episodes, seed, stream, model=model, randomize=randomize)
    envs.reset()
    policy.reset(episodes)

    def act(obs: np.ndarray, active: np.ndarray) -> np.ndarray:
        actions = np.asarray(policy.act(obs))
        if actions.shape != (episodes,) or actions.dtype.kind not in "iu":
            raise ValueError(
                f"policy.act returned {actions.dtype} array of shape {actions.shape}; expected integer actions of shape ({episodes},)"
            )
        illegal = (actions < 0) | (actions >= NUM_ACTIONS)
        if illegal.any():
            raise ValueError(f"policy returned {int(actions[illegal][0])}; expected {ACTION_RANGE}")
        return actions.astype(np.int64, copy=False)

    return play_first_episodes(envs, act)
