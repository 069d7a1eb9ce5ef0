"""The revisit rule: the penalty and the escape OnnxPolicy and TorchPolicy apply to their
Q-values, their choice on validation episodes, and their record in a policy.onnx."""

import json
import math

import numpy as np
import onnx
import pytest
from plumeseek import torch_files
import plumeseek
from plumeseek.cli import main
from plumeseek.evaluation import evaluate
from plumeseek.revisit_rule import (
    ESCAPE_VISITS,
    REVISIT_PENALTIES,
    SIGNIFICANT_GAIN,
    revisit_rule_on_validation,
    set_revisit_rule,
)
from plumeseek.export import write_metadata
from plumeseek_runtime import OnnxPolicy, RevisitRule

from cases import export_random_policy

H = W = 5
UP, DOWN, LEFT, RIGHT = range(4)


def observation(row: int, col: int, visited=(), walls=(), belief=None) -> np.ndarray:
    """One robot's (1, 4, H, W) observation at (row, col), the paper's trajectory encoding; with
    a belief ({cell: probability}), (1, 5, H, W) with the posterior as channel 4."""
    obs = np.zeros((1, 4 if belief is None else 5, H, W), np.float32)
    for r, c in visited:
        obs[0, 0, r, c] = plumeseek.TRAJECTORY_VISITED
    obs[0, 0, row, col] = plumeseek.TRAJECTORY_CURRENT
    for r, c in walls:
        obs[0, 3, r, c] = 1.0
    for (r, c), probability in (belief or {}).items():
        obs[0, 4, r, c] = probability
    return obs


def test_a_move_costs_the_penalty_times_the_earlier_visits_of_its_cell():
    rule = RevisitRule(2.0)
    rule.reset(1, H, W)
    q = np.array([[0.0, 0.0, 0.0, 0.0]])
    for cell in [(2, 3), (2, 2), (2, 3), (2, 2)]:  # (2, 3) twice, (2, 2) twice with this decision
        rule.visit(observation(*cell))
        penalised = rule.penalised(q)
    # From (2, 2): up (1, 2) and down (3, 2) never visited, left (2, 1) never, right (2, 3) twice.
    np.testing.assert_array_equal(penalised, [[0.0, 0.0, 0.0, -4.0]])


def test_masked_moves_stay_masked_and_off_grid_moves_cost_nothing_extra():
    rule = RevisitRule(5.0)
    rule.reset(1, H, W)
    q = np.array([[-np.inf, 1.0, -np.inf, 2.0]])  # at the top-left corner: up and left are off the grid
    rule.visit(observation(0, 0))
    penalised = rule.penalised(q)
    assert np.isneginf(penalised[0, UP]) and np.isneginf(penalised[0, LEFT])
    np.testing.assert_array_equal(penalised[0, [DOWN, RIGHT]], [1.0, 2.0])


def test_the_penalty_ends_a_back_and_forth_loop_that_greedy_decisions_keep():
    """Q-values that send the robot from A right to B and from B left to A: greedy, it loops; a
    penalty above the Q-values' margin sends it from B elsewhere than back to A."""
    a, b = (2, 1), (2, 2)
    q_at = {a: np.array([[0.0, 0.0, 0.0, 1.0]]), b: np.array([[0.0, 0.0, 1.0, 0.0]])}
    moves = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1)}

    def walk(penalty: float, steps: int = 6) -> list:
        rule = RevisitRule(penalty)
        rule.reset(1, H, W)
        cell, path = a, [a]
        for _ in range(steps):
            if cell not in q_at:
                break
            rule.visit(observation(*cell))
            action = int(rule.penalised(q_at[cell]).argmax())
            cell = (cell[0] + moves[action][0], cell[1] + moves[action][1])
            path.append(cell)
        return path

    assert walk(0.0) == [a, b, a, b, a, b, a]
    escaped = walk(3.0)
    assert escaped[:2] == [a, b] and escaped[2] not in (a, b)
    slow = walk(0.5)  # below the margin: it goes back until the visits times the penalty reach it
    assert slow[:4] == [a, b, a, b] and slow[4] not in (a, b)


def test_each_robot_of_a_batch_counts_its_own_visits():
    rule = RevisitRule(1.0)
    rule.reset(2, H, W)
    q = np.zeros((2, 4))
    rule.visit(np.concatenate([observation(1, 1), observation(3, 3)]))
    rule.visit(np.concatenate([observation(1, 2), observation(3, 2)]))
    np.testing.assert_array_equal(rule.penalised(q), [[0, 0, -1, 0], [0, 0, 0, -1]])  # each back to its own cell


def test_the_visit_count_encoding_marks_the_robot_with_a_negative_count():
    rule = RevisitRule(1.0, trajectory="visits")
    rule.reset(1, H, W)
    obs = np.zeros((1, 4, H, W), np.float32)
    obs[0, 0, 2, 2] = -1.0
    rule.visit(obs)
    obs[0, 0, 2, 2], obs[0, 0, 2, 3] = 1.0, -1.0
    rule.visit(obs)
    np.testing.assert_array_equal(rule.penalised(np.zeros((1, 4))), [[0, 0, -1, 0]])


@pytest.mark.parametrize("trajectory", ["paper", "visits"])
def test_the_runtime_finds_the_robot_where_the_network_does(trajectory):
    """The runtime's mark of the robot's cell (it cannot import the trainer's network) agrees
    with DRQN.current_cell on every step of simulated episodes, in both trajectory encodings."""
    import torch

    from plumeseek.model import DRQN
    from plumeseek.train import recipe_config
    from plumeseek_runtime.revisits import CURRENT_CELL

    cfg = recipe_config("fast", config="all_random", trajectory=trajectory)
    env_config = cfg.env_config()
    network = DRQN(cfg.network(env_config))
    env, rng = plumeseek.Env(env_config), np.random.default_rng(0)
    for episode in range(3):
        env.reset(plumeseek.stream_episode_seed("test", 0, episode))
        while not env.done:
            trajectory_plane = np.array(env.obs)[0]
            expected = network.current_cell(torch.from_numpy(trajectory_plane)).numpy() == 1.0
            np.testing.assert_array_equal(CURRENT_CELL[trajectory](trajectory_plane), expected)
            env.step(int(rng.integers(4)))


@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf, True, "3", None])
def test_a_penalty_that_is_not_a_finite_number_at_least_zero_is_refused(value):
    with pytest.raises(ValueError, match="revisit_penalty must be a finite number >= 0"):
        RevisitRule(value)


def test_an_observation_without_exactly_one_robot_cell_is_refused():
    rule = RevisitRule(1.0)
    rule.reset(1, H, W)
    with pytest.raises(ValueError, match=r"channel 0 \(trajectory\) of robot 0 marks 0 cells"):
        rule.visit(np.zeros((1, 4, H, W), np.float32))
    with pytest.raises(ValueError, match="call visit"):
        rule.penalised(np.zeros((1, 4)))
    with pytest.raises(ValueError, match="call reset"):
        rule.visit(np.concatenate([observation(1, 1)] * 2))
    with pytest.raises(ValueError, match="trajectory must be one of"):
        RevisitRule(1.0, trajectory="breadcrumbs")


def test_no_penalty_leaves_the_q_values_as_they_are_and_checks_nothing():
    rule = RevisitRule(0.0)
    q = np.array([[1.0, 2.0, 3.0, 4.0]])
    rule.visit(np.zeros((1, 4, H, W), np.float32))
    assert rule.penalised(q) is q


@pytest.mark.parametrize(
    "gains, chosen",
    [
        ({1.0: 0.001, 3.0: 0.002}, 0.0),  # gains within the noise of 200 episodes: stay greedy
        ({1.0: 0.5, 3.0: 1.0}, 3.0),  # the larger significant gain
        ({1.0: 0.5, 3.0: -1.0}, 1.0),
    ],
)
def test_a_penalty_is_chosen_only_for_a_significant_gain_in_validation_return(monkeypatch, gains, chosen):
    import plumeseek.revisit_rule as revisit_rule

    noise = np.random.default_rng(0).normal(0.0, 1.0, size=(4, 200))

    class Played:
        def __init__(self, penalty):
            # each episode's own difficulty (shared), and each penalty's own noise (about 0.01 on the mean gain)
            self.rewards = 10.0 + gains.get(penalty, 0.0) + noise[3] * 3.0 + noise[{0.0: 0, 1.0: 1, 3.0: 2}[penalty]] * 0.1
            self.reward_mean, self.success_rate, self.steps_mean = float(self.rewards.mean()), 1.0, 10.0

    monkeypatch.setattr(revisit_rule, "evaluate", lambda policy, config, revisit_penalty, **_: Played(revisit_penalty))
    rule, table = revisit_rule_on_validation("p.onnx", {"w": None}, episodes=200, candidates=(3.0, 0.0, 1.0), escapes=(0,))
    assert rule == {"revisit_penalty": chosen, "escape_visits": 0} and [row["revisit_penalty"] for row in table] == [
        0.0,
        1.0,
        3.0,
    ]


def test_over_several_worlds_a_penalty_is_chosen_on_the_mean_of_their_gains(monkeypatch):
    import plumeseek.revisit_rule as revisit_rule

    # Penalty 1 gains 1.0 in world a and loses 3.0 in b; penalty 3 gains 0.5 in both.
    gains = {("a", 1.0): 1.0, ("b", 1.0): -3.0, ("a", 3.0): 0.5, ("b", 3.0): 0.5}
    noise = np.random.default_rng(1).normal(0.0, 1.0, size=200)

    class Played:
        def __init__(self, world, penalty):
            self.rewards = 10.0 + gains.get((world, penalty), 0.0) + noise
            self.reward_mean, self.success_rate, self.steps_mean = float(self.rewards.mean()), 1.0, 10.0

    monkeypatch.setattr(revisit_rule, "evaluate", lambda policy, config, revisit_penalty, **_: Played(config, revisit_penalty))
    rule, table = revisit_rule_on_validation(
        "p.onnx", {"a": "a", "b": "b"}, episodes=200, candidates=(0.0, 1.0, 3.0), escapes=(0,)
    )
    assert rule["revisit_penalty"] == 3.0
    one = table[1]
    assert [w["world"] for w in one["worlds"]] == ["a", "b"] and one["episodes"] == 400
    assert one["gain"] == pytest.approx(-1.0) and one["gain_standard_error"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="worlds: give at least one world"):
        revisit_rule_on_validation("p.onnx", {}, episodes=200)


# --------------------------------------------------------------------------- in a policy file
@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A seeded random network's policy.pt and its export, with test results on 100 episodes."""
    folder, path, _ = export_random_policy(tmp_path_factory.mktemp("revisits"), seed=5, test_episodes=100)
    return folder, path


def test_a_policy_file_decides_the_same_with_a_penalty_through_pytorch_and_onnx_runtime(exported):
    folder, path = exported
    greedy = evaluate(path, "all_random", episodes=200)
    via_torch = evaluate(folder / "policy.pt", "all_random", episodes=200, revisit_penalty=3.0)
    via_onnx = evaluate(path, "all_random", episodes=200, revisit_penalty=3.0)
    np.testing.assert_array_equal(via_torch.steps, via_onnx.steps)
    assert not np.array_equal(greedy.steps, via_onnx.steps)  # the rule changes this network's decisions
    with pytest.raises(ValueError, match="only a policy file"):
        evaluate("greedy", "all_random", episodes=10, revisit_penalty=1.0)


def test_the_penalty_is_chosen_on_validation_and_recorded_with_the_test_results(exported, tmp_path):
    _, source = exported
    path = tmp_path / "policy.onnx"
    path.write_bytes(source.read_bytes())
    assert OnnxPolicy(path).revisits.penalty == 0.0  # an export decides greedily until a penalty is recorded
    rule, table = revisit_rule_on_validation(path, {"all_random": plumeseek.EnvConfig.preset("all_random")}, episodes=50)
    chosen = rule["revisit_penalty"]
    entries = set_revisit_rule(path, episodes=50)
    recorded = json.loads(entries["revisit_penalty_validation"])
    # A model-free policy has no posterior to escape by: only the penalties are tried.
    assert recorded == table and [(row["revisit_penalty"], row["escape_visits"]) for row in table] == [
        (p, 0) for p in REVISIT_PENALTIES
    ]
    paying = [row for row in table[1:] if row["gain"] > SIGNIFICANT_GAIN * row["gain_standard_error"]]
    assert chosen == (max(paying, key=lambda row: row["reward_mean"])["revisit_penalty"] if paying else 0.0)
    assert rule["escape_visits"] == 0 and entries["escape_visits"] == "0"
    policy = OnnxPolicy(path)
    assert policy.revisits.penalty == chosen == float(policy.metadata["revisit_penalty"])
    test = json.loads(policy.metadata["test_results"])
    again = evaluate(path, "all_random", episodes=100)
    assert (test["episodes"], test["revisit_penalty"], test["steps_mean"]) == (100, chosen, again.steps_mean)
    assert OnnxPolicy(path, revisit_penalty=0.0).revisits.penalty == 0.0  # the caller may still override it


def test_the_command_line_sets_a_penalty_and_refuses_a_bad_one(exported, tmp_path, capsys):
    _, source = exported
    path = tmp_path / "policy.onnx"
    path.write_bytes(source.read_bytes())
    assert main(["revisit-penalty", str(path), "--set", "2.5"]) == 0
    assert "wrote revisit_penalty 2.5" in capsys.readouterr().out
    assert OnnxPolicy(path).revisits.penalty == 2.5 and "revisit_penalty_validation" not in OnnxPolicy(path).metadata
    before = path.read_bytes()
    assert main(["revisit-penalty", str(path), "--set", "-1"]) == 2
    assert "revisit_penalty must be a finite number >= 0, got -1.0" in capsys.readouterr().err
    assert path.read_bytes() == before  # nothing written
    assert main(["evaluate", "--policy", str(path), "--config", "all_random", "--episodes", "5", "--revisit-penalty", "nan"]) == 2
    assert "revisit_penalty must be a finite number >= 0, got nan" in capsys.readouterr().err
    damaged = tmp_path / "damaged.onnx"
    write_metadata(onnx.load(path), {"revisit_penalty": "three"}, damaged)
    with pytest.raises(ValueError, match="metadata revisit_penalty 'three' is not a number"):
        OnnxPolicy(damaged)


def test_the_command_line_chooses_a_rule_on_the_worlds_it_is_given(exported, tmp_path, capsys):
    _, source = exported
    path = tmp_path / "policy.onnx"
    path.write_bytes(source.read_bytes())
    assert main(["revisit-penalty", str(path), "--worlds", "all_random", "no_walls", "--episodes", "20"]) == 0
    out = capsys.readouterr().out
    assert "20 validation episodes of each of all_random, no_walls" in out and out.count("   no_walls\n") == len(
        REVISIT_PENALTIES
    )
    recorded = json.loads(OnnxPolicy(path).metadata["revisit_penalty_validation"])
    assert [[w["world"] for w in row["worlds"]] for row in recorded] == [["all_random", "no_walls"]] * len(REVISIT_PENALTIES)
    assert main(["revisit-penalty", str(path), "--set", "1", "--worlds", "no_walls"]) == 2
    assert "--worlds: the worlds a rule is chosen on" in capsys.readouterr().err
    assert main(["revisit-penalty", str(path), "--worlds", "nowhere"]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_a_refused_trajectory_leaves_the_recurrent_state_as_it_was(exported):
    _, path = exported
    env = plumeseek.Env(plumeseek.EnvConfig.preset("all_random"))
    env.reset(plumeseek.stream_episode_seed("test", 0, 3))
    obs = np.array(env.obs)
    policy = OnnxPolicy(path, revisit_penalty=1.0)
    policy.reset(1)
    no_robot = obs.copy()
    no_robot[0] = 0.0
    with pytest.raises(ValueError, match=r"channel 0 \(trajectory\) of robot 0 marks 0 cells"):
        policy.act(no_robot)
    fresh = OnnxPolicy(path)
    fresh.reset(1)
    np.testing.assert_array_equal(policy.q_values(obs), fresh.q_values(obs))
    assert policy.revisits.visits.sum() == 0


def moves_to_a_least_visited_cell(run) -> list[bool]:
    """For every move of the training episodes in a run's replay: whether it led to a cell the
    robot had stood on no more often than on any other cell a legal move reached."""
    from plumeseek.train import CHECKPOINT
    from plumeseek_runtime.belief import MOVES

    replay = torch_files.load(run / CHECKPOINT, "run file")["replay"]
    obs, actions, ends = replay["obs"].numpy(), replay["action"].numpy(), replay["end"].numpy()
    least, start = [], 0
    while start < replay["filled"]:
        visits = np.zeros(obs.shape[2:], np.int64)
        for t in range(start, ends[start]):
            ((row, col),) = np.argwhere(obs[t, 0] == plumeseek.TRAJECTORY_CURRENT)
            visits[row, col] += 1
            reach = {}
            for action, (dr, dc) in enumerate(MOVES):
                r, c = row + dr, col + dc
                if 0 <= r < visits.shape[0] and 0 <= c < visits.shape[1] and obs[t, 3, r, c] == 0:
                    reach[action] = visits[r, c]
            least.append(reach[actions[t]] == min(reach.values()))
        start = ends[start] + 1
    return least


def test_a_learner_trained_with_the_penalty_acts_with_it(tmp_path):
    """Greedy training moves (no exploration) with a penalty that outweighs every Q-value always
    go to the least visited cell in reach; without it, the untrained network's do not."""
    from plumeseek.train import train
    from test_train import small_settings

    greedy = dict(updates=20, teacher="none", warmup_episodes=0, epsilon_start=0.0, epsilon_end=0.0)
    penalised = train(small_settings(**greedy, revisit_penalty=1e6), tmp_path / "penalised", progress=False)
    assert all(moves_to_a_least_visited_cell(penalised))
    plain = train(small_settings(**greedy), tmp_path / "plain", progress=False)
    assert not all(moves_to_a_least_visited_cell(plain))
    assert json.loads((penalised / "config.json").read_text())["train"]["revisit_penalty"] == 1e6
    # Its policy.pt and its export decide with the penalty it was trained and kept with.
    from plumeseek.export import export_onnx
    from plumeseek.policy_files import load_policy

    assert load_policy(penalised / "policy.pt", small_settings().env_config()).revisits.penalty == 1e6
    assert load_policy(penalised / "policy.pt", small_settings().env_config(), revisit_penalty=0.0).revisits.penalty == 0.0
    exported = OnnxPolicy(export_onnx(penalised, tmp_path / "policy.onnx", test_episodes=20))
    assert exported.revisits.penalty == 1e6 and exported.describe()["test_results"]["revisit_penalty"] == 1e6


def moves_the_escape_allows(run) -> list[bool]:
    """For every move of the training episodes in a run's replay: whether it is one of the legal
    moves of least expected walking distance to the source (an escape at every visit's; the
    Q-values break its ties)."""
    from plumeseek.train import CHECKPOINT

    replay = torch_files.load(run / CHECKPOINT, "run file")["replay"]
    obs, actions, ends = replay["obs"].numpy(), replay["action"].numpy(), replay["end"].numpy()
    rule = RevisitRule(0.0, escape_visits=1)
    allowed, start = [], 0
    while start < replay["filled"]:
        rule.reset(1, *obs.shape[2:])
        for t in range(start, ends[start]):
            rule.visit(obs[t][None])
            preferred = np.zeros((1, 4))
            preferred[0, actions[t]] = 1.0  # wins the escape's tie, if it is among the nearest
            allowed.append(int(rule.actions(preferred)[0]) == actions[t])
        start = ends[start] + 1
    return allowed


def test_a_learner_trained_with_the_escape_acts_with_it(tmp_path):
    """Greedy training moves of a belief learner that escapes at every visit walk towards the
    posterior; an untrained network's alone do not. Its policy.pt and its export decide so."""
    from plumeseek.export import export_onnx
    from plumeseek.policy_files import load_policy
    from plumeseek.train import train
    from test_train import small_settings

    greedy = dict(updates=20, teacher="none", warmup_episodes=0, epsilon_start=0.0, epsilon_end=0.0, observation="belief")
    escaping = train(small_settings(**greedy, escape_visits=1), tmp_path / "escaping", progress=False)
    assert all(moves_the_escape_allows(escaping))
    plain = train(small_settings(**greedy), tmp_path / "plain", progress=False)
    assert not all(moves_the_escape_allows(plain))
    world = small_settings(observation="belief").env_config()
    assert load_policy(escaping / "policy.pt", world).revisits.escape_visits == 1
    assert load_policy(escaping / "policy.pt", world, escape_visits=0).revisits.escape_visits == 0
    exported = OnnxPolicy(export_onnx(escaping, tmp_path / "policy.onnx", test_episodes=20))
    assert exported.revisits.escape_visits == 1 and exported.describe()["test_results"]["escape_visits"] == 1


def test_a_model_free_learner_is_refused_the_escape():
    from test_train import small_settings

    with pytest.raises(ValueError, match="escape_visits 3 needs a belief policy"):
        small_settings(escape_visits=3)


# --------------------------------------------------------------------------- the escape
def test_an_escape_walks_towards_the_posterior_around_the_walls():
    """The source's posterior all at (2, 4) behind a wall at (2, 3): from (2, 2) the walk goes up
    or down around it (3 moves either way; the tie goes to the higher Q-value), never left, where
    the Q-values point, and only from the cell's escape_visits-th visit."""
    rule = RevisitRule(0.0, escape_visits=3)
    rule.reset(1, H, W)
    belief = {(2, 4): 1.0}
    q_at = {
        (2, 2): np.array([[0.0, 0.5, 1.0, -np.inf]]),  # right, into the wall, is masked
        (2, 1): np.array([[0.0, 0.1, 1.0, 0.2]]),
    }
    chosen = []
    for cell in [(2, 2), (2, 1), (2, 2), (2, 1), (2, 2), (2, 1)]:
        rule.visit(observation(*cell, walls=[(2, 3)], belief=belief))
        chosen.append(int(rule.actions(q_at[cell])[0]))
    # (2, 2)'s third visit escapes down; at (2, 1)'s, up, down and right lead 4 moves from the
    # source and left 6: right, by its Q-value.
    assert chosen == [LEFT, LEFT, LEFT, LEFT, DOWN, RIGHT]


def test_the_escape_leaves_the_penalised_q_values_elsewhere_and_each_robot_its_own_map():
    rule = RevisitRule(1.0, escape_visits=2)
    rule.reset(2, H, W)
    q = np.array([[0.0, 0.0, 0.3, 0.2], [0.0, 0.0, 0.3, 0.2]])
    belief = {(0, 0): 1.0}
    for cells in [((4, 4), (4, 4)), ((4, 3), (4, 3)), ((4, 4), (3, 3))]:
        rule.visit(np.concatenate([observation(*cells[0], belief=belief), observation(*cells[1], belief=belief)]))
        moves = rule.actions(q)
    # Robot 0 is back at (4, 4): it escapes up or left towards (0, 0) (7 moves either way), up by
    # the penalised Q-values (left's cell, visited once, 0.3 - 1). Robot 1 is at (3, 3) for the
    # first time: the penalised Q-values, left best.
    assert list(moves) == [UP, LEFT]
    rule.restart([0])
    assert rule.visits[0].sum() == 0 and rule.visits[1].sum() == 3
    # A new search for robot 0 on another map, a wall across row 3 but for column 0: towards
    # (4, 4) it now goes left, 7 moves, against right 9 (on the map before, right was 3 moves).
    walls, source = [(3, 1), (3, 2), (3, 3), (3, 4)], {(4, 4): 1.0}
    q = np.array([[0.0, -np.inf, 0.0, 0.5], [0.0, 0.0, 0.3, 0.2]])
    for cell in [(2, 2), (2, 1), (2, 2)]:
        rule.visit(np.concatenate([observation(*cell, walls=walls, belief=source), observation(1, 1, belief=belief)]))
    assert int(rule.actions(q)[0]) == LEFT


@pytest.mark.parametrize("value", [-1, True, 2.5, "3", None])
def test_an_escape_that_is_not_a_whole_number_at_least_zero_is_refused(value):
    with pytest.raises(ValueError, match="escape_visits must be a whole number >= 0"):
        RevisitRule(0.0, escape_visits=value)


def test_an_escape_needs_the_posterior(exported, capsys):
    rule = RevisitRule(0.0, escape_visits=3)
    rule.reset(1, H, W)
    with pytest.raises(ValueError, match="no belief channel 4: escape_visits needs the posterior"):
        rule.visit(observation(2, 2))
    folder, path = exported  # a model-free policy
    with pytest.raises(ValueError, match="escape_visits 3 needs a belief policy"):
        OnnxPolicy(path, escape_visits=3)
    with pytest.raises(ValueError, match="escape_visits 3 needs a belief policy"):
        evaluate(folder / "policy.pt", "all_random", episodes=5, escape_visits=3)
    with pytest.raises(ValueError, match="only a policy file"):
        evaluate("greedy", "all_random", episodes=5, escape_visits=3)
    assert main(["evaluate", "--policy", str(path), "--config", "all_random", "--episodes", "5", "--escape-visits", "-1"]) == 2
    assert "escape_visits must be a whole number >= 0 (0: never escape), got -1" in capsys.readouterr().err


@pytest.fixture(scope="module")
def exported_belief(tmp_path_factory):
    """A seeded random belief network's policy.pt and its export, with test results on 50 episodes."""
    folder, path, _ = export_random_policy(tmp_path_factory.mktemp("escape"), seed=6, test_episodes=50, observation="belief")
    return folder, path


def test_a_belief_policy_escapes_the_same_through_pytorch_and_onnx_runtime(exported_belief):
    folder, path = exported_belief
    assert OnnxPolicy(path).revisits.escape_visits == 0  # an export never escapes until an escape is recorded
    plain = evaluate(path, "all_random", episodes=100)
    via_torch = evaluate(folder / "policy.pt", "all_random", episodes=100, escape_visits=3)
    via_onnx = evaluate(path, "all_random", episodes=100, escape_visits=3)
    np.testing.assert_array_equal(via_torch.steps, via_onnx.steps)
    assert not np.array_equal(plain.steps, via_onnx.steps)  # the escape changes this network's decisions


def test_a_belief_policys_escape_is_chosen_with_the_penalty_and_recorded(exported_belief, tmp_path, capsys):
    _, source = exported_belief
    path = tmp_path / "policy.onnx"
    path.write_bytes(source.read_bytes())
    entries = set_revisit_rule(path, episodes=30, candidates=(0.0, 3.0))
    table = json.loads(entries["revisit_penalty_validation"])
    assert [(row["revisit_penalty"], row["escape_visits"]) for row in table] == [
        (p, e) for e in ESCAPE_VISITS for p in (0.0, 3.0)
    ]
    policy = OnnxPolicy(path)
    test = policy.describe()["test_results"]
    assert (test["revisit_penalty"], test["escape_visits"]) == (policy.revisits.penalty, policy.revisits.escape_visits)
    assert test["steps_mean"] == evaluate(path, "all_random", episodes=50).steps_mean
    assert main(["revisit-penalty", str(path), "--set", "1", "--escape-visits", "4"]) == 0
    assert "wrote revisit_penalty 1.0 and escape_visits 4" in capsys.readouterr().out
    policy = OnnxPolicy(path)
    assert (policy.revisits.penalty, policy.revisits.escape_visits) == (1.0, 4)
    assert policy.describe()["test_results"]["escape_visits"] == 4
    assert OnnxPolicy(path, escape_visits=0).revisits.escape_visits == 0  # the caller may still override it
    before = path.read_bytes()
    assert main(["revisit-penalty", str(path), "--escape-visits", "3"]) == 2
    assert "--escape-visits 3 is recorded with --set PENALTY" in capsys.readouterr().err
    damaged = tmp_path / "damaged.onnx"
    write_metadata(onnx.load(path), {"escape_visits": "3.5"}, damaged)
    with pytest.raises(ValueError, match="metadata escape_visits '3.5' is not a whole number"):
        OnnxPolicy(damaged)
    assert path.read_bytes() == before


def test_the_rule_s_former_name_still_imports_with_a_warning():
    import plumeseek_runtime

    with pytest.warns(DeprecationWarning, match="RevisitRule"):
        assert plumeseek_runtime.RevisitPenalty is RevisitRule
