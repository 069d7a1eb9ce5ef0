"""The trainer: replay windows and masks, n-step targets, a smoke run with resume, bad input,
and a learning test that cannot pass by chance."""

import csv
import dataclasses
import io
import json
import math
import os
import shutil

import numpy as np
import pytest
import torch

import plumeseek
from plumeseek import torch_files
from plumeseek.model import DRQN
from plumeseek._core import VecEnv, evaluate_baseline
from plumeseek.policy_files import TorchPolicy, load_policy_file
from plumeseek.replay import EpisodeReplay, nstep_targets
from plumeseek.rollouts import Teacher
from plumeseek.run_directory import WALL_CLOCK_FIELDS
from plumeseek.torch_files import Fields
from plumeseek.train import CHECKPOINT, LogProgress, recipe_config, q_loss, teacher_weight_at, train


def save_to_buffer(obj) -> io.BytesIO:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    buffer.seek(0)
    return buffer


def fake_episode(length: int, tag: float):
    """length moves: observations carry (tag, step) so windows can be traced back."""
    obs = np.zeros((length + 1, 4, 3, 3), np.float32)
    obs[:, 1, 0, 0] = tag
    obs[:, 1, 0, 1] = np.arange(length + 1)
    return obs, np.arange(length) % 4, np.full(length, -0.5, np.float32)


def test_nstep_targets_cut_at_the_end_and_bootstrap_only_timeouts():
    rewards = np.array([1.0, 2.0, 4.0])
    returns, discounts, boots = nstep_targets(rewards, terminated=True, gamma=0.5, n=2)
    np.testing.assert_allclose(returns, [1 + 0.5 * 2, 2 + 0.5 * 4, 4])
    np.testing.assert_allclose(discounts, [0.25, 0.0, 0.0])  # the last two reach the terminal state
    np.testing.assert_array_equal(boots, [2, 2, 1])
    _, discounts, _ = nstep_targets(rewards, terminated=False, gamma=0.5, n=2)  # a timeout
    np.testing.assert_allclose(discounts, [0.25, 0.25, 0.5])


def test_replay_windows_stay_inside_one_episode_and_mask_past_its_end():
    replay = EpisodeReplay(64, (4, 3, 3), gamma=0.9, n_step=2, state_shape=None, rng=np.random.default_rng(0))
    for tag, length in enumerate([3, 7, 12, 1], start=1):
        replay.add(*fake_episode(length, float(tag)), terminated=True)
    assert replay.transitions == 3 + 7 + 12 + 1
    batch = replay.sample(256, trace=5, burn_in=0)
    lengths = {1.0: 3, 2.0: 7, 3.0: 12, 4.0: 1}
    for obs, mask in zip(batch["obs"], batch["mask"]):
        tag = obs[0, 1, 0, 0]
        step = obs[:, 1, 0, 1]
        length = lengths[float(tag)]
        inside = obs[:, 1, 0, 0] == tag
        # observations are consecutive steps of one episode, then zero padding
        n_inside = int(inside.sum())
        assert inside[:n_inside].all() and not inside[n_inside:].any()
        np.testing.assert_array_equal(step[:n_inside], step[0] + np.arange(n_inside))
        assert step[n_inside - 1] <= length
        # the loss covers moves only (never the final observation) and at most `trace` of them
        assert mask.sum() <= 5 and mask[:n_inside].sum() == mask.sum()
        assert (step[mask] < length).all()
        assert mask[0]  # without burn-in the window starts on a sampled move
    assert (batch["boot"] < batch["obs"].shape[1]).all()


def test_replay_evicts_whole_episodes_when_it_wraps():
    replay = EpisodeReplay(20, (4, 3, 3), gamma=0.9, n_step=1, state_shape=None, rng=np.random.default_rng(1))
    for tag in range(1, 6):
        replay.add(*fake_episode(6, float(tag)), terminated=False)  # 7 slots each
    live = {float(t) for t in np.unique(replay.obs[replay.start >= 0][:, 1, 0, 0])}
    assert replay.transitions == 6 * len(live)
    assert live == {4.0, 5.0}  # episodes 1-3 were overwritten or evicted whole
    batch = replay.sample(64, trace=3, burn_in=0)
    assert set(np.unique(batch["obs"][:, 0, 1, 0, 0])) <= {4.0, 5.0}


def test_stored_state_windows_start_from_the_stored_state_with_burn_in():
    replay = EpisodeReplay(64, (4, 3, 3), gamma=0.9, n_step=1, state_shape=(2, 1, 2), rng=np.random.default_rng(2))
    obs, actions, rewards = fake_episode(10, 1.0)
    states = np.arange(11, dtype=np.float32)[:, None, None, None] * np.ones((11, 2, 1, 2), np.float32)
    replay.add(obs, actions, rewards, terminated=True, states=states)
    batch = replay.sample(64, trace=4, burn_in=3)
    first_step = batch["obs"][:, 0, 1, 0, 1]
    np.testing.assert_array_equal(batch["state"][:, 0, 0, 0], first_step)  # state of the window's first slot
    offsets = np.argmax(batch["mask"], axis=1)
    # the burn-in is 3 steps, or as many as the episode has before the sampled move
    assert ((offsets == 3) | (first_step == 0)).all() and (offsets <= 3).all()


def test_replay_state_dict_restores_the_episodes_and_the_samples():
    def empty_replay(capacity, seed):
        return EpisodeReplay(capacity, (4, 3, 3), gamma=0.9, n_step=2, state_shape=(2, 1, 2), rng=np.random.default_rng(seed))

    def filled_replay(seed):
        replay = empty_replay(40, seed)
        for tag in range(1, 8):  # 7 episodes of 6-9 slots in a ring of 40: it wraps
            obs, actions, rewards = fake_episode(5 + tag % 4, float(tag))
            states = np.full((len(obs), 2, 1, 2), tag, np.float32)
            replay.add(obs, actions, rewards, terminated=tag % 2 == 0, states=states, teacher_actions=(actions + 1) % 4)
        return replay

    original = filled_replay(3)
    assert original.position < original.filled  # it wrapped
    saved = torch.load(save_to_buffer(original.state_dict()), weights_only=True)
    restored = empty_replay(40, 4)
    restored.check_state(Fields(saved, "the test's replay"), 4)
    restored.load_state_dict(saved)
    for name in EpisodeReplay.SLOT_ARRAYS:
        np.testing.assert_array_equal(getattr(restored, name), getattr(original, name), err_msg=name)
    assert (restored.position, restored.filled, restored.transitions) == (
        original.position,
        original.filled,
        original.transitions,
    )
    restored.rng, original.rng = np.random.default_rng(5), np.random.default_rng(5)
    expected, got = original.sample(16, trace=3, burn_in=2), restored.sample(16, trace=3, burn_in=2)
    for key in expected:
        np.testing.assert_array_equal(got[key], expected[key], err_msg=key)
    with pytest.raises(ValueError, match="field 'capacity' must be this run's replay_size 50, got 40"):
        empty_replay(50, 0).check_state(Fields(saved, "the test's replay"), 4)


def test_teacher_plays_the_episodes_its_baseline_plays():
    """Acting on the teacher's moves in a VecEnv (with autoreset) must replay exactly the
    episodes the C++ evaluation loop plays with that searcher on the same seeds."""
    config = plumeseek.EnvConfig.preset("all_random")
    envs = VecEnv(config, 4, seed=3, stream="train")
    envs.reset()
    teacher = Teacher("space_aware_infotaxis", envs)
    teacher.start(range(4))
    seeds, steps, success = [], [], []
    current = envs.episode_seeds.copy()
    while len(seeds) < 40:
        envs.step(teacher.moves().copy())
        ended = np.flatnonzero(envs.terminated | envs.truncated)
        for i in ended:
            seeds.append(int(current[i]))
            steps.append(int(envs.episode_steps[i]))
            success.append(bool(envs.success[i]))
        current = envs.episode_seeds.copy()
        teacher.start(ended)
    expected = evaluate_baseline("space_aware_infotaxis", config, np.array(seeds, np.uint64))
    np.testing.assert_array_equal(steps, expected["steps"])
    np.testing.assert_array_equal(success, expected["success"])
    assert np.mean(success) > 0.8


def test_teacher_labels_random_walks_with_legal_moves():
    config = plumeseek.EnvConfig.preset("all_random")
    envs = VecEnv(config, 8, seed=4, stream="train")
    envs.reset()
    teacher = Teacher("infotaxis", envs)
    teacher.start(range(8))
    rng = np.random.default_rng(0)
    model = DRQN(recipe_config("fast").network(config))
    for _ in range(200):
        labels = teacher.moves()
        legal = model.legal_actions(torch.tensor(envs.obs)).numpy()
        assert legal[np.arange(8), labels].all()
        envs.step(rng.integers(0, 4, size=8))
        teacher.start(np.flatnonzero(envs.terminated | envs.truncated))


def test_the_teacher_weight_holds_then_decays_linearly_to_its_end_value():
    cfg = recipe_config("fast", teacher_weight=10.0, teacher_weight_end=2.0, teacher_anneal_start=100, teacher_anneal_updates=50)
    assert [teacher_weight_at(cfg, u) for u in (0, 100, 125, 150, 10_000)] == [10.0, 10.0, 6.0, 2.0, 2.0]
    assert teacher_weight_at(dataclasses.replace(cfg, teacher_anneal_updates=0), 10_000) == 10.0
    assert teacher_weight_at(dataclasses.replace(cfg, teacher="none"), 0) == 0.0


@pytest.mark.parametrize("temperature", [0.0, 0.5])
def test_margin_loss_is_dqfd_large_margin_over_legal_moves(temperature):
    cfg = recipe_config(
        "fast",
        config="no_walls",
        teacher="space_aware_infotaxis",
        teacher_weight=1.0,
        teacher_margin=0.8,
        teacher_temperature=temperature,
    )
    env_config = cfg.env_config()
    model = DRQN(cfg.network(env_config))
    replay = EpisodeReplay(500, env_config.obs_shape, cfg.gamma, cfg.n_step, None, np.random.default_rng(0))
    envs = VecEnv(env_config, 1, seed=5, stream="train")
    for _ in range(3):
        envs.reset()
        obs, actions, labels = [envs.obs.copy()], [], []
        while True:
            legal = np.flatnonzero(model.legal_actions(torch.tensor(envs.obs)).numpy()[0])
            actions.append(int(legal[len(actions) % len(legal)]))
            labels.append(int(legal[0]))
            envs.step(np.array(actions[-1:]))
            obs.append(envs.final_obs.copy() if envs.terminated[0] or envs.truncated[0] else envs.obs.copy())
            if envs.terminated[0] or envs.truncated[0]:
                break
        replay.add(
            np.concatenate(obs),
            np.array(actions),
            np.zeros(len(actions), np.float32),
            bool(envs.terminated[0]),
            teacher_actions=np.array(labels),
        )
    batch = replay.sample(16, cfg.trace, 0)
    with torch.no_grad():
        total = q_loss(model, model, batch, cfg, "cpu", teacher_weight_at(cfg, 0)).item()
        td_only = q_loss(model, model, batch, cfg, "cpu", 0.0).item()
        q = model(torch.as_tensor(batch["obs"]))[0]  # masked: -inf on illegal moves
        label = torch.as_tensor(batch["teacher_action"])
        wanted = torch.as_tensor(batch["mask"]) & (label >= 0)
        q_label = q.gather(-1, label.clamp(min=0).unsqueeze(-1)).squeeze(-1)
        margins = torch.full_like(q, 0.8).scatter(-1, label.clamp(min=0).unsqueeze(-1), 0.0)
        # The hard max of DQfD, or its softmax at the temperature; illegal moves are -inf in q.
        best = temperature * torch.logsumexp((q + margins) / temperature, -1) if temperature else (q + margins).amax(-1)
        expected = (best - q_label)[wanted].mean().item()
    assert expected > 0
    assert total - td_only == pytest.approx(expected, rel=1e-4)


def small_settings(**overrides):
    settings = dict(
        config="no_walls",
        height=6,
        width=6,
        conv="padded",
        num_envs=8,
        batch_size=8,
        trace=6,
        learning_starts=200,
        replay_ratio=0.5,
        warmup_episodes=20,
        eval_episodes=30,
        eval_updates=10**9,
        checkpoint_updates=10**9,
        replay_size=5000,
        threads=1,
    )  # the suite may share the cores with other work
    settings.update(overrides)
    return recipe_config("fast", **settings)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "smoke"
    train(small_settings(updates=150), out, progress=False)
    return out


def test_smoke_run_writes_every_output(smoke_run):
    for name in ("config.json", "metrics.csv", "validation.csv", CHECKPOINT, "policy.pt", "training_curves.png", "summary.json"):
        assert (smoke_run / name).is_file(), name
    assert list((smoke_run / "tensorboard").glob("events.out.tfevents.*"))
    with open(smoke_run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    losses = [float(r["loss"]) for r in rows if r["loss"]]
    assert losses and all(math.isfinite(v) for v in losses)
    summary = json.loads((smoke_run / "summary.json").read_text())
    assert summary["counters"]["updates"] >= 150
    model, payload = load_policy_file(smoke_run / "policy.pt")
    assert payload["env_config"]["height"] == 6 and model.config.conv == "padded"
    libraries = json.loads((smoke_run / "config.json").read_text())["libraries"]
    assert libraries == {"torch": torch.__version__, "numpy": np.__version__}  # what a seed's weights depend on


def test_resume_continues_the_counters_and_the_policy(smoke_run, tmp_path):
    run = tmp_path / "resumed"
    shutil.copytree(smoke_run, run)
    before = torch_files.load(run / CHECKPOINT, "run file")
    model = DRQN(load_policy_file(run / "policy.pt")[0].config)
    model.load_state_dict(before["online"])
    obs = np.zeros((1, 4, 6, 6), np.float32)
    obs[0, 0, 2, 3] = 1.0
    obs[0, 1, 2, 3] = 2.0
    action_before = TorchPolicy(model).act(obs)
    # A budget already spent: resume loads, takes no update, and checkpoints the same state.
    cfg = small_settings(updates=before["counters"]["updates"])
    train(cfg, run, resume=True, progress=False)
    after = torch_files.load(run / CHECKPOINT, "run file")
    assert after["counters"]["updates"] == before["counters"]["updates"]
    assert after["counters"]["resumes"] == before["counters"]["resumes"] + 1
    assert before["replay"]["transitions"] > 0
    for key, value in before["replay"].items():  # the replay comes back whole
        assert torch.equal(after["replay"][key], value) if torch.is_tensor(value) else after["replay"][key] == value, key
    model.load_state_dict(after["online"])
    assert TorchPolicy(model).act(obs) == action_before
    # A larger budget continues from there.
    train(small_settings(updates=before["counters"]["updates"] + 40), run, resume=True, progress=False)
    later = torch_files.load(run / CHECKPOINT, "run file")
    assert later["counters"]["updates"] >= before["counters"]["updates"] + 40
    assert later["counters"]["episodes"] > before["counters"]["episodes"]
    assert (
        json.loads((run / "config.json").read_text())["train"]["updates"] == before["counters"]["updates"] + 40
    )  # the budget it now trains to
    # New episodes join the old ones (the small replay has not wrapped yet).
    kept = before["replay"]["filled"]
    assert later["replay"]["filled"] > kept and later["replay"]["transitions"] > before["replay"]["transitions"]
    assert torch.equal(later["replay"]["obs"][:kept], before["replay"]["obs"])


def test_a_resumed_run_is_unfinished_until_it_ends_again(smoke_run, tmp_path, monkeypatch):
    """A finished run gone on with a larger budget drops its summary.json, which marks a finished
    run, until it writes a new one: one stopped on the way is never taken for finished."""
    run = tmp_path / "resumed"
    shutil.copytree(smoke_run, run)
    done = json.loads((run / "summary.json").read_text())["counters"]["updates"]

    def stopped(*args, **kwargs):
        raise RuntimeError("stopped on the way")

    monkeypatch.setattr(plumeseek.train, "q_loss", stopped)
    with pytest.raises(RuntimeError, match="stopped on the way"):
        train(small_settings(updates=done + 40), run, resume=True, progress=False)
    assert not (run / "summary.json").exists()
    monkeypatch.undo()
    train(small_settings(updates=done + 40), run, resume=True, progress=False)
    assert json.loads((run / "summary.json").read_text())["counters"]["updates"] >= done + 40


def test_resume_of_a_checkpoint_without_a_replay_refills_it(smoke_run, tmp_path):
    """Checkpoints written before the replay was checkpointed still resume, from an empty replay."""
    run = tmp_path / "old"
    shutil.copytree(smoke_run, run)
    checkpoint = torch_files.load(run / CHECKPOINT, "run file")
    old_obs = checkpoint.pop("replay")["obs"]
    for key in ("playing", "lstm", "loop"):  # nor the episodes in progress
        checkpoint.pop(key)
    torch.save(checkpoint, run / CHECKPOINT)
    done = checkpoint["counters"]["updates"]
    train(small_settings(updates=done + 20), run, resume=True, progress=False)
    later = torch_files.load(run / CHECKPOINT, "run file")
    assert later["counters"]["updates"] >= done + 20
    assert later["replay"]["transitions"] >= small_settings().learning_starts  # refilled before updating
    assert not torch.equal(later["replay"]["obs"][:10], old_obs[:10])  # with new episodes from slot 0


def test_channels_pool_and_crop_set_the_shape_of_the_convolutions():
    from plumeseek.model import DRQN

    cfg = recipe_config("fast", observation="belief", centred=True, channels=8)
    net = DRQN(cfg.network(cfg.env_config()))
    assert [conv.out_channels for conv in net.convs] == [8, 8, 8]
    assert net.project.in_features == 8 * 19 * 19
    pooled = DRQN(recipe_config("fast", observation="belief", centred=True, channels=8, pool=2).network(cfg.env_config()))
    assert pooled.project.in_features == 8 * 10 * 10  # ceil(19 / 2) = 10
    with pytest.raises(ValueError, match=r"pool needs conv='padded'.*pool=2"):
        recipe_config("fast", conv="valid", pool=2)
    cropped = DRQN(recipe_config("fast", observation="belief", centred=True, channels=8, crop=5).network(cfg.env_config()))
    assert cropped.project.in_features == 8 * 11 * 11


@pytest.mark.parametrize(
    "field,value",
    [
        ("config", "maze"),
        ("recipe", "slow"),
        ("lr", 0.0),
        ("lr", -1e-3),
        ("batch_size", 0),
        ("trace", 0),
        ("minutes", -5.0),
        ("minutes", float("nan")),
        ("updates", 0),
        ("eval_updates", 0),
        ("checkpoint_updates", -1),
        ("num_envs", 0),
        ("channels", 0),
        ("pool", 0),
        ("crop", -1),
        ("loss", "l1"),
        ("sequence_state", "random"),
        ("teacher", "oracle"),
        ("teacher", "greedy"),
        ("teacher_weight", -1.0),
        ("teacher_margin", float("nan")),
        ("teacher_weight_end", -0.5),
        ("teacher_anneal_start", -1),
        ("teacher_anneal_updates", -10),
        ("teacher_temperature", -0.1),
        ("revisit_penalty", -1.0),
        ("revisit_penalty", float("nan")),
        ("escape_visits", -1),
    ],
)
def test_bad_settings_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        recipe_config("fast", **{field: value}) if field != "recipe" else recipe_config(value)


def test_unknown_setting_and_small_valid_grid_are_refused():
    with pytest.raises(ValueError, match="learning_rate"):
        recipe_config("fast", learning_rate=1e-3)
    with pytest.raises(ValueError, match="conv='valid'"):
        recipe_config("fast", height=5, width=5, conv="valid", edge_walls=False)


def test_resume_refuses_missing_truncated_and_mismatched_runs(smoke_run, tmp_path):
    with pytest.raises(ValueError, match="no such run directory"):
        train(small_settings(), tmp_path / "nowhere", resume=True, progress=False)
    run = tmp_path / "broken"
    shutil.copytree(smoke_run, run)
    data = (run / CHECKPOINT).read_bytes()
    (run / CHECKPOINT).write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or unreadable"):
        train(small_settings(), run, resume=True, progress=False)
    (run / CHECKPOINT).write_bytes(data)
    with pytest.raises(ValueError, match="another shape"):
        train(small_settings(conv="valid", height=10, width=10), run, resume=True, progress=False)


def test_a_checkpoint_older_than_a_network_setting_resumes_with_its_default(smoke_run, tmp_path):
    """A checkpoint written before NetworkConfig.pool existed was trained unpooled: it resumes,
    and one whose other settings differ is still refused."""
    import dataclasses

    import torch

    from plumeseek.train import load_run_config

    run = tmp_path / "older"
    shutil.copytree(smoke_run, run)
    checkpoint = torch_files.load(run / CHECKPOINT, "run file")
    del checkpoint["network_config"]["pool"]
    torch.save(checkpoint, run / CHECKPOINT)
    cfg = load_run_config(run)
    resumed = train(dataclasses.replace(cfg, updates=cfg.updates + 2), run, resume=True, progress=False)
    assert json.loads((resumed / "summary.json").read_text())["counters"]["updates"] == cfg.updates + 2
    checkpoint["network_config"]["channels"] = 4
    torch.save(checkpoint, run / CHECKPOINT)
    with pytest.raises(ValueError, match="another shape"):
        train(dataclasses.replace(cfg, updates=cfg.updates + 4), run, resume=True, progress=False)


def test_an_existing_run_is_never_overwritten(smoke_run):
    before = {p.name: p.read_bytes() for p in smoke_run.iterdir() if p.is_file()}
    with pytest.raises(ValueError, match="already holds files"):
        train(small_settings(), smoke_run, progress=False)
    assert {p.name: p.read_bytes() for p in smoke_run.iterdir() if p.is_file()} == before


def read_rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def without_wall_clock(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in WALL_CLOCK_FIELDS} for row in rows]


def assert_same_run(a, b) -> None:
    """Bit-identical weights (policy.pt and the final checkpoint's networks and optimizer) and
    identical metrics and checks, apart from the wall-clock columns."""
    policy_a, policy_b = (torch_files.load(r / "policy.pt", "run file") for r in (a, b))
    for key, value in policy_a["state_dict"].items():
        assert torch.equal(value, policy_b["state_dict"][key]), f"policy.pt: {key}"
    check_a, check_b = (torch_files.load(r / CHECKPOINT, "run file") for r in (a, b))
    for net in ("online", "target"):
        for key, value in check_a[net].items():
            assert torch.equal(value, check_b[net][key]), f"{net}: {key}"
    for state_a, state_b in zip(check_a["optimizer"]["state"].values(), check_b["optimizer"]["state"].values()):
        assert all(torch.equal(state_a[k], state_b[k]) for k in state_a)
    for name in ("metrics.csv", "validation.csv", "validation_worlds.csv"):
        rows_a, rows_b = without_wall_clock(read_rows(a / name)), without_wall_clock(read_rows(b / name))
        assert rows_a == rows_b, name
    summary_a, summary_b = (json.loads((r / "summary.json").read_text())["counters"] for r in (a, b))
    for key in ("episodes", "env_steps", "updates"):
        assert summary_a[key] == summary_b[key], key


# Small enough to run in seconds, with a teacher, checks between checkpoints, episodes in
# progress and the revisit penalty's visit counts at every checkpoint: every piece of state a
# resume must restore.
REPRODUCIBLE = dict(updates=300, eval_updates=75, checkpoint_updates=50, teacher="space_aware_infotaxis", revisit_penalty=1.0)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "uninterrupted"
    train(small_settings(**REPRODUCIBLE), out, progress=False)
    return out


@pytest.mark.parametrize("threads", [1, 2])
def test_the_same_seed_gives_the_same_run(uninterrupted, tmp_path, threads):
    # The module's uninterrupted run has these settings at one thread: it is the first of two there.
    runs = [uninterrupted] if threads == 1 else []
    while len(runs) < 2:
        runs.append(train(small_settings(**REPRODUCIBLE, threads=threads), tmp_path / f"run{len(runs)}", progress=False))
    assert_same_run(*runs)


def test_another_seed_gives_another_run(uninterrupted, tmp_path):
    other = tmp_path / "other"
    train(small_settings(**REPRODUCIBLE, seed=1), other, progress=False)
    with pytest.raises(AssertionError):
        assert_same_run(uninterrupted, other)


def cli_train(out, *extra):
    import sys

    return [
        sys.executable,
        "-m",
        "plumeseek",
        "train",
        "--config",
        "no_walls",
        "--height",
        "6",
        "--width",
        "6",
        "--conv",
        "padded",
        "--num-envs",
        "8",
        "--batch-size",
        "8",
        "--trace",
        "6",
        "--learning-starts",
        "200",
        "--replay-ratio",
        "0.5",
        "--warmup-episodes",
        "20",
        "--eval-episodes",
        "30",
        "--replay-size",
        "5000",
        "--threads",
        "1",
        "--quiet",
        "--out",
        str(out),
        *extra,
    ]


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGKILL"])
def test_ctrl_c_or_a_kill_then_resume_ends_with_the_uninterrupted_weights(uninterrupted, tmp_path, signal_name):
    """A run stopped by Ctrl-C (it finishes the step and checkpoints) or killed (it keeps its last
    periodic checkpoint, with checks and metrics written after it) and resumed ends with the same
    weights, metrics and checks as the run that was never stopped."""
    import signal
    import subprocess
    import sys

    flags = [f"--{k.replace('_', '-')}={v}" for k, v in REPRODUCIBLE.items()]
    run = tmp_path / "run"
    # The signal comes right after the first checkpoint is written: an event, not a moment in time.
    stopped_run = subprocess.run(
        [sys.executable, "-c", SIGNAL_AT_WRITE, "checkpoint.pt", "1", "after", signal_name, *cli_train(run, *flags)[3:]],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    out, err = stopped_run.stdout, stopped_run.stderr
    assert not (run / "summary.json").exists(), "the run finished before it was stopped"
    if signal_name == "SIGINT":
        assert stopped_run.returncode == 130 and "Traceback" not in err, err
        assert "plumeseek train --resume" in out
    else:
        assert stopped_run.returncode == -signal.SIGKILL, err[-2000:]
    stopped = torch_files.load(run / CHECKPOINT, "run file")["counters"]
    assert 0 < stopped["updates"] < REPRODUCIBLE["updates"]
    resumed = subprocess.run(
        [sys.executable, "-m", "plumeseek", "train", "--resume", str(run), "--quiet"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads((run / "summary.json").read_text())["counters"]["resumes"] == 1
    assert_same_run(uninterrupted, run)
    assert (run / "training_curves.png").is_file()


def test_the_minutes_cap_stops_a_run_and_says_so(tmp_path, monkeypatch):
    """The trainer's clock, replaced by one on which an hour passes between any two readings:
    a 30-minute cap is spent before the first update, whatever the host's speed."""
    import plumeseek.train

    class SlowHours:
        def __init__(self):
            self.seconds = 0.0

        def perf_counter(self) -> float:
            self.seconds += 3600.0
            return self.seconds

    monkeypatch.setattr(plumeseek.train, "time", SlowHours())
    out = train(small_settings(updates=10**6, minutes=30), tmp_path / "capped", progress=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_by"] == "minutes" and summary["counters"]["updates"] < 10**6


def test_resume_refuses_other_settings_on_the_command_line(smoke_run, tmp_path):
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "plumeseek", "train", "--resume", str(smoke_run), "--lr", "0.1"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert out.returncode == 2 and "only --updates and --minutes may change, got --lr" in out.stderr


def test_every_setting_parses_from_the_command_line():
    """Each TrainConfig field has a --flag that takes a value of the field's type (fields with a
    default_factory, such as threads, included)."""
    import dataclasses

    from plumeseek.cli import build_parser
    from plumeseek.train import TrainConfig
    from plumeseek.worlds import ranges_of

    defaults = TrainConfig()
    # config, recipe and world come from --config, --recipe and --world / --set (test_worlds.py);
    # randomize from --randomize FIELD=LOW:HIGH ... (test_randomization.py), mix from --mix WORLD ...
    names = [f.name for f in dataclasses.fields(TrainConfig) if f.name not in ("config", "recipe", "world", "randomize", "mix")]
    argv = ["train", "--randomize", "a_s=0.5:2", "sensor_background=0:1", "--mix", "room", "hall@80x60"]
    for name in names:
        value, flag = getattr(defaults, name), name.replace("_", "-")
        if isinstance(value, bool):
            argv.append(f"--{flag}" if value else f"--no-{flag}")
        else:
            argv += [f"--{flag}", str(value)]
    args = build_parser().parse_args(argv)
    for name in names:
        assert getattr(args, name) == getattr(defaults, name), name
    assert ranges_of(args.randomize) == {"a_s": [0.5, 2.0], "sensor_background": [0.0, 1.0]}
    assert args.mix == ["room", "hall@80x60"]


def test_every_train_option_has_a_one_line_help():
    import argparse

    from plumeseek.cli import build_parser

    subcommands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    train_options = [a for a in subcommands.choices["train"]._actions if a.option_strings]
    assert len(train_options) > 40
    assert [a.option_strings for a in train_options if not a.help] == []


# Run by a training subprocess: on the nth os.replace onto a file named TARGET it either kills
# itself with SIGKILL in the middle of writing the new file (its temporary copy cut to half, the
# old file untouched), or sends itself SIGNAL right after the new file took the old one's place.
SIGNAL_AT_WRITE = r"""
import os, signal, sys
target, nth, moment, signal_name = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
real_replace, seen = os.replace, 0
def replace(src, dst, *args, **kwargs):
    global seen
    if os.path.basename(os.fspath(dst)) != target:
        return real_replace(src, dst, *args, **kwargs)
    seen += 1
    if seen == nth and moment == "mid-write":
        with open(src, "r+b") as f:
            f.truncate(os.path.getsize(src) // 2)
        os.kill(os.getpid(), signal.SIGKILL)
    real_replace(src, dst, *args, **kwargs)
    if seen == nth and moment == "after":
        os.kill(os.getpid(), getattr(signal, signal_name))
os.replace = replace
from plumeseek.cli import main
sys.exit(main(sys.argv[5:]))
"""


def assert_whole_run_files(run) -> None:
    """What a kill may leave: no partial policy.pt, checkpoint.pt or CSV file."""
    from plumeseek.policy_files import load_policy_file

    if (run / "policy.pt").exists():
        load_policy_file(run / "policy.pt")
    if (run / CHECKPOINT).exists():
        assert "online" in torch_files.load(run / CHECKPOINT, "run file")
    for name in ("metrics.csv", "validation.csv"):
        for row in read_rows(run / name):  # a cut row would miss cells (None) or hold a cut number
            assert None not in row.values() and None not in row, name
            [float(value) for value in row.values() if value != ""]  # (loss is empty before the first update)


def test_kills_in_the_middle_of_every_kind_of_write_always_resume_to_the_uninterrupted_weights(uninterrupted, tmp_path):
    """Killed before its first checkpoint, in the middle of writing a checkpoint, a policy.pt and
    the metrics, and right after a checkpoint: each time the run directory holds only whole
    files, the run resumes, and it ends exactly where the run that was never killed ends."""
    import subprocess
    import sys

    flags = [f"--{k.replace('_', '-')}={v}" for k, v in REPRODUCIBLE.items()]
    run = tmp_path / "run"
    start = cli_train(run, *flags)[3:]  # the arguments after `python -m plumeseek`
    resume = ["train", "--resume", str(run), "--quiet"]
    # (file, which write of it in this process, when): metrics.csv's first write is its header.
    kills = [
        ("metrics.csv", 2, "mid-write"),
        ("checkpoint.pt", 2, "mid-write"),
        ("policy.pt", 1, "mid-write"),
        ("metrics.csv", 1, "mid-write"),
        ("checkpoint.pt", 1, "after"),
        ("validation.csv", 1, "after"),
    ]
    for k, (target, nth, moment) in enumerate(kills):
        argv = start if k == 0 else resume
        killed = subprocess.run(
            [sys.executable, "-c", SIGNAL_AT_WRITE, target, str(nth), moment, "SIGKILL", *argv],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert killed.returncode == -9, (target, nth, moment, killed.stderr[-2000:])
        assert not (run / "summary.json").exists()
        assert_whole_run_files(run)
        if k == 0:
            assert not (run / CHECKPOINT).exists()  # killed before its first checkpoint: --resume starts it over
    finished = subprocess.run(
        [sys.executable, "-m", "plumeseek", *resume], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert finished.returncode == 0, finished.stderr
    assert_whole_run_files(run)
    assert_same_run(uninterrupted, run)


def test_progress_in_a_log_is_a_few_whole_lines(tmp_path, capsys):
    """With stderr not a terminal (a log file, CI): no carriage returns, one line per validation
    check and per tenth of the budget, a start and an end, each with the rate and time left."""
    train(small_settings(updates=200, eval_updates=50), tmp_path / "run", progress=True)
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = err.strip().splitlines()
    checks = [line for line in lines if "validation: success" in line]
    assert len(checks) == 200 // 50
    assert len(lines) <= 1 + LogProgress.LINES + len(checks) + 1, lines
    assert lines[0].endswith("starting at update 0 of 200") and "finished: update 200/200" in lines[-1]
    assert all(line.startswith("[train no_walls] ") for line in lines)
    assert any("upd/s" in line and "min left" in line for line in checks)


def test_the_default_thread_count_is_the_free_cores_and_is_recorded(tmp_path):
    """threads 0 (the default) trains with the cores free at the start, at most 2, and
    config.json records the count used, so a resume or a rerun can use it again."""
    from plumeseek.train import free_cores

    assert 1 <= free_cores(0.05) <= (os.cpu_count() or 1)
    run = train(small_settings(updates=20, threads=0), tmp_path / "run", progress=False)
    recorded = json.loads((run / "config.json").read_text())["train"]["threads"]
    assert recorded in (1, 2) and recorded <= (os.cpu_count() or 1)
    assert json.loads((run / "summary.json").read_text())["config"]["threads"] == recorded


def test_a_run_directory_of_plumeseek_0_1_0_names_its_recipe_preset(tmp_path):
    from plumeseek.cli import build_parser
    from plumeseek.train import load_run_config

    run = tmp_path / "old"
    run.mkdir()
    settings = dataclasses.asdict(recipe_config("paper", config="no_walls"))
    settings["preset"] = settings.pop("recipe")
    (run / "config.json").write_text(json.dumps({"train": settings}))
    assert load_run_config(run).recipe == "paper"
    assert build_parser().parse_args(["train", "--preset", "paper"]).recipe == "paper"
