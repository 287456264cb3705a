"""python -m cogmodel.ingest: a CSV of per-step gaze and moves replayed into session targets."""

from __future__ import annotations

import re
import subprocess
import sys

import pandas as pd
import pytest
from test_play import Player, make_server, serve, snapshot

from cogmodel import rundir
from cogmodel.ingest import check_ingest
from cogmodel.schema import ConfigError

from conftest import compose_config

COLUMNS = ["participant", "session", "episode", "step", "move", "gaze_x_deg", "gaze_y_deg", "rt_ms"]


def ingest(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cogmodel.ingest", *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A session played through the server (one practice, two recorded episodes), and its CSV."""
    tmp = tmp_path_factory.mktemp("ingest")
    player = Player(serve(make_server(tmp / "play")))
    for _ in range(3):
        player.play_episode()
    steps = pd.read_parquet(tmp / "play" / "p01" / "s1" / rundir.STEPS)
    csv = tmp / "steps.csv"
    table = steps.rename(columns={"game": "episode"})[COLUMNS]
    table.assign(move=table.move.map(dict(enumerate(["up", "down", "left", "right", "stand"])))).to_csv(
        csv, index=False
    )
    return tmp, steps, csv


@pytest.mark.slow  # about 11 s: with the slow checks (the refusals stay fast)
def test_a_sessions_own_csv_ingests_to_its_own_tables(played):
    tmp, steps, csv = played
    done = ingest(f"csv={csv}", f"out={tmp / 'ingested'}", cwd=tmp)
    assert done.returncode == 0, done.stderr
    again = pd.read_parquet(tmp / "ingested" / "p01" / "s1" / rundir.STEPS)
    same = [c for c in steps.columns if c not in ("run", "wall_time_s")]
    pd.testing.assert_frame_equal(again[same], steps[same], check_dtype=False)
    assert again.wall_time_s.isna().all()
    episodes = pd.read_parquet(tmp / "ingested" / "p01" / "s1" / rundir.EPISODES)
    assert len(episodes) == 2 and not episodes.interrupted.any()
    # a second ingest of the same sessions is refused, and changes nothing
    before = snapshot(tmp / "ingested")
    refused = ingest(f"csv={csv}", f"out={tmp / 'ingested'}", cwd=tmp)
    assert refused.returncode != 0 and "already holds session(s) ['p01/s1']" in refused.stderr
    assert "Traceback" not in refused.stderr and snapshot(tmp / "ingested") == before


def test_a_cut_episode_is_interrupted(played):
    tmp, steps, csv = played
    table = pd.read_csv(csv)
    cut = table[~((table.episode == 1) & (table.step >= 2))]
    cut.to_csv(tmp / "cut.csv", index=False)
    cfg = compose_config([f"csv={tmp / 'cut.csv'}"], "ingest")
    rows = check_ingest(cfg)[1][("p01", "s1")]  # replayed by the check
    assert [r["interrupted"] for r in rows] == [r["game"] == 1 for r in rows]


@pytest.mark.parametrize(
    "change,message",
    [
        (lambda t: t.drop(columns=["gaze_y_deg"]), "lacks column(s) ['gaze_y_deg']"),
        (lambda t: t.drop(columns=["move", "step"]), "lacks column(s) ['step', 'move']"),
        (lambda t: t.assign(move="jump"), "column 'move' = 'jump' is invalid"),
        (lambda t: t.assign(gaze_x_deg="left"), "column 'gaze_x_deg' = 'left' is invalid"),
        (lambda t: t.assign(participant="../x"), "column 'participant' = '../x' is invalid"),
        (lambda t: t.assign(session="one"), "column 'session' = 'one' is invalid"),
        (lambda t: t.assign(episode=-1), "column 'episode' = -1 is invalid"),
        (lambda t: t.assign(rt_ms="slow"), "column 'rt_ms' = 'slow' is invalid"),
        (lambda t: t[t.step != 1], "column 'step' = 2 breaks episode 0 of p01/s1"),
        (lambda t: pd.concat([t, t.tail(1).assign(step=t.tail(1).step + 1)]), "after the engine ended the episode"),
        (lambda t: t.iloc[0:0], "a CSV with at least one step"),
    ],
)
def test_each_bad_column_is_refused_naming_its_row(played, tmp_path, change, message):
    """The app's check in process (the subprocess tests above show it runs before anything is
    written); a step after the episode's end is found by its replay."""
    _, _, csv = played
    change(pd.read_csv(csv)).to_csv(tmp_path / "bad.csv", index=False)
    cfg = compose_config([f"csv={tmp_path / 'bad.csv'}", f"out={tmp_path / 'out'}"], "ingest")
    with pytest.raises(ConfigError, match=re.escape(message)):
        check_ingest(cfg)
    assert not (tmp_path / "out").exists()
