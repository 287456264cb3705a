"""Fits that evaluate an amortized agent instead of training: a fit
through the app with a journal, resumed and with a dead worker's trial retried; its refusals;
the bootstrap's arithmetic and intervals; a recovery over a few truths and a specialist."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pandas as pd
import pytest
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import load_agent
from cogmodel.config import parse_run
from cogmodel.evaluate.records import evaluation_tables
from cogmodel.evaluate.runs import check_point
from cogmodel.fit.bootstrap import STATS, bootstrap, confidence_set, full_sample, intervals_of
from cogmodel.fit.recovery import draw_truths, recovery_fits, run_recovery
from cogmodel.fit.report import write_report
from cogmodel.fit.spec import FitSpec, trial_config
from cogmodel.fit.target import model_records, target_seed
from cogmodel.fit.worker import run_worker
from cogmodel.infer.box import Dimension
from cogmodel.infer.summaries import Moments, discrepancy, moments, statistics
from cogmodel.infer.target import episodes_of, read_target
from cogmodel.schema import ConfigError
from cogmodel.train.loop import train

from conftest import SMOKE, UNTOLD, compose_config
from people import write_session

ROOT = Path(__file__).resolve().parent.parent
TRUE = {"rho_ocular": 0.03, "rho_smear": 0.4, "fixation_ms": 250.0}
SPECIALIST = {"rho_ocular": 0.05, "rho_smear": 0.5, "fixation_ms": 300.0}
KEYS = ["cog.rho_ocular", "cog.rho_smear", "cog.fixation_ms"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory, smoke_runs):
    """A smoke amortized agent, a smoke specialist trained at one point, and a 100-episode
    target: the agent's own play at TRUE (on boards of their own, seed 7)."""
    root = tmp_path_factory.mktemp("amfit")
    smoke_runs.copy("amortized", root / "agent")
    train(compose_config([*SMOKE, *(f"cog.{k}={v}" for k, v in SPECIALIST.items())]), root / "specialist")
    agent = load_agent(root / "agent")[0]
    steps, _ = evaluation_tables(agent, parse_run(check_point(root / "agent", TRUE)), 100, 7, 32)
    rundir.write_table(steps, root / "target.parquet")
    return root


def _fit(runs, name="amortized", **changes):
    fit = OmegaConf.load(ROOT / "sweeps" / "fit" / f"{name}.yaml")
    fit.agent = str(runs / "agent")
    if name == "amortized":
        fit.target = str(runs / "target.parquet")
    fit.n_trials, fit.eval_episodes, fit.target_episodes = 6, 40, 60
    for k, v in changes.items():
        fit[k] = v
    return fit


def _spec(runs, name="amortized", **changes) -> FitSpec:
    return FitSpec.from_cfg(_fit(runs, name, **changes), compose_config)


def _journal(fit_dir: Path, study: str = "amortized") -> list:
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(fit_dir / "journal.log")))
    return optuna.load_study(study_name=study, storage=storage).get_trials()


@pytest.mark.slow  # about 12 s; the refusals and the worker's resume below stay in the fast suite
def test_an_amortized_fit_runs_through_the_app_and_writes_intervals(runs, tmp_path):
    fit_dir = tmp_path / "fit"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "cogmodel.fit",
            "+fit=amortized",
            f"fit.agent={runs / 'agent'}",
            f"fit.target={runs / 'target.parquet'}",
            "fit.n_trials=6",
            "fit.eval_episodes=40",
            f"hydra.run.dir={fit_dir}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    best = json.loads((fit_dir / "best.json").read_text())
    assert best["trials"] == {"COMPLETE": 6} and best["objective"] == "discrepancy"
    assert set(best["best"]["interval"]) == set(KEYS)
    assert best["bootstrap"]["resamples"] == 200 and best["bootstrap"]["level"] == 0.95
    assert best["best"]["overrides"][0].startswith("cog.rho_ocular=")  # the evaluate app's point keys
    assert {"journal.log", "trials.csv", "bootstrap.csv", "history.png", "importance.png"} <= {
        p.name for p in fit_dir.iterdir()
    }
    assert not (fit_dir / "trials").exists() and not (fit_dir / "truth").exists()  # nothing trained
    assert len(pd.read_csv(fit_dir / "bootstrap.csv")) == 200
    # A trial's value is the discrepancy of the agent played at its point on the fit's boards
    spec = _spec(runs)
    trials = _journal(fit_dir)
    t = trials[0]
    steps, episodes = model_records(load_agent(runs / "agent")[0], trial_config(spec, t.params), spec, 40)
    target = statistics(*read_target(runs / "target.parquet"), spec.curve_steps)
    assert t.value == pytest.approx(discrepancy(statistics(steps, episodes, spec.curve_steps), target))
    assert all(STATS in t.user_attrs for t in trials)


@pytest.mark.slow  # a fit, a dead worker's trial and a second start (about 11 s)
def test_a_fit_started_again_skips_its_finished_trials_and_retries_a_dead_worker_s(runs, tmp_path):
    spec = _spec(runs, n_trials=3)
    run_worker(spec, tmp_path, compose_config)
    first = {t.number: (t.params, t.value, t.datetime_complete) for t in _journal(tmp_path)}
    assert len(first) == 3
    run_worker(spec, tmp_path, compose_config)  # done already: nothing is run
    assert {t.number: (t.params, t.value, t.datetime_complete) for t in _journal(tmp_path)} == first
    # A trial left RUNNING by a worker that died is failed and run again with its parameters
    dead = subprocess.Popen(["true"])
    dead.wait()
    study = optuna.load_study(
        study_name="amortized",
        storage=optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(str(tmp_path / "journal.log"))
        ),
    )
    killed = study.ask({k: d for k, d in study.trials[0].distributions.items()})
    killed.set_user_attr("worker", f"{socket.gethostname()}:{dead.pid}")
    run_worker(FitSpec.from_cfg(_fit(runs, n_trials=5), compose_config), tmp_path, compose_config)
    trials = _journal(tmp_path)
    assert {t.number: (t.params, t.value, t.datetime_complete) for t in trials if t.number in first} == first
    assert [t.state.name for t in trials].count("COMPLETE") == 5
    [failed] = [t for t in trials if t.state.name == "FAIL"]
    assert failed.number == killed.number
    assert any(t.params == failed.params and t.state.name == "COMPLETE" for t in trials if t.number > failed.number)


def test_an_amortized_fit_reads_a_participant_s_sessions_without_broken_off_episodes(runs, tmp_path, capsys):
    # two sessions of one participant at the agent's game, one with an episode broken off
    game = OmegaConf.load(runs / "agent" / "config.yaml")
    write_session(tmp_path / "play", "p01", "s1", game, episodes=6, seed=50)
    write_session(tmp_path / "play", "p01", "s2", game, episodes=5, seed=60, interrupt=(1, 2))
    spec = _spec(runs, target=str(tmp_path / "play" / "p01"), n_trials=2, eval_episodes=20)
    study = run_worker(spec, tmp_path / "fit", compose_config)
    assert "dropped 1 interrupted episode(s)" in capsys.readouterr().out
    best = write_report(study, spec, tmp_path / "fit")
    assert best["trials"] == {"COMPLETE": 2} and set(best["best"]["interval"]) == set(KEYS)
    # a trial's value is its discrepancy to the 10 finished episodes of both sessions
    both = pd.concat([pd.read_parquet(tmp_path / "play" / "p01" / s / rundir.STEPS) for s in ("s1", "s2")])
    both = both[~both.interrupted].reset_index(drop=True)
    target = statistics(both, episodes_of(both), spec.curve_steps)
    t = study.trials[0]
    steps, episodes = model_records(load_agent(runs / "agent")[0], trial_config(spec, t.params), spec, 20)
    assert episodes_of(both).shape[0] == 10
    assert t.value == pytest.approx(discrepancy(statistics(steps, episodes, spec.curve_steps), target))


def _not_conditioned(runs, tmp_path):
    fake = tmp_path / "unconditioned"
    shutil.copytree(runs / "agent", fake)
    # not conditioned, so without the options only a conditioned agent may have (UNTOLD)
    cfg = OmegaConf.merge(
        OmegaConf.load(fake / "config.yaml"), OmegaConf.from_dotlist(["agent.conditioned=false", UNTOLD])
    )
    OmegaConf.save(cfg, fake / "config.yaml")
    return {"agent": str(fake)}


def _other_game(runs, tmp_path):
    fake = tmp_path / "other_game"
    shutil.copytree(runs / "specialist", fake)
    cfg = OmegaConf.load(fake / "config.yaml")
    cfg.env.move_cost = 0.2
    OmegaConf.save(cfg, fake / "config.yaml")
    return {"target": None, "specialists": [str(fake)], "truths": 0}


RECOVERY = {"target": None, "truths": 1}


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda r, t: {"agent": str(r / "specialist")}, r"'fit.agent' = .* trained at one point \(no prior\)"),
        (_not_conditioned, r"'fit.agent' = .* not told its parameters \(agent.conditioned false\)"),
        (lambda r, t: {"agent": str(t / "nowhere")}, r"'fit.agent' = .* holds no model.pt"),
        (lambda r, t: {"agent": "???"}, r"'fit.agent' = '\?\?\?' is invalid: allowed the directory"),
        (
            lambda r, t: {"space": {"cog.rho_ocular": {"low": 0.0, "high": 0.2}}},
            r"'fit.space.cog.rho_ocular' = .* leaves the prior .* \(rho_ocular in \[0.0, 0.1\]\)",
        ),
        (
            lambda r, t: {"space": {"cog.gaze_cost_weight": {"low": 0.0, "high": 0.2}}},
            r"names 'cog.gaze_cost_weight': an amortized agent is read at the parameters its prior varies .* allowed "
            r"\['cog.fixation_ms', 'cog.rho_ocular', 'cog.rho_smear', 'p_stag'\]",
        ),
        (
            lambda r, t: {"space": {"train.lr": {"low": 1e-4, "high": 1e-3}}},
            r"names 'train.lr': an amortized agent is read at",
        ),
        (
            lambda r, t: {"objective": "return"},
            r"'fit.objective' = 'return' is invalid: allowed 'discrepancy' with fit.agent",
        ),
        (
            lambda r, t: {"overrides": ["train.lr=0.01"]},
            r"'fit.overrides' = \['train.lr=0.01'\] is invalid: allowed \[\]",
        ),
        (
            lambda r, t: {"pruner": {"name": "median", "startup_trials": 1, "warmup_steps": 1}},
            r"'fit.pruner.name' = 'median' is invalid: allowed 'none' with fit.agent",
        ),
        (
            lambda r, t: {
                "target": None,
                "truth": {"cog.rho_ocular": 0.5, "cog.rho_smear": 0.3, "cog.fixation_ms": 200.0},
            },
            r"'fit.truth' = .*\(rho_ocular = 0.5 not in \[0.0, 0.1\]",
        ),
        (lambda r, t: {"target": None, "truth": {"cog.rho_ocular": 0.05}}, r"'fit.truth' lacks"),
        (lambda r, t: {"truths": 2}, r"'fit.target' = .* null with fit.truths"),
        (lambda r, t: {**RECOVERY, "truths": -1}, r"'fit.truths' = -1 is invalid"),
        (lambda r, t: {**RECOVERY, "specialists": "x"}, r"'fit.specialists' = 'x' is invalid: allowed a list"),
        (
            lambda r, t: {**RECOVERY, "specialists": [str(r / "agent")]},
            r"'fit.specialists\[0\]' = .* trained over a prior",
        ),
        (_other_game, r"'fit.specialists\[0\]' = .* env.move_cost = 0.2 differs from fit.agent's 0.1"),
        (
            lambda r, t: {
                **RECOVERY,
                "specialists": [str(r / "specialist")],
                "space": {
                    "cog.rho_ocular": {"low": 0.0, "high": 0.04},
                    "cog.rho_smear": {"low": 0.0, "high": 1.0},
                    "cog.fixation_ms": {"low": 100.0, "high": 400.0},
                },
            },
            r"'fit.specialists\[0\]' = .* outside fit.space \(cog.rho_ocular = 0.05 not in \[0.0, 0.04\]\)",
        ),
        (
            lambda r, t: {"bootstrap": {"resamples": -1, "level": 0.95, "model": True}},
            r"'fit.bootstrap.resamples' = -1 is",
        ),
        (lambda r, t: {"bootstrap": {"resamples": 10, "level": 1.5, "model": True}}, r"'fit.bootstrap.level' = 1.5 is"),
        (
            lambda r, t: {"bootstrap": {"resamples": 10, "level": 0.9, "model": 1}},
            r"'fit.bootstrap.model' = 1 is invalid",
        ),
        (
            lambda r, t: {"bootstrap": {"resamples": 10, "level": 0.9}},
            r"section 'fit.bootstrap' lacks key\(s\) \['fit.bootstrap.model'\]",
        ),
        (lambda r, t: {"bootstrap": None}, r"'fit.bootstrap' = None is invalid"),
    ],
)
def test_bad_amortized_fits_are_refused(runs, tmp_path, change, message):
    with pytest.raises(ConfigError, match=message):
        _spec(runs, **change(runs, tmp_path))


def test_recoveries_of_many_truths_need_an_agent():
    fit = OmegaConf.load(ROOT / "sweeps" / "fit" / "recovery.yaml")
    fit.truth, fit.truths = {}, 2
    with pytest.raises(ConfigError, match=r"'fit.truths' = 2 is invalid: allowed 0 and \[\] without fit.agent"):
        FitSpec.from_cfg(fit, compose_config)


def test_a_refused_amortized_fit_writes_nothing(runs, tmp_path):
    fit_dir = tmp_path / "fit"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "cogmodel.fit",
            "+fit=amortized",
            f"fit.agent={runs / 'specialist'}",
            f"fit.target={runs / 'target.parquet'}",
            f"hydra.run.dir={fit_dir}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode != 0 and "'fit.agent'" in done.stderr and "no prior" in done.stderr, done.stderr
    assert {p.name for p in fit_dir.rglob("*")} <= {"fit.log"}


def test_the_target_s_moments_give_its_statistics_whole_and_resampled(runs):
    steps, episodes = read_target(runs / "target.parquet")
    whole = statistics(steps, episodes, 5)
    m = moments(steps, episodes, 5)
    assert m.names == tuple(whole.index)
    mean, sd = m.statistics(np.ones((1, len(episodes))))
    np.testing.assert_allclose(mean[0], whole["mean"], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(sd[0], whole["sd"], rtol=1e-5, atol=1e-6)
    # A resample's statistics are those of the records drawn, each episode as often as drawn
    draw = np.random.default_rng(0).integers(0, len(episodes), len(episodes))
    parts = []
    for j, i in enumerate(draw):
        game, episode = episodes.game.iloc[i], episodes.episode.iloc[i]
        parts.append(steps[(steps.game == game) & (steps.episode == episode)].assign(game=0, episode=j))
    drawn = pd.concat(parts, ignore_index=True)
    redone = statistics(drawn, episodes.iloc[draw].assign(game=0, episode=range(len(draw))), 5)
    mean, sd = m.statistics(np.bincount(draw, minlength=len(episodes))[None].astype(float))
    got = pd.DataFrame({"mean": mean[0], "sd": sd[0]}, index=m.names).reindex(redone.index)
    np.testing.assert_allclose(got["mean"], redone["mean"], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(got["sd"], redone["sd"], rtol=1e-5, atol=1e-6)


@pytest.mark.slow  # four reports, each drawing its figures (about 10 s)
def test_the_bootstrap_s_interval_holds_the_best_point(runs, tmp_path):
    spec = _spec(runs, n_trials=8)
    study = run_worker(spec, tmp_path, compose_config)
    best = write_report(study, spec, tmp_path)
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    m = moments(*read_target(runs / "target.parquet"), spec.curve_steps)
    # The refit's arithmetic: at unit weights each trial's discrepancy is the value it reported
    np.testing.assert_allclose(full_sample(complete, m), [t.value for t in complete], rtol=1e-5)
    params = best["best"]["params"]
    held = pd.read_csv(tmp_path / "confidence_set.csv")
    assert sorted(held.number) == sorted(t.number for t in complete)
    assert held.set_index("number").in_set[best["best"]["number"]]  # the best is never ruled out
    assert best["bootstrap"]["set_trials"] == held.in_set.sum()
    for key, (low, high) in best["best"]["interval"].items():
        assert low <= params[key] <= high, key
        kept = held.loc[held.in_set, key]
        assert spec.space[key].low <= low <= kept.min() and kept.max() <= high <= spec.space[key].high, key
        assert low in (spec.space[key].low, *held[key]) and high in (spec.space[key].high, *held[key]), key
    rows = pd.read_csv(tmp_path / "bootstrap.csv")
    assert set(rows.number) <= {t.number for t in complete}
    assert best["bootstrap"]["best_share"] == pytest.approx((rows.number == best["best"]["number"]).mean())
    # Each resample also redrew every trial's own episodes, from the moments each trial saved
    assert best["bootstrap"]["model"] and "each trial's own episodes" in best["bootstrap"]["unit"]
    assert sorted(p.name for p in (tmp_path / "moments").iterdir()) == [f"{t.number:04d}.npz" for t in complete]
    # The target's episodes alone: intervals too, and so where a trial's moments are missing (said so)
    for spec1 in (_spec(runs, n_trials=8, bootstrap={"resamples": 200, "level": 0.95, "model": False}), spec):
        if spec1 is spec:
            (tmp_path / "moments" / f"{complete[0].number:04d}.npz").unlink()
        best1 = write_report(study, spec1, tmp_path)
        assert (
            not best1["bootstrap"]["model"] and best1["bootstrap"]["unit"] == "target episodes, drawn with replacement"
        )
        assert all(low <= params[k] <= high for k, (low, high) in best1["best"]["interval"].items())
    assert "were not redrawn" in best1["bootstrap"]["note"]
    # No resamples: no intervals, said so
    spec0 = _spec(runs, n_trials=8, bootstrap={"resamples": 0, "level": 0.95, "model": True})
    best0 = write_report(study, spec0, tmp_path)
    assert best0["best"]["interval"] is None and "no intervals" in best0["bootstrap"]["note"]


def _synthetic(values: dict[str, np.ndarray], means: np.ndarray, episodes: int, rng) -> tuple[list, Moments]:
    """Trials at ``values`` (key -> (trials,)) whose one statistic, 'length', has the model means
    ``means``, and a target of ``episodes`` episodes drawn around a true mean of 0 (sd 1)."""
    from types import SimpleNamespace

    trials = [
        SimpleNamespace(
            number=i, params={k: float(v[i]) for k, v in values.items()}, user_attrs={STATS: {"length": float(m)}}
        )
        for i, m in enumerate(means)
    ]
    x = rng.normal(0.0, 1.0, (episodes, 1))
    return trials, Moments(("length",), np.ones_like(x), x, x**2, np.zeros(1))


def test_the_interval_is_wide_where_behaviour_is_flat_and_narrow_where_it_moves():
    """Statistics that follow b but not a, over a grid whose a values crowd into [0.6, 1] as TPE
    crowds them: a's interval is its whole space, b's the grid's points near the truth, 0.3."""
    rng = np.random.default_rng(0)
    grid = np.array([(a, b) for a in [0.05, *np.linspace(0.6, 1.0, 9)] for b in np.linspace(0.0, 1.0, 11)])
    trials, target = _synthetic({"a": grid[:, 0], "b": grid[:, 1]}, 4.0 * (grid[:, 1] - 0.3), 500, rng)
    space = {k: Dimension(0.0, 1.0, False, False) for k in "ab"}
    found, rows, held = bootstrap(trials, space, target, 400, 0.95, 0)
    assert found["a"] == [0.0, 1.0]
    low, high = found["b"]
    assert 0.2 - 1e-9 <= low <= 0.3 + 1e-9 and 0.3 - 1e-9 <= high <= 0.4 + 1e-9  # the grid's b, in float
    assert len(rows) == 400 and held.in_set.sum() < len(grid) / 2


def test_the_confidence_set_holds_the_truth_s_trial_at_its_level():
    """Over 200 targets drawn at a truth the search ran, the 95% set keeps that trial in at
    least 90% of them (a slope small enough that several trials are within noise)."""
    rng = np.random.default_rng(1)
    b = np.linspace(0.0, 1.0, 21)
    held = 0
    for _ in range(200):
        trials, target = _synthetic({"b": b}, 0.3 * (b - 0.5), 200, rng)
        _, _, sets = bootstrap(
            trials, {"b": Dimension(0.0, 1.0, False, False)}, target, 200, 0.95, int(rng.integers(1 << 30))
        )
        held += bool(sets.in_set[10])
    assert held >= 180, held


def test_an_interval_ends_only_at_a_trial_ruled_out_for_its_own_key():
    """A rejection counts against a key's value only where the trial's other keys lie inside the
    kept trials' ranges; elsewhere the interval runs on to the space's bound."""
    space = {"c": Dimension(None, None, False, False, ("x", "y", "z")), "n": Dimension(0.0, 1.0, False, False)}
    params = {"c": ["x", "x", "x", "y", "z", "x"], "n": [0.5, 0.4, 0.6, 0.5, 0.9, 0.1]}
    kept = np.array([True, True, True, False, False, False])
    # y was ruled out at n = 0.5, inside the set's n: y is out. z only at n = 0.9, outside it: z stays in.
    # n = 0.1 was ruled out at c = x, as in the set: n ends there; n = 0.9 at c = z says nothing about n.
    assert intervals_of(params, kept, space) == {"c": ["x", "z"], "n": [0.1, 1.0]}
    powers = {"k": Dimension(1, 16, False, True, (1, 2, 4, 8, 16))}
    assert intervals_of({"k": [1, 2, 4, 8]}, np.array([True, False, True, False]), powers) == {"k": [1, 8]}
    # one trial equal to all: every trial stays in
    assert confidence_set(np.zeros((50, 3)), np.zeros(3), 0.95).all()


def test_a_trial_s_saved_moments_give_its_statistics(runs, tmp_path):
    spec = _spec(runs, n_trials=1)
    [t] = run_worker(spec, tmp_path, compose_config).get_trials()
    own = Moments.load(tmp_path / "moments" / f"{t.number:04d}.npz")
    mean, _ = own.statistics(np.ones((1, spec.eval_episodes)))
    recorded = np.array([np.nan if t.user_attrs[STATS][n] is None else t.user_attrs[STATS][n] for n in own.names])
    np.testing.assert_allclose(mean[0], recorded, rtol=1e-5, atol=1e-6)


@pytest.mark.slow  # about 12 s
def test_an_amortized_recovery_of_two_truths_and_a_specialist_runs(runs, tmp_path):
    spec = _spec(runs, "amortized_recovery", truths=2, n_trials=4, specialists=[str(runs / "specialist")])
    truths = draw_truths(spec)
    assert truths == draw_truths(spec) and len(truths) == 2  # seeded: every worker draws the same
    assert all(spec.space[k].low <= v <= spec.space[k].high for t in truths for k, v in t.items())
    summary = run_recovery(spec, tmp_path, compose_config)
    table = pd.read_csv(tmp_path / "recovery.csv")
    assert len(table) == 3 * 3 and set(table.parameter) == set(KEYS)
    assert table.truth.tolist()[::3] == ["truths/00", "truths/01", "specialists/00"]
    assert table[table.truth == "specialists/00"].set_index("parameter")["true"].to_dict() == {
        f"cog.{k}": v for k, v in SPECIALIST.items()
    }
    assert (table.interval_low <= table.recovered).all() and (table.recovered <= table.interval_high).all()
    assert set(summary["parameters"]) == set(KEYS)
    assert set(summary["parameters"]["cog.rho_ocular"]) == {"agent", "specialists"}
    assert json.loads((tmp_path / "recovery.json").read_text()) == summary
    assert (tmp_path / "recovery.png").is_file()
    for sub in ("truths/00", "truths/01", "specialists/00"):
        best = json.loads((tmp_path / sub / "best.json").read_text())
        assert best["trials"] == {"COMPLETE": 4} and set(best["best"]["interval"]) == set(KEYS)
    # A truth's target is the agent's own play there, on boards no trial plays
    _, sub, sub_dir = recovery_fits(spec, tmp_path)[0]
    assert target_seed(sub) >= sub.eval_seed + sub.eval_episodes
    agent = load_agent(runs / "agent")[0]
    run = parse_run(trial_config(sub, truths[0]))
    want = evaluation_tables(agent, run, sub.target_episodes, target_seed(sub), run.train.num_envs)[0]
    pd.testing.assert_frame_equal(pd.read_parquet(sub_dir / "target_steps.parquet"), want, check_dtype=False)
