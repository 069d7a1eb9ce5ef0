"""VecEnv: zero-copy numpy views, caller buffers, seeding streams, autoreset and final_obs."""

import gc

import numpy as np
import pytest

import plumeseek

CONFIG = plumeseek.EnvConfig.preset("all_random")


def _actions(step, num_envs, seed=0):
    """Per-env action streams that do not depend on num_envs."""
    return np.array([np.random.default_rng([seed, i, step]).integers(4) for i in range(num_envs)], dtype=np.int64)


def test_buffers_are_views_updated_in_place():
    vec = plumeseek.VecEnv(CONFIG, 8, seed=3)
    vec.reset()
    names = ["obs", "final_obs", "rewards", "terminated", "truncated", "success", "episode_steps", "episode_seeds"]
    first = {name: getattr(vec, name) for name in names}
    assert first["obs"].shape == (8, 4, 10, 10) and first["obs"].dtype == np.float32
    assert first["obs"].flags.c_contiguous
    assert first["rewards"].dtype == np.float32 and first["rewards"].shape == (8,)
    assert first["terminated"].dtype == bool and first["success"].dtype == bool
    assert first["episode_steps"].dtype == np.int32 and first["episode_seeds"].dtype == np.uint64
    obs_before = first["obs"].copy()
    steps_before = first["episode_steps"].copy()
    ended = False
    for t in range(30):
        vec.step(_actions(t, 8))
        ended |= bool(vec.terminated.any() or vec.truncated.any())
        for name in names:
            now = getattr(vec, name)
            assert np.shares_memory(first[name], now), name
            assert now.__array_interface__["data"][0] == first[name].__array_interface__["data"][0], name
            assert not now.flags.writeable, name
    assert ended
    assert not np.array_equal(obs_before, first["obs"])  # the old view sees the new values
    assert not np.array_equal(steps_before, first["episode_steps"])
    np.testing.assert_array_equal(first["obs"], vec.obs)
    np.testing.assert_array_equal(first["rewards"], vec.rewards)
    with pytest.raises(ValueError):
        first["obs"][0, 0, 0, 0] = 1.0


def test_env_obs_is_a_slice_of_the_vec_buffer():
    vec = plumeseek.VecEnv(CONFIG, 4, seed=1)
    vec.reset()
    for i in range(4):
        sub = vec.env(i).obs
        assert np.shares_memory(sub, vec.obs[i])
        np.testing.assert_array_equal(sub, vec.obs[i])


def test_views_outlive_the_vec_env():
    vec = plumeseek.VecEnv(CONFIG, 2, seed=1)
    vec.reset()
    obs = vec.obs
    expected = obs.copy()
    del vec
    gc.collect()
    np.testing.assert_array_equal(obs, expected)


@pytest.mark.parametrize("num_envs", [1, 5])
def test_caller_obs_buffer_is_written_in_place(num_envs):
    buffer = np.full((num_envs, 4, 10, 10), -7.0, dtype=np.float32)
    address = buffer.__array_interface__["data"][0]
    vec = plumeseek.VecEnv(CONFIG, num_envs, 9, obs_buffer=buffer)
    assert np.shares_memory(vec.obs, buffer)
    vec.reset()
    assert buffer.__array_interface__["data"][0] == address
    assert not (buffer == -7.0).any()
    reference = plumeseek.VecEnv(CONFIG, num_envs, 9)
    reference.reset()
    np.testing.assert_array_equal(buffer, reference.obs)
    for t in range(20):
        vec.step(_actions(t, num_envs))
        reference.step(_actions(t, num_envs))
        np.testing.assert_array_equal(buffer, reference.obs)
        np.testing.assert_array_equal(vec.final_obs, reference.final_obs)
    # The VecEnv keeps the buffer alive.
    del buffer
    gc.collect()
    vec.step(_actions(99, num_envs))
    reference.step(_actions(99, num_envs))
    np.testing.assert_array_equal(vec.obs, reference.obs)


def test_caller_obs_buffer_can_be_a_view_of_a_bigger_array():
    big = np.zeros((2, 3, 4, 10, 10), dtype=np.float32)
    vec = plumeseek.VecEnv(CONFIG, 3, 2, obs_buffer=big[1])
    vec.reset()
    assert not big[0].any() and big[1].any()


def _run(num_envs, steps, seed, stream="train", dtype=np.int64):
    vec = plumeseek.VecEnv(CONFIG, num_envs, seed, stream=stream)
    vec.reset()
    record = {
        "obs": [vec.obs.copy()],
        "rewards": [],
        "terminated": [],
        "truncated": [],
        "success": [],
        "final_obs": [],
        "episode_seeds": [vec.episode_seeds.copy()],
        "episode_steps": [],
    }
    for t in range(steps):
        vec.step(_actions(t, num_envs).astype(dtype))
        for name in ["obs", "rewards", "terminated", "truncated", "success", "episode_seeds", "episode_steps"]:
            record[name].append(getattr(vec, name).copy())
        done = vec.terminated | vec.truncated
        record["final_obs"].append(np.where(done[:, None, None, None], vec.final_obs, 0))
    return {k: np.stack(v) for k, v in record.items()}


def test_train_stream_same_seed_same_trajectories_whatever_num_envs():
    runs = {n: _run(n, 60, seed=42) for n in (1, 3, 8)}
    for n in (1, 3):
        for name, values in runs[n].items():
            np.testing.assert_array_equal(values, runs[8][name][:, :n], err_msg=f"{name}, num_envs={n}")
    again = _run(8, 60, seed=42)
    for name, values in again.items():
        np.testing.assert_array_equal(values, runs[8][name])
    other = _run(8, 60, seed=43)
    assert not np.array_equal(other["obs"], runs[8]["obs"])


def test_int32_actions_give_the_same_run():
    a, b = _run(4, 40, seed=5), _run(4, 40, seed=5, dtype=np.int32)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


def _episode_seed_sequences(vec, steps, num_envs):
    seeds = [[vec.env(i).episode_seed] for i in range(num_envs)]
    for t in range(steps):
        vec.step(_actions(t, num_envs))
        for i in np.flatnonzero(vec.terminated | vec.truncated):
            seeds[i].append(vec.env(int(i)).episode_seed)
    return seeds


def test_train_stream_episode_seeds():
    vec = plumeseek.VecEnv(CONFIG, 4, 17)
    vec.reset()
    sequences = _episode_seed_sequences(vec, 80, 4)
    assert sum(len(seq) for seq in sequences) > 12
    for i, seq in enumerate(sequences):
        assert seq == [plumeseek.train_episode_seed(17, i, k) for k in range(len(seq))]
        assert all(plumeseek.seed_stream_of(s) == "train" for s in seq)


@pytest.mark.parametrize("stream", ["test", "validation"])
def test_held_out_streams_play_episodes_in_order(stream):
    num_envs, seed = 5, 7
    vec = plumeseek.VecEnv(CONFIG, num_envs, seed, stream=stream)
    assert vec.stream == stream and vec.seed == seed and vec.num_envs == num_envs
    vec.reset()
    np.testing.assert_array_equal(vec.episode_seeds, [plumeseek.stream_episode_seed(stream, seed, i) for i in range(num_envs)])
    sequences = _episode_seed_sequences(vec, 80, num_envs)
    indices = set()
    for i, seq in enumerate(sequences):
        assert seq == [plumeseek.stream_episode_seed(stream, seed, i + k * num_envs) for k in range(len(seq))]
        assert all(plumeseek.seed_stream_of(s) == stream for s in seq)
        indices.update(i + k * num_envs for k in range(len(seq)))
    # Together the envs play a prefix-like set of the stream's episodes: 0 .. N-1 first, no repeats.
    assert set(range(num_envs)) <= indices
    # The stream's episode is the same whoever plays it: a lone Env replays it.
    env = plumeseek.Env(CONFIG)
    vec.reset()
    for i in range(num_envs):
        env.reset(plumeseek.stream_episode_seed(stream, seed, i))
        np.testing.assert_array_equal(env.obs, vec.obs[i])
    assert plumeseek.stream_episode_seed(stream, seed, 3) == ({"validation": 1, "test": 2}[stream] << 62) | (seed << 32) | 3


def test_reset_restarts_the_episode_sequence():
    vec = plumeseek.VecEnv(CONFIG, 3, 11, stream="test")
    vec.reset()
    first = vec.obs.copy()
    for t in range(30):
        vec.step(_actions(t, 3))
    vec.reset()
    np.testing.assert_array_equal(vec.obs, first)
    assert not vec.rewards.any() and not vec.terminated.any() and not vec.episode_steps.any()


def test_autoreset_and_final_obs_against_lone_envs():
    """Each VecEnv member replayed by a lone Env on the same episode seeds and actions."""
    num_envs = 6
    vec = plumeseek.VecEnv(CONFIG, num_envs, 23)
    vec.reset()
    shadows = [plumeseek.Env(CONFIG) for _ in range(num_envs)]
    for i, shadow in enumerate(shadows):
        shadow.reset(int(vec.episode_seeds[i]))
        np.testing.assert_array_equal(vec.obs[i], shadow.obs)
    endings = {"success": 0, "crash": 0}
    for t in range(120):
        actions = _actions(t, num_envs, seed=1)
        vec.step(actions)
        for i, shadow in enumerate(shadows):
            seed_before = shadow.episode_seed
            reward, terminated, truncated, success = shadow.step(int(actions[i]))
            assert vec.rewards[i] == np.float32(reward)
            assert (vec.terminated[i], vec.truncated[i], vec.success[i]) == (terminated, truncated, success)
            assert vec.episode_steps[i] == shadow.steps
            assert vec.episode_seeds[i] == seed_before  # the episode this step belonged to
            if terminated or truncated:
                endings["success" if success else "crash"] += 1
                np.testing.assert_array_equal(vec.final_obs[i], shadow.obs)
                next_seed = vec.env(i).episode_seed
                assert next_seed != seed_before
                shadow.reset(next_seed)
                # obs already holds the first observation of the next episode.
                np.testing.assert_array_equal(vec.obs[i], shadow.obs)
                assert vec.env(i).steps == 0
            else:
                np.testing.assert_array_equal(vec.obs[i], shadow.obs)
    assert endings["success"] > 0 and endings["crash"] > 0


def test_final_obs_of_a_truncated_episode():
    config = plumeseek.EnvConfig(wall_mode="none", episode_length=2, min_start_distance=4)
    vec = plumeseek.VecEnv(config, 16, 0)
    vec.reset()
    # Two steps that undo each other can neither crash both times nor reach a source 4 away...
    seen = 0
    for _ in range(2):
        starts = [vec.env(i).start for i in range(16)]
        actions = np.array([3 if s[1] < 9 else 2 for s in starts], dtype=np.int64)
        vec.step(actions)
        vec.step(np.array([2 if a == 3 else 3 for a in actions], dtype=np.int64))
        for i in range(16):
            if vec.truncated[i]:
                seen += 1
                final = vec.final_obs[i]
                assert final[0][starts[i]] == 1.0 and np.count_nonzero(final[0]) == 2
                assert vec.episode_steps[i] == 2 and vec.rewards[i] == -10.0
                assert not vec.terminated[i] and not vec.success[i]
    assert seen > 0


def test_actions_are_all_checked_before_any_env_moves():
    vec = plumeseek.VecEnv(CONFIG, 4, 1)
    vec.reset()
    before = vec.obs.copy()
    positions = [vec.env(i).position for i in range(4)]
    with pytest.raises(ValueError, match=r"actions\[3\].*got 4"):
        vec.step(np.array([0, 1, 2, 4], dtype=np.int64))
    np.testing.assert_array_equal(vec.obs, before)
    assert [vec.env(i).position for i in range(4)] == positions
    assert all(vec.env(i).steps == 0 for i in range(4))


def test_step_before_reset():
    vec = plumeseek.VecEnv(CONFIG, 2, 1)
    with pytest.raises(RuntimeError):
        vec.step(np.zeros(2, np.int64))


def test_actions_from_a_list_and_equivalent_dtypes():
    a = plumeseek.VecEnv(CONFIG, 3, 4)
    b = plumeseek.VecEnv(CONFIG, 3, 4)
    a.reset()
    b.reset()
    a.step([1, 2, 3])
    # An int64 array whose dtype object is equal to, but not the same object as, np.int64's.
    b.step(np.array([1, 2, 3], dtype=np.dtype(np.int64).newbyteorder("=")))
    np.testing.assert_array_equal(a.obs, b.obs)
    b.step(np.array([0, 0, 0], dtype=np.longlong))
    a.step(np.array([0, 0, 0], dtype=np.int64))
    np.testing.assert_array_equal(a.obs, b.obs)
