"""Can the size-free network copy a teacher's moves (the sweep's, or the walk's), and what would
let it: more capacity, or a wider view?

A diagnostic behind research/size-free.md (lever 7: the learner takes space-aware infotaxis's
blind moves more often than its teacher's). The teacher (`--teacher`, a ReadingSearcher:
"sweep_infotaxis" by default, or "walk_infotaxis") plays validation episodes with a share of
random legal moves, so that states off its own walk are labelled too; at every state the teacher
and space-aware infotaxis name their move. Classifiers then learn those moves from the state
alone (cross-entropy over the legal moves, one fixed number of updates each, one seed) and are
scored on other validation episodes, in the blind phase (before the first reading above 0) and
after it. Each is the size-free DRQN, run one step from the zero LSTM state (what its state
holds at a search's first step), on:

  view    the policies' view (plumeseek_runtime.egocentric: 11 view cells a side at 1, 4 and
          15 grid cells each), the shipped width (16 channels, LSTMs of 128)
  big     the same view, 64 channels and LSTMs of 256
  wide    the view at 21 view cells a side (the finest scale reaches 10 cells each way, the
          sweep's horizon), the shipped width
Trained on the teacher's labels; `view` also on space-aware infotaxis's, for comparison. Train
accuracy beside held-out accuracy separates a network that cannot fit the moves (capacity) from
one that fits and does not generalise; a wider view that fits the teacher better says the view
lacks what the plan is made of.

    python research/probes/probe_view_imitation.py --config room hall warehouse --episodes 400 --held-out 100 --updates 4000 --play 200
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.model import DRQN, NetworkConfig
from plumeseek.policy_files import observed_by
from plumeseek.stats import paired_difference
from plumeseek.worlds import preset_world
from plumeseek_runtime import OnnxPolicy, egocentric
from plumeseek_runtime.belief import MOVES
from plumeseek_runtime.revisits import RevisitRule

SAI = "space_aware_infotaxis"
WIDE = 21
CHUNK = 400  # searches played at once while collecting (the walk holds about 36 MB a search at 40 x 40)
VARIANTS = {  # name: (view window, channels, LSTM units, labels: the teacher's or SAI's)
    "view": (egocentric.WINDOW, 16, 128, "teacher"),
    "view, SAI's labels": (egocentric.WINDOW, 16, 128, SAI),
    "big": (egocentric.WINDOW, 64, 256, "teacher"),
    "wide": (WIDE, 16, 128, "teacher"),
}
ILLEGAL = -1e9

SHIPPED = Path(__file__).resolve().parents[2] / "models" / "size_free" / "policy.onnx"  # its rule is the recipe's


def view_key(window: int) -> str:
    """The name the collected views of a window are kept under."""
    return "view" if window == egocentric.WINDOW else "wide"


def legal_moves(obs: np.ndarray, trajectory: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, C, H, W) observations -> the robots' rows and columns, and (N, 4) their moves that stay
    on the grid and off the walls."""
    n, _, height, width = obs.shape
    rows, cols = egocentric.robot_cells(obs[:, 0], trajectory)
    legal = np.empty((n, len(MOVES)), bool)
    for m, (dr, dc) in enumerate(MOVES):
        r, c = rows + dr, cols + dc
        inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
        legal[:, m] = inside & (obs[np.arange(n), 3, np.clip(r, 0, height - 1), np.clip(c, 0, width - 1)] < 0.5)
    return rows, cols, legal


class Collector:
    """The behaviour policy for evaluate(): on each env's first search, the teacher's move, or with
    probability `epsilon` a random legal one; at every state of those searches, the teacher's and
    SAI's moves, the views at the windows asked for, the legal moves and the phase."""

    observation = "belief"

    def __init__(self, config: plumeseek.EnvConfig, teacher: str, epsilon: float, seed: int, windows: dict[str, int]):
        self.config, self.teacher, self.epsilon, self.seed, self.windows = config, teacher, epsilon, seed, windows

    def reset(self, batch: int) -> None:
        self.rng = np.random.default_rng(self.seed)
        names = {"teacher": self.teacher, SAI: SAI}
        self.searchers = [{key: plumeseek.ReadingSearcher(name) for key, name in names.items()} for _ in range(batch)]
        self.first_episode = np.ones(batch, bool)
        self.seen_reading = np.zeros(batch, bool)
        self.calls = 0
        self.kept = {key: [] for key in (*self.windows, "legal", "blind", "teacher", SAI)}

    def act(self, obs: np.ndarray) -> np.ndarray:
        rows, cols, legal_all = legal_moves(obs, self.config.trajectory)
        readings = obs[np.arange(len(obs)), 1, rows, cols]
        actions = np.zeros(len(obs), np.int64)
        active = []
        for i, searchers in enumerate(self.searchers):
            if self.calls > 0 and np.count_nonzero(obs[i, 0]) == 1:
                self.first_episode[i] = False  # evaluate() counts each env's first search only
            row, col, legal = int(rows[i]), int(cols[i]), legal_all[i]
            random_move = int(self.rng.choice(np.flatnonzero(legal)))
            if not self.first_episode[i]:
                actions[i] = random_move
                continue
            active.append(i)
            self.seen_reading[i] |= readings[i] > 0
            if self.calls == 0:  # the map, the start, the wind measured there
                for searcher in searchers.values():
                    searcher.begin(self.config, obs[i, 3].astype(np.uint8), (row, col), float(obs[i, 2, row, col]) * 2 * np.pi)
            labels = {name: searcher.next_move((row, col), float(readings[i])) for name, searcher in searchers.items()}
            for name, move in labels.items():
                self.kept[name].append(move)
            self.kept["legal"].append(legal)
            self.kept["blind"].append(not self.seen_reading[i])
            actions[i] = random_move if self.rng.random() < self.epsilon else labels["teacher"]
        if active:
            batch = obs[active]
            for key, window in self.windows.items():
                views = egocentric.egocentric_view(batch, "belief", self.config.trajectory, window=window)
                self.kept[key].extend(views.astype(np.float16))
        self.calls += 1
        return actions

    def arrays(self) -> dict:
        return {key: np.asarray(values) for key, values in self.kept.items()}


class Cloned:
    """A trained classifier as a policy for evaluate(): its move among the legal ones, with the
    size-free recipe's revisit rule on its scores, as the shipped file records it (penalty 1, escape
    at a cell's third visit)."""

    observation = "belief"

    def __init__(self, net: DRQN, window: int, trajectory: str):
        self.net, self.window, self.trajectory = net, window, trajectory
        metadata = OnnxPolicy(SHIPPED).metadata
        self.rule = RevisitRule(float(metadata["revisit_penalty"]), trajectory, escape_visits=int(metadata["escape_visits"]))

    def reset(self, batch: int) -> None:
        self.started = False

    def act(self, obs: np.ndarray) -> np.ndarray:
        n, _, height, width = obs.shape
        if not self.started:
            self.rule.reset(n, height, width)
            self.started = True
        self.rule.visit(obs)
        _, _, legal = legal_moves(obs, self.trajectory)
        views = egocentric.egocentric_view(obs, "belief", self.trajectory, window=self.window)
        with torch.no_grad():
            q = self.net.q_from_planes(torch.from_numpy(views), n)[0][:, 0].numpy().astype(np.float64)
        return self.rule.actions(np.where(legal, q, -np.inf))


def play(net: DRQN, window: int, trajectory: str, worlds: list[str], episodes: int) -> list[dict]:
    """The classifier with the rule on the first `episodes` validation searches (seed 0, the
    other probes' episodes) of each world, paired against space-aware infotaxis."""
    played = []
    for name in worlds:
        config = preset_world(name).env_config()
        policy = Cloned(net, window, trajectory)
        result = evaluate(policy, observed_by(policy, config), episodes=episodes, seed=0, stream="validation")
        reference = evaluate("space_aware_infotaxis", config, episodes=episodes, seed=0, stream="validation")
        paired = paired_difference(np.asarray(result.steps, float), np.asarray(reference.steps, float))
        played.append({"world": name, "success": result.success_rate, "sai_success": reference.success_rate, "paired": paired})
    return played


def collect(worlds: list[str], teacher: str, episodes: int, seeds: list[int], epsilon: float, windows: dict[str, int]) -> dict:
    """The states of `episodes` validation searches per world, joined, with each state's world
    index: CHUNK searches of each seed in turn (every search holds both searchers' tables while
    it plays, so the searches of one call are bounded)."""
    parts = []
    for index, name in enumerate(worlds):
        config = preset_world(name).env_config()
        started = time.perf_counter()
        found, states = 0.0, []
        for chunk, seed in zip(range(0, episodes, CHUNK), seeds, strict=True):
            collector = Collector(config, teacher, epsilon, seed, windows)
            count = min(CHUNK, episodes - chunk)
            outcome = evaluate(collector, observed_by(collector, config), episodes=count, seed=seed, stream="validation")
            found += outcome.success_rate * count
            states.append(collector.arrays())
        part = {key: np.concatenate([chunk[key] for chunk in states]) for key in states[0]}
        part["world"] = np.full(len(part["blind"]), index)
        parts.append(part)
        print(
            f"{name}: {len(part['blind'])} states from {episodes} searches ({100 * found / episodes:.1f} % found), "
            f"{100 * part['blind'].mean():.0f} % blind, labels agree on {100 * (part['teacher'] == part[SAI]).mean():.1f} %, "
            f"{time.perf_counter() - started:.0f} s",
            flush=True,
        )
    return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}


def network(window: int, channels: int, hidden: int, trajectory: str) -> DRQN:
    """The size-free DRQN at the given width; at another window its projection takes that view."""
    config = NetworkConfig(
        height=egocentric.WINDOW,
        width=egocentric.WINDOW,
        conv="padded",
        channels=channels,
        lstm_hidden=hidden,
        edge_walls=False,
        observation="belief",
        view="egocentric",
        trajectory=trajectory,
    )
    net = DRQN(config)
    if window != egocentric.WINDOW:
        net.project = nn.Linear(channels * window * window, config.padded_features)
    return net


def chosen_moves(net: DRQN, views: np.ndarray, legal: np.ndarray) -> np.ndarray:
    """Moves the classifier picks among the legal ones, in chunks (no gradients)."""
    picks = []
    with torch.no_grad():
        for start in range(0, len(views), 2048):
            x = torch.from_numpy(views[start : start + 2048].astype(np.float32))
            q = net.q_from_planes(x, len(x))[0][:, 0]
            picks.append(q.masked_fill(~torch.from_numpy(legal[start : start + 2048]), ILLEGAL).argmax(1).numpy())
    return np.concatenate(picks)


def train(
    variant: str, data: dict, held: dict, updates: int, batch: int, lr: float, seed: int, trajectory: str
) -> tuple[DRQN, dict]:
    window, channels, hidden, labels = VARIANTS[variant]
    key = view_key(window)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = network(window, channels, hidden, trajectory)
    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    views, legal, target = data[key], data["legal"], data[labels]
    started = time.perf_counter()
    for _ in range(updates):
        rows = rng.integers(0, len(target), batch)
        x = torch.from_numpy(views[rows].astype(np.float32))
        q = net.q_from_planes(x, batch)[0][:, 0].masked_fill(~torch.from_numpy(legal[rows]), ILLEGAL)
        loss = F.cross_entropy(q, torch.from_numpy(target[rows]))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    seconds = time.perf_counter() - started
    fit = rng.choice(len(target), min(20000, len(target)), replace=False)
    train_accuracy = float((chosen_moves(net, views[fit], legal[fit]) == target[fit]).mean())
    picks = chosen_moves(net, held[key], held["legal"])
    right = picks == held[labels]
    result = {"variant": variant, "labels": labels, "updates": updates, "seconds": round(seconds), "train": train_accuracy}
    result["held_out"] = float(right.mean())
    result["blind"] = float(right[held["blind"]].mean())
    result["after"] = float(right[~held["blind"]].mean())
    # Where the two searchers' moves differ: whose move the classifier makes.
    differ = held["teacher"] != held[SAI]
    result["differ_teacher"] = float((picks == held["teacher"])[differ].mean())
    result["differ_sai"] = float((picks == held[SAI])[differ].mean())
    result["worlds"] = [float(right[held["world"] == w].mean()) for w in range(int(held["world"].max()) + 1)]
    result["worlds_blind"] = [
        float(right[(held["world"] == w) & held["blind"]].mean()) for w in range(int(held["world"].max()) + 1)
    ]
    return net, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", nargs="+", default=["room", "hall", "warehouse"], help="presets, or PRESET@N")
    parser.add_argument("--episodes", type=int, default=400, help="training searches per world")
    parser.add_argument("--held-out", type=int, default=100, help="held-out searches per world")
    parser.add_argument("--teacher", default="sweep_infotaxis", choices=("sweep_infotaxis", "walk_infotaxis"))
    parser.add_argument("--epsilon", type=float, default=0.2, help="share of random legal moves in the teacher's walks")
    parser.add_argument("--updates", type=int, default=4000)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--play", type=int, default=0, help="validation searches per world each classifier plays (0: none)")
    parser.add_argument("--out", help="a JSON file for the results")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    trajectory = preset_world(args.config[0]).env_config().trajectory
    windows = {view_key(VARIANTS[v][0]): VARIANTS[v][0] for v in args.variants}
    # Training and held-out searches are validation episodes of other seeds than the checks' (0):
    # 11, 13, 15, ... for training, CHUNK searches each, and 12 for the held-out ones.
    if args.held_out > CHUNK:
        parser.error(f"--held-out {args.held_out}: at most {CHUNK}")
    data = collect(
        args.config,
        args.teacher,
        args.episodes,
        list(range(11, 11 + 2 * math.ceil(args.episodes / CHUNK), 2)),
        args.epsilon,
        windows,
    )
    held = collect(args.config, args.teacher, args.held_out, [12], args.epsilon, windows)
    agree = held["teacher"] == held[SAI]
    print(
        f"held out: {len(agree)} states; SAI's move is the teacher's on {100 * agree.mean():.1f} % "
        f"(blind {100 * agree[held['blind']].mean():.1f} %, after {100 * agree[~held['blind']].mean():.1f} %)",
        flush=True,
    )
    results = []
    for variant in args.variants:
        net, result = train(variant, data, held, args.updates, args.batch, args.lr, args.seed, trajectory)
        results.append(result)
        worlds = ", ".join(
            f"{name} {100 * all_:.1f} / {100 * blind:.1f}"
            for name, all_, blind in zip(args.config, result["worlds"], result["worlds_blind"])
        )
        print(
            f"{variant} ({result['labels']}, {result['seconds']} s): train {100 * result['train']:.1f} %, held out "
            f"{100 * result['held_out']:.1f} % (blind {100 * result['blind']:.1f}, after {100 * result['after']:.1f}); "
            f"where the searchers differ, the teacher's move {100 * result['differ_teacher']:.1f} %, SAI's {100 * result['differ_sai']:.1f} %; "
            f"per world, all / blind: {worlds}",
            flush=True,
        )
        if args.play:
            result["played"] = play(net, VARIANTS[variant][0], trajectory, args.config, args.play)
            print(
                f"{variant} with the rule on {args.play} validation searches: "
                + "; ".join(
                    f"{p['world']} {100 * p['success']:.1f} % (SAI {100 * p['sai_success']:.1f} %), paired "
                    f"{p['paired']['mean']:+.2f} ({p['paired']['standard_error']:.2f})"
                    for p in result["played"]
                ),
                flush=True,
            )
    if args.out:
        with open(args.out, "w") as file:
            json.dump({"args": vars(args), "sai_is_teacher": float(agree.mean()), "results": results}, file, indent=1)


if __name__ == "__main__":
    main()
