"""Deep recurrent Q-learning for gas source search (the paper's Algorithm 1), in one file.

Read top to bottom: the settings (TrainConfig and its two recipes), the update (Double DQN on
sequences, with DQfD's margin loss towards a teacher at a weight that may anneal), then train():
a loop of named steps (act, step the envs, store what finished, learn, check, checkpoint) on a
clock of gradient updates, so a seed reproduces a run on any host. The replay, the episodes in
progress and the teacher, the run directory and the policy files each have a module of their own.
"""

from __future__ import annotations

import dataclasses
import math
import os
import random
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

import plumeseek
from plumeseek import torch_files
from plumeseek._core import NUM_ACTIONS, Env, EnvConfig
from plumeseek.evaluation import BELIEF_SEARCHERS, evaluate
from plumeseek.expected_target import ExpectedTargetInputs, expected_targets, unrolled
from plumeseek.model import DRQN, VIEWS, NetworkConfig
from plumeseek.policy_files import TorchPolicy, save_policy
from plumeseek.replay import TARGET_INPUT_ARRAYS, EpisodeReplay
from plumeseek.rollouts import EpisodesInProgress, RevisitRules, Teacher, WorldMixture
from plumeseek.figures import plot_training_curves
from plumeseek.run_directory import EVAL_FIELDS, WORLD_EVAL_FIELDS, RunDirectory, write_json
from plumeseek.tables import paper_tables
from plumeseek.torch_files import Fields
from plumeseek.worlds import World, mix_world
from plumeseek_runtime import egocentric
from plumeseek_runtime.revisits import check_escape_visits, check_revisit_penalty

RECIPES = ("fast", "paper")
LOSSES = ("mse", "huber")
SEQUENCE_STATES = ("zeros", "stored")
TD_TARGETS = ("sampled", "expected")
# Searchers that act on what the robot observes (the oracle is told the source: no teacher).
TEACHERS = ("none", *BELIEF_SEARCHERS)
# EnvConfig fields that are training settings too (a world file may set them; they must agree).
WORLD_SETTINGS = ("height", "width", "trajectory", "observation")


# --------------------------------------------------------------------------- settings
def setting(default, help: str):
    """A TrainConfig field and its one-line help, which `plumeseek train --help` shows.
    default: a value, or a callable (dict, a lambda) that makes one per config."""
    if callable(default):
        return field(default_factory=default, metadata={"help": help})
    return field(default=default, metadata={"help": help})


@dataclass
class TrainConfig:
    """Every setting of a run; saved as config.json and overridable from the command line."""

    config: str = setting("all_random", "environment preset the run trains on")
    height: int = setting(0, "grid rows, applied to the preset (0: the preset's own)")
    width: int = setting(0, "grid columns, applied to the preset (0: the preset's own)")
    world: dict = setting(
        dict,
        "a world file's and --set's EnvConfig fields on top of the preset (a plumeseek.worlds.World as a dict); {}: the preset itself",
    )
    mix: list = setting(
        list,
        "more worlds to train on beside config's, each a preset, PRESET@N / PRESET@HxW (that preset as a site of N x N cells, EnvConfig.at_size) or a world file FILE.toml (a puff plume, a movie, a map ...), with the run's trajectory and observation; the envs are shared out evenly and a validation check plays each world (the kept check: the best mean return over them); []: config's world alone",
    )
    recipe: str = setting("fast", "the recipe these settings start from: fast (tuned for a 2-core CPU) or paper (Table I)")
    seed: int = setting(
        0, "seed of the networks' initial weights, the training episodes, the replay sampling and the validation episodes"
    )
    # Counted in gradient updates, so the same seed gives the same run on any host.
    updates: int = setting(
        36_000, "the budget in gradient updates (fast: what 30 minutes made on a 2-core CPU, research/learner-log.md)"
    )
    max_episodes: int = setting(0, "also stop after this many training episodes (0: no limit)")
    minutes: float = setting(0.0, "a wall-clock cap on top of the budget; summary.json says when it stopped the run (0: none)")
    num_envs: int = setting(32, "environments stepped side by side")
    # network
    conv: str = setting("padded", "convolutions: valid (the paper's 10 -> 6 -> 4 -> 2) or padded (H x W kept, then a projection)")
    edge_walls: bool = setting(False, "pad the wall channel with a ring of walls beyond the grid edge")
    centred: bool = setting(
        False, "the convolutions see the planes centred on the robot: a (2H-1) x (2W-1) map, walls beyond the grid"
    )
    crop: int = setting(
        0,
        "with centred: the convolutions see only the (2 crop + 1) x (2 crop + 1) cells around the robot (0: the whole centred map)",
    )
    channels: int = setting(16, "channels of each of the three convolutions")
    pool: int = setting(
        1, "max-pool the first convolution's output by this factor (conv padded): the later layers see a map 1/pool the size"
    )
    mask_illegal: bool = setting(True, "Q = -inf for moves into known walls or off the grid")
    trajectory: str = setting(
        "paper", "channel 0 encoding of the simulator: paper (1 current, 0.5 visited) or visits (visit counts)"
    )
    observation: str = setting(
        "paper",
        "what the network sees: paper (the four raw channels), belief (and the posterior over source cells from the robot's readings) or belief_distance (and that posterior's expected walking distance to the source from each cell)",
    )
    view: str = setting(
        "grid",
        "what the network reads: grid (the observation, cell by cell: one network per grid size) or egocentric (the robot-centred view at three scales of plumeseek_runtime.egocentric: one network for grids of 8 to 83 cells a side; needs observation belief or belief_distance)",
    )
    randomize: dict = setting(
        dict,
        "domain randomization: {field: [low, high]} of world fields drawn uniformly per training and validation episode (--randomize FIELD=LOW:HIGH ...; docs/worlds.md); the teacher and the belief channel keep the world as given for their model; {}: none",
    )
    # learning
    lr: float = setting(1e-3, "Adam's learning rate")
    gamma: float = setting(0.9, "discount factor")
    n_step: int = setting(3, "steps of reward in each sampled TD target")
    td_target: str = setting(
        "sampled",
        "TD target: sampled (the n-step return of the readings the steps drew) or expected (one step, the expectation over every reading the belief's plume model predicts at the new cell, as Loisy and Eloy 2022; needs --observation belief, --n-step 1 and an unperturbed world)",
    )
    loss: str = setting("huber", "TD loss: mse or huber")
    batch_size: int = setting(32, "sequences per gradient update")
    trace: int = setting(6, "steps per sampled sequence that the loss sees")
    burn_in: int = setting(3, "steps before each sequence that only warm up the LSTM state")
    sequence_state: str = setting("stored", "LSTM state at a sampled sequence's start: zeros (DRQN) or stored (R2D2)")
    replay_size: int = setting(100_000, "replay capacity in transitions")
    learning_starts: int = setting(1_000, "transitions in replay before the first update")
    replay_ratio: float = setting(0.125, "gradient updates per environment step")
    target_update_updates: int = setting(500, "hard target-network copy every this many updates (0: count episodes instead)")
    target_update_episodes: int = setting(0, "hard target-network copy every this many episodes (0: count updates instead)")
    grad_clip: float = setting(10.0, "gradient norm clip (0: none)")
    shaping: float = setting(1.0, "potential-based reward shaping scale, Phi = -shaping x BFS distance to the source (0: off)")
    # Demonstrations (DQfD's large-margin loss): a baseline searcher labels every stored step with
    # its move and plays the warm-up episodes.
    teacher: str = setting(
        "space_aware_infotaxis",
        "searcher whose moves the margin loss teaches: none (the paper's learner, from rewards alone), infotaxis, space_aware_infotaxis, sweep_infotaxis or walk_infotaxis",
    )
    teacher_weight: float = setting(10.0, "weight of the margin loss beside the TD loss (research/learner-log.md)")
    # Annealing hands the policy over to the TD targets once the teacher is matched, so they can improve on it.
    teacher_weight_end: float = setting(0.0, "the margin loss's weight once the anneal is over")
    teacher_anneal_start: int = setting(
        0, "update at which the margin loss's weight starts its linear decay to teacher_weight_end"
    )
    teacher_anneal_updates: int = setting(0, "updates the decay takes (0: no anneal, teacher_weight throughout)")
    teacher_margin: float = setting(3.0, "Q(s, teacher's move) must beat every other legal move by this much")
    teacher_temperature: float = setting(
        3.0, "0: DQfD's hard max over moves in the margin loss; > 0: a softmax (logsumexp) at this temperature"
    )
    # exploration
    warmup_episodes: int = setting(
        50, "first training episodes (counted over all envs) played by the teacher (random moves without one)"
    )
    epsilon_start: float = setting(1.0, "exploration rate after the warm-up")
    epsilon_end: float = setting(0.02, "exploration rate at the end of its linear decay")
    epsilon_decay: float = setting(0.002, "exploration rate decrease per episode after the warm-up")
    revisit_penalty: float = setting(
        0.0,
        "the revisit penalty (docs/deploy.md) of the moves the learner takes in training and in its validation checks: each move's Q-value less this times the earlier visits of its cell; 0: greedy",
    )
    escape_visits: int = setting(
        0,
        "the revisit rule's escape (docs/deploy.md; belief observations only) in training and in the validation checks: at a cell's escape_visits-th visit the move towards the posterior; with revisit_penalty, the rule the robot ships with, so the check kept is the best played that way; 0: never",
    )
    # bookkeeping, on the same clock as the budget
    eval_updates: int = setting(1_500, "a validation check every this many updates; policy.pt keeps the best check")
    eval_episodes: int = setting(
        2000,
        "validation episodes per check, never the test stream (on 300 the checks' noise hid their spread, research/learner-log.md)",
    )
    checkpoint_updates: int = setting(1_000, "a checkpoint (for --resume) every this many updates")
    threads: int = setting(
        0,
        "torch threads; 0: the cores free when training starts, at most 2 (beside a busy process 2 threads run 3-4 x slower than 1, docs/benchmarks.md); config.json records the count used",
    )
    device: str = setting("auto", "auto (CUDA when present), cpu or cuda[:N]")

    def validate(self) -> None:
        if self.config not in EnvConfig.preset_names():
            raise ValueError(f"config must be one of {EnvConfig.preset_names()}, got {self.config!r}")
        if self.recipe not in RECIPES:
            raise ValueError(f"recipe must be one of {RECIPES}, got {self.recipe!r}")
        if self.observation not in plumeseek.OBSERVATIONS:
            raise ValueError(f"observation must be one of {plumeseek.OBSERVATIONS}, got {self.observation!r}")
        if self.td_target not in TD_TARGETS:
            raise ValueError(f"td_target must be one of {TD_TARGETS}, got {self.td_target!r}")
        if self.view not in VIEWS:
            raise ValueError(f"view must be one of {VIEWS}, got {self.view!r}")
        if not (isinstance(self.mix, list) and all(isinstance(entry, str) for entry in self.mix)):
            raise ValueError(f"mix must be a list of worlds (PRESET, PRESET@N, PRESET@HxW or FILE.toml), got {self.mix!r}")
        worlds = self.env_configs()
        if self.num_envs < len(worlds):
            raise ValueError(f"num_envs {self.num_envs!r} is fewer than the {len(worlds)} worlds of config and mix")
        if self.view == "egocentric":
            if self.td_target != "sampled":
                raise ValueError("view 'egocentric' trains on sampled TD targets: td_target must be 'sampled'")
            egocentric.check_observation(self.observation)
            for env in worlds:
                egocentric.check_grid(env.height, env.width)
        elif len({env.obs_shape for env in worlds}) > 1:
            raise ValueError(
                f"view 'grid' reads one grid size; the worlds of config and mix {self.mix!r} have "
                f"{sorted({(env.height, env.width) for env in worlds})}: train them with view 'egocentric'"
            )
        if self.td_target == "expected":
            # The expectation needs the posterior in the observation, and it is over one step.
            if self.observation != "belief":
                raise ValueError(
                    f"td_target 'expected' needs observation 'belief' (the posterior it takes the expectation under), got {self.observation!r}"
                )
            if self.mix:
                raise ValueError(f"td_target 'expected' trains on one world: no mix, got {self.mix!r}")
            if self.n_step != 1:
                raise ValueError(f"td_target 'expected' is a one-step target: n_step must be 1, got {self.n_step!r}")
            # The expectation is under the plume model the belief reasons with: the world must be that model.
            if self.randomize:
                raise ValueError(
                    f"td_target 'expected' needs worlds the belief's plume model describes: no randomize, got {self.randomize!r}"
                )
            if self.env_config().perturbed:
                raise ValueError(
                    f"td_target 'expected' needs worlds the belief's plume model describes: world {self.world_name!r} "
                    "perturbs the wind or the sensor"
                )
            if self.env_config().plume != "model":
                raise ValueError(
                    f"td_target 'expected' needs worlds the belief's plume model describes: world {self.world_name!r} "
                    f"has plume {self.env_config().plume!r}, not Eq. 4-7's 'model'"
                )
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        if self.sequence_state not in SEQUENCE_STATES:
            raise ValueError(f"sequence_state must be one of {SEQUENCE_STATES}, got {self.sequence_state!r}")
        for name in ("height", "width"):
            value = getattr(self, name)
            if value != 0 and not plumeseek.MIN_GRID_SIZE <= value <= plumeseek.MAX_GRID_SIZE:
                raise ValueError(
                    f"{name} must be in {plumeseek.MIN_GRID_SIZE}..{plumeseek.MAX_GRID_SIZE} (0: the preset's), got {value!r}"
                )
        positive = (
            "channels",
            "pool",
            "lr",
            "batch_size",
            "trace",
            "num_envs",
            "replay_size",
            "n_step",
            "replay_ratio",
            "eval_episodes",
            "updates",
            "eval_updates",
            "checkpoint_updates",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not (math.isfinite(self.minutes) and self.minutes >= 0):
            raise ValueError(f"minutes must be >= 0 (0: no cap), got {self.minutes!r}")
        for name in (
            "threads",
            "crop",
            "max_episodes",
            "burn_in",
            "warmup_episodes",
            "learning_starts",
            "target_update_updates",
            "target_update_episodes",
            "teacher_anneal_start",
            "teacher_anneal_updates",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.target_update_updates == 0 and self.target_update_episodes == 0:
            raise ValueError("one of target_update_updates and target_update_episodes must be > 0")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if not 0 <= self.epsilon_end <= self.epsilon_start <= 1:
            raise ValueError(f"need 0 <= epsilon_end <= epsilon_start <= 1, got {self.epsilon_end!r}, {self.epsilon_start!r}")
        check_revisit_penalty(self.revisit_penalty)
        check_escape_visits(self.escape_visits, self.observation)
        if self.shaping < 0:
            raise ValueError(f"shaping must be >= 0, got {self.shaping!r}")
        if self.teacher not in TEACHERS:
            raise ValueError(f"teacher must be one of {TEACHERS}, got {self.teacher!r}")
        for name in ("teacher_weight", "teacher_weight_end", "teacher_margin", "teacher_temperature"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        if not 0 <= self.seed <= plumeseek.MAX_STREAM_SEED:
            raise ValueError(f"seed must be in 0..{plumeseek.MAX_STREAM_SEED}, got {self.seed!r}")
        if self.world:
            world = World.from_dict(self.world)
            if world.preset != self.config:
                raise ValueError(f"world {world.name!r} starts from preset {world.preset!r}, not config {self.config!r}")
            for name in WORLD_SETTINGS:
                if name in world.fields and world.fields[name] != getattr(self, name):
                    raise ValueError(
                        f"{name} {getattr(self, name)!r} conflicts with world {world.name!r}, whose {name} is {world.fields[name]!r}"
                    )
        if not isinstance(self.randomize, dict):
            raise ValueError(f"randomize must be a dict {{field: [low, high]}}, got {self.randomize!r}")
        if self.randomize:
            for env in worlds:
                Env(env, randomize=self.randomize)  # refuses unknown fields, LOW > HIGH and invalid ends by name
        self.network(self.env_config())  # refuses grids too small for conv="valid"

    @property
    def world_name(self) -> str:
        return self.world["name"] if self.world else self.config

    def env_config(self) -> EnvConfig:
        """config's world (the first the run trains on, and the one its policy files name)."""
        fields = {name: getattr(self, name) for name in WORLD_SETTINGS if getattr(self, name)} | self.world.get("fields", {})
        return EnvConfig.preset(self.config).replace(**fields)

    def world_names(self) -> list[str]:
        return [self.world_name, *self.mix]

    def env_configs(self) -> list[EnvConfig]:
        """Every world the run trains on: config's, then mix's with the run's trajectory and observation."""
        first = self.env_config()
        return [first] + [
            mix_world(entry).replace(trajectory=first.trajectory, observation=first.observation) for entry in self.mix
        ]

    def env_counts(self) -> list[int]:
        """num_envs shared out over the worlds, the first ones one more where it does not divide."""
        worlds = len(self.mix) + 1
        return [self.num_envs // worlds + (g < self.num_envs % worlds) for g in range(worlds)]

    def network(self, env: EnvConfig) -> NetworkConfig:
        # The egocentric view is one size on every grid: the network's input is that window.
        side = egocentric.WINDOW if self.view == "egocentric" else None
        return NetworkConfig(
            height=side or env.height,
            width=side or env.width,
            conv=self.conv,
            channels=self.channels,
            pool=self.pool,
            edge_walls=self.edge_walls,
            centred=self.centred,
            crop=self.crop,
            mask_illegal=self.mask_illegal,
            trajectory=env.trajectory,
            observation=env.observation,
            view=self.view,
        )


def world_settings(world: World) -> dict:
    """The TrainConfig fields that put a run on `world`: its preset, its fields and the grid
    size, trajectory encoding and observation it sets (which are training settings of their own too)."""
    if not world.fields:
        return {"config": world.preset}
    settings = {"config": world.preset, "world": world.to_dict()}
    settings.update({name: world.fields[name] for name in WORLD_SETTINGS if name in world.fields})
    return settings


def recipe_config(recipe: str, **overrides) -> TrainConfig:
    """`fast`: tuned for a 2-core CPU (docs/results.md, research/learner-log.md). `paper`: Table I as published."""
    if recipe not in RECIPES:
        raise ValueError(f"recipe must be one of {RECIPES}, got {recipe!r}")
    if recipe == "paper":
        base = TrainConfig(
            # Table I's 30,000 episodes; one update per env step, so at most 30,000 x 100 updates
            recipe="paper",
            updates=3_000_000,
            max_episodes=30_000,
            eval_updates=20_000,
            checkpoint_updates=20_000,
            num_envs=1,
            conv="padded",
            edge_walls=False,
            mask_illegal=False,
            lr=1e-4,
            gamma=0.9,
            n_step=1,
            loss="mse",
            batch_size=32,
            trace=20,
            burn_in=0,
            sequence_state="zeros",
            replay_size=20_000,
            learning_starts=32 * 20,
            replay_ratio=1.0,
            target_update_updates=0,
            target_update_episodes=20,
            shaping=0.0,
            warmup_episodes=500,
            epsilon_start=1.0,
            epsilon_end=0.001,
            epsilon_decay=0.0002,
            grad_clip=0.0,
            teacher="none",
        )
    else:
        base = TrainConfig()
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(overrides) - fields
    if unknown:
        raise ValueError(f"unknown training setting(s): {sorted(unknown)}")
    config = dataclasses.replace(base, **overrides)
    config.validate()
    return config


def epsilon_at(cfg: TrainConfig, episodes: int) -> float:
    if episodes < cfg.warmup_episodes:
        return 1.0
    return max(cfg.epsilon_end, cfg.epsilon_start - cfg.epsilon_decay * (episodes - cfg.warmup_episodes))


# --------------------------------------------------------------------------- update
def teacher_weight_at(cfg: TrainConfig, updates: int) -> float:
    """The margin loss's weight after `updates` gradient updates: teacher_weight, then a linear
    decay over teacher_anneal_updates from teacher_anneal_start, then teacher_weight_end."""
    if cfg.teacher == "none":
        return 0.0
    if cfg.teacher_anneal_updates == 0:
        return cfg.teacher_weight
    done = min(1.0, max(0.0, (updates - cfg.teacher_anneal_start) / cfg.teacher_anneal_updates))
    return cfg.teacher_weight + done * (cfg.teacher_weight_end - cfg.teacher_weight)


def q_loss(online: DRQN, target: DRQN, batch: dict, cfg: TrainConfig, device, teacher_weight: float) -> torch.Tensor:
    """Double DQN on sequences: y = R^(n) + discount * Q_target(s', argmax_a Q_online(s', a)), or
    with td_target "expected" that one-step target's expectation over the readings at s'
    (plumeseek.expected_target);
    with a teacher, plus DQfD's large-margin loss max_a [Q(s, a) + margin * (a != a_T)] - Q(s, a_T)
    over the legal moves (Hester et al. 2018), its max softened at cfg.teacher_temperature, at
    weight `teacher_weight` (teacher_weight_at)."""
    obs = torch.as_tensor(batch["obs"], device=device)
    state = None
    if batch["state"] is not None:
        s = torch.as_tensor(batch["state"], device=device)  # (B, 2, layers, hidden)
        state = (s[:, 0].transpose(0, 1).contiguous(), s[:, 1].transpose(0, 1).contiguous())
    planes = online.encode(obs.flatten(0, 1))
    mask = torch.as_tensor(batch["mask"], device=device)
    if cfg.td_target == "expected":
        q, h_on, c_on = unrolled(online, planes, obs.shape[0], state)
        with torch.no_grad():
            _, h_tg, c_tg = unrolled(target, planes, obs.shape[0], state)
            y = expected_targets(
                online,
                target,
                obs,
                batch,
                mask,
                ((h_on.detach(), c_on.detach()), (h_tg, c_tg)),
                cfg.gamma,
                cfg.env_config().success_distance,
                device,
            )
    else:
        q, _ = online.q_from_planes(planes, obs.shape[0], state)
    legal = online.legal_actions(obs.flatten(0, 1)).view(q.shape) if cfg.mask_illegal else torch.ones_like(q, dtype=torch.bool)
    if cfg.td_target == "sampled":
        with torch.no_grad():
            q_target, _ = target.q_from_planes(planes, obs.shape[0], state)
            choice = q.detach().masked_fill(~legal, -math.inf)
            next_values = q_target.gather(-1, choice.argmax(-1, keepdim=True)).squeeze(-1)
            boot = torch.as_tensor(batch["boot"], device=device)
            y = torch.as_tensor(batch["ret"], device=device) + torch.as_tensor(
                batch["discount"], device=device
            ) * next_values.gather(1, boot)
    taken = q.gather(-1, torch.as_tensor(batch["action"], device=device).unsqueeze(-1)).squeeze(-1)
    mask = mask.float()
    error = F.huber_loss(taken, y, reduction="none") if cfg.loss == "huber" else (taken - y) ** 2
    loss = (error * mask).sum() / mask.sum().clamp(min=1.0)
    if teacher_weight > 0:
        teacher = torch.as_tensor(batch["teacher_action"], device=device)
        # Steps without a label (burn-in, padding past an episode's end) add nothing.
        labelled = mask * (teacher >= 0)
        margin = large_margin(q, teacher.clamp(min=0), cfg.teacher_margin, legal, cfg.teacher_temperature)
        loss = loss + teacher_weight * (margin * labelled).sum() / labelled.sum().clamp(min=1.0)
    return loss


def large_margin(
    q: torch.Tensor, labels: torch.Tensor, margin: float, legal: torch.Tensor, temperature: float = 0.0
) -> torch.Tensor:
    """DQfD's per-step max_a [Q(s, a) + margin * (a != label)] - Q(s, label), the max over the
    legal moves: zero once the labelled move leads every other by the margin. With a temperature
    t > 0 the max becomes t * logsumexp(. / t): every legal move gets a gradient, not only the
    worst violator, and it fades once the label leads by a few t beyond the margin (so Q stays
    bounded, unlike cross-entropy). q: (..., 4) unmasked, so Q(s, label) is finite wherever the
    label points."""
    labels = labels.unsqueeze(-1)
    margins = torch.full_like(q, margin).scatter(-1, labels, 0.0)
    scores = (q + margins).masked_fill(~legal, -math.inf)
    best = temperature * torch.logsumexp(scores / temperature, -1) if temperature > 0 else scores.amax(-1)
    return best - q.gather(-1, labels).squeeze(-1)


# --------------------------------------------------------------------------- training
CHECKPOINT = "checkpoint.pt"


@dataclass
class Counters:
    episodes: int = 0
    env_steps: int = 0
    updates: int = 0
    wall_seconds: float = 0.0
    resumes: int = 0
    checked_at: int = 0  # updates at the last validation check
    best: dict = field(default_factory=dict)  # the validation check of the kept policy.pt
    first_target_met: dict = field(default_factory=dict)


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        return torch.device(name)
    except RuntimeError:
        raise ValueError(f"device must be 'auto', 'cpu' or 'cuda[:N]', got {name!r}") from None


def crossed(before: int, after: int, every: int) -> bool:
    """Whether the update count passed a multiple of `every` between two loop steps."""
    return after // every > before // every


class StopRequest:
    """Ctrl-C (SIGINT) asks the loop to stop after the step in progress, so the checkpoint it then
    writes is one the run resumes from exactly; a second Ctrl-C stops at once. Only the main
    thread can take signals (a sweep's trials run elsewhere and are stopped by their runner)."""

    def __init__(self):
        self.requested = False
        self.previous = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGINT, self._ask)
        return self

    def _ask(self, signum, frame) -> None:
        self.requested = True
        signal.signal(signal.SIGINT, self.previous)

    def __exit__(self, *exc) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)


def free_cores(sample_seconds: float = 0.25) -> int:
    """The cores this process may use that no other process kept busy over a short sample of
    /proc/stat (at least 1), or by the load average where there is no /proc/stat. A torch thread
    on a core another process keeps busy stalls the others: two threads beside one busy process
    ran 3-4 x slower than one (docs/benchmarks.md)."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1

    def times() -> tuple[int, int]:
        with open("/proc/stat") as f:
            values = [int(v) for v in f.readline().split()[1:]]
        return sum(values), values[3] + values[4]  # all, idle + iowait

    try:
        total, idle = times()
        time.sleep(sample_seconds)
        total2, idle2 = times()
        busy = (os.cpu_count() or 1) * (1 - (idle2 - idle) / max(1, total2 - total))
    except (OSError, ValueError, IndexError):
        busy = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    return max(1, min(usable, round(usable - busy)))


def library_versions() -> dict:
    """The versions of the libraries that compute a run's numbers: a seed gives the same weights
    only with the same ones (and the same thread count)."""
    return {"torch": torch.__version__, "numpy": np.__version__}


class Training:
    """A run's training state and its steps: the networks, the optimizer, the replay, the
    environments with their episodes in progress, the random generators and the counters.
    state_dict() and load_state_dict() are the checkpoint, saved and resumed by the same two
    methods; act, step_envs, store_finished and learn are one pass of the paper's Algorithm 1."""

    def __init__(self, cfg: TrainConfig, run: RunDirectory):
        self.cfg, self.run = cfg, run
        self.env_configs = cfg.env_configs()
        self.env_config = self.env_configs[0]
        self.network = cfg.network(self.env_config)
        self.device = pick_device(cfg.device)
        torch.set_num_threads(cfg.threads)
        self.np_rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)  # before the networks: the seed decides their initial weights
        random.seed(cfg.seed)
        self.online = DRQN(self.network).to(self.device)
        self.target = DRQN(self.network).to(self.device)
        self.target.load_state_dict(self.online.state_dict())
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=cfg.lr)
        self.stored = cfg.sequence_state == "stored"
        state_shape = (2, self.network.lstm_layers, self.network.lstm_hidden) if self.stored else None
        self.expected = cfg.td_target == "expected"
        # What the network reads, stored as it reads it: the observation, or its egocentric view.
        obs_shape = self.env_config.obs_shape if cfg.view == "grid" else (self.network.obs_channels, *self.network.input_size)
        self.replay = EpisodeReplay(
            cfg.replay_size, obs_shape, cfg.gamma, cfg.n_step, state_shape, self.np_rng, target_inputs=self.expected
        )
        self.n = cfg.num_envs
        self.start_envs(plumeseek.train_episode_seed(cfg.seed, 0, 0))
        horizon = max(env.episode_length for env in self.env_configs)
        self.playing = EpisodesInProgress(self.n, horizon, obs_shape, state_shape, target_inputs=self.expected)
        self.h, self.c = self.online.initial_state(self.n, self.device)
        self.revisits = RevisitRules(cfg.revisit_penalty, cfg.escape_visits, self.env_config.trajectory, self.envs)
        self.counters = Counters()
        self.update_debt, self.recent_loss, self.recent_success = 0.0, math.nan, []  # carried from step to step
        # What the logs see; not part of the state.
        self.metric_rows, self.updates_per_s, self.board, self.bar = [], 0.0, None, None
        self.started = self.rate_window = None

    def start_envs(self, seed: int) -> None:
        """The training environments, their first episodes, and the teacher and the expected target's inputs on them."""
        cfg, n = self.cfg, self.n
        self.envs = WorldMixture(
            self.env_configs,
            cfg.env_counts(),
            seed,
            stream="train",
            track_distances=cfg.shaping > 0,
            randomize=cfg.randomize or None,
        )
        self.envs.reset()
        self.teacher = Teacher(cfg.teacher, self.envs) if cfg.teacher != "none" else None
        if self.teacher is not None:
            self.teacher.start(range(n))
        # The expected target trains on one world (TrainConfig.validate).
        self.target_inputs = (
            ExpectedTargetInputs(self.envs.groups[0], self.env_config, cfg.gamma, cfg.shaping) if self.expected else None
        )
        if self.target_inputs is not None:
            self.target_inputs.start(range(n))

    # ------------------------------------------------------------------------- the checkpoint
    def state_dict(self) -> dict:
        """Everything the loop needs to go on exactly from here."""
        state = {
            "network_config": self.network.to_dict(),
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "replay": self.replay.state_dict(),
            "counters": dataclasses.asdict(self.counters),
            "numpy_rng": self.np_rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "python_rng": random.getstate(),
            "playing": self.playing.state_dict(self.envs),
            "lstm": (self.h.cpu(), self.c.cpu()),
            "loop": {
                "update_debt": self.update_debt,
                "recent_loss": self.recent_loss,
                "recent_success": self.recent_success,
                "visits": self.revisits.state(),
            },
        }
        if self.device.type == "cuda":
            state["cuda_rng"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state: dict) -> None:
        """The state a checkpoint holds (checked by load_checkpoint). Older checkpoints without the
        replay resume from an empty one; without the episodes in progress, from fresh episodes."""
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.counters = Counters(**state["counters"])
        self.np_rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        random.setstate(state["python_rng"])
        if "cuda_rng" in state and self.device.type == "cuda":
            torch.cuda.set_rng_state_all(state["cuda_rng"])
        if "replay" in state:
            self.replay.load_state_dict(state["replay"])
        if "playing" not in state:
            self.start_envs(plumeseek.train_episode_seed(self.cfg.seed, 0, self.counters.resumes + 1))
            return
        self.playing.restore(state["playing"], self.envs, self.teacher)
        if self.target_inputs is not None:
            self.target_inputs.start(range(self.n))
        self.h, self.c = (t.to(self.device) for t in state["lstm"])
        loop = state["loop"]
        self.update_debt, self.recent_loss, self.recent_success = loop["update_debt"], loop["recent_loss"], loop["recent_success"]
        visits = loop.get("visits")  # older checkpoints: greedy, no counts
        self.revisits.load(None if visits is None else self.envs.split_state(visits))

    def checkpoint(self) -> None:
        """The metrics so far, and the state to resume from."""
        self.run.append("metrics.csv", self.metric_rows)
        self.metric_rows = []
        self.counters.wall_seconds = time.perf_counter() - self.started
        torch_files.save(self.state_dict(), self.run.file(CHECKPOINT))

    # ------------------------------------------------------------------------- logs
    def open_logs(self, progress: bool) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.board = SummaryWriter(str(self.run.file("tensorboard")))  # the CSV files' numbers, for TensorBoard
        self.started = time.perf_counter() - self.counters.wall_seconds
        self.rate_window = (time.perf_counter(), self.counters.updates)
        self.bar = make_progress(self.cfg, self.counters, progress)

    def show_progress(self, epsilon: float) -> None:
        now = time.perf_counter()
        if now - self.rate_window[0] >= 5.0:  # for the progress bar and the metrics' wall-clock column only
            self.updates_per_s = (self.counters.updates - self.rate_window[1]) / (now - self.rate_window[0])
            self.rate_window = (now, self.counters.updates)
        if self.bar is not None and self.counters.updates > self.bar.n:
            self.bar.set_postfix(
                episodes=self.counters.episodes,
                eps=f"{epsilon:.3f}",
                success=f"{100 * np.mean(self.recent_success or [0]):.0f}%",
                upd_s=f"{self.updates_per_s:.0f}",
                refresh=False,
            )
            self.bar.update(self.counters.updates - self.bar.n)

    # ------------------------------------------------------------------------- one step
    def act(self, obs: list[np.ndarray], epsilon: float) -> np.ndarray:
        """Epsilon-greedy over the legal moves (the greedy move: the revisit rule's), the
        teacher's moves in the warm-up; labels every step with the teacher's move and keeps the
        LSTM state the step started from."""
        cfg, playing, device, n = self.cfg, self.playing, self.device, self.n
        seen = self.seen(obs)
        obs_t = torch.tensor(seen, device=device)
        if self.stored:
            playing.states[playing.rows, playing.length, 0] = self.h.transpose(0, 1).cpu().numpy()
            playing.states[playing.rows, playing.length, 1] = self.c.transpose(0, 1).cpu().numpy()
        self.revisits.visit(obs)
        with torch.inference_mode():
            q, (self.h, self.c) = self.online(obs_t.unsqueeze(1), (self.h, self.c))
            q = q.squeeze(1)
            # Greedy, the argmax stays on the device: no copy of the Q-values to the host.
            greedy = (
                torch.as_tensor(self.revisits.actions(q.cpu().numpy()), device=device)
                if not self.revisits.greedy
                else q.argmax(1)
            )
            legal = self.online.legal_actions(obs_t) if cfg.mask_illegal else torch.ones((n, 4), dtype=torch.bool, device=device)
            explore = torch.multinomial(legal.float(), 1).squeeze(1)
        pick_random = torch.as_tensor(self.np_rng.random(n) < epsilon, device=device)
        actions = torch.where(pick_random, explore, greedy).cpu().numpy().astype(np.int64)
        if self.teacher is not None:
            moves = self.teacher.moves()
            playing.teacher_actions[playing.rows, playing.length] = moves
            if self.counters.episodes < cfg.warmup_episodes:
                actions = moves.copy()  # the warm-up is demonstrations, not random moves
        playing.obs[playing.rows, playing.length] = seen
        playing.actions[playing.rows, playing.length] = actions
        if self.target_inputs is not None:
            for name, values in self.target_inputs.record(obs[0], actions).items():
                getattr(playing, name)[playing.rows, playing.length] = values
        return actions

    def seen(self, obs: list[np.ndarray]) -> np.ndarray:
        """Each world's (envs, C, H, W) observations as the network reads them, one batch."""
        if self.cfg.view == "egocentric":
            views = [egocentric.egocentric_view(o, self.network.observation, self.network.trajectory) for o in obs]
            return views[0] if len(views) == 1 else np.concatenate(views)
        return obs[0] if len(obs) == 1 else np.concatenate(obs)  # worlds of one grid size (TrainConfig.validate)

    def step_envs(self, actions: np.ndarray) -> None:
        """One step of every env; the reward stored is shaped by the walking distance."""
        cfg, envs, playing = self.cfg, self.envs, self.playing
        before = envs.distances.copy() if cfg.shaping > 0 else None
        envs.step(actions)
        rewards = envs.rewards.astype(np.float64)
        shaped = rewards.copy()
        if before is not None:
            # Potential-based shaping (Ng et al. 1999): Phi(s) = -shaping * distance; Phi = 0 once terminated.
            after = np.where(envs.terminated, 0.0, -cfg.shaping * envs.step_distances)
            shaped += cfg.gamma * after + cfg.shaping * before
        playing.rewards[playing.rows, playing.length] = shaped
        playing.returns += rewards
        playing.length += 1
        self.counters.env_steps += self.n

    def store_finished(self, epsilon: float) -> None:
        """Every episode that just ended goes to the replay and the metrics; its env has already
        started the next one, from the zero LSTM state."""
        cfg, envs, playing, counters = self.cfg, self.envs, self.playing, self.counters
        ended = np.flatnonzero(envs.terminated | envs.truncated)
        for i in ended:
            length = playing.length[i]
            playing.obs[i, length] = self.seen([envs.final_obs(i)[None]])[0]
            self.replay.add(
                playing.obs[i, : length + 1],
                playing.actions[i, :length],
                playing.rewards[i, :length],
                bool(envs.terminated[i]),
                playing.states[i, : length + 1] if self.stored else None,
                playing.teacher_actions[i, :length] if self.teacher is not None else None,
                {name: getattr(playing, name)[i, :length] for name in TARGET_INPUT_ARRAYS}
                if self.target_inputs is not None
                else None,
            )
            counters.episodes += 1
            success = bool(envs.success[i])
            self.recent_success = (self.recent_success + [float(success)])[-200:]
            self.metric_rows.append(
                [
                    counters.episodes,
                    counters.env_steps,
                    counters.updates,
                    round(time.perf_counter() - self.started, 2),
                    int(length),
                    round(float(playing.returns[i]), 2),
                    int(success),
                    round(epsilon, 5),
                    round(self.recent_loss, 5) if math.isfinite(self.recent_loss) else "",
                    round(self.updates_per_s, 2),
                ]
            )
            for key, value in (("reward", playing.returns[i]), ("steps", length), ("success", success), ("epsilon", epsilon)):
                self.board.add_scalar(f"episode/{key}", value, counters.episodes)
            playing.length[i] = 0
            playing.returns[i] = 0.0
            if cfg.target_update_episodes and counters.episodes % cfg.target_update_episodes == 0:
                self.target.load_state_dict(self.online.state_dict())
        if len(ended):
            if self.teacher is not None:
                self.teacher.start(ended)
            if self.target_inputs is not None:
                self.target_inputs.start(ended)
            self.revisits.restart(ended)
            with torch.inference_mode():
                self.h[:, ended] = 0.0
                self.c[:, ended] = 0.0

    def learn(self) -> None:
        """replay_ratio gradient steps per env step once the replay holds learning_starts
        transitions, never past the budget."""
        cfg, counters = self.cfg, self.counters
        if self.replay.transitions < cfg.learning_starts:
            return
        self.update_debt += cfg.replay_ratio * self.n
        while self.update_debt >= 1.0 and counters.updates < cfg.updates:
            self.update_debt -= 1.0
            teacher_weight = teacher_weight_at(cfg, counters.updates)
            batch = self.replay.sample(cfg.batch_size, cfg.trace, cfg.burn_in)
            loss = q_loss(self.online, self.target, batch, cfg, self.device, teacher_weight)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(self.online.parameters(), cfg.grad_clip)
            self.optimizer.step()
            counters.updates += 1
            self.recent_loss = loss.item()
            if counters.updates % 100 == 0:
                self.board.add_scalar("train/loss", self.recent_loss, counters.updates)
                self.board.add_scalar("train/teacher_weight", teacher_weight, counters.updates)
                self.board.add_scalar("train/updates_per_s", self.updates_per_s, counters.updates)
            if cfg.target_update_updates and counters.updates % cfg.target_update_updates == 0:
                self.target.load_state_dict(self.online.state_dict())

    def check_on_validation(self) -> None:
        """A check on the validation episodes of every world; policy.pt keeps the best by mean return."""
        cfg, counters = self.cfg, self.counters
        counters.checked_at = counters.updates
        results = [
            evaluate(
                TorchPolicy(
                    self.online, self.device, threads=None, revisit_penalty=cfg.revisit_penalty, escape_visits=cfg.escape_visits
                ),
                env,
                episodes=cfg.eval_episodes,
                seed=cfg.seed,
                stream="validation",
                randomize=cfg.randomize or None,
            )
            for env in self.env_configs
        ]
        self.online.train()
        worlds = [
            [counters.updates, name, r.success_rate, r.steps_mean, r.reward_mean] for name, r in zip(cfg.world_names(), results)
        ]
        self.run.append("validation_worlds.csv", worlds)
        # Over several worlds, each counts the same (a mean of their means).
        summary = {
            "success_rate": float(np.mean([r.success_rate for r in results])),
            "steps_mean": float(np.mean([r.steps_mean for r in results])),
            "reward_mean": float(np.mean([r.reward_mean for r in results])),
            "episode": counters.episodes,
            "env_steps": counters.env_steps,
            "updates": counters.updates,
            "wall_seconds": time.perf_counter() - self.started,
        }
        self.run.append("validation.csv", [[summary[k] for k in EVAL_FIELDS]])
        for key in ("success_rate", "steps_mean", "reward_mean"):
            self.board.add_scalar(f"validation/{key}", summary[key], counters.updates)
        if len(worlds) > 1:
            for row in worlds:
                for key, value in zip(WORLD_EVAL_FIELDS[2:], row[2:]):
                    self.board.add_scalar(f"validation/{row[1]}/{key}", value, counters.updates)
        # Kept by the paper's mean return (Table II): Q-learning's own objective, which weighs success
        # and path length together (a timeout, -59.5, against a find in 13 steps, +14, weighs as 147
        # steps). Ranking by success first kept lucky checks that took more steps (research/learner-log.md).
        if not counters.best or summary["reward_mean"] > counters.best["reward_mean"]:
            counters.best = summary
            save_policy(self.run.file("policy.pt"), self.online, self.env_config, dataclasses.asdict(cfg), summary)
        # The paper's success is a target on its own worlds only (not on a world file's or a site preset's).
        paper_success = paper_tables()["table_IV_success_percent"]["drqn"]
        target_rate = math.inf if cfg.world or cfg.config not in paper_success else paper_success[cfg.config] / 100
        if not counters.first_target_met and summary["success_rate"] >= target_rate:
            counters.first_target_met = summary
        if self.bar is not None:
            each = "".join(f"; {row[1]} {100 * row[2]:.1f}% / {row[3]:.1f}" for row in worlds) if len(worlds) > 1 else ""
            self.bar.write(
                f"validation: success {100 * summary['success_rate']:.1f}%  steps {summary['steps_mean']:.1f}  "
                f"(update {counters.updates:,}, episode {counters.episodes:,}){each}"
            )

    def stop_reason(self, stop: StopRequest) -> str:
        cfg, counters = self.cfg, self.counters
        if counters.updates >= cfg.updates:
            return "updates"
        if cfg.max_episodes and counters.episodes >= cfg.max_episodes:
            return "max_episodes"
        if stop.requested:
            return "interrupted"
        if cfg.minutes and time.perf_counter() - self.started >= cfg.minutes * 60:
            return "minutes"
        return ""


def train(cfg: TrainConfig, out: str | os.PathLike, resume: bool = False, progress: bool = True) -> Path:
    """Trains for cfg.updates gradient updates (or until max_episodes, the minutes cap or Ctrl-C);
    returns the run directory. The same settings, seed and thread count give the same weights and
    metrics on any host, and a resumed run ends where the uninterrupted one does."""
    cfg.validate()
    if cfg.threads == 0:
        cfg = dataclasses.replace(cfg, threads=min(2, free_cores()))
    run = RunDirectory(out)
    training = Training(cfg, run)
    # A run killed before its first checkpoint has nothing to go on from: it starts over.
    restart = resume and run.path.is_dir() and not run.file(CHECKPOINT).exists()
    if resume and not restart:
        training.load_state_dict(load_checkpoint(training))
        training.counters.resumes += 1
        run.truncate_csv("metrics.csv", "episode", training.counters.episodes)
        run.truncate_csv("validation.csv", "updates", training.counters.updates)
        run.truncate_csv("validation_worlds.csv", "updates", training.counters.updates)
        run.record_budget(cfg.updates, cfg.minutes)
        run.file("summary.json").unlink(missing_ok=True)  # a resumed run is unfinished until it writes a new one
    else:
        settings = {"train": dataclasses.asdict(cfg), "env": training.env_config.to_dict(), "network": training.network.to_dict()}
        run.create(
            {**settings, "plumeseek_version": plumeseek.__version__, "libraries": library_versions()},
            over_unfinished_start=restart,
        )
    training.open_logs(progress)
    counters = training.counters

    training.online.train()
    with StopRequest() as stop:
        try:
            while not (stopped_by := training.stop_reason(stop)):
                epsilon = epsilon_at(cfg, counters.episodes)
                actions = training.act(training.envs.obs, epsilon)
                training.step_envs(actions)
                training.store_finished(epsilon)
                updates_before = counters.updates
                training.learn()
                if crossed(updates_before, counters.updates, cfg.eval_updates):
                    training.check_on_validation()
                if crossed(updates_before, counters.updates, cfg.checkpoint_updates):
                    training.checkpoint()
                training.show_progress(epsilon)
        finally:
            training.board.flush()
            if training.bar is not None:
                if stopped_by in ("minutes", "interrupted"):
                    cap = "the --minutes cap" if stopped_by == "minutes" else "Ctrl-C"
                    training.bar.set_description(f"train {cfg.world_name}: stopped by {cap}")
                training.bar.close()
    if stopped_by == "interrupted":
        training.checkpoint()  # Ctrl-C loses nothing: the run resumes from exactly here
        training.board.close()
        print(f"\ninterrupted at update {counters.updates:,}: continue with  plumeseek train --resume {run.path}")
        raise KeyboardInterrupt
    if not counters.best or counters.updates > counters.checked_at:
        training.check_on_validation()  # the final network is always checked, and every run ends with a policy.pt
    training.board.close()
    training.checkpoint()
    summary = {"stopped_by": stopped_by, "counters": dataclasses.asdict(counters), "config": dataclasses.asdict(cfg)}
    write_json(run.file("summary.json"), summary)
    plot_training_curves(run.path)
    return run.path


def load_run_config(path: str | os.PathLike) -> TrainConfig:
    """The settings a run directory was started with (its config.json)."""
    settings = RunDirectory(path).saved_settings()
    return recipe_config(settings.pop("recipe"), **settings)


def load_checkpoint(training: Training) -> dict:
    """The run's checkpoint.pt, loaded without running code, every field checked against the
    networks and buffers of `training` before any of it is restored."""
    run, network, online, replay, playing = training.run, training.network, training.online, training.replay, training.playing
    path = run.file(CHECKPOINT)
    if not run.path.is_dir():
        raise ValueError(f"--resume {str(run.path)!r}: no such run directory")
    checkpoint = torch_files.load(path, "plumeseek checkpoint")
    # The fields are those Training.state_dict writes; cuda_rng only where it trained on a GPU.
    fields = Fields(checkpoint, f"--resume: {str(path)!r}", known={*training.state_dict(), "cuda_rng"})
    saved = fields.raw("network_config")
    # A field newer than the checkpoint was trained at its default.
    if not (
        isinstance(saved, dict)
        and all(type(v) in (str, int, bool) for v in saved.values())
        and {**NetworkConfig().to_dict(), **saved} == network.to_dict()
    ):
        raise fields.invalid("network_config", f"holds a network of another shape ({saved}), not {network.to_dict()}")
    weights = online.state_dict()
    fields.state_dict("online", weights)
    fields.state_dict("target", weights)
    check_adam_state(fields.sub("optimizer"), [p.shape for p in online.parameters()])
    if "replay" in checkpoint:  # older checkpoints resume from an empty replay
        replay.check_state(fields.sub("replay"), NUM_ACTIONS)
    counters = fields.sub("counters", known={f.name for f in dataclasses.fields(Counters)})
    for name in ("episodes", "env_steps", "updates", "resumes", "checked_at"):
        counters.integer(name, low=0, default=0)
    counters.number("wall_seconds", low=0.0, default=0.0)
    if counters.sub("best", default={}).data:
        counters.sub("best").number("reward_mean")
    counters.sub("first_target_met", default={})
    for key, scratch in (
        ("numpy_rng", lambda value: setattr(np.random.PCG64(), "state", value)),
        ("python_rng", lambda value: random.Random().setstate(value)),
    ):
        try:
            scratch(fields.raw(key))
        except (TypeError, ValueError, KeyError, OverflowError, IndexError, RuntimeError) as error:
            raise fields.invalid(key, f"is not a random generator's state ({error})") from None
    fields.tensor("torch_rng", tuple(torch.get_rng_state().shape), torch.uint8)
    if "cuda_rng" in checkpoint and not (
        isinstance(checkpoint["cuda_rng"], (list, tuple))
        and all(isinstance(t, torch.Tensor) and t.dtype == torch.uint8 for t in checkpoint["cuda_rng"])
    ):
        raise fields.invalid("cuda_rng", "must be a list of uint8 tensors, one per CUDA device")
    if "playing" in checkpoint:
        playing.check_state(fields.sub("playing"), NUM_ACTIONS, training.envs.obs_shapes())
        state_shape = (network.lstm_layers, playing.length.size, network.lstm_hidden)
        lstm = fields.raw("lstm")
        if not (isinstance(lstm, (list, tuple)) and len(lstm) == 2):
            raise fields.error("lstm", lstm, "must be the pair (h, c)")
        for name, value in zip("hc", lstm):
            Fields({name: value}, fields.where, "lstm.").tensor(name, state_shape, torch.float32)
        loop = fields.sub("loop", known={"update_debt", "recent_loss", "recent_success", "visits"})
        loop.number("update_debt", low=0.0)
        loop.number("recent_loss", low=0.0, allow_nan=True)
        recent = loop.raw("recent_success")
        if not (isinstance(recent, list) and all(isinstance(value, float) and value in (0.0, 1.0) for value in recent)):
            raise loop.error("recent_success", recent, "must be a list of 0.0 and 1.0 (the last episodes' outcomes)")
        if "visits" in loop.data:
            visits = loop.data["visits"]
            # Checkpoints of plumeseek 0.1.0 hold the counts as a numpy array.
            loop.data["visits"] = torch.from_numpy(visits) if isinstance(visits, np.ndarray) else visits
            if any((counts < 0).any() for counts in loop.tensors("visits", training.revisits.visits_shapes(), torch.int64)):
                raise loop.invalid("visits", "must count visits (>= 0)")
    return checkpoint


def check_adam_state(saved: Fields, shapes: list) -> None:
    """An Adam state_dict for parameters of these shapes: one group over all of them, and per
    parameter its step and moment estimates, finite and of its shape."""
    groups = saved.raw("param_groups")
    if not (isinstance(groups, list) and len(groups) == 1):
        raise saved.error("param_groups", groups, "must be a list of one parameter group")
    group = Fields(groups[0], saved.where, saved.prefix + "param_groups[0].")
    params = group.raw("params")
    if not (isinstance(params, list) and all(type(p) is int for p in params) and params == list(range(len(shapes)))):
        raise group.invalid("params", f"must list the network's {len(shapes)} parameters in order")
    group.number("lr", low=0.0)
    group.number("eps", low=0.0)
    group.number("weight_decay", low=0.0)
    betas = group.raw("betas")
    if not (isinstance(betas, (list, tuple)) and len(betas) == 2 and all(isinstance(b, float) and 0 <= b < 1 for b in betas)):
        raise group.error("betas", betas, "must be two numbers in [0, 1)")
    amsgrad = group.flag("amsgrad", default=False)
    state = saved.sub("state")
    if not set(state.data) <= set(range(len(shapes))):
        raise state.invalid(
            "", f"must be keyed by parameter indices 0..{len(shapes) - 1}, got {sorted(map(repr, state.data))[:5]}"
        )
    moments = ("exp_avg", "exp_avg_sq") + (("max_exp_avg_sq",) if amsgrad else ())
    for index in state.data:
        entry = Fields(state.data[index], saved.where, f"{state.prefix}{index}.", known={"step", *moments})
        if float(entry.tensor("step", (), torch.float32)) < 0:
            raise entry.invalid("step", "must be >= 0")
        for name in moments:
            moment = entry.tensor(name, tuple(shapes[index]), torch.float32)
            if name.endswith("_sq") and (moment < 0).any():
                raise entry.invalid(name, "must be >= 0 (a mean of squares)")


def make_progress(cfg: TrainConfig, counters: Counters, enabled: bool):
    """A live bar on a terminal; in a log (stderr redirected) a few whole lines instead."""
    if not enabled:
        return None
    desc = f"train {cfg.world_name}"
    if not sys.stderr.isatty():
        return LogProgress(cfg.updates, counters.updates, desc)
    from tqdm import tqdm

    return tqdm(total=cfg.updates, initial=counters.updates, unit="upd", desc=desc, dynamic_ncols=True, mininterval=1.0)


class LogProgress:
    """Training progress for a log: the trainer's lines (one per validation check) and one line
    per tenth of the budget, each with the updates done, the rate and the time left, where a
    live bar would write thousands of carriage-return updates. The calls are tqdm's that train() makes."""

    LINES = 10

    def __init__(self, total: int, initial: int, desc: str, stream=None):
        self.total, self.n, self.desc, self.stream = total, initial, desc, stream or sys.stderr
        self.start = (time.perf_counter(), initial)
        self.postfix: dict = {}
        self.next_line = self._tenth_after(initial)
        self.line(f"starting at update {initial:,} of {total:,}")

    def _tenth_after(self, updates: int) -> int:
        step = max(1, self.total // self.LINES)
        return (updates // step + 1) * step

    def rate(self) -> str:
        seconds, done = time.perf_counter() - self.start[0], self.n - self.start[1]
        if done <= 0 or seconds <= 0:
            return f"update {self.n:,}/{self.total:,}"
        per_second = done / seconds
        left = (self.total - self.n) / per_second
        return f"update {self.n:,}/{self.total:,}, {per_second:.1f} upd/s, {left / 60:.0f} min left"

    def line(self, text: str) -> None:
        print(f"[{self.desc}] {text}", file=self.stream, flush=True)

    def set_postfix(self, refresh: bool = False, **values) -> None:
        self.postfix = values

    def update(self, count: int) -> None:
        self.n += count
        if self.n >= self.next_line and self.n < self.total:
            self.line(f"{self.rate()}; " + ", ".join(f"{k} {v}" for k, v in self.postfix.items()))
            self.next_line = self._tenth_after(self.n)

    def write(self, text: str) -> None:
        self.line(f"{text}; {self.rate()}")

    def set_description(self, desc: str) -> None:
        self.line(desc.removeprefix(self.desc).lstrip(": "))

    def close(self) -> None:
        self.line(f"finished: {self.rate().split(', ')[0]} in {(time.perf_counter() - self.start[0]) / 60:.1f} min")
