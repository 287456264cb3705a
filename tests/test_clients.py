"""Third-party clients of ``cogmodel/StagHunt-v0``, used as their authors intend, with no
wrapper of ours: Gymnasium's episode statistics and vector env, Stable-Baselines3's Monitor,
VecMonitor and check_env, sb3-contrib's RecurrentPPO, and the two snippets of README.md's
"Use it from Stable-Baselines3 / CleanRL", run exactly as written there."""

from __future__ import annotations

import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import cogmodel  # noqa: F401  (registers the environment)
from cogmodel.env.gym_api import ENV_ID, RESERVED_INFO_KEYS

README = Path(__file__).resolve().parent.parent / "README.md"
SECTION = "## Use it from Stable-Baselines3 / CleanRL"
SHORT = {"env": {"max_steps": 6}}  # short games: many episode ends in few steps


def readme_snippets() -> dict[str, str]:
    """The Python blocks of the README section, by the library they show."""
    text = README.read_text()
    assert SECTION in text
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 2, "the section shows one Stable-Baselines3 and one CleanRL-style snippet"
    return {"sb3": blocks[0], "cleanrl": blocks[1]}


def run_snippet(code: str, name: str) -> dict:
    namespace = {"__name__": f"readme_{name}"}
    exec(compile(code, f"README.md ({name} snippet)", "exec"), namespace)
    return namespace


def vector_env(n: int, config: dict | None = None):
    return gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", config=config)


# ---- info keys -------------------------------------------------------------------------------

def test_the_env_uses_no_reserved_info_key():
    """Every key either face returns, at ordinary steps and at episode ends, against the keys
    the wrappers reserve; the vector env's final_obs pair is Gymnasium's own."""
    env = gym.make(ENV_ID, config=SHORT)
    env.reset(seed=0)
    env.action_space.seed(0)
    single, ends = set(), 0
    while ends < 3:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        single |= set(info)
        ends += terminated or truncated
    assert "episode_index" in single
    assert not single & set(RESERVED_INFO_KEYS)

    envs = vector_env(4, SHORT)
    envs.reset(seed=0)
    envs.action_space.seed(0)
    vector, ends = set(), 0
    for _ in range(12):
        _, _, terminated, _, info = envs.step(envs.action_space.sample())
        vector |= set(info)
        ends += int(terminated.sum())
    assert ends >= 4
    assert vector & set(RESERVED_INFO_KEYS) == {"final_obs", "_final_obs"}
    assert vector - {"final_obs", "_final_obs"} == single


def test_the_reserved_keys_are_those_the_wrappers_add():
    """Each key that Gymnasium's and SB3's wrappers (episode statistics, time limit, autoreset,
    vector envs) add to the env's own is in the reserved list."""
    env = gym.make(ENV_ID, config=SHORT)
    env.reset(seed=0)
    own = set(env.step([4, 12])[4])
    added = set()

    stats = gym.wrappers.RecordEpisodeStatistics(gym.make(ENV_ID, config=SHORT))
    monitor = Monitor(gym.make(ENV_ID, config=SHORT))
    limit = gym.wrappers.TimeLimit(gym.make(ENV_ID), max_episode_steps=3)  # truncates: adds no key
    autoreset = gym.wrappers.Autoreset(gym.make(ENV_ID, config=SHORT))  # resets on the next step: adds no key
    for wrapped in (stats, monitor, limit, autoreset):
        wrapped.reset(seed=0)
        done = False
        while not done:
            _, _, terminated, truncated, info = wrapped.step([4, 12])
            added |= set(info) - own
            done = terminated or truncated

    vec = VecMonitor(DummyVecEnv([lambda: gym.make(ENV_ID, config=SHORT)] * 2))
    vec.seed(0)
    vec.reset()
    for _ in range(6):
        _, _, _, infos = vec.step(np.array([[4, 12], [4, 12]]))
        for info in infos:
            added |= set(info) - own

    masks = {f"_{k}" for k in own}  # SyncVectorEnv's per-key masks (which games hold the key)
    sync = gym.wrappers.vector.RecordEpisodeStatistics(gym.vector.SyncVectorEnv(
        [lambda: gym.make(ENV_ID, config=SHORT)] * 2, autoreset_mode=AutoresetMode.SAME_STEP))
    sync.reset(seed=0)
    for _ in range(6):
        info = sync.step(np.array([[4, 12], [4, 12]]))[4]
        added |= set(info) - own - masks

    assert added == {"episode", "_episode", "final_obs", "_final_obs", "final_info", "_final_info",
                     "terminal_observation", "TimeLimit.truncated"}
    assert added <= set(RESERVED_INFO_KEYS)


def test_final_obs_is_laid_out_as_sync_vector_env_lays_it_out():
    """Same games, same actions: the batched env's final_obs equals SyncVectorEnv's over single
    envs, entry for entry (an observation where a game ended, None elsewhere)."""
    n, seed = 4, 11
    ours = vector_env(n, SHORT)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID, config=SHORT)] * n,
                                    autoreset_mode=AutoresetMode.SAME_STEP)
    ours.reset(seed=seed)
    sync.reset(seed=seed)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(15):
        act = np.stack([rng.integers(0, 5, n), rng.integers(0, 25, n)], axis=1)
        obs, rew, term, _, info = ours.step(act)
        s_obs, s_rew, s_term, _, s_info = sync.step(act)
        assert np.array_equal(rew, s_rew) and np.array_equal(term, s_term)
        assert all(np.array_equal(obs[k], s_obs[k]) for k in obs)
        assert ("final_obs" in info) == ("final_obs" in s_info)
        if "final_obs" in info:
            ends += int(term.sum())
            assert np.array_equal(info["_final_obs"], s_info["_final_obs"])
            assert info["final_obs"].dtype == s_info["final_obs"].dtype == object
            for mine, theirs in zip(info["final_obs"], s_info["final_obs"]):
                assert (mine is None) == (theirs is None)
                if mine is not None:
                    assert mine.keys() == theirs.keys()
                    assert all(np.array_equal(mine[k], theirs[k]) for k in mine)
    assert ends >= n


# ---- episode statistics ----------------------------------------------------------------------

def test_record_episode_statistics_single_reports_the_summed_rewards():
    env = gym.wrappers.RecordEpisodeStatistics(gym.make(ENV_ID))
    env.reset(seed=3)
    env.action_space.seed(3)
    episodes, total, steps = 0, 0.0, 0
    while episodes < 4:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += reward
        steps += 1
        if terminated or truncated:
            assert info["episode"]["r"] == pytest.approx(total, rel=1e-12, abs=1e-12)
            assert info["episode"]["l"] == steps == info["step"]
            episodes, total, steps = episodes + 1, 0.0, 0
            env.reset()
        else:
            assert "episode" not in info


def test_record_episode_statistics_vector_reports_the_summed_rewards():
    n = 8
    envs = gym.wrappers.vector.RecordEpisodeStatistics(vector_env(n))
    envs.reset(seed=5)
    envs.action_space.seed(5)
    total, steps, ended = np.zeros(n), np.zeros(n, dtype=int), 0
    for _ in range(60):
        _, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        total += reward
        steps += 1
        done = terminated | truncated
        if done.any():
            assert np.array_equal(info["_episode"], done)
            np.testing.assert_allclose(info["episode"]["r"][done], total[done], rtol=1e-12, atol=1e-12)
            assert np.array_equal(info["episode"]["l"][done], steps[done])
            assert np.array_equal(steps[done], info["step"][done])
            total[done], steps[done] = 0.0, 0
            ended += int(done.sum())
        else:
            assert "episode" not in info
    assert ended >= n


def test_sb3_monitor_and_vec_monitor_report_the_summed_rewards():
    with pytest.warns(UserWarning) as warned:  # SB3's advice only: it flattens a float32 image
        check_env(gym.make(ENV_ID).unwrapped)
    assert any("glimpse is an image" in str(w.message) for w in warned)
    n = 3
    monitored = DummyVecEnv([lambda: Monitor(gym.make(ENV_ID, config=SHORT))] * n)
    vec = VecMonitor(DummyVecEnv([lambda: gym.make(ENV_ID, config=SHORT)] * n))
    for venv in (monitored, vec):
        venv.seed(7)
        venv.reset()
        venv.action_space.seed(7)
        total, ended = np.zeros(n), 0
        for _ in range(20):
            _, reward, done, infos = venv.step(np.stack([venv.action_space.sample() for _ in range(n)]))
            total += reward
            for i in np.flatnonzero(done):
                assert infos[i]["episode"]["r"] == pytest.approx(total[i], rel=1e-5, abs=1e-5)
                assert infos[i]["episode"]["l"] == infos[i]["step"]
                total[i], ended = 0.0, ended + 1
            assert all("episode" not in infos[i] for i in np.flatnonzero(~done))
        assert ended >= n


# ---- the README's snippets -------------------------------------------------------------------

def test_readme_sb3_snippet_trains_recurrent_ppo_and_logs_a_finite_return(capsys):
    code = readme_snippets()["sb3"]
    # What the snippet must show: sb3-contrib's recurrent PPO through make_vec_env, no wrapper of ours.
    assert "RecurrentPPO(\"MultiInputLstmPolicy\"" in code and "make_vec_env(\"cogmodel/StagHunt-v0\"" in code
    assert not re.search(r"\bcogmodel\.", code)
    namespace = run_snippet(code, "sb3")
    logged = re.findall(r"\|\s*ep_rew_mean\s*\|\s*(\S+)\s*\|", capsys.readouterr().out)
    assert logged, "RecurrentPPO logged no ep_rew_mean"
    assert all(math.isfinite(float(v)) for v in logged)
    model = namespace["model"]
    assert model.num_timesteps >= 256 and len(logged) == model.num_timesteps // (model.n_steps * model.n_envs)
    assert model._n_updates > 0  # it trained, not only rolled out


def test_readme_cleanrl_snippet_reports_the_summed_rewards(capsys):
    """The snippet's returns, replayed on the bare vector env with the same seeds and actions."""
    namespace = run_snippet(readme_snippets()["cleanrl"], "cleanrl")
    returns = namespace["episodic_returns"]
    assert len(returns) >= 8 and "episodes, mean return" in capsys.readouterr().out
    n = namespace["envs"].num_envs
    bare = vector_env(n)
    bare.action_space.seed(0)
    bare.reset(seed=0)
    total, replayed = np.zeros(n), []
    while len(replayed) < len(returns):
        _, reward, terminated, _, _ = bare.step(bare.action_space.sample())
        total += reward
        replayed += total[terminated].tolist()
        total[terminated] = 0.0
    np.testing.assert_allclose(returns, replayed[:len(returns)], rtol=1e-12, atol=1e-12)
