"""The trainer's episode replay: whole episodes in one ring of observation slots, sampled as
windows of consecutive steps for the recurrent update, with n-step returns computed once."""

from __future__ import annotations

import numpy as np
import torch

from plumeseek.torch_files import Fields


TARGET_INPUT_ARRAYS = ("lam", "expected_reward", "next_cell")


class EpisodeReplay:
    """Whole episodes in one ring of observation slots. An episode of T moves takes T + 1
    consecutive slots (its observations s_0 .. s_T); slot k < T also holds the move made there.
    n-step returns are computed once, when the episode arrives."""

    SLOT_ARRAYS = ("obs", "action", "teacher_action", "ret", "discount", "boot", "start", "end", "state", *TARGET_INPUT_ARRAYS)

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple,
        gamma: float,
        n_step: int,
        state_shape: tuple | None,
        rng: np.random.Generator,
        target_inputs: bool = False,
    ):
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
        # For the expected TD target (plumeseek.expected_target): per move, lambda at the new cell for
        # every candidate source, the belief's expected immediate reward and the new cell.
        cells = obs_shape[1] * obs_shape[2]
        self.lam = np.zeros((capacity, cells), np.float32) if target_inputs else None
        self.expected_reward = np.zeros(capacity, np.float32) if target_inputs else None
        self.next_cell = np.zeros(capacity, np.int64) if target_inputs else None
        self.position = 0
        self.filled = 0  # slots [0, filled) have been written at least once
        self.transitions = 0

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: bool,
        states: np.ndarray | None = None,
        teacher_actions: np.ndarray | None = None,
        target_inputs: dict | None = None,
    ) -> None:
        """obs: (T + 1, ...) observations; actions, rewards, teacher_actions: (T,) (rewards
        already shaped); target_inputs: TARGET_INPUT_ARRAYS, (T, ...) each, when the replay keeps them."""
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
        if self.lam is not None:
            for name in TARGET_INPUT_ARRAYS:
                getattr(self, name)[lo : hi - 1] = target_inputs[name]
        self.start[lo:hi] = lo  # last: a Ctrl-C checkpoint taken mid-add sees the slots as empty
        self.transitions += moves
        self.position = hi
        self.filled = max(self.filled, hi)

    def state_dict(self) -> dict:
        """The stored episodes, for a checkpoint: the slots written so far, as tensors that share
        the arrays' memory (torch.save writes tensors about 10 x faster than numpy arrays)."""
        arrays = {
            name: torch.from_numpy(getattr(self, name)[: self.filled])
            for name in self.SLOT_ARRAYS
            if getattr(self, name) is not None
        }
        counts = {name: int(getattr(self, name)) for name in ("capacity", "position", "filled", "transitions")}
        return {**counts, **arrays}

    def load_state_dict(self, saved: dict) -> None:
        """A state_dict that check_state accepted."""
        filled = saved["filled"]
        for name in self.SLOT_ARRAYS:
            if getattr(self, name) is not None:
                getattr(self, name)[:filled] = saved[name].numpy()
        self.position, self.filled, self.transitions = saved["position"], filled, saved["transitions"]

    def check_state(self, saved: Fields, actions: int) -> None:
        """Refuses a checkpoint's replay that this run's could not have written: another capacity
        or slot shape, or slots whose episode bounds, moves or counts disagree (sampling reads them
        as indices)."""
        capacity = saved.integer("capacity")
        if capacity != self.capacity:
            raise saved.error("capacity", capacity, f"must be this run's replay_size {self.capacity}")
        filled = saved.integer("filled", 0, self.capacity)
        saved.integer("position", 0, self.capacity)
        transitions = saved.integer("transitions", 0, self.capacity)
        arrays = saved.buffers({name: getattr(self, name) for name in self.SLOT_ARRAYS}, "this run's replay", rows=filled)
        slots = np.arange(filled)
        start, end = arrays["start"], arrays["end"]
        used = start >= 0
        if not ((start[used] <= slots[used]) & (slots[used] <= end[used]) & (end[used] < filled)).all():
            raise saved.invalid("start", "and field 'replay.end' must bound every stored slot's episode within the filled slots")
        moves = used & (slots < end)
        if int(moves.sum()) != transitions:
            raise saved.error("transitions", transitions, f"must count the {int(moves.sum())} stored moves")
        bounds = {"action": (0, actions - 1), "teacher_action": (-1, actions - 1), "boot": (0, self.n_step)}
        if "next_cell" in arrays:
            bounds["next_cell"] = (0, self.lam.shape[1] - 1)
        for name, (low, high) in bounds.items():
            values = arrays[name][moves]
            if values.size and (values.min() < low or values.max() > high):
                raise saved.invalid(name, f"must hold values in {low}..{high} at every stored move")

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
            **{name: getattr(self, name)[idx] for name in TARGET_INPUT_ARRAYS if getattr(self, name) is not None},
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
