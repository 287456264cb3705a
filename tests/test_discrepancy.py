"""The model's discrepancy and the gate (cogmodel/infer/discrepancy.py): the between-policy
covariance recovered from offsets with known sampling noise, the likelihood that stops narrowing
at it, the per-target adjustments (a Huber loss on one feature; a feature no parameter
reproduces absorbed, the others still read), the gate's false alarms on the simulator's own play and its detection of a player beyond
the policies' spread, and (slow) the steps on a smoke ledger."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from test_infer import _spec

from cogmodel.infer.discrepancy import covariance, gate, gate_line, held_out, shrinkage
from cogmodel.infer.estimator import _train_gaussian, adjusted_log_prob
from cogmodel.infer.posterior import grid_posterior
from cogmodel.infer.spec import DiscrepancySpec

NAMES = ("landing_rms_per_deg", "saccade_rate")  # the linear simulator's two columns, named as features


def _offsets(delta: np.ndarray, sampling: np.ndarray, k: int, seed: int = 0) -> list[dict]:
    """k offsets drawn from N(0, delta + sampling), each with its sampling covariance."""
    rng = np.random.default_rng(seed)
    d = rng.multivariate_normal(np.zeros(len(delta)), delta + sampling, size=k)
    return [{"offset": row.tolist(), "sampling": sampling.tolist()} for row in d]


def test_the_pooled_covariance_is_what_the_offsets_hold_beyond_their_sampling():
    delta = np.diag([0.0, 0.5, 2.0])
    delta[1, 2] = delta[2, 1] = 0.6
    sampling = np.diag([0.2, 0.2, 0.1])
    entries = _offsets(delta, sampling, 20000)
    diagonal = covariance(entries, "diagonal").numpy()
    np.testing.assert_allclose(np.diag(diagonal), [0.0, 0.5, 2.0], atol=0.05)  # a feature without excess: 0
    assert diagonal[1, 2] == 0.0
    full = covariance(entries, "full").numpy()
    np.testing.assert_allclose(full, delta, atol=0.06)
    assert np.linalg.eigvalsh(full).min() >= -1e-9  # never a negative variance
    # No excess at all: sampling noise alone gives (almost) nothing, never below 0.
    none = covariance(_offsets(np.zeros((3, 3)), sampling, 20000), "diagonal").numpy()
    assert np.diag(none).min() >= 0.0 and np.diag(none).max() < 0.01
    # Grouped: each feature its group's mean (landing alone; the two saccade features together).
    grouped = covariance(entries, "group", ("landing_rms_per_deg", "saccade_rate", "amplitude_deg")).numpy()
    np.testing.assert_allclose(np.diag(grouped), [0.0, 1.25, 1.25], atol=0.05)
    assert covariance(entries, "none") is None and covariance([], "diagonal") is None
    # Shrunk towards the grouped diagonal by its own sampling error: with many offsets it is the
    # full covariance, correlation included; from a few it leans on the groups.
    names = ("landing_rms_per_deg", "saccade_rate", "amplitude_deg")
    np.testing.assert_allclose(covariance(entries, "shrunk", names).numpy(), delta, atol=0.06)
    few = entries[:3]
    each = np.array([np.outer(e["offset"], e["offset"]) - sampling for e in few])
    assert shrinkage(each, covariance(few, "group", names).numpy()) > 0.5
    assert shrinkage(each[:1], np.zeros((3, 3))) == 1.0


def test_a_point_left_out_is_checked_against_the_other_points_discrepancy_alone():
    sampling = np.zeros((2, 2)).tolist()
    entries = [
        {"point": "a", "offset": [3.0, 0.0], "sampling": sampling},
        {"point": "a", "offset": [-3.0, 0.0], "sampling": sampling},
        {"point": "b", "offset": [0.0, 1.0], "sampling": sampling},
    ]
    found = {point: (len(held), delta.numpy()) for point, held, delta in held_out(entries, "diagonal", ())}
    assert found["a"][0] == 2 and np.allclose(found["a"][1], np.diag([0.0, 1.0]))  # from b alone
    assert found["b"][0] == 1 and np.allclose(found["b"][1], np.diag([9.0, 0.0]))  # from a alone
    (only,) = held_out(entries[:2], "diagonal", ())
    assert only[2] is None  # one point: nothing else to pool


@pytest.fixture(scope="module")
def linear():
    """The linear-Gaussian simulator of test_infer: x = (theta + N(0, 0.5^2), N(0, 1)), learned."""
    torch.manual_seed(0)
    spec = _spec()
    theta = torch.rand(spec.simulations, 1)
    x = torch.cat([theta + 0.5 * torch.randn_like(theta), torch.randn_like(theta)], 1)
    model, _ = _train_gaussian(spec, theta, x, progress=False)
    return spec, model


def _play(truth: float, n: int, shift: float = 0.0, gen=None) -> torch.Tensor:
    return torch.cat([truth + shift + 0.5 * torch.randn(n, 1, generator=gen), torch.randn(n, 1, generator=gen)], 1)


def test_with_the_discrepancy_an_interval_stops_narrowing_at_the_policies_spread(linear):
    """The first feature's mean offset has a between-policy s.d. of 0.1 (0.1 of the range, after
    standardising by the feature's s.d.): at 20,000 episodes the simulator's own noise is 0.0035,
    so the width is the spread's, about 4 x 0.1, where without it it is about 4 x 0.0035."""
    spec, model = linear
    x = _play(0.5, 20000, gen=torch.Generator().manual_seed(3))
    sd = float(model.x_std[0])
    try:
        model.discrepancy = torch.diag(torch.tensor([(0.1 / sd) ** 2, 0.0], dtype=torch.float64))
        wide = grid_posterior(model, spec, x, seed=1)[:, 0]
        model.discrepancy = None
        narrow = grid_posterior(model, spec, x, seed=1)[:, 0]
    finally:
        model.discrepancy = None
    assert 0.08 < wide.std() < 0.13, wide.std()
    assert narrow.std() < 0.02, narrow.std()


def test_a_profiled_adjustment_is_a_huber_loss_on_each_standardised_residual():
    """With independent features, each feature's adjustment under Laplace(0, b) costs the Huber
    loss of its residual z (in its s.d.): z^2 / 2 up to 1 / b, then |z| / b - 1 / (2 b^2)."""
    sd = torch.tensor([[0.5, 2.0, 1.0]], dtype=torch.float64)
    law = torch.distributions.MultivariateNormal(torch.zeros(1, 3, dtype=torch.float64), torch.diag_embed(sd**2))
    x = torch.tensor([0.2, 10.0, -3.0], dtype=torch.float64)
    log_p, gamma = adjusted_log_prob(law, x, 0.5)
    z = x / sd[0]
    huber = torch.where(z.abs() <= 2.0, 0.5 * z**2, 2.0 * z.abs() - 2.0)
    torch.testing.assert_close(log_p, law.log_prob(torch.zeros(3, dtype=torch.float64)) - huber.sum())
    torch.testing.assert_close(gamma[0], torch.tensor([0.0, 3.0, -1.0], dtype=torch.float64))  # beyond 2 s.d. only


def test_adjustments_absorb_a_feature_no_parameter_reproduces_and_keep_reading_the_others(linear):
    """The noise feature shifted by 0.3 of its s.d. at 2,000 episodes (13 standard errors). The
    plain likelihood is dragged off the truth: the learned mean of that feature varies a little
    with theta, and 13 standard errors make that little decisive. The adjusted one centres where
    the unshifted play does, and its adjustment is the shift. It is wider: a residual of the
    first feature beyond 1 / b s.d. is absorbed too, so the posterior's tails fall off linearly,
    not quadratically (about twice the s.d. here)."""
    spec, model = linear
    gen = torch.Generator().manual_seed(7)
    own = torch.cat([_play(0.4, 2000, gen=gen)[:, :1], torch.randn(2000, 1, generator=gen)], 1)
    shifted = own + torch.tensor([0.0, 0.3])
    reference = grid_posterior(model, spec, own, seed=1)[:, 0]
    plain = grid_posterior(model, spec, shifted, seed=1)[:, 0]
    try:
        model.adjust = 0.5
        adjusted = grid_posterior(model, spec, shifted, seed=1)[:, 0]
        law = model.mean_law(torch.tensor([[0.4]]), len(shifted))
        _, gamma = adjusted_log_prob(law, model.standardise(shifted).mean(0).double(), 0.5)
    finally:
        model.adjust = 0.0
    assert abs(np.median(reference) - 0.4) < 0.04 and abs(np.median(plain) - 0.4) > 0.2
    assert abs(np.median(adjusted) - np.median(reference)) < 0.02
    assert 1.0 < adjusted.std() / reference.std() < 3.0
    sd_mean = float(torch.sqrt(law.covariance_matrix[0, 1, 1]))
    assert abs(float(gamma[0, 1]) * sd_mean * float(model.x_std[1]) - 0.3) < 0.05  # in the feature's units
    assert float(gamma[0, 0]) == 0.0  # the reproduced feature is left alone


def test_the_gate_passes_the_simulator_s_own_play_and_stops_a_player_beyond_the_spread(linear):
    spec, model = linear
    spec = dataclasses.replace(spec, discrepancy=DiscrepancySpec("none", "ledger", 0.0))
    gen = torch.Generator().manual_seed(5)
    own = [gate(model, spec, {"cog.rho_smear": t}, _play(t, 500, gen=gen), NAMES) for t in np.linspace(0.1, 0.9, 100)]
    beyond = np.mean([g["verdict"] == "beyond" for g in own])
    assert beyond <= 0.12, beyond  # about the gate's 5%, in 100 draws
    p = np.array([g["p_value"] for g in own])
    assert 0.3 < np.median(p) < 0.7
    # The second feature (pure noise) shifted by 0.3 of its s.d.: far beyond at 500 episodes,
    # and named as the driver.
    shifted = torch.cat([_play(0.5, 500, gen=gen)[:, :1], 0.3 + torch.randn(500, 1, generator=gen)], 1)
    g = gate(model, spec, {"cog.rho_smear": 0.5}, shifted, NAMES)
    assert g["verdict"] == "beyond" and g["p_value"] < 1e-6 and next(iter(g["drivers"])) == "saccade_rate"
    assert "BEYOND THE GATE" in gate_line(g) and "saccade_rate" in gate_line(g)
    # Within the discrepancy's spread, the same shift is the model's own.
    model.discrepancy = torch.diag(torch.tensor([0.0, 0.3**2], dtype=torch.float64))
    try:
        assert gate(model, spec, {"cog.rho_smear": 0.5}, shifted, NAMES)["verdict"] == "within"
    finally:
        model.discrepancy = None


SMALL = [
    "infer.simulations=600",
    "infer.chunk=300",
    "infer.estimator.members=2",
    "infer.estimator.max_epochs=3",
    "infer.posterior.samples=200",
    "infer.posterior.grid=5",
    "infer.posterior.stages=2",
    "progress=false",
]


def _app(agent, ledger_root, out, *overrides) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "cogmodel.infer",
            "+infer=ledger",
            f"infer.agent={agent}",
            f"infer.discrepancy.ledger={ledger_root}",
            f"hydra.run.dir={out}",
            *SMALL,
            *overrides,
        ],
        capture_output=True,
        text=True,
        cwd=out.parent,
    )


@pytest.mark.slow
def test_the_steps_measure_the_ledger_s_discrepancy_leave_its_points_out_and_gate_a_posterior(smoke_runs, tmp_path):
    from cogmodel import ledger
    from cogmodel.train.loop import train

    from conftest import SMOKE, compose_config

    runs = tmp_path / "runs"
    for seed in (0, 1):
        smoke_runs.copy(f"specialist_{seed}", runs / f"s{seed}")
    train(compose_config([*SMOKE, "cog.rho_smear=0.7"]), runs / "elsewhere")
    agent = smoke_runs.copy("amortized", runs / "amortized")
    root = tmp_path / "ledger"
    ledger.add([runs / "s0", runs / "s1", runs / "elsewhere"], root)
    ledger.evaluate(root, ledger.evaluation_settings(24))
    out = tmp_path / "inf"
    refused = _app(agent, root, out, "step=posterior", f"target={ledger.entries(root)[0] / 'eval_steps.parquet'}")
    assert refused.returncode == 1 and "config key 'infer.features'" in refused.stderr  # no estimator yet
    for step in ("simulate", "train"):
        done = _app(agent, root, out, f"step={step}")
        assert done.returncode == 0, done.stderr[-2000:]
    target = ledger.entries(root)[0] / "eval_steps.parquet"
    refused = _app(agent, root, out, "step=posterior", f"target={target}")
    assert refused.returncode == 1 and "run step=discrepancy first" in refused.stderr
    done = _app(agent, root, out, "step=discrepancy")
    assert done.returncode == 0, done.stderr[-2000:]
    estimator = out / "estimators" / "gaussian-outcome+saccades+landing+gaze"
    measured = json.loads((estimator / "discrepancy.json").read_text())
    assert [e["entry"] for e in measured["entries"]] == [d.name for d in ledger.entries(root)]
    assert {e["episodes"] for e in measured["entries"]} == {24} and len(measured["features"]) == 17

    done = _app(agent, root, out, "step=ledger")
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((estimator / "ledger" / "group" / "recovery.json").read_text())
    assert summary["targets"] == 3 and summary["points"] == 2
    assert set(summary["parameters"]) == {"cog.rho_ocular", "cog.rho_smear", "cog.fixation_ms", "p_stag"}
    none = _app(agent, root, out, "step=ledger", "infer.discrepancy.form=none")
    assert none.returncode == 0, none.stderr[-2000:]
    plain = json.loads((estimator / "ledger" / "none" / "recovery.json").read_text())
    assert (summary["form"], plain["form"]) == ("group", "none") and plain["targets"] == 3
    assert (estimator / "ledger" / "group" / "recovery.png").is_file()

    done = _app(agent, root, out, "step=posterior", f"target={target}")
    assert done.returncode == 0, done.stderr[-2000:]
    line = next(s for s in done.stdout.splitlines() if s.startswith("gate: "))
    best = json.loads(next((estimator / "posteriors-group").iterdir()).joinpath("best.json").read_text())
    g = best["gate"]
    assert g["discrepancy"] == "group" and g["features"] == 17 and g["verdict"] in ("within", "beyond")
    assert f"p = {g['p_value']:.3g}" in line and len(g["drivers"]) == 3


def test_a_held_out_truth_s_policy_offset_is_drawn_from_the_discrepancy(linear):
    from cogmodel.infer.calibrate import policy_offset

    _, model = linear
    assert torch.equal(policy_offset(model, 0), torch.zeros(2))  # none set: the simulator's own play
    model.discrepancy = torch.diag(torch.tensor([0.0, 0.25], dtype=torch.float64))
    try:
        draws = torch.stack([policy_offset(model, s) for s in range(4000)])
        assert torch.equal(policy_offset(model, 7), policy_offset(model, 7))  # seeded per truth
    finally:
        model.discrepancy = None
    assert float(draws[:, 0].abs().max()) == 0.0
    # s.d. 0.5 in standardised units: 0.5 of the feature's own s.d. in its units
    assert abs(float(draws[:, 1].std()) - 0.5 * float(model.x_std[1])) < 0.03 * float(model.x_std[1])
