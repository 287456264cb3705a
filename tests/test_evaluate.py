"""The evaluation app on a smoke-trained agent: its documented columns, refusals, and every
figure drawn from its data."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib import image

from analysis import figures
from analysis.film import film_gif, film_strip, replay
from analysis.load import load, run_table
from cogmodel.evaluate.runs import evaluate_runs, trained_runs
from cogmodel.rundir import EPISODES, SETTINGS, STEPS, find_runs
from cogmodel.schema import ConfigError

ROOT = Path(__file__).resolve().parent.parent
SETTINGS_40 = {"episodes": 40, "policy": "sampled", "seed": 1_000_000_000, "num_envs": 16}
STEP_COLUMNS = {
    "run",
    "seed",
    "cog.rho_ocular",
    "cog.rho_smear",
    "cog.fixation_ms",
    "env.partner_mix.stag",
    "env.partner_mix.plant",
    "game",
    "episode",
    "step",
    "partner_policy",
    "a_row",
    "a_col",
    "b_row",
    "b_col",
    "stag_row",
    "stag_col",
    "plant0_row",
    "plant0_col",
    "plant1_row",
    "plant1_col",
    "gaze_action",
    "gaze_aim_x_deg",
    "gaze_aim_y_deg",
    "gaze_x_deg",
    "gaze_y_deg",
    "saccade",
    "saccade_amplitude_deg",
    "saccade_ms",
    "dist_stag_deg",
    "dist_plant_deg",
    "dist_a_deg",
    "dist_b_deg",
    "on_stag",
    "on_plant",
    "on_a",
    "on_b",
    "on_any_plant",
    "intent_p_stag",
    "intent_p_plant",
    "intent_entropy",
    "move",
    "reward",
    "outcome",
}
EPISODE_COLUMNS = {
    "run",
    "seed",
    "game",
    "episode",
    "return",
    "length",
    "outcome",
    "partner_policy",
    "saccades",
    "look_ms_stag",
    "look_ms_plant",
    "look_ms_a",
    "look_ms_b",
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, smoke_runs):
    """Two smoke-trained seeds in a multirun-like layout."""
    root = tmp_path_factory.mktemp("sweep")
    for seed in (0, 1):
        smoke_runs.copy(f"specialist_{seed}", root / str(seed))
    return root


@pytest.fixture(scope="module")
def evaluated(runs):
    assert len(evaluate_runs(trained_runs(runs), SETTINGS_40)) == 2
    return runs


def test_evaluation_writes_the_documented_columns(evaluated):
    steps = pd.read_parquet(evaluated / "0" / STEPS)
    episodes = pd.read_parquet(evaluated / "0" / EPISODES)
    assert set(steps.columns) >= STEP_COLUMNS and set(episodes.columns) == EPISODE_COLUMNS | {
        c for c in episodes.columns if c.startswith(("cog.", "env."))
    }
    assert len(episodes) == 40 and json.loads((evaluated / "0" / SETTINGS).read_text()) == SETTINGS_40
    # every kept episode's steps, and no others: lengths agree step by step
    per_episode = steps.groupby(["game", "episode"]).size()
    assert per_episode.to_dict() == episodes.set_index(["game", "episode"]).length.to_dict()
    assert (steps.groupby(["game", "episode"]).step.max() + 1).equals(per_episode)
    last = steps.groupby(["game", "episode"]).tail(1)
    assert (last.outcome != "running").all() and (steps.drop(last.index).outcome == "running").all()
    returns = steps.groupby(["game", "episode"]).reward.sum()
    assert np.allclose(returns.to_numpy(), episodes.set_index(["game", "episode"])["return"].loc[returns.index])
    assert np.allclose(steps.intent_p_stag + steps.intent_p_plant, 1.0, atol=1e-5)
    assert (steps.intent_entropy >= 0).all() and (steps.intent_entropy <= np.log(2) + 1e-6).all()
    assert (steps[[c for c in steps.columns if c.startswith("dist_")]] >= 0).all().all()
    # a hold has no saccade; the number of saccades per episode is their count
    assert (steps.loc[~steps.saccade, "saccade_ms"] == 0).all() and (steps.loc[steps.saccade, "saccade_ms"] > 0).all()
    assert (
        steps.groupby(["game", "episode"]).saccade.sum().to_dict()
        == episodes.set_index(["game", "episode"]).saccades.to_dict()
    )
    assert (episodes.look_ms_b % 200 == 0).all()  # whole fixations of 200 ms
    assert set(steps.seed) == {0} and set(steps["cog.rho_ocular"]) == {0.01}


def test_distances_are_from_the_gaze_to_the_cell_centres(evaluated):
    steps = pd.read_parquet(evaluated / "1" / STEPS)
    cell_deg = 0.8  # 32 px cells at 40 px/deg; cell (r, c) centre at ((c - 2) * 0.8, (r - 2) * 0.8) deg
    for name, (r, c) in {"stag": ("stag_row", "stag_col"), "a": ("a_row", "a_col"), "b": ("b_row", "b_col")}.items():
        dx = steps.gaze_x_deg - (steps[c] - 2) * cell_deg
        dy = steps.gaze_y_deg - (steps[r] - 2) * cell_deg
        assert np.allclose(np.hypot(dx, dy), steps[f"dist_{name}_deg"], atol=1e-5)
        assert ((np.maximum(dx.abs(), dy.abs()) <= 0.4 + 1e-6) == steps[f"on_{name}"]).all()


def test_evaluation_is_deterministic_skips_and_refuses(evaluated, tmp_path):
    before = pd.read_parquet(evaluated / "0" / STEPS)
    runs = trained_runs(evaluated)
    assert evaluate_runs(runs, SETTINGS_40) == []  # already evaluated at these settings
    with pytest.raises(ConfigError, match="replace=true"):
        evaluate_runs(runs, {**SETTINGS_40, "episodes": 30})
    assert pd.read_parquet(evaluated / "0" / STEPS).equals(before)
    # the same run evaluated again elsewhere gives the same table
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("config.yaml", "model.pt", "metrics.parquet"):
        (copy / name).write_bytes((evaluated / "0" / name).read_bytes())
    evaluate_runs([copy], SETTINGS_40)
    again = pd.read_parquet(copy / STEPS)
    assert again.drop(columns="run").equals(before.drop(columns="run"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="holds no trained run"):
        trained_runs(tmp_path / "empty")


def _non_blank(path: Path) -> bool:
    pixels = image.imread(path)
    return path.stat().st_size > 0 and pixels.reshape(-1, pixels.shape[-1]).std(0).max() > 0.01


@pytest.mark.slow  # about 13 s, kept out of the fast suite's 4 minutes (the app's figures below are slow too)
def test_every_figure_draws_from_small_data(evaluated, tmp_path):
    roots = [evaluated]
    table = run_table(find_runs(roots))
    steps, episodes, metrics = load(roots, "steps"), load(roots, "episodes"), load(roots, "metrics")
    drawn = {
        "learning_curves": figures.learning_curves(metrics, table),
        "figure2_entropy": figures.figure2_entropy(steps),
        "figure2_mix": figures.figure2_mix(steps),
        "gaze_heatmap": figures.gaze_heatmap(steps, 4.0, 4.0, (5, 5)),
        "outcomes": figures.outcomes_by_parameter(episodes, None),
        "outcomes_by_fixation": figures.outcomes_by_parameter(
            episodes.assign(**{"cog.fixation_ms": episodes.seed * 100.0 + 100.0}), "cog.fixation_ms"
        ),
        "film_strip": film_strip(replay(evaluated / "0")),
    }
    for name, fig in drawn.items():
        png, pdf = figures.save(fig, tmp_path, name)
        assert _non_blank(png), name
        assert pdf.stat().st_size > 0
    gif = film_gif(replay(evaluated / "0"), tmp_path / "film.gif")
    assert gif.read_bytes()[:6] == b"GIF89a"


def test_make_figures_without_runs_says_how_to_make_them(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "analysis", str(tmp_path / "runs"), "--out", str(tmp_path / "f")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode != 0 and "make run" in done.stderr and "python -m cogmodel.train" in done.stderr
    assert not (tmp_path / "f").exists()


# About 20 s (a process evaluating two runs, then every figure): the same figures draw in-process
# above, and tests/test_analysis.py runs the app's film options in the fast suite.
@pytest.mark.slow
def test_analysis_app_evaluates_and_draws_everything(evaluated, tmp_path):
    out = tmp_path / "figs"
    done = subprocess.run(
        [sys.executable, "-m", "analysis", str(evaluated), "--out", str(out), "--episodes", "40"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    names = {p.name for p in out.iterdir()}
    for stem in ("learning_curves", "figure2_entropy", "figure2_mix", "gaze_heatmap", "outcomes", "film_strip"):
        assert {f"{stem}.png", f"{stem}.pdf"} <= names, stem
    assert {"film.gif", "runs.csv", "episodes_by_run.csv"} <= names
