"""Domain randomization (--randomize: world fields drawn per episode) in the simulator, the
evaluation and the trainer, and the marginalising belief of the infotaxis searchers."""

import json

import numpy as np
import pytest

from plumeseek._core import RANDOMIZABLE_FIELDS, Env, EnvConfig, VecEnv, make_policy
from plumeseek.cli import main
from plumeseek.evaluation import evaluate
from plumeseek.prior import marginal_prior
from plumeseek.robustness import robustness
from plumeseek.train import recipe_config, train
from test_train import REPRODUCIBLE, assert_same_run, small_settings

GRID_RANGES = {"a_s": (0.25, 4.0), "wind_offset_deg": (-90.0, 90.0), "sensor_background": (0.0, 1.0)}


@pytest.mark.parametrize(
    "ranges,message",
    [
        ({"a_s": [4.0, 0.25]}, "randomize a_s=4:0.25: LOW must be <= HIGH"),
        ({"a_c": [0.0, 1.0]}, "unknown field 'a_c'"),
        ({"sensor_dropout": [0.0, 2.0]}, "EnvConfig.sensor_dropout must be a probability"),
        ({"wind_offset_deg": [0.0, float("inf")]}, "LOW and HIGH must be finite"),
        ({"a_s": 1.0}, "randomize[a_s] must be a (low, high) pair"),
        ({"a_s": [0.5, "high"]}, "randomize[a_s] must be a pair of numbers"),
        ([("a_s", 0.5, 1.0)], "randomize must be a dict"),
    ],
)
def test_bad_ranges_are_refused_naming_the_field(ranges, message):
    with pytest.raises(ValueError) as error:
        recipe_config("fast", config="no_walls", randomize=ranges)
    assert message in str(error.value)


def test_the_command_line_parses_ranges_and_refuses_malformed_or_repeated_ones(capsys):
    with pytest.raises(SystemExit):
        main(["evaluate", "--policy", "greedy", "--randomize", "a_s=1"])
    assert "expected FIELD=LOW:HIGH" in capsys.readouterr().err
    assert main(["evaluate", "--policy", "greedy", "--randomize", "a_s=1:2", "a_s=2:3"]) == 2
    assert "--randomize: each field once, got a_s" in capsys.readouterr().err
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "greedy",
                "--config",
                "no_walls",
                "--episodes",
                "20",
                "--json",
                "--randomize",
                "sensor_background=0:1",
                "wind_offset_deg=-90:90",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["randomize"] == {"sensor_background": [0.0, 1.0], "wind_offset_deg": [-90.0, 90.0]}


def test_env_and_vec_env_draw_each_episodes_world_and_keep_the_model():
    base = EnvConfig.preset("all_random")
    env = Env(base, randomize=GRID_RANGES)
    assert set(GRID_RANGES) <= set(RANDOMIZABLE_FIELDS)
    drawn = []
    for seed in range(50):
        env.reset(seed)
        drawn.append((env.config.a_s, env.config.wind_offset_deg, env.config.sensor_background))
        assert env.model.a_s == base.a_s and env.model.sensor_background == 0.0
    drawn = np.array(drawn)
    for column, (low, high) in enumerate(GRID_RANGES.values()):
        assert low <= drawn[:, column].min() < drawn[:, column].max() <= high
    envs = VecEnv(base, 4, 0, "test", randomize=GRID_RANGES)
    envs.reset()
    assert envs.randomize == {k: tuple(v) for k, v in GRID_RANGES.items()}
    assert len({envs.env(i).config.a_s for i in range(4)}) == 4


class ReadingPolicy:
    """A recurrent-style policy whose moves depend on the readings it sees."""

    def reset(self, batch):
        self.turn = np.zeros(batch, np.int64)

    def act(self, obs):
        self.turn += obs[:, 1].sum((1, 2)).astype(np.int64)
        return self.turn % 4


def reading_callable(obs):
    return int(obs[1].sum()) % 4


@pytest.mark.parametrize(
    "policy",
    ["space_aware_infotaxis", "greedy", ReadingPolicy(), reading_callable],
    ids=["space_aware_infotaxis", "greedy", "policy-object", "callable"],
)
def test_a_range_of_one_value_evaluates_as_that_world_with_the_config_as_its_model(policy):
    base = EnvConfig.preset("no_walls")
    world = base.replace(a_s=3.0, sensor_background=0.5)
    point = evaluate(policy, base, episodes=40, randomize={"a_s": (3.0, 3.0), "sensor_background": (0.5, 0.5)})
    perturbed = evaluate(policy, world, episodes=40, model=base)
    nominal = evaluate(policy, base, episodes=40)
    np.testing.assert_array_equal(point.steps, perturbed.steps)
    np.testing.assert_array_equal(point.rewards, perturbed.rewards)
    assert not np.array_equal(point.rewards, nominal.rewards)


RANDOMIZED = dict(REPRODUCIBLE, randomize={"a_s": [0.25, 4.0], "sensor_background": [0.0, 1.0]})


def test_a_randomized_run_is_reproducible_and_its_checks_play_randomized_validation_episodes(tmp_path):
    first, second, plain = tmp_path / "first", tmp_path / "second", tmp_path / "plain"
    for out in (first, second):
        train(small_settings(**RANDOMIZED), out, progress=False)
    assert_same_run(first, second)
    train(small_settings(**REPRODUCIBLE), plain, progress=False)
    with pytest.raises(AssertionError):
        assert_same_run(first, plain)
    assert json.loads((first / "config.json").read_text())["train"]["randomize"] == RANDOMIZED["randomize"]
    # The kept check is what the policy scores on the randomized validation episodes.
    best = json.loads((first / "summary.json").read_text())["counters"]["best"]
    cfg = small_settings(**RANDOMIZED)
    check = evaluate(
        first / "policy.pt",
        cfg.env_config(),
        episodes=cfg.eval_episodes,
        seed=cfg.seed,
        stream="validation",
        randomize=cfg.randomize,
    )  # with the revisit penalty the run trained with, the file's own
    assert (check.success_rate, check.steps_mean, check.reward_mean) == (
        best["success_rate"],
        best["steps_mean"],
        best["reward_mean"],
    )


def test_the_marginal_prior_takes_the_midpoints_of_equal_bins():
    model = EnvConfig.preset("no_walls").replace(a_s=2.0)
    prior = marginal_prior(model, {"a_s": (0.5, 4.5), "wind_offset_deg": (-90.0, 90.0)}, points=2)
    assert prior == [(s / 2.0, o, 0.0) for s in (1.5, 3.5) for o in (-45.0, 45.0)]
    assert len(marginal_prior(model, GRID_RANGES, 3)) == 27
    assert marginal_prior(model, {}, 4) == [(1.0, 0.0, 0.0)]
    for ranges, points, message in [
        ({"sensor_dropout": (0.0, 0.5)}, 3, "cannot be marginalised"),
        ({"a_s": (2.0, 1.0)}, 3, "need finite LOW <= HIGH"),
        ({}, 0, "points must be"),
    ]:
        with pytest.raises(ValueError, match=message):
            marginal_prior(model, ranges, points)


def test_the_marginalising_searchers_in_the_robustness_grid(tmp_path):
    policies = ["space_aware_infotaxis", "space_aware_infotaxis+marginal", "infotaxis+marginal"]
    report = robustness("no_walls", policies, episodes=10, out=tmp_path / "wide")
    assert report["prior"] == {"ranges": {"a_s": (0.25, 4.0), "wind_offset_deg": (-90.0, 90.0)}, "points": 5, "hypotheses": 25}
    assert "marginalise over a uniform prior" in (tmp_path / "wide" / "robustness.md").read_text()
    offsets = report["axes"]["wind_offset_deg"]["results"]
    assert offsets["space_aware_infotaxis"] != offsets["space_aware_infotaxis+marginal"]
    # A prior of the model's own numbers alone is the plain searcher, cell for cell.
    exact = robustness("no_walls", policies[:2], episodes=10, out=tmp_path / "exact", prior={"a_s": (1.0, 1.0)}, prior_points=1)
    for axis in exact["axes"].values():
        assert axis["results"]["space_aware_infotaxis"] == axis["results"]["space_aware_infotaxis+marginal"]
    with pytest.raises(ValueError, match="only the infotaxis baselines"):
        evaluate("greedy", "no_walls", episodes=5, hypotheses=[(1.0, 0.0, 0.0)])
    with pytest.raises(ValueError, match=r"hypotheses\[0\].background"):
        make_policy("infotaxis", hypotheses=[(1.0, 0.0, -1.0)]).begin_episode(*started_env())


def test_evaluate_and_compare_take_the_marginalising_searchers_by_name(capsys):
    world = EnvConfig.preset("no_walls").replace(wind_offset_deg=60.0)
    named = evaluate("space_aware_infotaxis+marginal", world, episodes=10, model=EnvConfig.preset("no_walls"))
    given = evaluate(
        "space_aware_infotaxis",
        world,
        episodes=10,
        model=EnvConfig.preset("no_walls"),
        hypotheses=marginal_prior(EnvConfig.preset("no_walls"), {"a_s": (0.25, 4.0), "wind_offset_deg": (-90.0, 90.0)}),
    )
    assert named.policy == "space_aware_infotaxis+marginal"
    assert (named.steps.tolist(), named.successes.tolist()) == (given.steps.tolist(), given.successes.tolist())
    assert (
        named.steps.tolist()
        != evaluate("space_aware_infotaxis", world, episodes=10, model=EnvConfig.preset("no_walls")).steps.tolist()
    )

    command = ["evaluate", "--config", "no_walls", "--episodes", "10", "--json", "--policy", "infotaxis+marginal"]
    assert main([*command, "--prior", "a_s=0.5:2", "--prior-points", "3"]) == 0
    printed = json.loads(capsys.readouterr().out)
    exact = evaluate(
        "infotaxis", "no_walls", episodes=10, hypotheses=marginal_prior(EnvConfig.preset("no_walls"), {"a_s": (0.5, 2.0)}, 3)
    )
    assert (printed["policy"], printed["steps_mean"]) == ("infotaxis+marginal", exact.steps_mean)
    assert main(["evaluate", "--config", "no_walls", "--episodes", "5", "--policy", "greedy", "--prior-points", "3"]) == 2
    assert (
        "only a +marginal searcher (infotaxis+marginal, space_aware_infotaxis+marginal, sweep_infotaxis+marginal, walk_infotaxis+marginal) takes a prior, "
        "not 'greedy'" in capsys.readouterr().err
    )
    assert main([*command, "--prior", "sensor_dropout=0:1"]) == 2
    assert "sensor_dropout" in capsys.readouterr().err
    assert main(["compare", "--config", "no_walls", "--episodes", "5", "--policies", "space_aware_infotaxis+marginal"]) == 0
    assert "space_aware_infotaxis+marginal (ours)" in capsys.readouterr().out


def started_env():
    env = Env(EnvConfig.preset("no_walls"))
    env.reset(0)
    return env, 0


def test_a_shipped_card_gives_the_ranges_as_the_option_that_trains_them():
    from plumeseek.cli import build_parser, reproduce_overrides
    from plumeseek.reproduce import settings_options

    args = build_parser().parse_args(
        ["reproduce", "--observation", "belief", "--randomize", "a_s=0.25:4", "wind_offset_deg=-90:90"]
    )
    overrides = reproduce_overrides(args)
    assert overrides == {"observation": "belief", "randomize": {"a_s": [0.25, 4.0], "wind_offset_deg": [-90.0, 90.0]}}
    text = settings_options(overrides)
    assert text == " --observation belief --randomize a_s=0.25:4 wind_offset_deg=-90:90"
    assert reproduce_overrides(build_parser().parse_args(["reproduce"])) is None
