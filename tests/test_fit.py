"""Fits: the discrepancy on known data, clear errors, pruning, two workers on one study, a
killed fit resumed, and the return objective (the PPO recipe search)."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pandas as pd
import pytest
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import load_agent
from cogmodel.fit import space as fit_space
from cogmodel.fit.recipe import RecipeTuning
from cogmodel.fit.report import write_report
from cogmodel.fit.space import at_point
from cogmodel.fit.spec import FitSpec
from cogmodel.fit.storage import make_storage, run_number
from cogmodel.fit.target import model_records
from cogmodel.fit.worker import run_worker
from cogmodel.infer.summaries import MISSING_Z, SD_FLOOR, discrepancy, statistics
from cogmodel.infer.target import episodes_of, read_target
from cogmodel.schema import ConfigError

from conftest import compose_config

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ["experiment=smoke", "train.eval_episodes=16"]


def _fit(**changes):
    fit = OmegaConf.load(ROOT / "sweeps" / "fit" / "recovery.yaml")
    fit.overrides = SMOKE
    fit.n_trials, fit.eval_episodes, fit.target_episodes = 2, 30, 40
    for k, v in changes.items():
        fit[k] = v
    return fit


def _recipe(**changes):
    """The recipe search at smoke size over one train key and one (integer) agent key."""
    fit = OmegaConf.load(ROOT / "sweeps" / "fit" / "recipe.yaml")
    fit.overrides = SMOKE
    fit.space = {"train.lr": {"low": 1e-4, "high": 1e-2, "log": True}, "agent.memory": {"low": 4, "high": 16}}
    fit.n_trials, fit.eval_episodes = 3, 30
    fit.pruner = {"name": "none"}
    for k, v in changes.items():
        fit[k] = v
    return fit


def _steps(n_episodes, length, dist, outcome="plant", saccade=True):
    rows = []
    for e in range(n_episodes):
        for s in range(length):
            rows.append(
                {
                    "game": 0,
                    "episode": e,
                    "step": s,
                    "partner_policy": "stag",
                    "saccade": saccade,
                    "saccade_amplitude_deg": 1.0 if saccade else 0.0,
                    "outcome": outcome if s == length - 1 else "running",
                    "reward": 0.1,
                    **{f"dist_{o}_deg": dist for o in ("stag", "plant", "a", "b")},
                }
            )
    return pd.DataFrame(rows)


def test_statistics_and_discrepancy_on_known_data():
    target = _steps(4, 3, 1.0)
    stats = statistics(target, episodes_of(target), curve_steps=2)
    assert stats.loc["length", "mean"] == 3 and stats.loc["rate_plant", "mean"] == 1.0
    assert stats.loc["saccades", "mean"] == 3 and stats.loc["amplitude", "mean"] == 1.0
    assert stats.loc["dist_stag|stag|0", "mean"] == 1.0 and "dist_stag|stag|2" not in stats.index
    assert discrepancy(stats, stats) == 0.0
    # The model's distances are 0.5 deg off everywhere: each of the 8 curve points is 0.5 / SD_FLOOR sd off
    model = _steps(4, 3, 1.5)
    d = discrepancy(statistics(model, episodes_of(model), 2), stats)
    assert d == pytest.approx(8 * (0.5 / SD_FLOOR) ** 2 / len(stats))
    # A model whose episodes end after one step cannot produce the step-1 curve points
    short = _steps(4, 1, 1.0)
    d_short = discrepancy(statistics(short, episodes_of(short), 2), stats)
    assert d_short > 4 * MISSING_Z**2 / len(stats)


def test_target_files_read_and_refused(tmp_path):
    steps = _steps(2, 2, 1.0)
    steps.to_parquet(tmp_path / "s.parquet")
    episodes_of(steps).to_csv(tmp_path / "e.csv", index=False)
    s, e = read_target(tmp_path / "s.parquet")
    assert len(s) == 4 and e.length.tolist() == [2, 2]
    s, e = read_target(tmp_path / "e.csv")
    assert s is None and len(e) == 2
    with pytest.raises(ConfigError, match=r"fit.target.*\.parquet or \.csv"):
        read_target(tmp_path / "x.txt")
    with pytest.raises(ConfigError, match="no such file"):
        read_target(tmp_path / "missing.csv")
    pd.DataFrame({"a": [1]}).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ConfigError, match="per-step records need columns"):
        read_target(tmp_path / "bad.csv")


@pytest.mark.parametrize(
    "change, message",
    [
        (
            {"space": {"env.width": {"low": 3, "high": 7}}},
            r"allowed <section>.<key> for sections \['cog', 'train', 'agent'\]",
        ),
        ({"space": {"cog.nope": {"low": 0.0, "high": 1.0}}}, "names 'cog.nope': allowed"),
        ({"objective": "maximum"}, r"'fit.objective' = 'maximum' is invalid: allowed \['discrepancy', 'return'\]"),
        (
            {"objective": "return"},
            r"\['fit.truth', 'fit.target_episodes', 'fit.curve_steps', 'fit.bootstrap'\] only apply to "
            r"fit.objective",
        ),
        ({"space": {"cog.rho_ocular": {"low": 0.2, "high": 0.1}}}, "low < high"),
        ({"space": {"cog.rho_ocular": {"low": 0.0, "high": 0.1, "log": True}}}, "log scale needs low > 0"),
        (
            {"space": {"cog.fixation_ms": {"low": -100.0, "high": 100.0}}, "truth": {"cog.fixation_ms": 50.0}},
            "fixation_ms",
        ),
        ({"space": {}}, "fit.space"),
        ({"truth": {}, "target": None}, "fit.target"),
        ({"target": "nowhere.parquet", "truth": {}}, "no such file"),
        ({"n_trials": 0}, "fit.n_trials"),
        ({"pruner": {"name": "hyperband"}}, "fit.pruner.name"),
        ({"pruner": {"name": "threshold"}}, "threshold pruner needs a number 'lower'"),
        ({"truth": {"cog.rho_ocular": 0.05}}, "lacks"),
        ({"heartbeat_s": 0}, r"'fit.heartbeat_s' = 0 is invalid: allowed an integer >= 1"),
        ({"grace_s": 30}, r"'fit.grace_s' = 30 is invalid: allowed an integer greater than fit.heartbeat_s = 30"),
        ({"storage": ""}, r"'fit.storage' = '' is invalid: allowed null .* or an RDB URL"),
    ],
)
def test_bad_fits_are_refused(change, message):
    with pytest.raises(ConfigError, match=message):
        FitSpec.from_cfg(_fit(**change), compose_config)


@pytest.mark.parametrize(
    "space, message",
    [
        ({"train.clip_value_loss": {"low": 0, "high": 1}}, r"takes true or false, so allowed \{choices"),
        ({"train.epochs": {"low": 2.0, "high": 8.0}}, "integer key, so allowed integers"),
        ({"train.rollout_steps": {"choices": [8, 16.5]}}, "list of integers"),
        ({"train.clip_value_loss": {"choices": [True, 1]}}, "list of true or false"),
        ({"train.rollout_steps": {"choices": [8, 8]}}, "distinct"),
        ({"train.lr": {"low": 0.0, "high": 1e-2}}, r"can draw \{'train.lr': 0.0\}.*'train.lr' = 0.0"),
        ({"agent.memory": {"low": 0, "high": 8}}, r"'agent.memory' = 0 is invalid"),
        # A value inside the range that config.py refuses: 3**3 = 27 px blocks do not tile a 32 px cell
        ({"cog.scale_factor": {"low": 1, "high": 4}}, r"can draw \{'cog.scale_factor': 3\}.*divides env.cell_px"),
        # A combination refused where neither value is alone: 4 minibatches of 1 game
        (
            {"train.num_envs": {"low": 1, "high": 32}, "train.minibatches": {"choices": [1, 4]}},
            r"can draw \{'train.num_envs': 1, 'train.minibatches': 4\}.*at most train.num_envs",
        ),
        (
            {"train.rollout_steps": {"choices": [8, 256]}},
            r"'train.total_steps' = 4096 is invalid",
        ),  # 32 games x 256 > 4096
    ],
)
def test_bad_search_spaces_are_refused(space, message):
    with pytest.raises(ConfigError, match=message):
        FitSpec.from_cfg(_recipe(space=space), compose_config)


@pytest.mark.parametrize(
    "key",
    [
        "seed",
        "train.threads",
        "train.progress",
        "train.tensorboard",
        "train.resume",
        "train.checkpoint_every",
        "train.eval_every",
        "train.eval_episodes",
        "train.eval_seed",
    ],
)
def test_keys_that_do_not_change_what_is_learned_are_not_searched(key):
    with pytest.raises(ConfigError, match=f"names '{key}', which is not a setting of what a trial learns"):
        FitSpec.from_cfg(_recipe(space={key: {"low": 1, "high": 4}}), compose_config)


def test_a_large_space_is_still_checked_at_every_point_of_each_key(monkeypatch):
    monkeypatch.setattr(fit_space, "GRID_CHECKS", 1)  # one key at a time, the others at their ends
    with pytest.raises(ConfigError, match=r"'cog.scale_factor': 3\}.*divides"):
        FitSpec.from_cfg(
            _recipe(space={"train.lr": {"low": 1e-4, "high": 1e-2}, "cog.scale_factor": {"low": 1, "high": 4}}),
            compose_config,
        )


def test_draws_are_of_each_key_s_type_and_compose_to_it():
    spec = FitSpec.from_cfg(
        _recipe(
            space={
                "train.clip_value_loss": {"choices": [True, False]},
                "train.rollout_steps": {"choices": [8, 16]},
                "train.epochs": {"low": 1, "high": 8, "log": True},
            }
        ),
        compose_config,
    )
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    draws = []
    for _ in range(8):
        trial = study.ask()
        params = {k: d.suggest(trial, k) for k, d in spec.space.items()}
        study.tell(trial, 0.0)
        assert type(params["train.clip_value_loss"]) is bool
        assert type(params["train.rollout_steps"]) is int and type(params["train.epochs"]) is int
        cfg = compose_config(at_point(spec.overrides, params))
        assert (cfg.train.clip_value_loss, cfg.train.rollout_steps, cfg.train.epochs) == tuple(params.values())
        assert type(cfg.train.clip_value_loss) is bool and type(cfg.train.epochs) is int
        draws.append(params)
    assert {d["train.clip_value_loss"] for d in draws} == {True, False}
    assert {d["train.rollout_steps"] for d in draws} == {8, 16}


@pytest.mark.slow  # an app process (about 5 s); tests/test_checks.py refuses fit keys in-process
def test_a_bad_objective_is_refused_before_any_file_is_written(tmp_path):
    fit_dir = tmp_path / "fit"
    done = subprocess.run(
        [sys.executable, "-m", "cogmodel.fit", "+fit=recipe", "fit.objective=maximum", f"hydra.run.dir={fit_dir}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode != 0
    assert "config key 'fit.objective' = 'maximum' is invalid: allowed ['discrepancy', 'return']" in done.stderr
    assert {p.name for p in fit_dir.rglob("*")} <= {"fit.log"}  # Hydra's own (empty) log, nothing of the fit's


def test_the_recipe_search_composes_and_its_space_passes_the_checks():
    cfg = compose_config(["+fit=recipe"], "fit")
    spec = FitSpec.from_cfg(cfg.fit, compose_config)
    assert (spec.objective, spec.direction) == ("return", "maximize")
    assert isinstance(spec, RecipeTuning) and not {"target", "truth"} & {f.name for f in dataclasses.fields(spec)}
    assert spec.n_trials == 16 and spec.pruner["name"] == "median"
    assert "train.total_steps=1048576" in spec.overrides
    space = spec.space
    assert set(space) == {
        "train.lr",
        "train.clip",
        "train.ent_coef",
        "train.gae_lambda",
        "train.rollout_steps",
        "train.epochs",
        "train.vf_coef",
        "train.gaze_ent_coef",
        "agent.memory_norm",
    }
    assert space["agent.memory_norm"].choices == (True, False)
    assert (space["train.lr"].low, space["train.lr"].high, space["train.lr"].log) == (3e-4, 3e-3, True)
    assert (space["train.ent_coef"].low, space["train.ent_coef"].high, space["train.ent_coef"].log) == (
        1e-3,
        1e-1,
        True,
    )
    assert space["train.rollout_steps"].choices == (8, 16, 32)
    assert all(type(c) is int for c in space["train.rollout_steps"].choices)
    epochs = space["train.epochs"]
    assert epochs.integer and (epochs.low, epochs.high) == (2, 8) and type(epochs.low) is int
    assert not any(
        space[k].integer for k in ("train.lr", "train.clip", "train.ent_coef", "train.gae_lambda", "train.vf_coef")
    )
    # The budget is whole updates at every rollout length, so every trial trains the same steps
    train = compose_config(spec.overrides).train
    assert all(train.total_steps % (train.num_envs * c) == 0 for c in space["train.rollout_steps"].choices)


@pytest.mark.slow  # about 15 s: a fit of smoke trainings
def test_a_return_fit_maximises_the_sampled_return(tmp_path):
    spec = FitSpec.from_cfg(_recipe(), compose_config)
    study = run_worker(spec, tmp_path, compose_config)
    trials = study.get_trials()
    assert study.direction == optuna.study.StudyDirection.MAXIMIZE
    assert [t.state.name for t in trials] == ["COMPLETE"] * 3
    for t in trials:
        assert type(t.params["agent.memory"]) is int and 4 <= t.params["agent.memory"] <= 16
        assert isinstance(t.distributions["agent.memory"], optuna.distributions.IntDistribution)
        cfg = OmegaConf.load(tmp_path / "trials" / f"{t.number:04d}" / rundir.CONFIG)
        assert cfg.agent.memory == t.params["agent.memory"] and cfg.train.lr == pytest.approx(t.params["train.lr"])
        # smoke: 4 updates of 32 games x 32 steps, an evaluation every 2 updates
        assert sorted(t.intermediate_values) == [2048, 4096] and t.value == t.intermediate_values[4096]
    # The value is the sampled policy's mean return over fit.eval_episodes episodes on the fit's boards
    t = trials[0]
    agent, _ = load_agent(tmp_path / "trials" / f"{t.number:04d}")
    _, episodes = model_records(agent, compose_config(at_point(spec.overrides, t.params)), spec, spec.eval_episodes)
    assert len(episodes) == 30 and t.value == pytest.approx(episodes["return"].mean())
    values = {t.number: t.value for t in trials}
    assert len(set(values.values())) > 1
    best = write_report(study, spec, tmp_path)
    assert (best["objective"], best["direction"]) == ("return", "maximize")
    assert best["best"]["number"] == max(values, key=values.get)
    assert best["best"]["return"] == max(values.values())
    assert best["best"]["overrides"] == [f"{k}={v!r}" for k, v in trials[best["best"]["number"]].params.items()]
    assert json.loads((tmp_path / "best.json").read_text()) == best
    assert {"trials.csv", "history.png", "importance.png"} <= {p.name for p in tmp_path.iterdir()}
    assert not {"target_steps.parquet", "truth", "recovery.csv"} & {p.name for p in tmp_path.iterdir()}


@pytest.mark.slow  # about 13 s: a fit of smoke trainings and its bootstrap
def test_a_training_recovery_reports_bootstrap_intervals(tmp_path):
    """A training fit's trials record their final statistics, so its best point gets intervals
    as an amortized fit's does (tests/test_fit_amortized.py tests the bootstrap itself)."""
    spec = FitSpec.from_cfg(_fit(pruner={"name": "none"}), compose_config)
    study = run_worker(spec, tmp_path, compose_config)
    assert all("stats" in t.user_attrs for t in study.get_trials())
    best = write_report(study, spec, tmp_path)
    params = best["best"]["params"]
    assert set(best["best"]["interval"]) == set(spec.space)
    assert all(low <= params[k] <= high for k, (low, high) in best["best"]["interval"].items())
    table = pd.read_csv(tmp_path / "recovery.csv")
    assert {"interval_low", "interval_high", "covered"} <= set(table.columns)
    assert (tmp_path / "bootstrap.csv").is_file() and (tmp_path / "recovery.png").is_file()


@pytest.mark.parametrize("make_fit, study, stored", [(_recipe, "recipe", "minimize"), (_fit, "recovery", "maximize")])
def test_a_study_made_for_the_other_objective_is_refused(tmp_path, make_fit, study, stored):
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / "journal.log")))
    optuna.create_study(study_name=study, storage=storage, direction=stored)
    spec = FitSpec.from_cfg(make_fit(), compose_config)
    with pytest.raises(
        ConfigError, match=f"'fit.objective' = '{spec.objective}' is invalid for study '{study}'.*made to {stored}"
    ):
        run_worker(spec, tmp_path, compose_config)
    assert [p.name for p in tmp_path.iterdir()] == ["journal.log"]  # no trial, no truth trained


@pytest.mark.slow  # about 11 s: a fit of smoke trainings
def test_a_trial_that_reports_badly_is_pruned(tmp_path):
    spec = FitSpec.from_cfg(_fit(pruner={"name": "threshold", "upper": 1e-9}), compose_config)
    study = run_worker(spec, tmp_path, compose_config)
    trials = study.get_trials()
    assert [t.state for t in trials] == [optuna.trial.TrialState.PRUNED] * 2
    assert all(len(t.intermediate_values) == 1 for t in trials)  # pruned at its first report (of 2)
    assert all(v > 1e-9 for t in trials for v in t.intermediate_values.values())
    best = write_report(study, spec, tmp_path)
    assert best["best"] is None and best["trials"] == {"PRUNED": 2}
    assert (tmp_path / "trials.csv").is_file() and (tmp_path / "history.png").is_file()


def test_an_unreachable_storage_is_refused_naming_it(tmp_path):
    spec = FitSpec.from_cfg(_recipe(storage="postgresql+psycopg://fit@127.0.0.1:1/none"), compose_config)
    with pytest.raises(
        ConfigError,
        match=r"(?s)'fit.storage' = 'postgresql\+psycopg://fit@127.0.0.1:1/none' cannot be "
        r"opened: .*allowed null",
    ):
        make_storage(spec, tmp_path)


def _fit_cmd(fit_dir, n_trials, fit="recovery", *extra, kill_at=None):
    """The fit app's command line at smoke size; with ``kill_at=(file name, n)`` the worker
    SIGKILLs itself as it is about to save that run file for the n-th time (KILL_AT_SAVE)."""
    recovery = ["fit.target_episodes=40"] if fit == "recovery" else []
    app = ["-m", "cogmodel.fit"] if kill_at is None else ["-c", KILL_AT_SAVE, kill_at[0], str(kill_at[1])]
    return [
        sys.executable,
        *app,
        f"+fit={fit}",
        f"hydra.run.dir={fit_dir}",
        "fit.overrides=[" + ",".join(f"'{o}'" for o in SMOKE) + "]",
        f"fit.n_trials={n_trials}",
        "fit.eval_episodes=30",
        *recovery,
        "fit.pruner.name=none",
        *extra,
    ]


# The fit app, killed with SIGKILL at a chosen save of a run file: a kill at a known point of a
# trial (mid-training after a checkpoint, or while writing the final model.pt), not at a
# moment a poll happened to catch.
KILL_AT_SAVE = """
import os, signal, sys
from cogmodel import rundir
name, nth = sys.argv.pop(1), int(sys.argv.pop(1))
real, seen = rundir.save, []
def save(obj, path):
    seen.extend([path] if path.name == name else [])
    if len(seen) == nth:
        os.kill(os.getpid(), signal.SIGKILL)
    real(obj, path)
rundir.save = save
import runpy
runpy.run_module("cogmodel.fit", run_name="__main__", alter_sys=True)  # as python -m cogmodel.fit
"""


# The recipe search over train.lr alone: every trial trains smoke's 4 updates (its rollout_steps
# would change the number of updates), evaluated at updates 2 and 4 (env steps 2048 and 4096).
# (A space given as fit.space={...} is merged into the fit file's, so it is replaced whole.)
LR_ONLY = ["~fit.space", "+fit.space={train.lr:{low:1e-4,high:1e-2,log:true}}"]


def journal_trials(fit_dir, study="recipe"):
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(fit_dir / "journal.log")))
    return optuna.load_study(study_name=study, storage=storage).get_trials()


def check_killed_and_retried(trials, fit_dir, n_trials):
    """Exactly ``n_trials`` complete, none left running, each killed trial retried to COMPLETE with
    its parameters in its own run directory, and a run directory for each complete series only.
    Returns the (killed, retry) pairs."""
    states = [t.state.name for t in trials]
    assert states.count("COMPLETE") == n_trials and "RUNNING" not in states and "WAITING" not in states
    killed = [t for t in trials if t.state.name == "FAIL" and not t.user_attrs.get("surplus")]
    pairs = []
    for k in killed:
        retries = [t for t in trials if t.number > k.number and run_number(t) == run_number(k)]
        assert retries and retries[-1].state.name == "COMPLETE" and retries[-1].params == k.params
        pairs.append((k, retries[-1]))
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    assert sorted(p.name for p in (fit_dir / "trials").iterdir()) == sorted(f"{run_number(t):04d}" for t in complete)
    return pairs


@pytest.mark.slow  # about 45 s: two worker processes, four smoke trainings
def test_two_workers_finish_the_trials_exactly_once_between_them(tmp_path):
    fit_dir = tmp_path / "fit"
    workers = [
        subprocess.Popen(_fit_cmd(fit_dir, 4), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    for w in workers:
        out, err = w.communicate(timeout=900)
        assert w.returncode == 0, err
    trials = pd.read_csv(fit_dir / "trials.csv")
    finished = trials[trials.state.isin(["COMPLETE", "PRUNED"])]
    assert len(finished) == 4
    assert set(trials.state) <= {"COMPLETE", "PRUNED", "FAIL"}
    if "user_attrs_surplus" in trials:  # a worker that asked one trial too many told it FAIL at once
        assert trials[trials.state == "FAIL"].user_attrs_surplus.fillna(False).all()
    assert len(set(trials.user_attrs_worker.dropna())) == 2  # both workers ran trials
    assert sorted(p.name for p in (fit_dir / "trials").iterdir()) == [f"{n:04d}" for n in finished.number]
    best = json.loads((fit_dir / "best.json").read_text())
    assert best["best"]["number"] in finished.number.tolist()
    table = pd.read_csv(fit_dir / "recovery.csv")
    assert table.parameter.tolist() == ["cog.rho_ocular", "cog.fixation_ms"]
    assert table["true"].tolist() == [0.05, 300.0]
    assert {"recovery.png", "importance.png", "history.png", "target_steps.parquet"} <= {
        p.name for p in fit_dir.iterdir()
    }


# A discrepancy study and a return study (25-30 s each).
@pytest.mark.slow
@pytest.mark.parametrize("fit", ["recovery", "recipe"])
def test_a_killed_fit_resumes_without_redoing_finished_trials(tmp_path, fit):
    fit_dir = tmp_path / "fit"
    first = subprocess.Popen(_fit_cmd(fit_dir, 3, fit), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    storage = None
    deadline = time.time() + 600
    while time.time() < deadline:  # kill it once a trial has finished and the next is under way
        time.sleep(0.5)
        if (fit_dir / "journal.log").is_file():
            storage = optuna.storages.JournalStorage(
                optuna.storages.journal.JournalFileBackend(str(fit_dir / "journal.log"))
            )
            try:
                trials = optuna.load_study(study_name=fit, storage=storage).get_trials()
            except KeyError:
                continue
            states = [t.state.name for t in trials]
            if (
                states.count("COMPLETE") == 1
                and states[-1] == "RUNNING"
                and (fit_dir / "trials" / f"{len(trials) - 1:04d}" / "checkpoint.pt").is_file()
            ):
                break
    else:
        pytest.fail("the first fit never reached its second trial")
    os.kill(first.pid, signal.SIGKILL)
    first.wait()
    finished_before = {t.number: t.value for t in trials if t.state.name == "COMPLETE"}
    second = subprocess.run(_fit_cmd(fit_dir, 3, fit), cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert second.returncode == 0, second.stderr
    study = optuna.load_study(
        study_name=fit,
        storage=optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(str(fit_dir / "journal.log"))
        ),
    )
    after = study.get_trials()
    assert {t.number: t.value for t in after if t.number in finished_before} == finished_before  # not redone
    assert sum(t.state.name == "COMPLETE" for t in after) == 3
    killed = [t for t in after if t.state.name == "FAIL" and not t.user_attrs.get("surplus")]
    assert len(killed) == 1
    retry = [t for t in after if t.number != killed[0].number and run_number(t) == killed[0].number]
    assert len(retry) == 1 and retry[0].params == killed[0].params and retry[0].state.name == "COMPLETE"
    assert not (fit_dir / "trials" / f"{retry[0].number:04d}").exists()  # it went on in the killed trial's run
    best = json.loads((fit_dir / "best.json").read_text())
    pick = max if fit == "recipe" else min
    assert (
        best["best"]["number"] == pick((t for t in after if t.state.name == "COMPLETE"), key=lambda t: t.value).number
    )


@pytest.mark.slow  # 20-40 s each (workers train and are killed); .ci/run runs the slow checks
def test_a_worker_killed_beside_another_leaves_the_survivor_to_finish_every_trial(tmp_path):
    """Two workers; one is SIGKILLed during its first trial, after that trial's first checkpoint.
    The survivor retries the killed trial from that checkpoint and finishes exactly n_trials."""
    fit_dir = tmp_path / "fit"
    killed = subprocess.Popen(
        _fit_cmd(fit_dir, 4, "recipe", *LR_ONLY, kill_at=(rundir.CHECKPOINT, 2)),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    survivor = subprocess.run(
        _fit_cmd(fit_dir, 4, "recipe", *LR_ONLY), cwd=ROOT, capture_output=True, text=True, timeout=900
    )
    assert killed.wait(timeout=60) == -signal.SIGKILL
    assert survivor.returncode == 0, survivor.stderr
    trials = journal_trials(fit_dir)
    [(dead, retry)] = check_killed_and_retried(trials, fit_dir, 4)
    assert retry.user_attrs["worker"].endswith(f":{survivor_pid(trials, dead)}")
    assert sorted(retry.intermediate_values) == [2048, 4096]
    best = json.loads((fit_dir / "best.json").read_text())
    assert best["trials"]["COMPLETE"] == 4


def survivor_pid(trials, dead):
    """The process id of the worker that is not ``dead``'s."""
    [pid] = {t.user_attrs["worker"].rpartition(":")[2] for t in trials} - {dead.user_attrs["worker"].rpartition(":")[2]}
    return pid


@pytest.mark.slow  # 20-40 s each (workers train and are killed); .ci/run runs the slow checks
def test_a_trial_killed_twice_goes_on_from_its_latest_checkpoint(tmp_path):
    """Killed at update 2 (checkpoint of update 1), its retry killed at update 3 (checkpoint of
    update 2): the second retry resumes at update 2 in the first trial's run directory."""
    fit_dir = tmp_path / "fit"
    run_dir = fit_dir / "trials" / "0000"
    for _ in range(2):
        killed = subprocess.run(
            _fit_cmd(fit_dir, 1, "recipe", *LR_ONLY, kill_at=(rundir.CHECKPOINT, 2)),
            cwd=ROOT,
            capture_output=True,
            timeout=600,
        )
        assert killed.returncode == -signal.SIGKILL
    before = pd.read_parquet(run_dir / rundir.METRICS)  # written just before each checkpoint, so one update ahead
    assert before["update"].tolist() == [1, 2, 3]
    last = subprocess.run(
        _fit_cmd(fit_dir, 1, "recipe", *LR_ONLY), cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert last.returncode == 0, last.stderr
    trials = journal_trials(fit_dir)
    assert [t.state.name for t in trials] == ["FAIL", "FAIL", "COMPLETE"]
    [_, (_, retry)] = check_killed_and_retried(trials, fit_dir, 1)
    assert [run_number(t) for t in trials] == [0, 0, 0]
    assert optuna.storages.RetryHeartbeatStaleTrialCallback.retry_history(retry) == [0, 1]
    after = pd.read_parquet(run_dir / rundir.METRICS)
    assert after["update"].tolist() == [1, 2, 3, 4]
    # Update 1 is the first worker's row, update 2 the second's, timings and all: the last worker
    # went on from the second's checkpoint, neither from the first's nor from scratch.
    pd.testing.assert_frame_equal(after.iloc[:2], before.iloc[:2])
    assert after.sps[2] != before.sps[2]  # update 3, past that checkpoint, was trained again
    assert sorted(retry.intermediate_values) == [2048, 4096]  # the report at update 2 came with the retry


@pytest.mark.slow  # 20-40 s each (workers train and are killed); .ci/run runs the slow checks
def test_a_worker_killed_writing_the_final_model_is_finished_by_the_next(tmp_path):
    """Killed as it saves model.pt (its last checkpoint and report done): a restart reports the
    saved model's evaluation, the value the killed worker reported at that step."""
    fit_dir = tmp_path / "fit"
    killed = subprocess.run(
        _fit_cmd(fit_dir, 1, "recipe", *LR_ONLY, kill_at=(rundir.MODEL, 1)), cwd=ROOT, capture_output=True, timeout=600
    )
    assert killed.returncode == -signal.SIGKILL
    assert not (fit_dir / "trials" / "0000" / rundir.MODEL).exists()
    again = subprocess.run(
        _fit_cmd(fit_dir, 1, "recipe", *LR_ONLY), cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert again.returncode == 0, again.stderr
    trials = journal_trials(fit_dir)
    [(dead, retry)] = check_killed_and_retried(trials, fit_dir, 1)
    assert retry.value == dead.intermediate_values[4096]
    assert json.loads((fit_dir / "best.json").read_text())["best"]["return"] == retry.value
