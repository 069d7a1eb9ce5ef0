"""The expected TD target (Loisy and Eloy, Proc. R. Soc. A 2022): a move's target is the
expectation over every reading the belief's plume model predicts at the new cell, instead of the
one reading the step drew.

For a move from cell x, with belief b (the posterior the observation there holds), to cell x':

    y = P_f r_success + (1 - P_f) r_on + shaping (E_b[d(x)] - gamma E_b[d(x'); not found])
        + gamma sum_k P(k, not found) max_a Q_target(o'_k, a)

P_f is the belief's mass within success_distance of x', r_on the step's reward if the search goes
on (the failure reward on the episode's last step), d the walking distance to the source (the
potential-based shaping's Phi = -shaping d, in expectation over the belief), and o'_k the next
observation had the reading at x' been k: the real next observation (its path, wind and walls do
not depend on the reading) with that reading and the posterior it leaves. The reading's
probability P(k, not found) = sum_s b(s) [s not near x'] Poisson(k; lambda_s(x')).

At acting time `ExpectedTargetInputs` records, per move, lambda_s(x') for every candidate source s and
the expected immediate reward; at update time `expected_targets` builds the o'_k and asks the
networks, from the LSTM state the sequence left at x.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from plumeseek._core import CHANNELS, EnvConfig, SourceBelief, VecEnv, bfs_distances
from plumeseek_runtime.belief import MOVES

READING = CHANNELS.index("reading")
BELIEF = CHANNELS.index("belief")
TAIL_MASS = 1e-5  # readings less likely than this (jointly with not finding the source) are left out
CRASHED = -1  # next_cell of a move into a wall or off the grid: the episode ends there


class ExpectedTargetInputs:
    """Per env of a VecEnv, the plume model the belief channel reasons with (reset at each episode's
    start, or at any step of it), and for the move each env is about to make: lambda at the new cell
    for every candidate source, the belief's expected immediate reward, and the new cell."""

    def __init__(self, envs: VecEnv, config: EnvConfig, gamma: float, shaping: float):
        self.envs = [envs.env(i) for i in range(envs.num_envs)]
        self.models = [SourceBelief() for _ in self.envs]
        self.config, self.gamma, self.shaping = config, gamma, shaping
        self.rows, self.cols = np.divmod(np.arange(config.height * config.width), config.width)

    def start(self, indices) -> None:
        for i in indices:
            self.models[i].reset(self.envs[i])

    def record(self, obs: np.ndarray, actions: np.ndarray) -> dict:
        """For the move actions[i] from the observation obs[i] of every env i: lam (N, cells),
        expected_reward (N,) and next_cell (N,), the replay's TARGET_INPUT_ARRAYS."""
        cfg = self.config
        n = len(self.envs)
        lam, expected_reward, next_cell = (
            np.zeros((n, cfg.height * cfg.width), np.float32),
            np.zeros(n, np.float32),
            np.zeros(n, np.int64),
        )
        for i, (env, model) in enumerate(zip(self.envs, self.models)):
            row, col = env.position
            dr, dc = MOVES[int(actions[i])]
            nrow, ncol = row + dr, col + dc
            walls = env.walls
            belief = obs[i, BELIEF].ravel().astype(np.float64)
            belief /= belief.sum()
            here = float(belief @ bfs_distances(walls, (row, col)).ravel())
            if not (0 <= nrow < cfg.height and 0 <= ncol < cfg.width) or walls[nrow, ncol]:
                lam[i], next_cell[i] = 0.0, CRASHED
                expected_reward[i] = cfg.reward_failure + self.shaping * here
                continue
            near = np.abs(self.rows - nrow) + np.abs(self.cols - ncol) <= cfg.success_distance
            found = float(belief[near].sum())
            there = float(np.where(near, 0.0, belief) @ bfs_distances(walls, (nrow, ncol)).ravel())
            going_on = cfg.reward_failure if env.steps + 1 >= cfg.episode_length else cfg.reward_step
            expected_reward[i] = (
                found * cfg.reward_success + (1.0 - found) * going_on + self.shaping * (here - self.gamma * there)
            )
            lam[i] = model.lambda_at(nrow, ncol).ravel()
            next_cell[i] = nrow * cfg.width + ncol
        return {"lam": lam, "expected_reward": expected_reward, "next_cell": next_cell}


def unrolled(net, planes: torch.Tensor, batch: int, state=None):
    """The network over a minibatch of sequences one step at a time: Q (B, T, 4) unmasked, and the
    LSTM state after every step, h and c (T, layers, B, hidden)."""
    x = net.features(planes)
    x = x.view(batch, x.shape[0] // batch, -1)
    outs, hs, cs = [], [], []
    for t in range(x.shape[1]):
        out, state = net.lstm(x[:, t : t + 1], state)
        outs.append(out)
        hs.append(state[0])
        cs.append(state[1])
    return net.head(torch.cat(outs, 1)), torch.stack(hs), torch.stack(cs)


def next_observations(obs: torch.Tensor, lam: torch.Tensor, next_cell: torch.Tensor, success_distance: int, width: int):
    """For N moves, from observations obs (N, C, H, W) to next_cell (N,), with lam (N, cells) the
    expected reading at next_cell for every candidate source: the readings k the belief predicts
    there, jointly with not finding the source, above TAIL_MASS.

    Returns per kept pair (M,) its move, its reading k and P(k, not found) (float64, the left-out
    tail shared out so that each move's pairs sum to P(not found)); the posterior each pair leaves
    (M, cells) float64; and P(not found) per move (N,)."""
    n, cells = lam.shape
    belief = obs[:, BELIEF].reshape(n, cells).double()
    belief = belief / belief.sum(1, keepdim=True)
    index = torch.arange(cells, device=obs.device)
    rows, cols = index // width, index % width
    nrow, ncol = (next_cell // width).unsqueeze(1), (next_cell % width).unsqueeze(1)
    near = (rows - nrow).abs() + (cols - ncol).abs() <= success_distance
    rest = belief.masked_fill(near, 0.0)
    going_on = rest.sum(1)
    lam = lam.double()
    top = float(torch.where(rest > 0, lam, torch.zeros_like(lam)).max()) if n else 0.0
    readings = torch.arange(int(top + 6.0 * math.sqrt(top) + 6.0) + 1, device=obs.device, dtype=torch.float64)
    log_pmf = (
        readings[None, :, None] * lam.clamp_min(1e-300).log()[:, None, :]
        - lam[:, None, :]
        - torch.lgamma(readings + 1.0)[None, :, None]
    )
    joint = rest[:, None, :] * log_pmf.exp()  # (N, K, cells): P(source s, reading k, not found)
    mass = joint.sum(2)
    move, k = torch.nonzero(mass > TAIL_MASS, as_tuple=True)
    kept = mass[move, k]
    # The readings left out hand their mass to the ones kept, so each move's total stays P(not found).
    total = torch.zeros(n, dtype=torch.float64, device=obs.device).index_add_(0, move, kept)
    kept = kept * going_on[move] / total[move]
    return move, k, kept, joint[move, k] / mass[move, k].unsqueeze(1), going_on


def expected_targets(
    online, target, obs: torch.Tensor, batch: dict, loss_steps: torch.Tensor, states, gamma: float, success_distance: int, device
) -> torch.Tensor:
    """The expected TD target of every loss step (B, T). obs: (B, T, C, H, W); loss_steps: (B, T)
    bool; states: the online and target networks' LSTM states after every step, from unrolled."""
    (h_on, c_on), (h_tg, c_tg) = states
    width = obs.shape[-1]
    b, t = torch.nonzero(loss_steps, as_tuple=True)
    lam = torch.as_tensor(batch["lam"], device=device)[b, t]
    next_cell = torch.as_tensor(batch["next_cell"], device=device)[b, t]
    y = torch.as_tensor(batch["expected_reward"], device=device)[b, t].double()
    goes_on = next_cell >= 0
    bb, tt = b[goes_on], t[goes_on]
    move, k, weight, posterior, _ = next_observations(obs[bb, tt], lam[goes_on], next_cell[goes_on], success_distance, width)
    if len(move):
        frames = obs[bb[move], tt[move] + 1].clone()
        cell = next_cell[goes_on][move]
        frames[:, READING].view(len(move), -1)[torch.arange(len(move), device=device), cell] = k.float()
        frames[:, BELIEF] = posterior.float().view_as(frames[:, BELIEF])
        planes = online.encode(frames)
        legal = (
            online.legal_actions(frames)
            if online.config.mask_illegal
            else torch.ones((len(move), 4), dtype=torch.bool, device=device)
        )

        def q_next(net, h, c):
            state = (h[tt[move], :, bb[move]].transpose(0, 1).contiguous(), c[tt[move], :, bb[move]].transpose(0, 1).contiguous())
            out, _ = net.lstm(net.features(planes).unsqueeze(1), state)
            return net.head(out.squeeze(1))

        choice = q_next(online, h_on, c_on).masked_fill(~legal, -math.inf).argmax(1, keepdim=True)
        values = q_next(target, h_tg, c_tg).gather(1, choice).squeeze(1)
        bootstrap = torch.zeros(len(bb), dtype=torch.float64, device=device).index_add_(0, move, weight * values.double())
        y[goes_on] += gamma * bootstrap
    out = torch.zeros(loss_steps.shape, dtype=torch.float32, device=device)
    out[b, t] = y.float()
    return out
