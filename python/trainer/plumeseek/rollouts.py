"""What the training envs are playing: each env's episode in progress, kept until it ends and
goes to the replay, and the teacher that labels every step with its move. Both can be put back
exactly after a restart, so a resumed run plays on as if it had never stopped."""

from __future__ import annotations

import numpy as np
import torch

from plumeseek._core import VecEnv, make_policy, policy_seed
from plumeseek.replay import TARGET_INPUT_ARRAYS
from plumeseek.torch_files import Fields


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

    def state_dict(self, envs: VecEnv) -> dict:
        """For a checkpoint: the buffers (as tensors sharing their memory: torch.save writes them at
        once), and which episode each env is playing."""
        arrays = {name: torch.from_numpy(getattr(self, name)) for name in self.ARRAYS if getattr(self, name) is not None}
        return {
            **arrays,
            "episodes_started": torch.from_numpy(envs.episodes_started.astype(np.int64)),
            "current_obs": torch.from_numpy(np.array(envs.obs)),
        }

    def check_state(self, saved: Fields, actions: int, env_obs_shape: tuple) -> None:
        """Refuses a checkpoint's episodes in progress that do not fit these buffers (and the
        envs' observations of env_obs_shape), or whose lengths or moves could not have been played."""
        n, horizon = self.actions.shape
        arrays = saved.buffers({name: getattr(self, name) for name in self.ARRAYS}, "this run's episodes in progress")
        saved.tensor("current_obs", (n, *env_obs_shape), torch.float32)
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

    def restore(self, saved: dict, envs: VecEnv, teacher: Teacher | None) -> None:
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
        if not np.array_equal(np.asarray(envs.obs), saved["current_obs"].numpy()):
            raise ValueError(
                "the checkpoint's episodes in progress do not replay to the saved observations "
                "(was it written by another version of the simulator?)"
            )
