"""Deep recurrent Q-learning for gas source search (the paper's Algorithm 1), in one file.

Read top to bottom: the settings (TrainConfig and its two presets), the episode replay, the
update (Double DQN on sequences), the acting loop over a plumeseek.VecEnv, then the run
directory (checkpoints, metrics, validation, curves) and resume.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

import plumeseek
from plumeseek._core import EnvConfig, VecEnv, make_policy, policy_seed
from plumeseek.evaluation import evaluate
from plumeseek.model import DRQN, NetworkConfig
from plumeseek.tables import paper_tables

PRESETS = ("fast", "paper")
LOSSES = ("mse", "huber")
SEQUENCE_STATES = ("zeros", "stored")
# Searchers that act on what the robot observes (the oracle is told the source: no teacher).
TEACHERS = ("none", "infotaxis", "space_aware_infotaxis")
CHECKPOINT = "checkpoint.pt"


# --------------------------------------------------------------------------- settings
@dataclass
class TrainConfig:
    """Every setting of a run; saved as config.json and overridable from the command line."""

    config: str = "all_random"  # environment preset
    height: int = 10  # grid size applied to the preset
    width: int = 10
    preset: str = "fast"
    seed: int = 0
    minutes: float = 10.0  # wall-clock budget of the training loop
    max_episodes: int = 0  # 0: no limit
    max_updates: int = 0  # 0: no limit
    num_envs: int = 32
    # network
    conv: str = "padded"
    edge_walls: bool = False
    mask_illegal: bool = True
    trajectory: str = "paper"  # channel 0 encoding of the simulator: "paper" or "visits"
    # learning
    lr: float = 1e-3
    gamma: float = 0.9
    n_step: int = 3
    loss: str = "huber"
    batch_size: int = 32  # m sequences ...
    trace: int = 6  # ... of this many steps
    burn_in: int = 3
    sequence_state: str = "stored"  # LSTM state at a sampled sequence's start: zeros (DRQN) or stored (R2D2)
    replay_size: int = 100_000  # transitions
    learning_starts: int = 1_000  # transitions in replay before the first update
    replay_ratio: float = 0.125  # gradient steps per environment step
    target_update_updates: int = 500  # hard target copy every this many updates (0: use episodes)
    target_update_episodes: int = 0
    grad_clip: float = 10.0
    shaping: float = 1.0  # potential-based shaping scale (Phi = -shaping * BFS distance); 0: off
    # demonstrations (DQfD's large-margin loss): a baseline searcher labels every stored step with
    # its move, and plays the warm-up episodes; "none": the paper's learner, from rewards alone
    teacher: str = "space_aware_infotaxis"
    teacher_weight: float = 10.0  # weight of the margin loss beside the TD loss (docs/results.md, session 5)
    teacher_margin: float = 3.0  # Q(s, a_teacher) must beat every other legal move by this much
    teacher_temperature: float = 3.0  # 0: DQfD's hard max over moves in the margin loss; > 0: a softmax (logsumexp) at this temperature
    # exploration: warmup_episodes played by the teacher (random moves without one), then epsilon
    # decays linearly per episode
    warmup_episodes: int = 50
    epsilon_start: float = 1.0
    epsilon_end: float = 0.02
    epsilon_decay: float = 0.002  # per episode after the warm-up
    # bookkeeping
    eval_seconds: float = 60.0
    # validation episodes (never the test stream); policy.pt is the best check on them, and on 300 the
    # checks' noise (+-1.3 points) hid a 1.5-1.9 point spread between them (docs/results.md, session 6)
    eval_episodes: int = 2000
    checkpoint_seconds: float = 60.0
    # torch threads: on a quiet 2-core machine two give 1.8 x the updates per minute of one
    # (docs/results.md); with another busy process on the cores, 1 (two then slow to a crawl)
    threads: int = field(default_factory=lambda: min(2, os.cpu_count() or 1))
    device: str = "auto"

    def validate(self) -> None:
        if self.config not in EnvConfig.preset_names():
            raise ValueError(f"config must be one of {EnvConfig.preset_names()}, got {self.config!r}")
        if self.preset not in PRESETS:
            raise ValueError(f"preset must be one of {PRESETS}, got {self.preset!r}")
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        if self.sequence_state not in SEQUENCE_STATES:
            raise ValueError(f"sequence_state must be one of {SEQUENCE_STATES}, got {self.sequence_state!r}")
        for name in ("height", "width"):
            value = getattr(self, name)
            if not plumeseek.MIN_GRID_SIZE <= value <= plumeseek.MAX_GRID_SIZE:
                raise ValueError(f"{name} must be in {plumeseek.MIN_GRID_SIZE}..{plumeseek.MAX_GRID_SIZE}, got {value!r}")
        positive = ("lr", "batch_size", "trace", "num_envs", "replay_size", "n_step", "threads", "replay_ratio", "eval_episodes")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not (math.isfinite(self.minutes) and self.minutes > 0):
            raise ValueError(f"minutes must be > 0, got {self.minutes!r}")
        for name in ("max_episodes", "max_updates", "burn_in", "warmup_episodes", "learning_starts", "target_update_updates", "target_update_episodes"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.target_update_updates == 0 and self.target_update_episodes == 0:
            raise ValueError("one of target_update_updates and target_update_episodes must be > 0")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if not 0 <= self.epsilon_end <= self.epsilon_start <= 1:
            raise ValueError(f"need 0 <= epsilon_end <= epsilon_start <= 1, got {self.epsilon_end!r}, {self.epsilon_start!r}")
        if self.shaping < 0:
            raise ValueError(f"shaping must be >= 0, got {self.shaping!r}")
        if self.teacher not in TEACHERS:
            raise ValueError(f"teacher must be one of {TEACHERS}, got {self.teacher!r}")
        for name in ("teacher_weight", "teacher_margin", "teacher_temperature"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        if not 0 <= self.seed <= plumeseek.MAX_STREAM_SEED:
            raise ValueError(f"seed must be in 0..{plumeseek.MAX_STREAM_SEED}, got {self.seed!r}")
        self.network(self.env_config())  # refuses grids too small for conv="valid"

    def env_config(self) -> EnvConfig:
        return EnvConfig.preset(self.config).replace(height=self.height, width=self.width, trajectory=self.trajectory)

    def network(self, env: EnvConfig) -> NetworkConfig:
        return NetworkConfig(
            height=env.height, width=env.width, conv=self.conv, edge_walls=self.edge_walls, mask_illegal=self.mask_illegal,
            trajectory=env.trajectory,
        )


def preset_config(preset: str, **overrides) -> TrainConfig:
    """`fast`: tuned for a 2-core CPU (docs/results.md). `paper`: Table I as published."""
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    if preset == "paper":
        base = TrainConfig(
            preset="paper", minutes=24 * 60.0, max_episodes=30_000, num_envs=1, conv="padded", edge_walls=False,
            mask_illegal=False, lr=1e-4, gamma=0.9, n_step=1, loss="mse", batch_size=32, trace=20, burn_in=0,
            sequence_state="zeros",
            replay_size=20_000, learning_starts=32 * 20, replay_ratio=1.0, target_update_updates=0,
            target_update_episodes=20, shaping=0.0, warmup_episodes=500, epsilon_start=1.0, epsilon_end=0.001,
            epsilon_decay=0.0002, grad_clip=0.0, teacher="none",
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


# --------------------------------------------------------------------------- replay
class EpisodeReplay:
    """Whole episodes in one ring of observation slots. An episode of T moves takes T + 1
    consecutive slots (its observations s_0 .. s_T); slot k < T also holds the move made there.
    n-step returns are computed once, when the episode arrives."""

    SLOT_ARRAYS = ("obs", "action", "teacher_action", "ret", "discount", "boot", "start", "end", "state")

    def __init__(self, capacity: int, obs_shape: tuple, gamma: float, n_step: int, state_shape: tuple | None, rng: np.random.Generator):
        self.capacity = capacity
        self.gamma, self.n_step, self.rng = gamma, n_step, rng
        self.obs = np.zeros((capacity, *obs_shape), np.float32)
        self.action = np.zeros(capacity, np.int64)
        self.teacher_action = np.full(capacity, -1, np.int64)  # the teacher's move at slot k; -1: none
        self.ret = np.zeros(capacity, np.float32)  # n-step (shaped) return from slot k
        self.discount = np.zeros(capacity, np.float32)  # gamma^n, or 0 where the episode terminated within n
        self.boot = np.zeros(capacity, np.int64)  # slot offset of the bootstrap observation
        self.start = np.full(capacity, -1, np.int64)  # first slot of the episode; -1 empty
        self.end = np.zeros(capacity, np.int64)  # last slot (final observation) of the episode
        self.state = np.zeros((capacity, *state_shape), np.float32) if state_shape else None
        self.position = 0
        self.filled = 0  # slots [0, filled) have been written at least once
        self.transitions = 0

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, terminated: bool, states: np.ndarray | None = None,
            teacher_actions: np.ndarray | None = None) -> None:
        """obs: (T + 1, ...) observations; actions, rewards, teacher_actions: (T,) (rewards
        already shaped)."""
        length = len(obs)
        if length > self.capacity:
            raise ValueError(f"an episode of {length} observations does not fit a replay of {self.capacity}")
        if self.position + length > self.capacity:
            self._evict(self.position, self.capacity)
            self.position = 0
        lo, hi = self.position, self.position + length
        self._evict(lo, hi)
        moves = length - 1
        returns, discounts, boots = nstep_targets(rewards, terminated, self.gamma, self.n_step)
        self.obs[lo:hi] = obs
        self.action[lo : hi - 1] = actions
        self.teacher_action[lo:hi] = -1
        if teacher_actions is not None:
            self.teacher_action[lo : hi - 1] = teacher_actions
        self.ret[lo : hi - 1], self.discount[lo : hi - 1], self.boot[lo : hi - 1] = returns, discounts, boots
        self.end[lo:hi] = hi - 1
        if self.state is not None:
            self.state[lo:hi] = states
        self.start[lo:hi] = lo  # last: a Ctrl-C checkpoint taken mid-add sees the slots as empty
        self.transitions += moves
        self.position = hi
        self.filled = max(self.filled, hi)

    def state_dict(self) -> dict:
        """The stored episodes, for a checkpoint: the slots written so far, as tensors that share
        the arrays' memory (torch.save writes tensors about 10 x faster than numpy arrays)."""
        arrays = {name: torch.from_numpy(getattr(self, name)[: self.filled]) for name in self.SLOT_ARRAYS if getattr(self, name) is not None}
        counts = {name: int(getattr(self, name)) for name in ("capacity", "position", "filled", "transitions")}
        return {**counts, **arrays}

    def load_state_dict(self, saved: dict) -> None:
        shapes = {name: tuple(saved[name].shape[1:]) if name in saved else None for name in self.SLOT_ARRAYS}
        expected = {name: getattr(self, name).shape[1:] if getattr(self, name) is not None else None for name in self.SLOT_ARRAYS}
        if saved["capacity"] != self.capacity or shapes != expected:
            raise ValueError(f"the checkpoint's replay (capacity {saved['capacity']}, slots {shapes}) does not fit this run's "
                             f"(capacity {self.capacity}, slots {expected})")
        filled = saved["filled"]
        for name in self.SLOT_ARRAYS:
            if expected[name] is not None:
                getattr(self, name)[:filled] = saved[name].numpy()
        self.position, self.filled, self.transitions = saved["position"], filled, saved["transitions"]

    def _evict(self, lo: int, hi: int) -> None:
        """Drops every episode overlapping slots [lo, hi)."""
        while lo < hi:
            if self.start[lo] < 0:
                lo += 1
                continue
            first, last = self.start[lo], self.end[lo]
            self.transitions -= last - first
            self.start[first : last + 1] = -1
            lo = last + 1

    def sample(self, batch: int, trace: int, burn_in: int) -> dict:
        """`batch` windows of burn_in + trace + n_step slots within one episode each; loss on the
        `trace` moves after the burn-in, bootstrap observations up to n_step further."""
        starts = self._sample_move_slots(batch)
        first = np.maximum(self.start[starts], starts - burn_in)
        width = burn_in + trace + self.n_step
        idx = first[:, None] + np.arange(width)[None, :]
        end = self.end[starts][:, None]
        inside = idx <= end
        idx = np.minimum(idx, end)
        offset = (starts - first)[:, None]
        steps = np.arange(width)[None, :]
        loss_mask = (steps >= offset) & (steps < offset + trace) & (idx < end) & inside
        return {
            "obs": self.obs[idx] * inside[..., None, None, None],
            "action": self.action[idx],
            "teacher_action": self.teacher_action[idx],
            "ret": self.ret[idx],
            "discount": self.discount[idx],
            "boot": np.minimum(steps + self.boot[idx], width - 1),
            "mask": loss_mask,
            "state": self.state[first] if self.state is not None else None,
        }

    def _sample_move_slots(self, batch: int) -> np.ndarray:
        """Uniform over stored moves (slots that are not an episode's final observation)."""
        out = np.empty(batch, np.int64)
        filled = 0
        while filled < batch:
            candidates = self.rng.integers(0, self.capacity, size=2 * batch)
            ok = candidates[(self.start[candidates] >= 0) & (candidates < self.end[candidates])]
            take = min(len(ok), batch - filled)
            out[filled : filled + take] = ok[:take]
            filled += take
        return out


def nstep_targets(rewards: np.ndarray, terminated: bool, gamma: float, n: int):
    """For each move k of an episode: the n-step return sum_i gamma^i r_{k+i} (cut at the end),
    the bootstrap discount (gamma^n', or 0 if the episode terminated within it: a timeout keeps
    its bootstrap) and the offset n' of the bootstrap observation."""
    moves = len(rewards)
    returns = np.zeros(moves, np.float64)
    discounts = np.zeros(moves, np.float64)
    boots = np.zeros(moves, np.int64)
    for k in range(moves):
        horizon = min(n, moves - k)
        returns[k] = sum(gamma**i * rewards[k + i] for i in range(horizon))
        boots[k] = horizon
        ends_in_terminal = terminated and k + horizon == moves
        discounts[k] = 0.0 if ends_in_terminal else gamma**horizon
    return returns, discounts, boots


# --------------------------------------------------------------------------- update
def q_loss(online: DRQN, target: DRQN, batch: dict, cfg: TrainConfig, device) -> torch.Tensor:
    """Double DQN on sequences: y = R^(n) + discount * Q_target(s', argmax_a Q_online(s', a));
    with a teacher, plus DQfD's large-margin loss max_a [Q(s, a) + margin * (a != a_T)] - Q(s, a_T)
    over the legal moves (Hester et al. 2018), its max softened at cfg.teacher_temperature."""
    obs = torch.as_tensor(batch["obs"], device=device)
    state = None
    if batch["state"] is not None:
        s = torch.as_tensor(batch["state"], device=device)  # (B, 2, layers, hidden)
        state = (s[:, 0].transpose(0, 1).contiguous(), s[:, 1].transpose(0, 1).contiguous())
    planes = online.encode(obs.flatten(0, 1))
    q, _ = online.q_from_planes(planes, obs.shape[0], state)
    legal = online.legal_actions(obs.flatten(0, 1)).view(q.shape) if cfg.mask_illegal else torch.ones_like(q, dtype=torch.bool)
    with torch.no_grad():
        q_target, _ = target.q_from_planes(planes, obs.shape[0], state)
        choice = q.detach().masked_fill(~legal, -math.inf)
        next_values = q_target.gather(-1, choice.argmax(-1, keepdim=True)).squeeze(-1)
        boot = torch.as_tensor(batch["boot"], device=device)
        y = torch.as_tensor(batch["ret"], device=device) + torch.as_tensor(batch["discount"], device=device) * next_values.gather(1, boot)
    taken = q.gather(-1, torch.as_tensor(batch["action"], device=device).unsqueeze(-1)).squeeze(-1)
    mask = torch.as_tensor(batch["mask"], device=device, dtype=torch.float32)
    error = F.huber_loss(taken, y, reduction="none") if cfg.loss == "huber" else (taken - y) ** 2
    loss = (error * mask).sum() / mask.sum().clamp(min=1.0)
    if cfg.teacher != "none" and cfg.teacher_weight > 0:
        teacher = torch.as_tensor(batch["teacher_action"], device=device)
        # Steps without a label (burn-in, padding past an episode's end) add nothing.
        labelled = mask * (teacher >= 0)
        margin = large_margin(q, teacher.clamp(min=0), cfg.teacher_margin, legal, cfg.teacher_temperature)
        loss = loss + cfg.teacher_weight * (margin * labelled).sum() / labelled.sum().clamp(min=1.0)
    return loss


def large_margin(q: torch.Tensor, labels: torch.Tensor, margin: float, legal: torch.Tensor, temperature: float = 0.0) -> torch.Tensor:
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


# --------------------------------------------------------------------------- teacher
class Teacher:
    """One baseline searcher per environment of a VecEnv, following whatever moves are made:
    start(...) when episodes begin, then moves() once per observation."""

    def __init__(self, name: str, envs: VecEnv):
        self.envs = [envs.env(i) for i in range(envs.num_envs)]
        self.policies = [make_policy(name) for _ in self.envs]
        self.actions = np.zeros(len(self.envs), np.int64)

    def start(self, indices) -> None:
        for i in indices:
            env = self.envs[i]
            self.policies[i].begin_episode(env, policy_seed(env.episode_seed))

    def moves(self) -> np.ndarray:
        for i, (policy, env) in enumerate(zip(self.policies, self.envs)):
            self.actions[i] = policy.act(env)
        return self.actions


# --------------------------------------------------------------------------- policy for evaluation
class TorchPolicy:
    """Greedy recurrent policy over a batch: reset(batch), then act(obs) once per step."""

    def __init__(self, model: DRQN, device="cpu", threads: int | None = 1):
        # One thread: on a 2-core machine a second one mostly waits for the busy core.
        if threads is not None:
            torch.set_num_threads(threads)
        self.model, self.device = model.eval(), torch.device(device)
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        self.h, self.c = self.model.initial_state(batch, self.device)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            q, self.h, self.c = self.model.step(torch.tensor(obs, device=self.device), self.h, self.c)
        return q.cpu().numpy()

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.q_values(obs).argmax(axis=1)


def save_policy(path: Path, model: DRQN, cfg: TrainConfig, env: EnvConfig, validation: dict) -> None:
    payload = {
        "format": "plumeseek-policy-v1",
        "plumeseek_version": plumeseek.__version__,
        "network_config": model.config.to_dict(),
        "state_dict": model.state_dict(),
        "env_config": env.to_dict(),
        "train_config": dataclasses.asdict(cfg),
        "validation": validation,
    }
    atomic_save(payload, path)


def load_policy_file(path: str | os.PathLike) -> tuple[DRQN, dict]:
    """A policy.pt written by training: the model (eval mode) and its metadata."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as error:  # truncated or not a torch file
        raise ValueError(f"{os.fspath(path)!r} is not a readable plumeseek policy file: {error}") from None
    if not isinstance(payload, dict) or payload.get("format") != "plumeseek-policy-v1":
        raise ValueError(f"{os.fspath(path)!r} is not a plumeseek policy file (no 'plumeseek-policy-v1' format tag)")
    model = DRQN(NetworkConfig(**payload["network_config"]))
    model.load_state_dict(payload["state_dict"])
    return model.eval(), payload


def atomic_save(obj, path: Path) -> None:
    tmp = Path(f"{path}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


# --------------------------------------------------------------------------- run directory
METRIC_FIELDS = ("episode", "env_steps", "updates", "wall_seconds", "steps", "reward", "success", "epsilon", "loss", "updates_per_s")
EVAL_FIELDS = ("episode", "env_steps", "updates", "wall_seconds", "success_rate", "steps_mean", "reward_mean")


class RunDirectory:
    def __init__(self, path: Path):
        self.path = path

    def file(self, name: str) -> Path:
        return self.path / name

    def create(self, cfg: TrainConfig, env: EnvConfig, network: NetworkConfig) -> None:
        if self.path.exists() and any(self.path.iterdir()):
            raise ValueError(f"output directory {str(self.path)!r} already holds files (a different run?): choose another --out, or --resume it")
        self.path.mkdir(parents=True, exist_ok=True)
        description = {"train": dataclasses.asdict(cfg), "env": env.to_dict(), "network": network.to_dict(), "plumeseek_version": plumeseek.__version__}
        self.file("config.json").write_text(json.dumps(description, indent=2) + "\n")
        for name, fields in (("metrics.csv", METRIC_FIELDS), ("validation.csv", EVAL_FIELDS)):
            with open(self.file(name), "w", newline="") as f:
                csv.writer(f).writerow(fields)

    def load_config(self) -> TrainConfig:
        path = self.file("config.json")
        if not path.exists():
            raise ValueError(f"--resume {str(self.path)!r}: no config.json there (not a plumeseek run directory)")
        train = json.loads(path.read_text())["train"]
        return preset_config(train.pop("preset"), **{k: v for k, v in train.items()})

    def truncate_csv(self, name: str, keep_episodes: int) -> None:
        """Drops rows written after the checkpoint (the part of the run a resume redoes)."""
        path = self.file(name)
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        kept = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) <= keep_episodes]
        with open(path, "w", newline="") as f:
            csv.writer(f).writerows(kept)

    def append(self, name: str, rows: list) -> None:
        with open(self.file(name), "a", newline="") as f:
            csv.writer(f).writerows(rows)


# --------------------------------------------------------------------------- training
@dataclass
class Counters:
    episodes: int = 0
    env_steps: int = 0
    updates: int = 0
    wall_seconds: float = 0.0
    resumes: int = 0
    best: dict = field(default_factory=dict)  # the validation check of the kept policy.pt
    first_target_met: dict = field(default_factory=dict)


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        return torch.device(name)
    except RuntimeError:
        raise ValueError(f"device must be 'auto', 'cpu' or 'cuda[:N]', got {name!r}") from None


def train(cfg: TrainConfig, out: str | os.PathLike, resume: bool = False, progress: bool = True) -> Path:
    """Trains until the budget (minutes, max_episodes, max_updates) runs out; returns the run dir."""
    cfg.validate()
    run = RunDirectory(Path(out))
    env_config = cfg.env_config()
    network = cfg.network(env_config)
    device = pick_device(cfg.device)
    torch.set_num_threads(cfg.threads)

    online = DRQN(network).to(device)
    target = DRQN(network).to(device)
    optimizer = torch.optim.Adam(online.parameters(), lr=cfg.lr)
    counters = Counters()
    np_rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    random.seed(cfg.seed)

    if resume:
        checkpoint = load_checkpoint(run, network)
        online.load_state_dict(checkpoint["online"])
        target.load_state_dict(checkpoint["target"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        counters = Counters(**checkpoint["counters"])
        counters.resumes += 1
        np_rng.bit_generator.state = checkpoint["numpy_rng"]
        torch.set_rng_state(checkpoint["torch_rng"])
        random.setstate(checkpoint["python_rng"])
        run.truncate_csv("metrics.csv", counters.episodes)
        run.truncate_csv("validation.csv", counters.episodes)
    else:
        run.create(cfg, env_config, network)
        target.load_state_dict(online.state_dict())

    stored = cfg.sequence_state == "stored"
    state_shape = (2, network.lstm_layers, network.lstm_hidden) if stored else None
    replay = EpisodeReplay(cfg.replay_size, env_config.obs_shape, cfg.gamma, cfg.n_step, state_shape, np_rng)
    if resume and "replay" in checkpoint:  # older checkpoints hold no replay: it refills
        replay.load_state_dict(checkpoint["replay"])
    # A resumed run plays fresh training episodes: the env seed moves on with each resume.
    envs = VecEnv(env_config, cfg.num_envs, seed=plumeseek.train_episode_seed(cfg.seed, 0, counters.resumes), stream="train", track_distances=cfg.shaping > 0)
    envs.reset()
    n, horizon = cfg.num_envs, env_config.episode_length
    teacher = Teacher(cfg.teacher, envs) if cfg.teacher != "none" else None
    if teacher is not None:
        teacher.start(range(n))
    ep_teacher = np.zeros((n, horizon), np.int64)
    ep_obs = np.zeros((n, horizon + 1, *env_config.obs_shape), np.float32)
    ep_act = np.zeros((n, horizon), np.int64)
    ep_rew = np.zeros((n, horizon), np.float32)
    ep_state = np.zeros((n, horizon + 1, *state_shape), np.float32) if stored else None
    ep_len = np.zeros(n, np.int64)
    ep_return = np.zeros(n, np.float64)
    h, c = online.initial_state(n, device)
    rows = np.arange(n)

    started = time.perf_counter() - counters.wall_seconds
    last_checkpoint = last_eval = time.perf_counter()
    update_debt, recent_loss, metric_rows = 0.0, math.nan, []
    recent_success: list[float] = []
    rate_window = (time.perf_counter(), counters.updates)
    updates_per_s = 0.0
    bar = make_progress(cfg, counters, progress)
    from torch.utils.tensorboard import SummaryWriter

    board = SummaryWriter(str(run.file("tensorboard")))  # the same numbers as the CSV files, for TensorBoard

    def budget_left() -> bool:
        if time.perf_counter() - started >= cfg.minutes * 60:
            return False
        if cfg.max_episodes and counters.episodes >= cfg.max_episodes:
            return False
        return not (cfg.max_updates and counters.updates >= cfg.max_updates)

    def checkpoint_now() -> None:
        counters.wall_seconds = time.perf_counter() - started
        atomic_save(
            {
                "network_config": network.to_dict(), "online": online.state_dict(), "target": target.state_dict(),
                "optimizer": optimizer.state_dict(), "replay": replay.state_dict(), "counters": dataclasses.asdict(counters),
                "numpy_rng": np_rng.bit_generator.state, "torch_rng": torch.get_rng_state(), "python_rng": random.getstate(),
            },
            run.file(CHECKPOINT),
        )

    def validate_now() -> None:
        result = evaluate(TorchPolicy(online, device, threads=None), env_config, episodes=cfg.eval_episodes, seed=cfg.seed, stream="validation")
        online.train()
        summary = {"success_rate": result.success_rate, "steps_mean": result.steps_mean, "reward_mean": result.reward_mean,
                   "episode": counters.episodes, "env_steps": counters.env_steps, "updates": counters.updates,
                   "wall_seconds": time.perf_counter() - started}
        run.append("validation.csv", [[summary[k] for k in EVAL_FIELDS]])
        for key in ("success_rate", "steps_mean", "reward_mean"):
            board.add_scalar(f"validation/{key}", summary[key], counters.env_steps)
        # Kept by the paper's mean return (Table II): Q-learning's own objective, which weighs success
        # and path length together (a timeout, -59.5, against a find in 13 steps, +14, weighs as 147 steps).
        # Ranking by success first kept a lucky 100 % check of 300 episodes: on 1000 others it took
        # 0.6 more steps than the run's final network at the same success (docs/results.md).
        best = counters.best
        if not best or summary["reward_mean"] > best["reward_mean"]:
            counters.best = summary
            save_policy(run.file("policy.pt"), online, cfg, env_config, summary)
        target_rate = paper_tables()["table_IV_success_percent"]["drqn"][cfg.config] / 100
        if not counters.first_target_met and summary["success_rate"] >= target_rate:
            counters.first_target_met = summary
        if bar is not None:
            bar.write(f"validation: success {100 * summary['success_rate']:.1f}%  steps {summary['steps_mean']:.1f}  "
                      f"(episode {counters.episodes}, {summary['wall_seconds'] / 60:.1f} min)")

    online.train()
    try:
        while budget_left():
            obs = envs.obs
            epsilon = epsilon_at(cfg, counters.episodes)
            obs_t = torch.tensor(obs, device=device)
            if stored:
                ep_state[rows, ep_len, 0] = h.transpose(0, 1).cpu().numpy()
                ep_state[rows, ep_len, 1] = c.transpose(0, 1).cpu().numpy()
            with torch.inference_mode():
                q, (h, c) = online(obs_t.unsqueeze(1), (h, c))
                greedy = q.squeeze(1).argmax(1)
                legal = online.legal_actions(obs_t) if cfg.mask_illegal else torch.ones((n, 4), dtype=torch.bool, device=device)
                explore = torch.multinomial(legal.float(), 1).squeeze(1)
            pick_random = torch.as_tensor(np_rng.random(n) < epsilon, device=device)
            actions = torch.where(pick_random, explore, greedy).cpu().numpy().astype(np.int64)
            if teacher is not None:
                teacher_moves = teacher.moves()
                ep_teacher[rows, ep_len] = teacher_moves
                if counters.episodes < cfg.warmup_episodes:
                    actions = teacher_moves.copy()  # the warm-up is demonstrations, not random moves
            ep_obs[rows, ep_len] = obs
            ep_act[rows, ep_len] = actions
            before = envs.distances.copy() if cfg.shaping > 0 else None
            envs.step(actions)
            rewards = envs.rewards.astype(np.float64)
            done = envs.terminated | envs.truncated
            shaped = rewards.copy()
            if before is not None:
                # Potential-based shaping (Ng et al. 1999): Phi(s) = -shaping * distance; Phi = 0 once terminated.
                after = np.where(envs.terminated, 0.0, -cfg.shaping * envs.step_distances)
                shaped += cfg.gamma * after + cfg.shaping * before
            ep_rew[rows, ep_len] = shaped
            ep_return += rewards
            ep_len += 1
            counters.env_steps += n
            ended = np.flatnonzero(done)
            for i in ended:
                length = ep_len[i]
                ep_obs[i, length] = envs.final_obs[i]
                replay.add(ep_obs[i, : length + 1], ep_act[i, :length], ep_rew[i, :length], bool(envs.terminated[i]),
                           ep_state[i, : length + 1] if stored else None, ep_teacher[i, :length] if teacher is not None else None)
                counters.episodes += 1
                success = bool(envs.success[i])
                recent_success = (recent_success + [float(success)])[-200:]
                metric_rows.append([counters.episodes, counters.env_steps, counters.updates, round(time.perf_counter() - started, 2),
                                    int(length), round(float(ep_return[i]), 2), int(success), round(epsilon, 5),
                                    round(recent_loss, 5) if math.isfinite(recent_loss) else "", round(updates_per_s, 2)])
                for key, value in (("reward", ep_return[i]), ("steps", length), ("success", success), ("epsilon", epsilon)):
                    board.add_scalar(f"episode/{key}", value, counters.episodes)
                ep_len[i] = 0
                ep_return[i] = 0.0
                if cfg.target_update_episodes and counters.episodes % cfg.target_update_episodes == 0:
                    target.load_state_dict(online.state_dict())
            if len(ended):
                if teacher is not None:
                    teacher.start(ended)
                with torch.inference_mode():  # a new episode starts from the zero state
                    h[:, ended] = 0.0
                    c[:, ended] = 0.0
            if replay.transitions >= cfg.learning_starts:
                update_debt += cfg.replay_ratio * n
                while update_debt >= 1.0:
                    update_debt -= 1.0
                    loss = q_loss(online, target, replay.sample(cfg.batch_size, cfg.trace, cfg.burn_in), cfg, device)
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    if cfg.grad_clip > 0:
                        torch.nn.utils.clip_grad_norm_(online.parameters(), cfg.grad_clip)
                    optimizer.step()
                    counters.updates += 1
                    recent_loss = loss.item()
                    if counters.updates % 100 == 0:
                        board.add_scalar("train/loss", recent_loss, counters.updates)
                        board.add_scalar("train/updates_per_s", updates_per_s, counters.updates)
                    if cfg.target_update_updates and counters.updates % cfg.target_update_updates == 0:
                        target.load_state_dict(online.state_dict())
            now = time.perf_counter()
            if now - rate_window[0] >= 5.0:
                updates_per_s = (counters.updates - rate_window[1]) / (now - rate_window[0])
                rate_window = (now, counters.updates)
            if now - last_eval >= cfg.eval_seconds and counters.updates > 0:
                validate_now()
                last_eval = time.perf_counter()
            if now - last_checkpoint >= cfg.checkpoint_seconds or len(metric_rows) >= 5000:
                run.append("metrics.csv", metric_rows)
                metric_rows = []
                checkpoint_now()
                last_checkpoint = time.perf_counter()
            if bar is not None:
                elapsed = min(int(time.perf_counter() - started), bar.total)
                if elapsed > bar.n:  # tqdm redraws at most every mininterval seconds
                    bar.set_postfix(episodes=counters.episodes, eps=f"{epsilon:.3f}",
                                    success=f"{100 * np.mean(recent_success or [0]):.0f}%", upd_s=f"{updates_per_s:.0f}", refresh=False)
                    bar.update(elapsed - bar.n)
    except KeyboardInterrupt:
        run.append("metrics.csv", metric_rows)
        metric_rows = []
        checkpoint_now()  # Ctrl-C loses nothing: resume from exactly here
        print(f"\ninterrupted: continue with  plumeseek train --resume {run.path}")
        raise
    finally:
        run.append("metrics.csv", metric_rows)
        board.flush()
        if bar is not None:
            bar.close()
    validate_now()
    board.close()
    checkpoint_now()
    (run.file("summary.json")).write_text(json.dumps({"counters": dataclasses.asdict(counters), "config": dataclasses.asdict(cfg)}, indent=2) + "\n")
    plot_training_curves(run.path)
    return run.path


def load_checkpoint(run: RunDirectory, network: NetworkConfig) -> dict:
    path = run.file(CHECKPOINT)
    if not run.path.is_dir():
        raise ValueError(f"--resume {str(run.path)!r}: no such run directory")
    if not path.exists():
        raise ValueError(f"--resume {str(run.path)!r}: no {CHECKPOINT} there yet (the run stopped before its first checkpoint)")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as error:
        raise ValueError(f"--resume: {str(path)!r} is truncated or unreadable ({error})") from None
    if checkpoint.get("network_config") != network.to_dict():
        raise ValueError(f"--resume: {str(path)!r} holds a network of another shape ({checkpoint.get('network_config')}), not {network.to_dict()}")
    return checkpoint


def make_progress(cfg: TrainConfig, counters: Counters, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=int(cfg.minutes * 60), initial=int(counters.wall_seconds), unit="s", desc=f"train {cfg.config}",
                dynamic_ncols=True, mininterval=1.0)


def plot_training_curves(run_dir: str | os.PathLike) -> Path:
    """training_curves.png: rolling-average reward and steps per episode (the paper's Fig. 4)
    and the validation success rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    metrics = np.genfromtxt(run_dir / "metrics.csv", delimiter=",", names=True)
    validation = np.genfromtxt(run_dir / "validation.csv", delimiter=",", names=True)
    metrics, validation = np.atleast_1d(metrics), np.atleast_1d(validation)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    if metrics.size:
        window = max(1, min(1000, metrics.size // 10))
        kernel = np.ones(window) / window
        episodes = metrics["episode"][window - 1 :]
        for ax, key, label in ((axes[0], "reward", "reward per episode"), (axes[1], "steps", "steps per episode")):
            ax.plot(episodes, np.convolve(metrics[key], kernel, mode="valid"), color="C0", label=f"{window}-episode rolling mean")
            ax.set_xlabel("training episode")
            ax.set_ylabel(label)
            ax.legend(loc="best")
            ax.grid(alpha=0.3)
    if validation.size:
        axes[2].plot(validation["wall_seconds"] / 60, 100 * validation["success_rate"], "o-", color="C2")
    axes[2].set_xlabel("training wall clock (minutes)")
    axes[2].set_ylabel("validation success (%)")
    axes[2].set_ylim(0, 101)
    axes[2].grid(alpha=0.3)
    config = json.loads((run_dir / "config.json").read_text())["train"]["config"]
    fig.suptitle(f"DRQN training on {config}: reward, steps (paper's Fig. 4) and held-out success")
    fig.tight_layout()
    path = run_dir / "training_curves.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path

