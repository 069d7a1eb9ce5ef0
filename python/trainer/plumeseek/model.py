"""The paper's CNN-LSTM deep recurrent Q-network (Section IV-A), taking raw observations, or
the size-free egocentric view of them.

Everything between the simulator's raw (C, H, W) observation and the Q-values lives in the
graph (input encoding, the grid-edge walls, the mask of moves into walls or off the grid), so an
exported policy takes exactly what the robot measures: the paper's four channels, and with
observation="belief" a fifth, the posterior over source cells that the robot's own readings give,
and with "belief_distance" a sixth, that posterior's expected walking distance to the source.
With view="egocentric" the network instead takes plumeseek_runtime.egocentric's view of a belief
observation, the same shape on every grid, which the policy computes with numpy before each
step: one network then runs on any grid that view holds.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from plumeseek_runtime import egocentric
from plumeseek._core import (
    MAX_GRID_SIZE,
    NUM_ACTIONS,
    OBSERVATIONS,
    EnvConfig,
    TRAJECTORY_CURRENT,
    TRAJECTORY_ENCODINGS,
    TRAJECTORY_VISITED,
)

CONV_MODES = ("valid", "padded")
VIEWS = ("grid", "egocentric")
TRAJECTORIES = TRAJECTORY_ENCODINGS  # the simulator's EnvConfig.trajectory
# The paper's trajectory codes, read back half-way between them (and 0 for a cell never visited).
VISITED_ABOVE = TRAJECTORY_VISITED / 2
CURRENT_ABOVE = (TRAJECTORY_VISITED + TRAJECTORY_CURRENT) / 2
MASKED_Q = -math.inf  # Q-value of a move into a wall or off the grid when masking is on
# Each size's largest value: far past any network trained here, and small enough that a file
# asking for more is refused before a layer is built.
LARGEST = {
    "height": MAX_GRID_SIZE,
    "width": MAX_GRID_SIZE,
    "channels": 1024,
    "pool": MAX_GRID_SIZE,
    "lstm_hidden": 4096,
    "lstm_layers": 16,
    "padded_features": 65536,
}


@dataclass(frozen=True)
class NetworkConfig:
    height: int = 10
    width: int = 10
    conv: str = "valid"  # "valid": 10 -> 6 -> 4 -> 2; "padded": H x W kept, then a projection
    channels: int = 16
    pool: int = 1  # conv="padded": max-pool the first convolution's output by this factor, so the later layers see ceil(H'/pool) x ceil(W'/pool)
    lstm_hidden: int = 128
    lstm_layers: int = 2
    padded_features: int = 100  # the paper's "1 x trace x 100" LSTM input, for conv="padded"
    edge_walls: bool = True  # pad the wall channel with one ring of walls beyond the grid edge
    centred: bool = False  # shift the planes so the robot's cell is the centre of a (2H-1) x (2W-1) map, walls beyond the grid
    crop: int = 0  # centred: keep only the (2 crop + 1) x (2 crop + 1) cells around the robot (0: the whole centred map)
    mask_illegal: bool = True  # Q = -inf for moves into known walls or off the grid
    trajectory: str = "paper"  # how channel 0 encodes the path: must match the simulator's
    observation: str = "paper"  # the simulator's EnvConfig.observation: "belief" adds the posterior channel, "belief_distance" also its expected distance
    view: str = "grid"  # "grid": the raw H x W observation; "egocentric": its view (plumeseek_runtime.egocentric), height = width = its WINDOW

    def __post_init__(self):
        if self.conv not in CONV_MODES:
            raise ValueError(f"conv must be one of {CONV_MODES}, got {self.conv!r}")
        if self.trajectory not in TRAJECTORIES:
            raise ValueError(f"trajectory must be one of {TRAJECTORIES}, got {self.trajectory!r}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")
        if self.view not in VIEWS:
            raise ValueError(f"NetworkConfig.view must be one of {VIEWS}, got {self.view!r}")
        if self.view == "egocentric":
            self._check_egocentric()
        for name, largest in LARGEST.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= largest:
                raise ValueError(f"NetworkConfig.{name} must be an integer in 1..{largest}, got {value!r}")
        for name in ("edge_walls", "centred", "mask_illegal"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"NetworkConfig.{name} must be true or false, got {getattr(self, name)!r}")
        if isinstance(self.crop, bool) or not isinstance(self.crop, int) or self.crop < 0:
            raise ValueError(f"NetworkConfig.crop must be an integer >= 0 (0: no crop), got {self.crop!r}")
        if self.crop and not self.centred:
            raise ValueError(f"NetworkConfig.crop needs centred=True (it keeps the cells around the robot), got crop={self.crop}")
        if self.crop:
            h, w = self.ringed_size
            if 2 * self.crop + 1 > min(2 * h - 1, 2 * w - 1):
                raise ValueError(
                    f"NetworkConfig.crop {self.crop} keeps {2 * self.crop + 1} x {2 * self.crop + 1} cells, more than the "
                    f"{2 * h - 1} x {2 * w - 1} centred map; give crop <= {min(h, w) - 1}"
                )
        if self.conv == "valid" and self.pool != 1:
            raise ValueError(
                f"NetworkConfig.pool needs conv='padded' (valid convolutions shrink the map themselves), got pool={self.pool}"
            )
        if self.conv == "valid":
            side = min(self.input_size)
            if side < 9:
                raise ValueError(
                    f"conv='valid' needs a grid of at least 9 x 9 (with the edge ring: {9 - 2 * self.edge_ring}), "
                    f"got {self.height} x {self.width}; use conv='padded'"
                )

    def _check_egocentric(self) -> None:
        """The view is already robot-centred, padded and of a fixed size: the grid network's
        options for those do not apply."""
        if self.observation == "paper":
            raise ValueError(
                "NetworkConfig.view 'egocentric' reads the posterior: it needs observation belief or belief_distance"
            )
        if (self.height, self.width) != (egocentric.WINDOW, egocentric.WINDOW):
            raise ValueError(
                f"NetworkConfig.view 'egocentric' takes the {egocentric.WINDOW} x {egocentric.WINDOW} view: height and width must be "
                f"{egocentric.WINDOW}, got {self.height} x {self.width}"
            )
        fixed = {"conv": "padded", "pool": 1, "edge_walls": False, "centred": False, "crop": 0}
        for name, value in fixed.items():
            if getattr(self, name) != value:
                raise ValueError(f"NetworkConfig.view 'egocentric' needs {name}={value!r}, got {getattr(self, name)!r}")

    @property
    def obs_channels(self) -> int:
        """Channels of the observation the network takes: the simulator's for this observation,
        or the egocentric view's."""
        if self.view == "egocentric":
            return egocentric.view_channels(self.observation)
        return EnvConfig(observation=self.observation).channels

    @property
    def raw_channels(self) -> int:
        """Channels of the simulator's observation, which the policy reads."""
        return EnvConfig(observation=self.observation).channels

    @property
    def edge_ring(self) -> int:
        return 1 if self.edge_walls else 0

    @property
    def ringed_size(self) -> tuple[int, int]:
        """Height and width of the grid with its edge ring."""
        return self.height + 2 * self.edge_ring, self.width + 2 * self.edge_ring

    @property
    def input_size(self) -> tuple[int, int]:
        """Height and width of the planes the convolutions take."""
        h, w = self.ringed_size
        if self.crop:
            return 2 * self.crop + 1, 2 * self.crop + 1
        return (2 * h - 1, 2 * w - 1) if self.centred else (h, w)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, fields: dict) -> NetworkConfig:
        """The config a file recorded; a field it lacks (newer than the file) takes its default,
        which the file's network was built with."""
        unknown = sorted(map(repr, set(fields) - set(cls.__dataclass_fields__)))
        if unknown:
            raise ValueError(f"NetworkConfig has no field {unknown[0]} (unknown: {', '.join(unknown)})")
        return cls(**fields)


def centring_shifts(size: int, crop: int = 0) -> torch.Tensor:
    """(size, 2 size - 1, size): entry [k, i, y] is 1 where a robot at index k sees index y at
    index i of the centred map (the robot at index size - 1); with crop, only the 2 crop + 1
    indices i around the robot: (size, 2 crop + 1, size), the robot at index crop."""
    half = crop if crop else size - 1
    k, i, y = torch.meshgrid(torch.arange(size), torch.arange(2 * half + 1), torch.arange(size), indexing="ij")
    return (y == k + i - half).float()


class DRQN(nn.Module):
    """Three convolutions (config.channels, 16 by default; kernels 5, 3, 3; stride 1; ReLU; with
    pool > 1 the first one's map max-pooled), two stacked LSTMs of 128 units, a linear head to 4
    Q-values."""

    def __init__(self, config: NetworkConfig):
        super().__init__()
        self.config = config
        padding = (2, 1, 1) if config.conv == "padded" else (0, 0, 0)
        # current cell, visited (or log1p visits), log1p(reading), wind cos, wind sin, walls; the
        # posterior as a density (H W P, 1 where uniform over the grid) when it is observed; and
        # the nearness 1 / (1 + expected walking distance) when that is: one plane per raw channel,
        # two for the trajectory and two for the wind
        in_channels = config.obs_channels + 2 if config.view == "grid" else config.obs_channels
        self.convs = nn.ModuleList(
            nn.Conv2d(c_in, config.channels, kernel, stride=1, padding=p)
            for c_in, kernel, p in zip((in_channels, config.channels, config.channels), (5, 3, 3), padding)
        )
        h, w = config.input_size
        if config.conv == "valid":
            h, w = h - 8, w - 8
        self.pool = nn.MaxPool2d(config.pool, ceil_mode=True) if config.pool > 1 else None
        h, w = -(-h // config.pool), -(-w // config.pool)
        flat = config.channels * h * w
        if config.conv == "padded":
            self.project = nn.Linear(flat, config.padded_features)
            lstm_input = config.padded_features
        else:
            self.project = None
            lstm_input = flat
        self.lstm = nn.LSTM(lstm_input, config.lstm_hidden, num_layers=config.lstm_layers, batch_first=True)
        self.head = nn.Linear(config.lstm_hidden, NUM_ACTIONS)
        kernel = torch.zeros(NUM_ACTIONS, 1, 3, 3)
        for action, (row, col) in enumerate(((0, 1), (2, 1), (1, 0), (1, 2))):  # up, down, left, right
            kernel[action, 0, row, col] = 1.0
        self.register_buffer("neighbour_kernel", kernel, persistent=False)
        if config.centred:
            h, w = config.ringed_size
            self.register_buffer("row_shifts", centring_shifts(h, config.crop), persistent=False)
            self.register_buffer("col_shifts", centring_shifts(w, config.crop), persistent=False)

    def initial_state(self, batch: int, device=None) -> tuple[torch.Tensor, torch.Tensor]:
        shape = (self.config.lstm_layers, batch, self.config.lstm_hidden)
        return torch.zeros(shape, device=device), torch.zeros(shape, device=device)

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) raw observations -> (N, 6, 7 or 8, H', W') network inputs, (H', W') the
        config's input_size. Channel slices keep their dimension, so the exported graph stays a
        handful of nodes. The egocentric view is already the network's input."""
        if self.config.view == "egocentric":
            return obs
        trajectory, reading, wind, walls = obs[:, 0:1], obs[:, 1:2], obs[:, 2:3], obs[:, 3:4]
        current = self.current_cell(trajectory)
        if self.config.trajectory == "paper":
            visited = (trajectory > VISITED_ABOVE).float()
        else:
            visited = torch.log1p(trajectory.abs())
        angle = wind * (2 * math.pi)
        seen = (trajectory != 0).float()
        planes = (current, visited, torch.log1p(reading), torch.cos(angle) * seen, torch.sin(angle) * seen)
        if self.config.observation != "paper":
            planes += (obs[:, 4:5] * float(self.config.height * self.config.width),)
        if self.config.observation == "belief_distance":
            planes += (1.0 / (1.0 + obs[:, 5:6]),)
        planes = torch.cat(planes, dim=1)
        ring = self.config.edge_ring
        if ring:
            planes = F.pad(planes, (ring, ring, ring, ring), value=0.0)
            walls = F.pad(walls, (ring, ring, ring, ring), value=1.0)
        if self.config.centred:
            # Shift matrices from the robot's row and column (plane 0, the current cell, ring
            # included): matrix products, so the exported graph needs no gather; cells beyond the
            # grid read 0, and walls there read 1.
            current = planes[:, 0:1]
            rows = (current.sum(dim=3).flatten(1) @ self.row_shifts.flatten(1)).view(-1, 1, *self.row_shifts.shape[1:])
            cols = (current.sum(dim=2).flatten(1) @ self.col_shifts.flatten(1)).view(-1, 1, *self.col_shifts.shape[1:])
            planes = rows @ planes @ cols.transpose(2, 3)
            walls = 1.0 - rows @ (1.0 - walls) @ cols.transpose(2, 3)
        return torch.cat((planes, walls), dim=1)

    def current_cell(self, trajectory: torch.Tensor) -> torch.Tensor:
        """1.0 at the robot's cell: 1.0 in the paper's encoding, negative with visit counts."""
        if self.config.trajectory == "paper":
            return (trajectory > CURRENT_ABOVE).float()
        return (trajectory < -0.5).float()

    def legal_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) -> (N, 4) bool: the move from the current cell stays on the grid and off
        walls. An observation with no current cell (padding past an episode's end) allows all."""
        if self.config.view == "egocentric":
            # The finest scale's walls plane around the robot's view cell: 1 for a wall or beyond the grid.
            walls = obs[:, egocentric.plane_names(self.config.observation).index("walls@1")]
            centre = egocentric.CENTRE
            neighbours = torch.stack([walls[:, centre + dr, centre + dc] for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))], 1)
            return neighbours < 0.5
        current = self.current_cell(obs[:, 0:1])
        # Cells beyond the edge count as walls; a fixed 3 x 3 convolution reads the wall state of
        # each cell's up, down, left and right neighbour into four planes.
        blocked = F.conv2d(F.pad(obs[:, 3:4], (1, 1, 1, 1), value=1.0), self.neighbour_kernel)
        return (blocked * current).sum(dim=(2, 3)) < 0.5

    def mask(self, q: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """q (N, 4) for observations (N, C, H, W), with MASKED_Q where a move is illegal."""
        if not self.config.mask_illegal:
            return q
        return q.masked_fill(~self.legal_actions(obs), MASKED_Q)

    def forward(self, obs: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None = None):
        """obs (B, T, C, H, W) -> Q (B, T, 4) and the final (h, c), each (layers, B, hidden).
        Masked moves get MASKED_Q when mask_illegal is on."""
        q, state = self.q_unmasked(obs, state)
        return self.mask(q.flatten(0, 1), obs.flatten(0, 1)).view(q.shape), state

    def q_unmasked(self, obs: torch.Tensor, state=None):
        return self.q_from_planes(self.encode(obs.flatten(0, 1)), obs.shape[0], state)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """encode()d inputs (N, 6 or 7, H', W') -> LSTM inputs (N, features)."""
        first, *later = self.convs
        x = F.relu(first(x))
        if self.pool is not None:
            x = self.pool(x)
        for conv in later:
            x = F.relu(conv(x))
        x = x.flatten(1)
        return self.project(x) if self.project is not None else x

    def q_from_planes(self, x: torch.Tensor, batch: int, state=None):
        """Q-values from encode()d inputs (batch * time, 6, H', W'): lets the online and target
        networks share one encoding of a minibatch."""
        x = self.features(x)
        out, state = self.lstm(x.view(batch, x.shape[0] // batch, -1), state)
        return self.head(out), state

    def step(self, obs: torch.Tensor, h: torch.Tensor, c: torch.Tensor):
        """One time step: obs (B, C, H, W), h and c (layers, B, hidden) -> q (B, 4), h, c.
        The same computation as forward() on a sequence of length 1, without its reshapes (the
        graph that is exported)."""
        out, (h, c) = self.lstm(self.features(self.encode(obs)).unsqueeze(1), (h, c))
        return self.mask(self.head(out.squeeze(1)), obs), h, c
