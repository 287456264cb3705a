"""Fits: the discrepancy on known data, clear errors, pruning, two workers on one study, and a
killed fit resumed."""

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
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from cogmodel.config import CONF_DIR, ConfigError
from cogmodel.fit.discrepancy import MISSING_Z, SD_FLOOR, discrepancy, episodes_of, read_target, statistics
from cogmodel.fit.study import FitSpec, run_worker, write_report

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ["experiment=smoke", "train.eval_episodes=16"]


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="train", overrides=overrides)


def _fit(**changes):
    fit = OmegaConf.load(ROOT / "sweeps" / "fit" / "recovery.yaml")
    fit.overrides = SMOKE
    fit.n_trials, fit.eval_episodes, fit.target_episodes = 2, 30, 40
    for k, v in changes.items():
        fit[k] = v
    return fit


def _steps(n_episodes, length, dist, outcome="plant", saccade=True):
    rows = []
    for e in range(n_episodes):
        for s in range(length):
            rows.append({"game": 0, "episode": e, "step": s, "partner_policy": "stag", "saccade": saccade,
                         "saccade_amplitude_deg": 1.0 if saccade else 0.0,
                         "outcome": outcome if s == length - 1 else "running", "reward": 0.1,
                         **{f"dist_{o}_deg": dist for o in ("stag", "plant", "a", "b")}})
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
    assert d_short > 4 * MISSING_Z ** 2 / len(stats)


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


@pytest.mark.parametrize("change, message", [
    ({"space": {"env.width": {"low": 3, "high": 7}}}, "allowed cog keys"),
    ({"space": {"cog.nope": {"low": 0.0, "high": 1.0}}}, "allowed cog keys"),
    ({"space": {"cog.rho_ocular": {"low": 0.2, "high": 0.1}}}, "low < high"),
    ({"space": {"cog.rho_ocular": {"low": 0.0, "high": 0.1, "log": True}}}, "log scale needs low > 0"),
    ({"space": {"cog.fixation_ms": {"low": -100.0, "high": 100.0}}, "truth": {"cog.fixation_ms": 50.0}}, "fixation_ms"),
    ({"space": {}}, "fit.space"),
    ({"truth": {}, "target": None}, "fit.target"),
    ({"target": "nowhere.parquet", "truth": {}}, "no such file"),
    ({"n_trials": 0}, "fit.n_trials"),
    ({"pruner": {"name": "hyperband"}}, "fit.pruner.name"),
    ({"truth": {"cog.rho_ocular": 0.05}}, "lacks"),
])
def test_bad_fits_are_refused(change, message):
    with pytest.raises(ConfigError, match=message):
        FitSpec.from_cfg(_fit(**change), _compose)


def test_a_trial_that_reports_badly_is_pruned(tmp_path):
    spec = FitSpec.from_cfg(_fit(pruner={"name": "threshold", "upper": 1e-9}), _compose)
    study = run_worker(spec, tmp_path, _compose)
    trials = study.get_trials()
    assert [t.state for t in trials] == [optuna.trial.TrialState.PRUNED] * 2
    assert all(len(t.intermediate_values) == 1 for t in trials)  # pruned at its first report (of 2)
    assert all(v > 1e-9 for t in trials for v in t.intermediate_values.values())
    best = write_report(study, spec, tmp_path)
    assert best["best"] is None and best["trials"] == {"PRUNED": 2}
    assert (tmp_path / "trials.csv").is_file() and (tmp_path / "history.png").is_file()


def _fit_cmd(fit_dir, n_trials, *extra):
    return [sys.executable, "-m", "cogmodel.fit", "+fit=recovery", f"hydra.run.dir={fit_dir}",
            "fit.overrides=[" + ",".join(f"'{o}'" for o in SMOKE) + "]", f"fit.n_trials={n_trials}", "fit.eval_episodes=30",
            "fit.target_episodes=40", "fit.pruner.name=none", *extra]


def test_two_workers_finish_the_trials_exactly_once_between_them(tmp_path):
    fit_dir = tmp_path / "fit"
    workers = [subprocess.Popen(_fit_cmd(fit_dir, 4), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True) for _ in range(2)]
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
        p.name for p in fit_dir.iterdir()}


def test_a_killed_fit_resumes_without_redoing_finished_trials(tmp_path):
    fit_dir = tmp_path / "fit"
    first = subprocess.Popen(_fit_cmd(fit_dir, 3), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    storage = None
    deadline = time.time() + 600
    while time.time() < deadline:  # kill it once a trial has finished and the next is under way
        time.sleep(0.5)
        if (fit_dir / "journal.log").is_file():
            storage = optuna.storages.JournalStorage(
                optuna.storages.journal.JournalFileBackend(str(fit_dir / "journal.log")))
            try:
                trials = optuna.load_study(study_name="recovery", storage=storage).get_trials()
            except KeyError:
                continue
            states = [t.state.name for t in trials]
            if states.count("COMPLETE") == 1 and states[-1] == "RUNNING" and (
                    fit_dir / "trials" / f"{len(trials) - 1:04d}" / "checkpoint.pt").is_file():
                break
    else:
        pytest.fail("the first fit never reached its second trial")
    os.kill(first.pid, signal.SIGKILL)
    first.wait()
    finished_before = {t.number: t.value for t in trials if t.state.name == "COMPLETE"}
    second = subprocess.run(_fit_cmd(fit_dir, 3), cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert second.returncode == 0, second.stderr
    study = optuna.load_study(study_name="recovery", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(fit_dir / "journal.log"))))
    after = study.get_trials()
    assert {t.number: t.value for t in after if t.number in finished_before} == finished_before  # not redone
    assert sum(t.state.name == "COMPLETE" for t in after) == 3
    killed = [t for t in after if t.state.name == "FAIL" and not t.user_attrs.get("surplus")]
    assert len(killed) == 1
    retry = [t for t in after if t.user_attrs.get("retry_of") == killed[0].number]
    assert len(retry) == 1 and retry[0].params == killed[0].params and retry[0].state.name == "COMPLETE"
    assert not (fit_dir / "trials" / f"{retry[0].number:04d}").exists()  # it went on in the killed trial's run
