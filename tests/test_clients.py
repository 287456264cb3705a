"""Third-party clients of ``cogmodel/StagHunt-v0``, used as their authors intend, with no
wrapper of ours: Gymnasium's episode statistics and vector env, Stable-Baselines3's Monitor,
VecMonitor and check_env, sb3-contrib's RecurrentPPO, and the two snippets of docs/environment.md's
"Third-party clients: Stable-Baselines3 and CleanRL", run exactly as written there."""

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

README = Path(__file__).resolve().parent.parent / "docs" / "environment.md"
SECTION = "## Third-party clients: Stable-Baselines3 and CleanRL"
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
    the wrappers reserve; the vector env's final_obs and final_info pairs are Gymnasium's own,
    and its other keys are the single env's, each with its mask."""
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
    vector, final, ends = set(), set(), 0
    for _ in range(12):
        _, _, terminated, _, info = envs.step(envs.action_space.sample())
        vector |= set(info)
        final |= set(info.get("final_info", ()))
        ends += int(terminated.sum())
    assert ends >= 4
    gymnasium_own = {"final_obs", "_final_obs", "final_info", "_final_info"}
    assert vector & set(RESERVED_INFO_KEYS) == gymnasium_own
    assert vector - gymnasium_own == final == single | {f"_{k}" for k in single}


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
    sync = gym.wrappers.vector.RecordEpisodeStatistics(
        gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID, config=SHORT)] * 2, autoreset_mode=AutoresetMode.SAME_STEP)
    )
    sync.reset(seed=0)
    for _ in range(6):
        info = sync.step(np.array([[4, 12], [4, 12]]))[4]
        added |= set(info) - own - masks

    assert added == {
        "episode",
        "_episode",
        "final_obs",
        "_final_obs",
        "final_info",
        "_final_info",
        "terminal_observation",
        "TimeLimit.truncated",
    }
    assert added <= set(RESERVED_INFO_KEYS)


def assert_same_info(mine: dict, theirs: dict, where: str = "info") -> None:
    """The same keys at every level, and each array of the same type, dtype, shape and entries
    (object arrays: None at the same games, equal dicts elsewhere)."""
    assert mine.keys() == theirs.keys(), (where, set(mine) ^ set(theirs))
    for k, v in mine.items():
        w, at = theirs[k], f"{where}[{k!r}]"
        if isinstance(v, dict):
            assert isinstance(w, dict), at
            assert_same_info(v, w, at)
            continue
        assert type(v) is type(w) is np.ndarray, at
        assert (v.dtype, v.shape) == (w.dtype, w.shape), at
        if v.dtype == object:
            for i, (a, b) in enumerate(zip(v, w)):
                assert (a is None) == (b is None), (at, i)
                if a is not None:
                    assert_same_info(a, b, f"{at}[{i}]")
        else:
            assert np.array_equal(v, w), at


def test_info_is_laid_out_as_sync_vector_env_lays_it_out():
    """Same games, same actions: the batched env's info equals that of SyncVectorEnv over single
    envs in SAME_STEP mode, key for key and mask for mask: final_obs (an observation where a
    game ended, None elsewhere), final_info (the ended games' last step) and the top level (the
    games that go on), through steps where no game, some games and every game ended."""
    n, seed = 4, 11
    ours = vector_env(n, SHORT)
    sync = gym.vector.SyncVectorEnv(
        [lambda: gym.make(ENV_ID, config=SHORT)] * n, autoreset_mode=AutoresetMode.SAME_STEP
    )
    assert_same_info(ours.reset(seed=seed)[1], sync.reset(seed=seed)[1], "reset info")
    rng = np.random.default_rng(0)
    ended = set()  # how many games ended, per step
    for t in range(15):
        # B standing for the first game's length: only B's moves end a game early, so every
        # game ends together at the time limit; random moves after that end them apart.
        moves = np.full(n, 4) if t < SHORT["env"]["max_steps"] else rng.integers(0, 5, n)
        act = np.stack([moves, rng.integers(0, 25, n)], axis=1)
        obs, rew, term, _, info = ours.step(act)
        s_obs, s_rew, s_term, _, s_info = sync.step(act)
        assert np.array_equal(rew, s_rew) and np.array_equal(term, s_term)
        assert all(np.array_equal(obs[k], s_obs[k]) for k in obs)
        assert_same_info(info, s_info, f"step {t} info")
        assert ("final_info" in info) == bool(term.any())
        ended.add(int(term.sum()))
    assert {0, n} < ended  # steps with no end, with every game ending, and with some (not all)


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
            assert np.array_equal(steps[done], info["final_info"]["step"][done])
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


@pytest.mark.slow  # about 25 s of RecurrentPPO; the other clients' snippets stay in the fast suite
def test_readme_sb3_snippet_trains_recurrent_ppo_and_logs_a_finite_return(capsys):
    code = readme_snippets()["sb3"]
    # What the snippet must show: sb3-contrib's recurrent PPO through make_vec_env, no wrapper of ours.
    assert 'RecurrentPPO("MultiInputLstmPolicy"' in code and 'make_vec_env("cogmodel/StagHunt-v0"' in code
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
    np.testing.assert_allclose(returns, replayed[: len(returns)], rtol=1e-12, atol=1e-12)
