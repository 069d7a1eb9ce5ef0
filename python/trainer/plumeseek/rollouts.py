"""What the training envs are playing: the worlds they play on, each env's episode in progress,
kept until it ends and goes to the replay, and the teacher that labels every step with its move.
All can be put back exactly after a restart, so a resumed run plays on as if it had never stopped."""

from __future__ import annotations

import numpy as np
import torch

from plumeseek._core import EnvConfig, VecEnv, make_policy, policy_seed, train_episode_seed
from plumeseek.replay import TARGET_INPUT_ARRAYS
from plumeseek.torch_files import Fields
from plumeseek_runtime.revisits import RevisitRule


class WorldMixture:
    """The training envs on one or more worlds: a VecEnv per world, its envs numbered after the
    previous world's, stepped as one batch (their per-env arrays joined in that order). Each
    world keeps its own grid, so `obs` is a list: one (envs, C, H, W) array per world."""

    def __init__(self, configs: list[EnvConfig], counts: list[int], seed: int, **options):
        # The first world's episodes are those of a one-world run of the same seed.
        self.groups = [
            VecEnv(config, count, seed=seed if g == 0 else train_episode_seed(seed, g, 0), **options)
            for g, (config, count) in enumerate(zip(configs, counts))
        ]
        bounds = np.cumsum([0, *counts])
        self.slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.num_envs = int(bounds[-1])
        self._where = [(g, j) for g, count in enumerate(counts) for j in range(count)]

    def _joined(self, name: str) -> np.ndarray:
        arrays = [getattr(group, name) for group in self.groups]
        return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)

    @property
    def obs(self) -> list[np.ndarray]:
        return [group.obs for group in self.groups]

    rewards = property(lambda self: self._joined("rewards"))
    terminated = property(lambda self: self._joined("terminated"))
    truncated = property(lambda self: self._joined("truncated"))
    success = property(lambda self: self._joined("success"))
    distances = property(lambda self: self._joined("distances"))
    step_distances = property(lambda self: self._joined("step_distances"))
    episodes_started = property(lambda self: self._joined("episodes_started"))

    def reset(self) -> None:
        for group in self.groups:
            group.reset()

    def step(self, actions: np.ndarray) -> None:
        for group, rows in zip(self.groups, self.slices):
            group.step(actions[rows])

    def env(self, index: int):
        g, j = self._where[index]
        return self.groups[g].env(j)

    def final_obs(self, index: int) -> np.ndarray:
        """The last observation of env `index`'s episode that just ended, (C, H, W) on its world's grid."""
        g, j = self._where[index]
        return self.groups[g].final_obs[j]

    def episode_seed_of(self, index: int, episode: int) -> int:
        g, j = self._where[index]
        return self.groups[g].episode_seed_of(j, episode)

    def resume(self, episodes_started: np.ndarray) -> None:
        for group, rows in zip(self.groups, self.slices):
            group.resume(episodes_started[rows])

    def local(self, indices) -> list[np.ndarray]:
        """Env indices of the batch as each world's own."""
        indices = np.asarray(indices, np.int64)
        return [indices[(indices >= rows.start) & (indices < rows.stop)] - rows.start for rows in self.slices]

    def obs_shapes(self) -> list[tuple]:
        """Each world's (envs, C, H, W)."""
        return [(group.num_envs, *group.config.obs_shape) for group in self.groups]

    def joined_state(self, arrays: list[np.ndarray]):
        """Per-world arrays for a checkpoint: one world's as a tensor (the format of one-world
        runs), several as a list (read back by Fields.tensors)."""
        tensors = [torch.from_numpy(np.ascontiguousarray(a)) for a in arrays]
        return tensors[0] if len(tensors) == 1 else tensors

    @staticmethod
    def split_state(saved) -> list[np.ndarray]:
        """joined_state's tensor or list read back as one numpy array per world."""
        return [tensor.numpy() for tensor in (saved if isinstance(saved, list) else [saved])]


class RevisitRules:
    """The revisit rule of the training robots: one RevisitRule per world, since it counts
    visits on its world's grid."""

    def __init__(self, penalty: float, escape_visits: int, trajectory: str, envs: WorldMixture):
        self.envs, self.greedy = envs, penalty == 0.0 and escape_visits == 0
        self.rules = [RevisitRule(penalty, trajectory, escape_visits) for _ in envs.groups]
        for rule, group in zip(self.rules, envs.groups):
            rule.reset(group.num_envs, group.config.height, group.config.width)

    def visit(self, obs: list[np.ndarray]) -> None:
        for rule, world_obs in zip(self.rules, obs):
            rule.visit(world_obs)

    def actions(self, q: np.ndarray) -> np.ndarray:
        return np.concatenate([rule.actions(q[rows]) for rule, rows in zip(self.rules, self.envs.slices)])

    def restart(self, ended) -> None:
        for rule, robots in zip(self.rules, self.envs.local(ended)):
            if robots.size:
                rule.restart(robots)

    def state(self):
        return self.envs.joined_state([rule.visits.copy() for rule in self.rules])

    def visits_shapes(self) -> list[tuple]:
        return [rule.visits.shape for rule in self.rules]

    def load(self, visits: list[np.ndarray] | None) -> None:
        """The counts of a checkpoint (None: one from before they were saved, greedy, no counts)."""
        for g, rule in enumerate(self.rules):
            rule.visits[:] = 0 if visits is None else visits[g]


class Teacher:
    """One baseline searcher per training env, following whatever moves are made: start(...)
    when episodes begin, then moves() once per observation."""

    def __init__(self, name: str, envs: WorldMixture | VecEnv):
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


class EpisodesInProgress:
    """Per env of a VecEnv, the current episode so far: observations s_0 .. s_t, moves, shaped
    rewards, the teacher's labels, the LSTM state before each observation, and the raw return."""

    ARRAYS = ("obs", "actions", "rewards", "teacher_actions", "states", "length", "returns", *TARGET_INPUT_ARRAYS)

    def __init__(self, num_envs: int, horizon: int, obs_shape: tuple, state_shape: tuple | None, target_inputs: bool = False):
        n = num_envs
        self.obs = np.zeros((n, horizon + 1, *obs_shape), np.float32)
        self.actions = np.zeros((n, horizon), np.int64)
        self.rewards = np.zeros((n, horizon), np.float32)
        self.teacher_actions = np.zeros((n, horizon), np.int64)
        self.states = np.zeros((n, horizon + 1, *state_shape), np.float32) if state_shape else None
        cells = obs_shape[1] * obs_shape[2]
        self.lam = (
            np.zeros((n, horizon, cells), np.float32) if target_inputs else None
        )  # the expected target's, as in EpisodeReplay
        self.expected_reward = np.zeros((n, horizon), np.float32) if target_inputs else None
        self.next_cell = np.zeros((n, horizon), np.int64) if target_inputs else None
        self.length = np.zeros(n, np.int64)
        self.returns = np.zeros(n, np.float64)
        self.rows = np.arange(n)

    def state_dict(self, envs: WorldMixture) -> dict:
        """For a checkpoint: the buffers (as tensors sharing their memory: torch.save writes them at
        once), and which episode each env is playing."""
        arrays = {name: torch.from_numpy(getattr(self, name)) for name in self.ARRAYS if getattr(self, name) is not None}
        return {
            **arrays,
            "episodes_started": torch.from_numpy(envs.episodes_started.astype(np.int64)),
            "current_obs": envs.joined_state([np.array(obs) for obs in envs.obs]),
        }

    def check_state(self, saved: Fields, actions: int, obs_shapes: list[tuple]) -> None:
        """Refuses a checkpoint's episodes in progress that do not fit these buffers (and the
        envs' observations, (envs, C, H, W) per world), or whose lengths or moves could not have been played."""
        n, horizon = self.actions.shape
        arrays = saved.buffers({name: getattr(self, name) for name in self.ARRAYS}, "this run's episodes in progress")
        saved.tensors("current_obs", obs_shapes, torch.float32)
        if (saved.tensor("episodes_started", (n,), torch.int64) < 1).any():
            raise saved.invalid("episodes_started", "must count at least the episode each env is playing (>= 1)")
        lengths = arrays["length"]
        if lengths.min() < 0 or lengths.max() >= horizon:
            raise saved.invalid("length", f"must hold lengths in 0..{horizon - 1}, got {lengths.tolist()}")
        played = np.arange(horizon)[None, :] < lengths[:, None]
        for name, low in (("actions", 0), ("teacher_actions", -1)):
            values = arrays[name][played]
            if values.size and (values.min() < low or values.max() >= actions):
                raise saved.invalid(name, f"must hold moves in {low}..{actions - 1} for the steps played")

    def restore(self, saved: dict, envs: WorldMixture, teacher: Teacher | None) -> None:
        """Puts every env (and its teacher) back into the episode it was playing at the
        checkpoint: the episode's seed, then its moves so far, the teacher shown every
        observation as in play. The replayed observations must be the saved ones."""
        for name in self.ARRAYS:
            if getattr(self, name) is not None:
                getattr(self, name)[...] = saved[name].numpy()
        started = saved["episodes_started"].numpy().astype(np.uint64)
        for i in range(envs.num_envs):
            env = envs.env(i)
            env.reset(envs.episode_seed_of(i, int(started[i]) - 1))
            if teacher is not None:
                teacher.start([i])
            for t in range(self.length[i]):
                if teacher is not None:
                    teacher.policies[i].act(env)
                env.step(int(self.actions[i, t]))
        envs.resume(started)
        current = envs.split_state(saved["current_obs"])
        if not all(np.array_equal(np.asarray(obs), kept) for obs, kept in zip(envs.obs, current)):
            raise ValueError(
                "the checkpoint's episodes in progress do not replay to the saved observations "
                "(was it written by another version of the simulator?)"
            )
