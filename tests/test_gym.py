"""The Gymnasium faces: registration, env checker, spaces, vector env and autoreset."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import cogmodel  # noqa: F401  (registers the environment)
from cogmodel.env.engine import TIME_LIMIT
from cogmodel.env.gym_api import StagHuntEnv, StagHuntVectorEnv

ENV_ID = "cogmodel/StagHunt-v0"


def test_check_env_passes():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings count as failures
        check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_make_gives_the_single_env():
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, StagHuntEnv)
    assert env.action_space == gym.spaces.MultiDiscrete([5, 25])
    obs, info = env.reset(seed=0)
    assert obs["glimpse"].shape == (12, 16, 16) and obs["glimpse"].dtype == np.float32
    assert obs["location"].tolist() == [0.0, 0.0]
    assert obs in env.observation_space


def test_single_env_terminates_at_time_limit():
    env = gym.make(ENV_ID, config={"env": {"max_steps": 3}})
    env.reset(seed=0)
    for _ in range(3):
        # STAND and hold: only B's moves can end a game early
        obs, r, term, trunc, info = env.step(np.array([4, 12]))
        assert not trunc
        assert isinstance(r, float)
    assert term
    assert info["outcome"] == TIME_LIMIT


def test_render_rgb_array():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (160, 160, 3) and frame.dtype == np.uint8


def test_make_vec_is_the_batched_env():
    envs = gym.make_vec(ENV_ID, num_envs=8, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, StagHuntVectorEnv)
    assert envs.num_envs == 8
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert envs.single_action_space == gym.spaces.MultiDiscrete([5, 25])
    obs_space = envs.single_observation_space
    assert obs_space["glimpse"] == gym.spaces.Box(0.0, 1.0, (12, 16, 16), np.float32)
    assert obs_space["location"] == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert envs.action_space.shape == (8, 2)
    envs.close()


def test_vector_rollout_obs_in_space_and_final_obs():
    n = 8
    envs = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", config={"env": {"max_steps": 10}})
    obs, info = envs.reset(seed=0)
    assert obs in envs.observation_space
    envs.action_space.seed(0)
    finished = 0
    for _ in range(40):
        obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
        assert obs in envs.observation_space
        assert rew.shape == (n,) and term.shape == (n,) and trunc.shape == (n,)
        assert not trunc.any()
        if term.any():
            finished += int(term.sum())
            assert "final_obs" in info and "_final_obs" in info
            assert np.array_equal(info["_final_obs"], term) and np.array_equal(info["_final_info"], term)
            # Gymnasium's layout (SyncVectorEnv): one observation per game, None where none ended
            assert info["final_obs"].shape == (n,) and info["final_obs"].dtype == object
            assert all(o is None for o in info["final_obs"][~term])
            for i in np.flatnonzero(term):
                single = info["final_obs"][i]
                assert np.array_equal(single["location"], info["final_info"]["gaze_xy"][i])
                assert np.array_equal(obs["location"][i], [0.0, 0.0])  # the new game's first
                assert single in envs.single_observation_space
        else:
            assert "final_obs" not in info
    assert finished >= n
    envs.close()


def test_vector_games_equal_single_envs():
    n, seed = 4, 77
    envs = gym.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        config={"env": {"max_steps": 8}, "cog": {"rho_ocular": 0.05}},
    )
    singles = [gym.make(ENV_ID, config={"env": {"max_steps": 8}, "cog": {"rho_ocular": 0.05}}) for _ in range(n)]
    obs, _ = envs.reset(seed=seed)
    single_obs = [s.reset(seed=seed + i)[0] for i, s in enumerate(singles)]
    rng = np.random.default_rng(0)
    for t in range(20):
        for i in range(n):
            for k in obs:
                assert np.array_equal(obs[k][i], single_obs[i][k]), (t, i, k)
        act = np.stack([rng.integers(0, 5, n), rng.integers(0, 25, n)], axis=1)
        obs, rew, term, _, info = envs.step(act)
        for i, s in enumerate(singles):
            o, r, d, _, inf = s.step(act[i])
            assert r == pytest.approx(float(rew[i]), abs=0)
            assert d == bool(term[i])
            step_info = info["final_info"] if d else info  # an ended game's step is in final_info
            for k in ("a_pos", "b_pos", "stag", "plants", "outcome", "gaze_xy", "gaze_cost"):
                assert np.array_equal(step_info[k][i], inf[k]), k
            if d:
                for k in o:
                    assert np.array_equal(info["final_obs"][i][k], o[k])
                o, _ = s.reset()  # the vector env starts the next episode in the same step
            single_obs[i] = o
    envs.close()


def test_vector_render():
    envs = StagHuntVectorEnv(num_envs=3, render_mode="rgb_array")
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 3
    assert all(f.shape == (160, 160, 3) and f.dtype == np.uint8 for f in frames)


def test_vector_env_action_array_reused_in_place():
    envs = gym.make_vec(
        ENV_ID,
        num_envs=2,
        vectorization_mode="vector_entry_point",
        config={"cog": {"rho_ocular": 0.0}, "env": {"max_steps": 30}},
    )
    envs.reset(seed=0)
    act = np.array([[4, 12], [4, 12]])
    envs.step(act)
    act[:, 1] = 13  # the next action, written into the same array
    _, _, _, _, info = envs.step(act)
    assert info["saccade_ms"] == pytest.approx([2.7 * 0.8 + 37] * 2, abs=1e-4)
    np.testing.assert_allclose(info["gaze_xy"], [[0.4, 0.0], [0.4, 0.0]], atol=1e-6)


def test_vector_env_fresh_action_arrays_saccade():
    # the same sequence with a fresh array each step works (the control for the test above)
    envs = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", config={"cog": {"rho_ocular": 0.0}}
    )
    envs.reset(seed=0)
    envs.step(np.array([[4, 12], [4, 12]]))
    _, _, _, _, info = envs.step(np.array([[4, 13], [4, 13]]))
    assert info["saccade_ms"] == pytest.approx([2.7 * 0.8 + 37] * 2, abs=1e-4)
