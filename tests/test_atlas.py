"""The atlas (analysis/atlas.py): its measures per run against hand counts, the value of looking
paired by cell and seed, the heat-maps with the default cell marked, an atlas sweep through the
analysis app and make atlas's one submission, finished by a second call (slow)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
import pytest

from analysis import atlas
from cogmodel import rundir
from cogmodel.rundir import find_runs

matplotlib.use("Agg")
ROOT = Path(__file__).resolve().parent.parent


def _runs():
    """Two cells (rho_smear 0.3 and 1.0) x two gaze modes x two seeds: a learned run returns
    1 + smear + seed, a pinned one 1 + seed - smear / 2; each plays two episodes of 6 steps in
    game 0, and one of 3 steps in game 1 (episode 0 of its game, as the evaluation counts)."""
    table, episodes, steps = [], [], []
    for smear in (0.3, 1.0):
        for gaze in ("learned", "centre"):
            for seed in (0, 1):
                run = f"s{smear}-{gaze}-{seed}"
                table.append({"run": run, "seed": seed, "agent.gaze": gaze, "cog.rho_smear": smear, "cog.n_scales": 4})
                ret = 1 + smear + seed if gaze == "learned" else 1 + seed - smear / 2
                for game, episode, length in ((0, 0, 6), (0, 1, 6), (1, 0, 3)):
                    episodes.append(
                        {
                            "run": run,
                            "game": game,
                            "episode": episode,
                            "return": ret,
                            "saccades": 2 * episode + game,
                            "length": length,
                        }
                    )
                    for step in range(length):
                        steps.append(
                            {
                                "run": run,
                                "game": game,
                                "episode": episode,
                                "step": step,
                                "on_a": step < 2,  # the early third
                                "on_stag": step >= 4,  # the late third
                                "on_b": step == 2,  # half of the middle third
                                "partner_policy": "stag",
                                # the intent head names A's policy at step 3 in episode 1 only
                                "intent_p_stag": 0.9 if episode == 1 else 0.2,
                                "intent_p_plant": 0.1 if episode == 1 else 0.8,
                            }
                        )
    return pd.DataFrame(table), pd.DataFrame(steps), pd.DataFrame(episodes)


def test_each_run_s_measures_match_a_hand_count():
    _, steps, episodes = _runs()
    m = atlas.per_run(steps, episodes).set_index("run").loc["s0.3-learned-1"]
    assert m["return"] == pytest.approx(2.3) and m["saccades"] == 1.0  # (0 + 2 + 1) / 3
    # the 3-step episode's thirds are its steps 0, 1 and 2 (on A, on A, on B)
    assert (m["on_a_early"], m["on_a_middle"], m["on_a_late"]) == (1.0, pytest.approx(1 / 5), 0.0)
    assert (m["on_b_early"], m["on_b_middle"], m["on_b_late"]) == (0.0, pytest.approx(2 / 5), pytest.approx(1 / 5))
    assert m["on_stag_late"] == pytest.approx(4 / 5)
    assert m["intent_accuracy_3"] == 0.5  # the 3-step episode has no step 3


def test_the_value_of_looking_pairs_each_learned_run_with_the_pinned_run_of_its_cell_and_seed():
    table, steps, episodes = _runs()
    grid = atlas.cells(table, atlas.per_run(steps, episodes), ["cog.rho_smear", "cog.n_scales"])
    by = grid.set_index("cog.rho_smear")
    assert by.loc[0.3, "value_of_looking"] == pytest.approx(1.5 * 0.3)  # (1 + s + seed) - (1 + seed - s/2)
    assert by.loc[1.0, "value_of_looking"] == pytest.approx(1.5) and by.loc[1.0, "value_of_looking_sd"] == 0
    assert by.loc[1.0, "return"] == pytest.approx(2.5) and by.loc[1.0, "seeds"] == 2
    # a learned run whose pinned twin is missing has no value of looking
    lone = table[~((table["agent.gaze"] == "centre") & (table.seed == 1))]
    grid = atlas.cells(lone, atlas.per_run(steps, episodes), ["cog.rho_smear"]).set_index("cog.rho_smear")
    assert grid.loc[1.0, "value_of_looking"] == pytest.approx(1.5)  # seed 0 alone
    assert grid.loc[1.0, "return"] == pytest.approx(2.5)  # the learned runs of both seeds


def test_runs_differing_in_gaze_mode_and_seed_alone_are_one_cell(tmp_path):
    from analysis.draw import draw_atlas

    table, steps, episodes = _runs()
    one = table[table["cog.rho_smear"] == 0.3]
    assert draw_atlas(one, steps[steps.run.isin(one.run)], episodes[episodes.run.isin(one.run)], tmp_path) == []
    grid = pd.read_csv(tmp_path / "atlas.csv")
    assert len(grid) == 1 and grid.loc[0, "seeds"] == 2
    assert grid.loc[0, "value_of_looking"] == pytest.approx(1.5 * 0.3) and grid.loc[0, "return"] == pytest.approx(1.8)


def test_the_heat_maps_outline_the_default_config_s_cell():
    table, steps, episodes = _runs()
    grid = atlas.cells(table, atlas.per_run(steps, episodes), ["cog.rho_smear", "cog.n_scales"])
    axes = ["cog.rho_smear", "cog.n_scales"]
    fig = atlas.heatmaps(grid, axes, atlas.MEASURES[:4], atlas.default_point(table, axes))
    ax = fig.axes[0]
    outlined = [p for p in ax.patches if isinstance(p, matplotlib.patches.Rectangle) and not p.get_fill()]
    assert len(outlined) == 1 and outlined[0].get_xy() == (0, 0)  # rho_smear 0.3 is the first column
    assert [t.get_text() for t in ax.texts] == ["1.80", "2.50"]  # the learned gaze's mean return
    assert np.isclose(float(fig.axes[1].texts[1].get_text()), 1.5)


@pytest.mark.slow
def test_an_atlas_sweep_trains_both_gaze_modes_and_draws_its_heat_maps(tmp_path):
    """atlas_smear narrowed to two cells and one seed of smoke trainings, then the analysis app."""
    sweep = tmp_path / "atlas_smear"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "cogmodel.train",
            "--multirun",
            "+sweep=atlas_smear",
            "experiment=smoke",
            "cog.rho_smear=0.3,1.0",
            "cog.n_scales=3",
            "seed=0",
            f"hydra.sweep.dir={sweep}",
            "train.progress=false",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    done = subprocess.run(
        [sys.executable, "-m", "analysis", str(sweep), "--out", str(sweep / "figures"), "--episodes", "20"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    grid = pd.read_csv(sweep / "figures" / "atlas.csv")
    assert sorted(grid["cog.rho_smear"]) == [0.3, 1.0] and (grid.seeds == 1).all()
    assert grid[list(atlas.MEASURES)].notna().all(axis=None)
    for name in ("atlas.png", "atlas_gaze.png"):
        assert (sweep / "figures" / name).stat().st_size > 0


def test_an_atlas_away_from_the_default_eyes_has_no_paper_s_point():
    table, _, _ = _runs()
    axes = ["cog.rho_smear", "cog.n_scales"]
    assert atlas.default_point(table, axes) == {"cog.rho_smear": 0.3, "cog.n_scales": 4}
    assert atlas.default_point(table.assign(**{"cog.acuity": "eccentricity"}), axes) is None


def test_a_run_whose_episodes_never_reach_a_phase_has_it_as_nan():
    steps = pd.DataFrame(
        {"run": "r", "game": 0, "episode": 0, "step": [0], "on_a": [True], "on_stag": [False], "on_b": [False]}
    )
    episodes = pd.DataFrame(
        {"run": ["r"], "game": [0], "episode": [0], "return": [1.0], "saccades": [0], "length": [1]}
    )
    m = atlas.per_run(steps, episodes).iloc[0]
    assert m["on_a_early"] == 1.0 and np.isnan(m["on_a_middle"]) and np.isnan(m["on_b_late"])
    assert np.isnan(m["intent_accuracy_3"])  # no intent head


# Made to fail by the test, once: the training of every job whose directory holds each of
# ATLAS_FAIL's words raises before it starts, until the file ATLAS_FAILED exists (written then).
FAIL_ONCE = """
import os, sys
if os.environ.get("ATLAS_FAIL") and "cogmodel.train" in sys.orig_argv:
    from pathlib import Path

    import cogmodel.train.loop as loop

    real = loop.train

    def train(cfg, run_dir, *args, **kwargs):
        marker = Path(os.environ["ATLAS_FAILED"])
        if all(w in str(run_dir) for w in os.environ["ATLAS_FAIL"].split()) and not marker.exists():
            marker.touch()
            raise RuntimeError(f"{run_dir}: made to fail by the test")
        return real(cfg, run_dir, *args, **kwargs)

    loop.train = train
"""


@pytest.mark.slow  # about 9 minutes on 2 busy cores: 6 smoke trainings, their evaluations, 3 analyses, twice
def test_make_atlas_submits_its_sweeps_together_and_a_second_call_finishes_a_failed_job(tmp_path):
    """The atlas's sweeps narrowed to one cell each (both gaze modes, one seed), one job made to
    fail: the others train and are evaluated as jobs, the two whole sweeps are drawn, and make
    atlas again trains the failed job alone, evaluates it and draws its sweep."""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(FAIL_ONCE)
    out = tmp_path / "atlas"
    env = {
        **os.environ,
        "PYTHONPATH": str(hook),
        "ATLAS_FAIL": "atlas_ocular agent.gaze-centre",
        "ATLAS_FAILED": str(tmp_path / "failed"),
    }
    args = "experiment=smoke seed=0 cog.n_scales=3 cog.rho_smear=0.3 cog.rho_ocular=0.05 cog.half_res_deg=2.3"
    cmd = ["make", "--no-print-directory", "atlas", f"ATLAS_DIR={out}", f"ARGS={args}", "EVAL_ARGS=episodes=20"]

    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1200, env=env)
    assert done.returncode != 0 and (tmp_path / "failed").is_file(), done.stdout + done.stderr
    assert "atlas_ocular: unfinished" in done.stdout and f"make atlas ATLAS_DIR={out} again" in done.stdout
    assert "made to fail by the test" in (out / "atlas_ocular.log").read_text()
    for sweep in ("atlas_smear", "atlas_acuity"):
        assert f"{sweep}: done" in done.stdout
        runs = find_runs([out / sweep], rundir.MODEL)
        assert len(runs) == 2
        for run in runs:  # evaluated by the evaluate app's jobs, at their settings, not the analysis's
            assert json.loads((run / rundir.SETTINGS).read_text())["episodes"] == 20
        assert len(list((out / "evaluate" / sweep).glob("*/evaluate.log"))) == 2
        assert len(pd.read_csv(out / sweep / "figures" / "atlas.csv")) == 1
    (learned,) = find_runs([out / "atlas_ocular"], rundir.MODEL)  # the failed job's twin trained and evaluated
    assert "agent.gaze-learned" in learned.name and (learned / rundir.SETTINGS).is_file()
    assert not (out / "atlas_ocular" / "figures").exists()
    kept = {p: p.stat().st_mtime_ns for p in out.glob("*/*/model.pt")}  # the five finished runs
    assert len(kept) == 5

    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1200, env=env)
    assert done.returncode == 0, done.stdout + done.stderr
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # finished runs left as they were
    runs = find_runs([out / "atlas_ocular"], rundir.MODEL)
    assert len(runs) == 2 and all((r / rundir.SETTINGS).is_file() for r in runs)
    grid = pd.read_csv(out / "atlas_ocular" / "figures" / "atlas.csv")
    assert len(grid) == 1 and grid["value_of_looking"].notna().all()
