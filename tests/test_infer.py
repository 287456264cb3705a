"""Simulation-based inference (cogmodel/infer/): an episode's features against a hand count,
the landing offset against the engine's cell centres, the Gaussian ensemble's posterior against
the exact one of a linear-Gaussian simulator, the definition's refusals, and (slow) the whole
app on a smoke amortized agent: simulate (resumed), train, posterior, calibrate, recovery."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.config import EnvConfig, parse
from cogmodel.infer.box import Dimension
from cogmodel.infer.estimator import GaussianEnsemble, _train_gaussian
from cogmodel.infer.features import FEATURE_GROUPS, episode_features, feature_names, landing_offset_deg
from cogmodel.infer.posterior import grid_posterior, interval
from cogmodel.infer.spec import CalibrateSpec, DiscrepancySpec, EstimatorSpec, InferSpec, PosteriorSpec, parse_infer
from cogmodel.schema import ConfigError
from cogmodel.vision.gaze import Gaze

from conftest import compose_config

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def amortized_run(tmp_path_factory, smoke_runs) -> Path:
    """A smoke amortized agent (its prior the default one)."""
    return smoke_runs.copy("amortized", tmp_path_factory.mktemp("infer") / "agent")


def _env() -> EnvConfig:
    return parse(compose_config([]))[0]


def test_the_landing_offset_is_zero_at_every_cell_centre_and_the_distance_from_it_elsewhere():
    env, cog = parse(compose_config([]))
    gaze = Gaze(env, cog)
    centres = gaze.to_deg(gaze.cell_xy).numpy().astype(np.float64)
    assert np.abs(landing_offset_deg(centres, env)).max() < 1e-6  # the centres are float32
    cell = env.cell_px / env.px_per_deg
    moved = centres + np.array([0.3, -0.2]) * cell
    np.testing.assert_allclose(
        landing_offset_deg(moved, env), np.tile([0.3 * cell, -0.2 * cell], (len(moved), 1)), atol=1e-6
    )
    # Past the board's edge the nearest cell is the edge's.
    corner = centres[:1] - np.array([[0.8, 0.8]]) * cell
    np.testing.assert_allclose(landing_offset_deg(corner, env), [[-0.8 * cell, -0.8 * cell]], atol=1e-6)


def _steps() -> pd.DataFrame:
    """Two episodes by hand: the first of 3 steps with saccades at steps 0 and 2, the second of 1
    step without one."""
    env = _env()
    cell = env.cell_px / env.px_per_deg
    base = -env.width / 2 * cell + cell / 2  # x (deg) of column 0's centre; y likewise for row 0
    rows = []
    for step, (saccade, amp, dx) in enumerate([(True, 2.0, 0.1), (False, 0.0, 0.1), (True, 4.0, -0.2)]):
        rows.append(
            dict(
                game=0,
                episode=0,
                step=step,
                partner_policy="stag",
                saccade=saccade,
                saccade_amplitude_deg=amp,
                outcome="stag_together" if step == 2 else "running",
                reward=0.0,
                dist_stag_deg=1.0 + step,
                dist_plant_deg=2.0,
                dist_a_deg=3.0,
                dist_b_deg=4.0 * step,
                gaze_x_deg=base + dx,
                gaze_y_deg=base,
            )
        )
    rows.append(
        dict(
            game=1,
            episode=0,
            step=0,
            partner_policy="plant",
            saccade=False,
            saccade_amplitude_deg=0.0,
            outcome="time_limit",
            reward=0.0,
            dist_stag_deg=5.0,
            dist_plant_deg=6.0,
            dist_a_deg=7.0,
            dist_b_deg=8.0,
            gaze_x_deg=base,
            gaze_y_deg=base,
        )
    )
    return pd.DataFrame(rows)


def test_an_episode_s_features_are_its_hand_counted_summaries():
    f = episode_features(_steps(), _env(), ("stag", "plant"), "target").set_index("game")
    first, second = f.loc[0], f.loc[1]
    assert (first.partner_stag, second.partner_stag) == (1.0, 0.0)
    assert (first.outcome_stag_together, second.outcome_time_limit) == (1.0, 1.0)
    assert (first.length, second.length) == (3.0, 1.0)
    assert first.saccade_rate == pytest.approx(2 / 3) and second.saccade_rate == 0.0
    assert first.amplitude_deg == pytest.approx(3.0) and second.amplitude_deg == 0.0
    assert (first.first_saccade, second.first_saccade) == (1.0, 0.0)
    # per axis: the offsets 0.1 and -0.2 (x only) over amplitudes 2 and 4, each squared and halved
    assert first.landing_rms_per_deg == pytest.approx(np.sqrt(((0.1 / 2) ** 2 / 2 + (0.2 / 4) ** 2 / 2) / 2))
    assert second.landing_rms_per_deg == 0.0
    assert first.mean_dist_stag_deg == pytest.approx(2.0) and first.first_dist_b_deg == 0.0
    assert second.mean_dist_b_deg == 8.0
    names = feature_names(tuple(FEATURE_GROUPS), ("stag", "plant"))
    assert "partner_plant" not in names and "outcome_time_limit" not in names  # implied by the others
    assert set(names) <= set(f.columns)


def test_features_refuse_records_without_the_gaze_or_with_another_partner():
    with pytest.raises(ConfigError, match=r"'target' .*lack columns \['gaze_x_deg'\]"):
        episode_features(_steps().drop(columns="gaze_x_deg"), _env(), ("stag", "plant"), "target")
    with pytest.raises(ConfigError, match=r"A plays \['plant'\] .*\['stag'\]"):
        episode_features(_steps(), _env(), ("stag",), "target")


def _spec(**changes) -> InferSpec:
    """A one-parameter inference over [0, 1] (no agent is read by the estimator or the posterior)."""
    spec = InferSpec(
        name="linear",
        agent=Path("unused"),
        space={"cog.rho_smear": Dimension(0.0, 1.0, False, False)},
        features=("landing",),
        simulations=8000,
        chunk=8000,
        seed=0,
        estimator=EstimatorSpec("gaussian", 3, 32, 2, 256, 0.003, 12, 3, 0.1),
        posterior=PosteriorSpec(4000, 32, 3, 0.95, 0.05),
        discrepancy=DiscrepancySpec("none", Path("ledger"), 0.0),
        calibrate=CalibrateSpec(10, 100, (10, 100), 0, 100, 0),
    )
    return dataclasses.replace(spec, **changes)


def test_the_gaussian_ensemble_s_posterior_is_the_exact_one_of_a_linear_gaussian_simulator():
    """x = (theta + N(0, 0.5^2), N(0, 1)): for n episodes the exact posterior is N(mean x_0, 0.25 /
    n) cut to [0, 1]; the ensemble, trained on single episodes, gives its centre and width."""
    torch.manual_seed(0)
    spec = _spec()
    theta = torch.rand(spec.simulations, 1)
    x = torch.cat([theta + 0.5 * torch.randn_like(theta), torch.randn_like(theta)], 1)
    model, history = _train_gaussian(spec, theta, x, progress=False)
    assert len(history["members"]) == 3
    for n, truth in ((100, 0.4), (1000, 0.62)):
        target = torch.cat([truth + 0.5 * torch.randn(n, 1), torch.randn(n, 1)], 1)
        samples = grid_posterior(model, spec, target, seed=1)[:, 0]
        exact_mean, exact_sd = float(target[:, 0].mean()), 0.5 / np.sqrt(n)
        # the members' spread widens it where their means differ: never narrower than the exact one
        assert 0.8 * exact_sd < samples.std() < 2.5 * exact_sd, (n, samples.std(), exact_sd)
        assert abs(samples.mean() - exact_mean) < 1.5 * samples.std(), (n, samples.mean(), exact_mean)
    lo, hi = interval(np.linspace(0, 1, 1001)[:, None], 0.5)
    assert (lo[0], hi[0]) == pytest.approx((0.25, 0.75))


def test_the_ensemble_round_trips_through_its_state():
    spec = _spec()
    model = GaussianEnsemble(spec.estimator, 1, 2, [0.0], [1.0], torch.zeros(2), torch.ones(2))
    again = GaussianEnsemble(spec.estimator, 1, 2, [0.0], [1.0], torch.zeros(2), torch.ones(2))
    again.load_state_dict(model.state_dict())
    t, x = torch.rand(7, 1), torch.randn(20, 2)
    assert torch.equal(model.log_likelihood(t, x), again.log_likelihood(t, x))


def _infer(agent: str, **changes) -> dict:
    c = OmegaConf.to_container(OmegaConf.load(ROOT / "sweeps" / "infer" / "amortized.yaml"))
    c["agent"] = agent
    for k, v in changes.items():
        section, _, key = k.rpartition(".")
        (c[section] if section else c)[key] = v
    return c


@pytest.mark.parametrize(
    "change, message",
    [
        ({"estimator.method": "mcmc"}, r"'infer.estimator.method' = 'mcmc' .*\['gaussian'\]"),
        ({"features": ["eyes"]}, r"'infer.features' = \['eyes'\] .*among \['outcome'"),
        ({"features": []}, r"'infer.features' = \[\] .*non-empty"),
        ({"simulations": 1}, r"'infer.simulations' = 1 .*integer >= 2"),
        ({"calibrate.width_draws": 500}, r"'infer.calibrate.width_draws' = 500 .*at most infer.calibrate.draws = 200"),
        ({"calibrate.widths": []}, r"'infer.calibrate.widths' = \[\] .*non-empty list"),
        ({"calibrate.widths": [10, 0]}, r"'infer.calibrate.widths' = 0 .*integer >= 1"),
        ({"posterior": {"samples": 10}}, r"section 'infer.posterior' lacks key\(s\) \['infer.posterior.grid'"),
        ({"calibrate": None}, r"'infer.calibrate' = None .*a mapping with keys \['draws'"),
        ({"estimator.lr": 0}, r"'infer.estimator.lr' = 0 .*> 0.0 and < 1.0"),
        ({"posterior.level": 1.0}, r"'infer.posterior.level' = 1.0 .*> 0.0 and < 1.0"),
        ({"posterior.gate": 0}, r"'infer.posterior.gate' = 0 .*> 0.0 and < 1.0"),
        ({"discrepancy.adjust": -0.5}, r"'infer.discrepancy.adjust' = -0.5 .*number >= 0"),
        (
            {"discrepancy.form": "robust"},
            r"'infer.discrepancy.form' = 'robust' .*\['none', 'diagonal', 'group', 'full', 'shrunk'\]",
        ),
        ({"space": {"cog": {"rho_ocular": {"choices": [0.0, 0.1]}}}}, r"'infer.space.cog.rho_ocular' .*\{low, high\}"),
        (
            {"space": {"cog": {"rho_ocular": {"low": 0.0, "high": 0.5}}}},
            r"'infer.space.cog.rho_ocular' .*leaves the prior",
        ),
        ({"space": {"cog": {"n_scales": {"low": 2, "high": 4}}}}, r"names 'cog.n_scales'.*allowed \["),
    ],
)
def test_bad_inferences_are_refused_naming_the_key(amortized_run, change, message):
    with pytest.raises(ConfigError, match=message):
        parse_infer(_infer(str(amortized_run), **change))


def test_an_integer_key_takes_a_whole_number_written_with_an_exponent(amortized_run):
    """``infer.simulations=1e3`` is 1000, as ``train.total_steps=2e6`` is 2,000,000 (schema.whole)."""
    spec = parse_infer(_infer(str(amortized_run), simulations=1e3, **{"calibrate.widths": [1e1, 2e1]}))
    assert spec.simulations == 1000 and isinstance(spec.simulations, int) and spec.calibrate.widths == (10, 20)
    with pytest.raises(ConfigError, match=r"'infer.simulations' = 1500.5 .*integer >= 2"):
        parse_infer(_infer(str(amortized_run), simulations=1500.5))


def test_an_inference_needs_an_amortized_agent(tmp_path):
    with pytest.raises(ConfigError, match=r"'infer.agent'"):
        parse_infer(_infer(str(tmp_path)))


@pytest.mark.slow
def test_a_refused_step_writes_nothing(amortized_run, tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "cogmodel.infer",
            "+infer=amortized",
            f"infer.agent={amortized_run}",
            "step=posterior",
            f"hydra.run.dir={tmp_path / 'out'}",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert done.returncode == 1 and "config key 'target' = None is invalid" in done.stderr
    assert "nothing was written" in done.stderr and not (tmp_path / "out").exists()


def _app(agent: Path, out: Path, *overrides: str) -> subprocess.CompletedProcess:
    small = [
        "infer.simulations=600",
        "infer.chunk=256",
        "infer.estimator.members=2",
        "infer.estimator.max_epochs=3",
        "infer.posterior.samples=400",
        "infer.posterior.grid=8",
        "infer.calibrate.draws=4",
        "infer.calibrate.episodes=20",
        "infer.calibrate.widths=[10,20]",
        "infer.calibrate.width_draws=2",
        "infer.calibrate.samples=50",
    ]
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "cogmodel.infer",
            "+infer=amortized",
            f"infer.agent={agent}",
            f"hydra.run.dir={out}",
            "progress=false",
            *small,
            *overrides,
        ],
        capture_output=True,
        text=True,
        cwd=out.parent,
    )


@pytest.mark.slow
def test_the_app_simulates_resumably_trains_and_gives_posteriors_calibration_and_a_recovery(amortized_run, tmp_path):
    from cogmodel.agent.load import load_agent
    from cogmodel.config import parse_run
    from cogmodel.evaluate.records import evaluation_tables
    from cogmodel.evaluate.runs import check_point

    out = tmp_path / "inf"
    done = _app(amortized_run, out, "step=simulate")
    assert done.returncode == 0, done.stderr[-2000:]
    sims = out / "simulations"
    files = sorted(sims.glob("*.parquet"))
    assert [f.name for f in files] == ["00000.parquet", "00001.parquet", "00002.parquet"]
    whole = pd.concat([rundir.read_table(f) for f in files], ignore_index=True)
    assert len(whole) == 600 and whole["theta_rho_ocular"].between(0.0, 0.1).all()
    assert whole["theta_fixation_ms"].nunique() > 300  # every episode at its own draw
    # Killed after its first file: started again, it writes what it would have written.
    second = rundir.read_table(files[1])
    files[1].unlink()
    files[2].unlink()
    assert _app(amortized_run, out, "step=simulate").returncode == 0
    pd.testing.assert_frame_equal(rundir.read_table(files[1]), second)
    refused = _app(amortized_run, out, "step=simulate", "infer.seed=5")
    assert refused.returncode == 1 and "infer.seed = 5 (the simulations' 2000000000)" in refused.stderr

    done = _app(amortized_run, out, "step=train")
    assert done.returncode == 0, done.stderr[-2000:]
    estimator = out / "estimators" / "gaussian-outcome+saccades+landing+gaze"
    training = json.loads((estimator / "training.json").read_text())
    assert training["simulations"] == 600 and len(training["members"]) == 2
    again = _app(amortized_run, out, "step=train")
    assert again.returncode == 1 and "estimator.pt exists" in again.stderr

    agent = load_agent(amortized_run)[0]
    truth = {"rho_ocular": 0.05, "rho_smear": 0.5, "fixation_ms": 250.0}
    steps, _ = evaluation_tables(agent, parse_run(check_point(amortized_run, truth)), 60, 11, 32)
    rundir.write_table(steps, tmp_path / "target.parquet")
    done = _app(amortized_run, out, "step=posterior", f"target={tmp_path / 'target.parquet'}")
    assert done.returncode == 0, done.stderr[-2000:]
    post = next((estimator / "posteriors").iterdir())
    best = json.loads((post / "best.json").read_text())
    assert best["episodes"] == 60 and set(best["params"]) == {"cog.rho_ocular", "cog.rho_smear", "cog.fixation_ms"}
    for key, p in best["params"].items():
        assert p["prior"][0] <= p["interval"][0] <= p["median"] <= p["interval"][1] <= p["prior"][1], key
    assert len(rundir.read_table(post / "samples.parquet")) == 400 and (post / "pairplot.png").is_file()

    done = _app(amortized_run, out, "step=calibrate")
    assert done.returncode == 0, done.stderr[-2000:]
    cal = json.loads((estimator / "calibration" / "calibration.json").read_text())
    assert cal["truths"] == 4 and set(cal["widths"]["cog.rho_smear"]) == {"10", "20"}
    ranks = pd.read_csv(estimator / "calibration" / "ranks.csv")
    assert len(ranks) == 12 and ranks["rank"].between(0, 50).all()
    assert len(sorted((out / "heldout").glob("*.parquet"))) == 4

    # A recovery fit's directory, as +fit=amortized_recovery writes it: each truth's target and the table.
    fit = tmp_path / "fit"
    (fit / "truths" / "00").mkdir(parents=True)
    rundir.write_table(steps, fit / "truths" / "00" / "target_steps.parquet")
    pd.DataFrame(
        [
            dict(
                truth="truths/00",
                source="agent",
                parameter=f"cog.{k}",
                true=v,
                recovered=v,
                interval_low=v * 0.5,
                interval_high=v * 1.5,
            )
            for k, v in truth.items()
        ]
    ).to_csv(fit / "recovery.csv", index=False)
    done = _app(amortized_run, out, "step=recovery", f"recovery={fit}")
    assert done.returncode == 0, done.stderr[-2000:]
    table = pd.read_csv(estimator / "recovery" / "fit" / "recovery.csv")
    assert set(table["method"]) == {"fit", "infer"} and len(table) == 6
    assert table[table.method == "fit"]["covered"].all()
