"""The learning test: the main job (``make run``) at its default budget beats the best policy
that ignores A's intent. A module of its own, and the first of the slow checks (make test-slow
keeps the modules' order): its half hour on one worker, the rest on the other."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


# Its own limit, past make test-slow's per test: the training (one torch thread) takes about 30
# minutes beside the other slow checks on a 2-core machine, and more on busy ones.
@pytest.mark.timeout(3900)
def test_main_job_learns_to_beat_blind_stag_and_draws_its_figures(tmp_path):
    """The main job (make run) at its default budget: training, then evaluation and figures.
    Agent B ends above the best policy that ignores A's intent (always hunt, blind_stag), on
    the same evaluation boards, by 0.5: 4 of blind_stag's standard errors there (0.12), and
    0.32 (7 seed s.d.) below the lowest of five seeds at this budget (3.41-3.52, s.d. 0.045);
    this very run (seed 0) ended at 3.45. A run that collapses into waiting (one in seven at
    the old entropy weight ended at 2.33) fails it (docs/decisions.md, "The agent and its training")."""
    run = tmp_path / "runs" / "train" / "default"
    done = subprocess.run(
        [sys.executable, "-m", "cogmodel.train", "train.progress=false", f"hydra.run.dir={run}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=3600,
    )  # before the test's own limit, so that a slow training fails with its stderr
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    references = json.loads((run / "references.json").read_text())
    blind_stag, oracle = references["blind_stag"], references["oracle"]
    bar = blind_stag["mean_return"] + 0.5
    assert summary["eval_return"] > bar, (summary, blind_stag)
    assert summary["eval_return"] < oracle["mean_return"] + 3 * oracle["se_return"]  # nothing beats the oracle
    figures = tmp_path / "figures"
    done = subprocess.run(
        [sys.executable, "-m", "analysis", str(tmp_path / "runs"), "--out", str(figures)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    episodes = pd.read_parquet(run / "eval_episodes.parquet")
    assert len(episodes) == 1000 and episodes["return"].mean() > bar
    for stem in ("learning_curves", "figure2_entropy", "figure2_mix", "gaze_heatmap", "outcomes", "film_strip"):
        assert (figures / f"{stem}.png").stat().st_size > 0 and (figures / f"{stem}.pdf").stat().st_size > 0
