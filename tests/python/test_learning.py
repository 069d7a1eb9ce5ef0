"""Learning itself, budgeted in updates: short trainings on 5 x 5 no_walls, with the teacher and
from rewards alone, against the random walk on unseen test episodes. A file of its own, so that
the suite's workers run it beside test_train.py."""

import pytest

import plumeseek
from plumeseek.evaluation import evaluate
from plumeseek.policy_files import load_policy_file
from plumeseek.train import train
from test_train import read_rows, small_settings

# Updates per learner on 5 x 5 with small_settings. The run is the same on every host, so the bound
# below holds with the margin measured at these budgets: 97.7 % (teacher) and 81.3 % (rewards
# alone) of the test episodes, against the bound's 70.3 %.
LEARNING_TEST_UPDATES = {"space_aware_infotaxis": 800, "none": 2_500}


@pytest.mark.parametrize("teacher", LEARNING_TEST_UPDATES)
def test_short_training_beats_the_random_walk_by_a_wide_margin(tmp_path, teacher):
    """5 x 5 no_walls: a random walk finds the source in about a third of the test episodes; a
    short training, with the teacher or from rewards alone, must do far better on unseen (test)
    episodes. Budgeted in updates, so a slow host takes longer but learns the same."""
    config = plumeseek.EnvConfig.preset("no_walls").replace(height=5, width=5)
    random_rate = evaluate("random", config, episodes=300, seed=0).success_rate
    updates = LEARNING_TEST_UPDATES[teacher]
    cfg = small_settings(height=5, width=5, updates=updates, eval_updates=updates // 5, teacher=teacher)
    run = train(cfg, tmp_path / "learn", progress=False)
    learned = evaluate(run / "policy.pt", config, episodes=300, seed=0)
    assert learned.success_rate >= min(0.95, random_rate + 0.4), (learned.success_rate, random_rate)
    # policy.pt is the validation check with the highest mean return, the first of equals
    checks = read_rows(run / "validation.csv")
    assert [int(c["updates"]) for c in checks] == [updates // 5 * k for k in range(1, 6)]
    kept = max(checks, key=lambda c: float(c["reward_mean"]))
    _, payload = load_policy_file(run / "policy.pt")
    assert payload["validation"]["updates"] == int(kept["updates"])
    assert payload["validation"]["reward_mean"] == pytest.approx(float(kept["reward_mean"]))
