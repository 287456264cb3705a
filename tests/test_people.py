"""A person's play sessions as fit targets: read together, broken-off episodes dropped, and
refused, naming fit.target, where they are not records of the fit's game."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.evaluate.people import PERSON_COLUMNS, find_sessions
from cogmodel.fit.spec import FitSpec
from cogmodel.infer.summaries import statistics
from cogmodel.infer.target import STEP_COLUMNS, episodes_of, read_target
from cogmodel.schema import ConfigError

from conftest import compose_config
from people import write_session

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def play_dir(tmp_path_factory):
    """Two sessions of participant p01 (the second with episode 2 broken off) and one of p02,
    at the default game."""
    root = tmp_path_factory.mktemp("play")
    cfg = compose_config()
    write_session(root, "p01", "s1", cfg, episodes=5, seed=100)
    write_session(root, "p01", "s2", cfg, episodes=4, seed=200, interrupt=(2, 3))
    write_session(root, "p02", "s1", cfg, episodes=3, seed=300)
    return root


def _noise(target) -> FitSpec:
    fit = OmegaConf.load(ROOT / "sweeps" / "fit" / "noise.yaml")
    fit.target = str(target)
    return FitSpec.from_cfg(fit, compose_config)


def test_a_session_holds_the_evaluation_s_columns_and_a_person_s(play_dir):
    session = play_dir / "p01" / "s1"
    steps = pd.read_parquet(session / rundir.STEPS)
    assert list(steps.columns[:2]) == ["run", "seed"] and set(PERSON_COLUMNS) <= set(steps.columns)
    assert not [c for c in steps.columns if c.startswith("intent_")]
    assert {"ideal_p_stag", "ideal_p_plant", "ideal_entropy"} <= set(steps.columns)
    assert (steps.episode == 0).all() and sorted(steps.game.unique()) == list(range(5))
    assert find_sessions([play_dir]) == [play_dir / "p01" / "s1", play_dir / "p01" / "s2", play_dir / "p02" / "s1"]


def test_a_participant_s_sessions_are_one_target_without_broken_off_episodes(play_dir):
    said = []
    steps, episodes = read_target(play_dir / "p01", report=said.append)
    assert said == [f"fit.target = '{play_dir / 'p01'}': 8 finished episode(s) from 2 file(s); dropped 1 "
                    "interrupted episode(s) (broken off, never finished)"]  # fmt: skip
    assert len(episodes) == 8 and not steps.interrupted.any()
    # the same as the two files read by hand, the broken-off episode left out
    both = pd.concat([pd.read_parquet(play_dir / "p01" / s / rundir.STEPS) for s in ("s1", "s2")])
    both = both[~both.interrupted].reset_index(drop=True)
    assert statistics(steps, episodes).equals(statistics(both, episodes_of(both)))
    # a session's directory or its file alone
    one, _ = read_target(play_dir / "p01" / "s2")
    assert len(one) == len(pd.read_parquet(play_dir / "p01" / "s2" / rundir.STEPS).query("~interrupted"))
    assert read_target(play_dir / "p01" / "s2" / rundir.STEPS)[0].equals(one)


def test_a_fit_takes_a_participant_s_directory_and_refuses_other_games(play_dir, tmp_path):
    assert _noise(play_dir / "p01").target == play_dir / "p01"
    (tmp_path / "empty" / "p03").mkdir(parents=True)
    with pytest.raises(ConfigError, match=r"'fit.target' = '.*empty' is invalid: the directory holds no eval_steps"):
        _noise(tmp_path / "empty")
    write_session(tmp_path / "wide", "p04", "s1", compose_config(["env.width=6"]), episodes=2)
    with pytest.raises(
        ConfigError,
        match=r"'fit.target' = '.*wide' is invalid: .*eval_steps.parquet was played at another game than the "
        r"trials' \(.*config.yaml: env.width = 6 there, 5 in the fit\)",
    ):
        _noise(tmp_path / "wide")
    short = tmp_path / "short"
    short.mkdir()
    steps = pd.read_parquet(play_dir / "p02" / "s1" / rundir.STEPS)
    steps.drop(columns=["saccade", "dist_a_deg"]).to_parquet(short / rundir.STEPS)
    with pytest.raises(ConfigError, match=r"'fit.target' = '.*short' is invalid: .* lacks per-step columns "
                       r"\['saccade', 'dist_a_deg'\]"):  # fmt: skip
        _noise(short)
    assert set(STEP_COLUMNS) <= set(steps.columns)
