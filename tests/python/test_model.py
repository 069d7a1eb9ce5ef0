"""The CNN-LSTM Q-network: sequence and step agree, the mask comes from the observation."""

import math

import numpy as np
import pytest
import torch

import plumeseek
from plumeseek.model import DRQN, MASKED_Q, NetworkConfig


def rollout_obs(config: plumeseek.EnvConfig, batch: int, steps: int, seed: int = 0) -> np.ndarray:
    """(batch, steps, 4, H, W) observations of random-walk episodes (autoreset inside)."""
    envs = plumeseek.VecEnv(config, batch, seed=seed)
    envs.reset()
    rng = np.random.default_rng(seed)
    out = np.zeros((batch, steps, *config.obs_shape), np.float32)
    for t in range(steps):
        out[:, t] = envs.obs
        envs.step(rng.integers(0, 4, batch))
    return out


@pytest.mark.parametrize("conv, pool", [("valid", 1), ("padded", 1), ("padded", 2)])
@pytest.mark.parametrize("edge_walls", [True, False])
@pytest.mark.parametrize("centred, crop", [(False, 0), (True, 0), (True, 5)])
def test_sequence_and_step_give_the_same_q_values(conv, pool, edge_walls, centred, crop):
    torch.manual_seed(0)
    net = NetworkConfig(conv=conv, pool=pool, edge_walls=edge_walls, centred=centred, crop=crop)
    model = DRQN(net).eval()
    obs = torch.tensor(rollout_obs(plumeseek.EnvConfig.preset("all_random"), batch=3, steps=9))
    h0, c0 = model.initial_state(3)
    h0, c0 = h0 + 0.1 * torch.randn_like(h0), c0 + 0.1 * torch.randn_like(c0)
    with torch.no_grad():
        q_seq, (h_seq, c_seq) = model(obs, (h0, c0))
        h, c = h0, c0
        q_steps = []
        for t in range(obs.shape[1]):
            q, h, c = model.step(obs[:, t], h, c)
            q_steps.append(q)
    q_steps = torch.stack(q_steps, dim=1)
    finite = torch.isfinite(q_seq)
    assert torch.equal(finite, torch.isfinite(q_steps))
    assert (q_seq[finite] - q_steps[finite]).abs().max() <= 1e-5
    assert (h_seq - h).abs().max() <= 1e-5 and (c_seq - c).abs().max() <= 1e-5


def hand_obs(height=10, width=10, robot=(0, 0), walls=()):
    obs = np.zeros((1, 4, height, width), np.float32)
    obs[0, 0][robot] = 1.0
    for cell in walls:
        obs[0, 3][cell] = 1.0
    return torch.tensor(obs)


def test_legal_actions_block_grid_edges_and_walls():
    legal_actions = DRQN(NetworkConfig()).legal_actions
    # corner: up and left leave the grid
    assert legal_actions(hand_obs(robot=(0, 0))).tolist() == [[False, True, False, True]]
    # bottom-right corner with a wall to the left
    assert legal_actions(hand_obs(robot=(9, 9), walls=[(9, 8)])).tolist() == [[True, False, False, False]]
    # middle, walls above and to the right
    assert legal_actions(hand_obs(robot=(4, 4), walls=[(3, 4), (4, 5)])).tolist() == [[False, True, True, False]]
    # visited cells (0.5) are not the current cell; no current cell at all allows every move
    obs = hand_obs(robot=(5, 5))
    obs[0, 0, 0, 0] = 0.5
    assert legal_actions(obs).tolist() == [[True, True, True, True]]
    assert legal_actions(torch.zeros(1, 4, 10, 10)).tolist() == [[True, True, True, True]]


def test_masked_moves_get_minus_infinity_and_are_never_chosen():
    model = DRQN(NetworkConfig(mask_illegal=True)).eval()
    obs = hand_obs(robot=(0, 9), walls=[(1, 9)])
    with torch.no_grad():
        q, _, _ = model.step(obs, *model.initial_state(1))
    assert q[0, 0] == MASKED_Q and q[0, 1] == MASKED_Q and q[0, 3] == MASKED_Q
    assert math.isfinite(q[0, 2]) and int(q.argmax()) == 2
    unmasked = DRQN(NetworkConfig(mask_illegal=False)).eval()
    with torch.no_grad():
        assert torch.isfinite(unmasked.step(obs, *unmasked.initial_state(1))[0]).all()


def test_valid_convolutions_refuse_small_grids():
    with pytest.raises(ValueError, match="conv='valid'.*5 x 5"):
        NetworkConfig(height=5, width=5, conv="valid")
    with pytest.raises(ValueError, match="conv='valid'.*8 x 12"):
        NetworkConfig(height=8, width=12, conv="valid", edge_walls=False)
    NetworkConfig(height=5, width=5, conv="padded")  # padded works on any grid
    NetworkConfig(height=7, width=7, conv="valid", edge_walls=True)  # the edge ring makes it 9 x 9


@pytest.mark.parametrize("field,value", [("conv", "same"), ("channels", 0), ("lstm_hidden", -1), ("height", 2.5)])
def test_network_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        NetworkConfig(**{field: value})


def test_valid_mode_feeds_64_features_per_step_without_the_edge_ring():
    model = DRQN(NetworkConfig(conv="valid", edge_walls=False))
    assert model.lstm.input_size == 64
    assert DRQN(NetworkConfig(conv="padded")).lstm.input_size == 100


def test_visit_count_encoding_finds_the_current_cell_and_masks_like_the_paper_encoding():
    paper = plumeseek.EnvConfig.preset("all_random")
    visits = paper.replace(trajectory="visits")
    obs_paper = torch.tensor(rollout_obs(paper, batch=16, steps=12, seed=4)).flatten(0, 1)
    obs_visits = torch.tensor(rollout_obs(visits, batch=16, steps=12, seed=4)).flatten(0, 1)
    # the same episodes, only channel 0 differs
    assert torch.equal(obs_paper[:, 1:], obs_visits[:, 1:])
    assert torch.equal((obs_paper[:, 0] == 1.0), (obs_visits[:, 0] < 0))
    assert torch.equal((obs_paper[:, 0] != 0), (obs_visits[:, 0] != 0))
    legal_paper = DRQN(NetworkConfig(trajectory="paper")).legal_actions(obs_paper)
    legal_visits = DRQN(NetworkConfig(trajectory="visits")).legal_actions(obs_visits)
    assert torch.equal(legal_paper, legal_visits)


@pytest.mark.parametrize("edge_walls", [False, True])
def test_centred_planes_put_the_robot_at_the_centre_and_walls_beyond_the_grid(edge_walls):
    config = plumeseek.EnvConfig.preset("all_random").replace(observation="belief")
    obs = torch.tensor(rollout_obs(config, batch=8, steps=6, seed=3)).flatten(0, 1)
    obs[-1] = 0.0  # padding past an episode's end: no current cell, so walls everywhere
    net = NetworkConfig(observation="belief", edge_walls=edge_walls)
    grid = DRQN(net).encode(obs).numpy()
    centred = DRQN(NetworkConfig(observation="belief", edge_walls=edge_walls, centred=True)).encode(obs).numpy()
    h, w = grid.shape[2:]
    assert centred.shape[2:] == (2 * h - 1, 2 * w - 1) == NetworkConfig(centred=True, edge_walls=edge_walls).input_size
    ring = int(edge_walls)
    for n in range(len(obs) - 1):
        # a map three grids wide, walls beyond the grid, read around the robot
        wide = np.zeros((grid.shape[1], 3 * h, 3 * w), np.float32)
        wide[-1] = 1.0
        wide[:, h : 2 * h, w : 2 * w] = grid[n]
        row, col = np.argwhere(obs[n, 0].numpy() == 1.0)[0] + ring
        want = wide[:, row + 1 : row + 2 * h, col + 1 : col + 2 * w]
        np.testing.assert_array_equal(centred[n], want)
        assert centred[n, 0, h - 1, w - 1] == 1.0  # the current-cell plane
    assert (centred[-1, -1] == 1.0).all() and (centred[-1, :-1] == 0.0).all()
    # A crop keeps the centred map's 2 crop + 1 cells around the robot, the same values.
    crop = 4
    cropped = DRQN(NetworkConfig(observation="belief", edge_walls=edge_walls, centred=True, crop=crop)).encode(obs).numpy()
    assert (
        cropped.shape[2:]
        == (2 * crop + 1, 2 * crop + 1)
        == NetworkConfig(centred=True, crop=crop, edge_walls=edge_walls).input_size
    )
    np.testing.assert_array_equal(cropped, centred[:, :, h - 1 - crop : h + crop, w - 1 - crop : w + crop])


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"crop": 3}, r"crop needs centred=True.*crop=3"),
        ({"centred": True, "crop": -1}, r"crop must be an integer >= 0 \(0: no crop\), got -1"),
        ({"centred": True, "crop": True}, r"crop must be an integer >= 0"),
        ({"centred": True, "crop": 10}, r"crop 10 keeps 21 x 21 cells, more than the 19 x 19 centred map; give crop <= 9"),
    ],
)
def test_a_crop_that_does_not_fit_the_centred_map_is_refused_by_name(settings, message):
    with pytest.raises(ValueError, match=message):
        NetworkConfig(edge_walls=False, conv="padded", **settings)
