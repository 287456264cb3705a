"""The training app: config composition, the smoke run end to end, its run directory,
refusals, determinism, and a crashed run resumed to the uninterrupted result."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch

from cogmodel import rundir
from cogmodel.config import parse_run
from cogmodel.env.engine import OUTCOMES
from cogmodel.schema import ConfigError
from cogmodel.train.loop import schedule, train

from conftest import SMOKE_RUNS, UNTOLD, compose_config, compose_smoke

ROOT = Path(__file__).resolve().parent.parent
METRIC_COLUMNS = {
    "update",
    "env_steps",
    "wall_s",
    "sps",
    "episodes",
    "episodic_return",
    "return_100",
    "episode_length",
    *(f"rate_{o}" for o in OUTCOMES[1:]),
    "policy_loss",
    "value_loss",
    "entropy",
    "intent_loss",
    "approx_kl",
    "clip_fraction",
    "grad_norm",
    "explained_variance",
    "intent_accuracy",
    "saccade_rate",
    "saccade_amplitude_deg",
    "learning_rate",
    "gaze_ent_coef",
}


@pytest.mark.parametrize("experiment, steps", [(None, 5_000_000), ("paper", 17_000_000), ("smoke", 4096)])
def test_every_experiment_composes_and_checks(experiment, steps):
    cfg = compose_config([f"experiment={experiment}"] if experiment else [])
    run = parse_run(cfg)
    assert run.train.total_steps == steps
    assert run.env.max_steps == 30 and run.cog.rho_ocular == 0.01


def test_spec_ppo_settings_are_the_defaults():
    tc = parse_run(compose_config()).train
    assert (tc.gamma, tc.gae_lambda, tc.clip, tc.gaze_ent_coef, tc.vf_coef, tc.max_grad_norm) == (
        0.99,
        0.95,
        0.1,
        0.01,
        0.5,
        0.5,
    )
    assert (tc.epochs, tc.minibatches, tc.anneal_lr, tc.norm_adv) == (4, 4, True, True)
    assert (tc.num_envs, tc.rollout_steps, tc.lr, tc.ent_coef) == (
        256,
        8,
        1e-3,
        0.03,
    )  # chosen by measurement: docs/decisions.md


@pytest.mark.parametrize(
    "override, key",
    [
        ("train.lr=0", "train.lr"),
        ("train.max_grad_norm=0", "train.max_grad_norm"),
        ("train.gamma=1.5", "train.gamma"),
        ("train.epochs=0", "train.epochs"),
        ("train.resume=maybe", "train.resume"),
        ("train.total_steps=10", "train.total_steps"),
        ("train.minibatches=64", "train.minibatches"),
        ("agent.view=retina", "agent.view"),
        ("agent.gaze=random", "agent.gaze"),
        ("agent.memory_norm=1", "agent.memory_norm"),
        ("train.gaze_ent_coef=-0.1", "train.gaze_ent_coef"),
        ("seed=-1", "seed"),
        ("cog.rho_ocular=-0.1", "cog.rho_ocular"),
        ("cog.acuity=foveal", "cog.acuity"),
        ("cog.half_res_deg=0", "cog.half_res_deg"),
    ],
)
def test_bad_values_name_their_key_before_any_work(tmp_path, override, key):
    with pytest.raises(ConfigError, match=f"'{key}'"):
        train(compose_smoke(override), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_the_schedules_fall_linearly_to_zero_after_the_last_update_only_where_annealed():
    tc = parse_run(compose_smoke("train.anneal_gaze_ent=true")).train  # 4 updates
    assert [schedule(tc, u) for u in (1, 2, 3, 4)] == [
        pytest.approx((1e-3 * left, 0.01 * left)) for left in (1.0, 0.75, 0.5, 0.25)
    ]
    tc = parse_run(compose_smoke("train.anneal_lr=false")).train
    assert schedule(tc, 4) == (1e-3, 0.01)


@pytest.mark.slow  # four smoke trainings
def test_an_annealed_gaze_bonus_reaches_the_loss(tmp_path):
    """The weight each update logs is the one its loss used: with the gaze bonus annealed the
    network ends elsewhere than with it constant (same seed, same games), and with the gaze bonus
    at 0 annealing changes nothing."""

    def final(name: str, *overrides: str) -> dict[str, torch.Tensor]:
        cfg = compose_smoke("train.progress=false", "train.tensorboard=false", *overrides)
        train(cfg, tmp_path / name)
        return torch.load(tmp_path / name / rundir.MODEL, weights_only=True)["agent"]

    constant, annealed = final("constant"), final("annealed", "train.anneal_gaze_ent=true")
    metrics = pd.read_parquet(tmp_path / "annealed" / rundir.METRICS)
    assert metrics.gaze_ent_coef.tolist() == pytest.approx([0.01, 0.0075, 0.005, 0.0025])
    assert any(not torch.equal(constant[k], annealed[k]) for k in constant)
    off = ("train.gaze_ent_coef=0",)
    zero, zero_annealed = final("zero", *off), final("zero_annealed", *off, "train.anneal_gaze_ent=true")
    assert all(torch.equal(zero[k], zero_annealed[k]) for k in zero)


def test_unknown_train_key_is_refused():
    with pytest.raises(ConfigError, match="unknown key"):
        parse_run(compose_smoke("+train.learning_rate=0.1"))


# Three app processes (about 22 s): with the slow checks; the fast suite trains in-process.
@pytest.mark.slow
def test_smoke_app_end_to_end(tmp_path):
    run = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "cogmodel.train", "experiment=smoke", f"hydra.run.dir={run}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary == json.loads((run / rundir.SUMMARY).read_text())
    assert summary["env_steps"] == 4096 and summary["updates"] == 4
    for name in (rundir.CONFIG, rundir.REFERENCES, rundir.METRICS, rundir.EVAL, rundir.CHECKPOINT, rundir.MODEL):
        assert (run / name).stat().st_size > 0, name
    metrics = pd.read_parquet(run / rundir.METRICS)
    assert set(metrics.columns) == METRIC_COLUMNS and len(metrics) == 4
    assert metrics.env_steps.tolist() == [1024, 2048, 3072, 4096]
    assert metrics.learning_rate.iloc[0] == 1e-3 and metrics.learning_rate.is_monotonic_decreasing
    assert (metrics.gaze_ent_coef == 0.01).all()  # constant unless train.anneal_gaze_ent
    evals = pd.read_parquet(run / rundir.EVAL)
    assert evals[["update", "policy"]].values.tolist() == [[2, "greedy"], [2, "sampled"], [4, "greedy"], [4, "sampled"]]
    assert (evals.episodes == 32).all()
    assert summary["eval_return"] == pytest.approx(evals.mean_return.iloc[-1])
    refs = json.loads((run / rundir.REFERENCES).read_text())
    assert set(refs) == {"oracle", "blind_stag", "blind_plant", "observer"} and refs["oracle"]["episodes"] == 32
    model = torch.load(run / rundir.MODEL, weights_only=False)
    assert model["config"]["agent"]["memory"] == 64 and "lstm.weight_hh_l0" in model["agent"]

    files = {
        p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.suffix != ".log"
    }  # Hydra appends to train.log
    again = subprocess.run(
        [sys.executable, "-m", "cogmodel.train", "experiment=smoke", f"hydra.run.dir={run}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.returncode != 0 and "already holds results" in again.stderr
    finished = subprocess.run(
        [sys.executable, "-m", "cogmodel.train", "experiment=smoke", "train.resume=true", f"hydra.run.dir={run}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    # A finished run resumed is left as it is: its summary again, every file untouched.
    assert finished.returncode == 0, finished.stderr
    assert json.loads(finished.stdout.strip().splitlines()[-1]) == summary
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.suffix != ".log"} == files


def _params(run: Path) -> dict:
    return torch.load(run / rundir.MODEL, weights_only=False)["agent"]


def _same_params(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _results(run: Path) -> pd.DataFrame:
    return pd.read_parquet(run / rundir.METRICS).drop(columns=["wall_s", "sps"])


def test_same_seed_same_run_other_seed_other_run(tmp_path, smoke_runs):
    # the shared smoke runs at seeds 0 and 1, trained in this process or another worker's
    smoke_runs.copy("specialist_0", tmp_path / "a")
    smoke_runs.copy("specialist_1", tmp_path / "c")
    train(compose_config(SMOKE_RUNS["specialist_0"]), tmp_path / "b")
    assert _same_params(_params(tmp_path / "a"), _params(tmp_path / "b"))
    pd.testing.assert_frame_equal(_results(tmp_path / "a"), _results(tmp_path / "b"))
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "a" / rundir.EVAL), pd.read_parquet(tmp_path / "b" / rundir.EVAL)
    )
    assert not _same_params(_params(tmp_path / "a"), _params(tmp_path / "c"))


def _amortized_smoke(*overrides: str):
    """experiment=amortized at smoke size: the recipe, told heads, told advantages and told gaze entropy on."""
    return compose_config(["experiment=amortized", "+experiment@_global_=smoke", *overrides])


def _untold_smoke(*overrides: str):
    """A conditioned agent told its values through the encoder alone, PPO's normalisation as a specialist's."""
    return _amortized_smoke(UNTOLD, *overrides)


@pytest.mark.slow  # two trainings a case, about 11 s each: kept out of the fast suite's 4 minutes
@pytest.mark.parametrize("scaling", ["scale_by_told", "told_size"])
def test_told_scaling_changes_the_updates_not_the_first_rollout(tmp_path, monkeypatch, scaling):
    """agent.told scales the advantages (scale_by_told) and weights the gaze entropy (told_size):
    with either left out, the same games are played before any update, and the updates differ."""
    from cogmodel.train import loop

    with monkeypatch.context() as patch:
        neutral = {
            "scale_by_told": lambda advantages, told: advantages,
            "told_size": lambda advantages, told: torch.ones_like(advantages),
        }
        patch.setattr(loop, scaling, neutral[scaling])
        train(_amortized_smoke(), tmp_path / "plain")
    train(_amortized_smoke(), tmp_path / "told")
    plain, told = (
        pd.read_parquet(tmp_path / "plain" / rundir.METRICS),
        pd.read_parquet(tmp_path / "told" / rundir.METRICS),
    )
    assert plain.episodic_return[0] == told.episodic_return[0]  # the same games, played before any update
    assert not _same_params(_params(tmp_path / "plain"), _params(tmp_path / "told"))


def _specialist_smoke(*overrides: str):
    """The suite's shared smoke specialist's config (conftest's SMOKE_RUNS) with ``overrides``."""
    return compose_config([*SMOKE_RUNS["specialist_0"], *overrides])


@pytest.mark.parametrize(
    "compose",
    [
        _specialist_smoke,
        # about 13 s each: the conditioned agents' resumes run with the slow checks
        pytest.param(_amortized_smoke, marks=pytest.mark.slow),
        pytest.param(_untold_smoke, marks=pytest.mark.slow),
    ],
    ids=["default", "amortized", "untold"],
)
def test_resumed_crash_reaches_the_uninterrupted_parameters(tmp_path, monkeypatch, compose, smoke_runs):
    if compose is _specialist_smoke:  # the uninterrupted run is the suite's shared one: trained once
        smoke_runs.copy("specialist_0", tmp_path / "whole")
    else:
        train(compose(), tmp_path / "whole")
    save, saved = rundir.save, []

    def crash_after_second_checkpoint(obj, path):
        save(obj, path)
        saved.append(path.name)
        if saved.count(rundir.CHECKPOINT) == 2:
            raise RuntimeError("simulated crash")

    monkeypatch.setattr(rundir, "save", crash_after_second_checkpoint)
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(compose(), tmp_path / "broken")
    monkeypatch.setattr(rundir, "save", save)
    assert torch.load(tmp_path / "broken" / rundir.CHECKPOINT, weights_only=False)["update"] == 2
    with pytest.raises(ConfigError, match="train.resume=true"):
        train(compose(), tmp_path / "broken")
    with pytest.raises(ConfigError, match="cog.rho_ocular"):
        train(compose("train.resume=true", "cog.rho_ocular=0.05"), tmp_path / "broken")
    train(compose("train.resume=true"), tmp_path / "broken")
    assert _same_params(_params(tmp_path / "whole"), _params(tmp_path / "broken"))
    pd.testing.assert_frame_equal(_results(tmp_path / "whole"), _results(tmp_path / "broken"))


@pytest.mark.parametrize(
    "overrides",
    [
        ("+ablation=centre_gaze",),
        # the other ablations train with the slow checks (about 6 s each)
        pytest.param(("+ablation=board_view",), marks=pytest.mark.slow),
        pytest.param(("+ablation=perfect_eyes",), marks=pytest.mark.slow),
        pytest.param(("+ablation=no_intent",), marks=pytest.mark.slow),
        pytest.param(("agent.memory_norm=false",), marks=pytest.mark.slow),
    ],
)
def test_ablations_train_end_to_end(tmp_path, overrides):
    """Every ablation of sweeps/sweep/ablation.yaml composes and trains; with the gaze pinned B
    never makes a saccade, and the board view reads every cell."""
    cfg = compose_smoke(*overrides)
    summary = train(cfg, tmp_path / "run")
    metrics = pd.read_parquet(tmp_path / "run" / rundir.METRICS)
    assert summary["env_steps"] == 4096 and metrics.entropy.notna().all()
    if overrides == ("+ablation=centre_gaze",):
        assert (metrics.saccade_rate == 0).all()
        # only the move head is left to be uncertain: at most log(5) nats
        assert (metrics.entropy <= torch.log(torch.tensor(5.0)).item() + 1e-6).all()
    else:
        assert (metrics.saccade_rate > 0).all()


def _tensors(obj):
    if isinstance(obj, torch.Tensor):
        yield obj
    elif isinstance(obj, dict):
        for value in obj.values():
            yield from _tensors(value)
    elif isinstance(obj, (list, tuple)):
        for value in obj:
            yield from _tensors(value)


def test_a_step_size_of_1e20_stops_the_run_before_any_checkpoint(tmp_path):
    from cogmodel.train.loop import DivergedError

    with pytest.raises(DivergedError, match=r"update 1: the (loss|gradient norm|weight \S+) is not finite"):
        train(compose_smoke("train.lr=1e20"), tmp_path)
    assert not (tmp_path / rundir.CHECKPOINT).exists() and not (tmp_path / rundir.MODEL).exists()


def test_a_loss_turning_nan_stops_at_its_update_and_keeps_the_last_finite_checkpoint(tmp_path, monkeypatch):
    from cogmodel.train import loop

    cfg = compose_smoke()
    per_update = cfg.train.epochs * cfg.train.minibatches
    ppo_loss, calls = loop.ppo_loss, []

    def nan_in_update_3(*args, **kwargs):
        loss = ppo_loss(*args, **kwargs)
        calls.append(1)
        return loss._replace(total=loss.total * math.nan) if len(calls) > 2 * per_update else loss

    monkeypatch.setattr(loop, "ppo_loss", nan_in_update_3)
    with pytest.raises(loop.DivergedError, match="update 3: the loss is not finite"):
        train(cfg, tmp_path)
    saved = torch.load(tmp_path / rundir.CHECKPOINT, weights_only=False)
    assert saved["update"] == 2
    floats = [t for t in _tensors([saved["agent"], saved["optimizer"]]) if t.is_floating_point()]
    assert floats and all(bool(torch.isfinite(t).all()) for t in floats)  # the network and Adam's moments
    assert not (tmp_path / rundir.MODEL).exists()


def test_a_run_directory_another_process_is_writing_is_refused_before_anything_is_written(tmp_path):
    """Two runs started within the same second share ``runs/train/<date_time>``: each passes the
    check for results while the directory is empty, so the one that comes second is refused at
    the directory's lock, and the directory is free again once the first is done."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"from cogmodel import rundir; import sys, pathlib\nwith rundir.writing(pathlib.Path({str(tmp_path)!r})):\n    print('held', flush=True); sys.stdin.readline()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(
            ConfigError, match=r"'hydra.run.dir' = .* cannot go on: another run is writing that directory"
        ):
            train(compose_smoke(), tmp_path)
        assert list(tmp_path.iterdir()) == []
    finally:
        holder.communicate("\n", timeout=30)
    with rundir.writing(tmp_path):  # released with the process that held it
        pass
