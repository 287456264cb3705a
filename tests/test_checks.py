"""Every app's check (cogmodel/callback.py's APP_CHECKS, each beside its app): bad values of every
key refused, naming the key, with no file written (property-based, hypothesis); the refusals the
apps make before Hydra writes."""

from __future__ import annotations

import hashlib
import json
import math
import os
import random
import re
import shutil
import socket
import subprocess
import sys
from collections import Counter
from functools import cache
from pathlib import Path

import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from analysis.load import load
from cogmodel import rundir
from cogmodel.callback import APP_CHECKS, CheckConfig
from cogmodel.evaluate.runs import evaluate_runs
from cogmodel.fit.check import check_fit
from cogmodel.prior import PRIOR_PARAMS
from cogmodel.schema import ConfigError

from conftest import SMOKE_RUNS, compose_config

ROOT = Path(__file__).resolve().parent.parent
COUNTS: Counter = Counter()  # (app, "generated" | "refused") -> examples
SIGNED = ("env.rewards.",)  # keys that take any finite number, negative ones too
FRACTIONS = ("train.gamma", "train.gae_lambda", "fit.bootstrap.level")
CHOICES = (
    "policy",
    "agent.view",
    "agent.gaze",
    "cog.acuity",
    "fit.objective",
    "fit.pruner.name",
    "train.device",
    "device",
)
MAPPINGS = ("env.partner_mix", "fit.space")  # a mapping key: perturbed whole
POINT = tuple(f"cog.{n}" for n in PRIOR_PARAMS[:-1]) + ("p_stag",)  # conf/evaluate.yaml's point keys
NOT_SCALAR = (
    "fit.overrides",
    "fit.truth",
    "fit.specialists",
)  # fit lists and mappings checked elsewhere (test_fit*.py)


@cache
def _defaults(app: str, tmp: Path, fit: str = "recipe", agent: Path | None = None):
    """An app's default config; for the fit app that of ``+fit=<fit>``, with a target file (in
    ``tmp``) and ``agent`` (an amortized run) where the fit needs them."""
    extra = []
    if fit in ("noise", "amortized"):
        target = tmp / "target.csv"
        target.write_text("episode,length,outcome\n0,5,stag_together\n1,7,plant\n")
        extra.append(f"fit.target={target}")
    if fit.startswith("amortized"):
        extra.append(f"fit.agent={agent}")
    overrides = {"evaluate": [f"run={agent or tmp}"], "fit": [f"+fit={fit}", *extra]}.get(app, [])
    return compose_config(overrides, config_name=app)


def _keys(cfg) -> dict[str, object]:
    """Every key of a composed config with its default value: leaves, and MAPPINGS whole."""
    out = {}

    def walk(node, prefix):
        for k, v in node.items():
            key = f"{prefix}{k}"
            if key in NOT_SCALAR:
                continue
            if isinstance(v, dict) and key not in MAPPINGS:
                walk(v, f"{key}.")
            else:
                out[key] = v

    walk(OmegaConf.to_container(cfg, resolve=True), "")
    return out


def _empty():
    return st.sampled_from(["", None, [], {}])


def _text(**size):
    """Strings without '$': a '${' opens an interpolation, which OmegaConf parses (and Hydra resolves)
    before any check of ours sees the value."""
    return st.text(alphabet=st.characters(exclude_characters="$"), **size)


def _wrong_type(default):
    """Values of another type than ``default``'s, as a YAML file or the command line could give."""
    text = _text(min_size=1, max_size=8).filter(lambda s: not s.strip().lstrip("-").replace(".", "").isdigit())
    options = [text, st.lists(st.integers(), min_size=1, max_size=3), _empty()]
    if not isinstance(default, bool):
        options.append(st.booleans())
    if isinstance(default, bool) or isinstance(default, str) or default is None:
        options.append(st.floats(allow_nan=True, allow_infinity=True))
    return st.one_of(options)


def _bad(key: str, default):
    """Out-of-range, wrong-type, NaN/inf and empty values for ``key`` (default ``default``)."""
    wrong = _wrong_type(default)
    if default is None and key in POINT:  # evaluate's point: null (the run's own value) or a number
        out = [
            st.sampled_from(["", [], {}, math.nan, math.inf, -math.inf, True]),
            _text(min_size=1, max_size=8),
            st.floats(max_value=-1e-9, allow_infinity=False),
        ]
        if key == "p_stag":
            out.append(st.floats(min_value=1.0001, allow_infinity=False))
        return st.one_of(out)
    if key in MAPPINGS:
        return st.one_of(
            _empty(),
            _text(max_size=5),
            st.lists(st.integers(), max_size=2),
            st.dictionaries(st.sampled_from(["stag", "walker", "cog.nope"]), st.just(-1.0), min_size=1),
        )
    if isinstance(default, bool):
        return wrong
    if isinstance(default, int):
        return st.one_of(
            wrong,
            st.integers(max_value=-1),
            st.integers(min_value=2**63),
            st.floats(allow_nan=True, allow_infinity=True).filter(
                lambda f: not (math.isfinite(f) and f.is_integer() and f >= 0)
            ),
        )
    if isinstance(default, float):
        out = [wrong, st.sampled_from([math.nan, math.inf, -math.inf])]
        if not key.startswith(SIGNED):
            out.append(st.floats(max_value=-1e-9, allow_infinity=False))
        if key in FRACTIONS:
            out.append(st.floats(min_value=1.0001, allow_infinity=False))
        return st.one_of(out)
    if key in CHOICES:
        return st.one_of(wrong, _text(max_size=8))
    if key == "run":
        return st.one_of(_empty(), st.just("/nonexistent/run"), st.integers())
    if key == "train.init":  # a finished run's directory, or null (a fresh network)
        return st.one_of(st.sampled_from(["", "  ", "???", "/nonexistent/run", [], {}]), st.integers(), st.booleans())
    if key == "fit.target":  # a records file (null for a recovery, which makes its own)
        return st.one_of(
            [
                st.sampled_from(["", "nowhere.parquet", "records.txt"]),
                st.integers(),
                st.lists(st.integers(), min_size=1),
            ]
            + ([st.none()] if default is not None else [])
        )
    if key == "fit.agent":
        return st.one_of(_empty(), st.sampled_from(["/nonexistent/run", "???"]), st.integers(), st.lists(st.integers()))
    if key == "fit.storage":
        return st.one_of(st.sampled_from(["", "not a url", "journal.log"]), st.integers(), st.lists(st.integers()))
    if key in ("fit.name", "fit.study"):
        return st.one_of(st.sampled_from(["", "a/b", "../x", "with space"]), st.integers(), st.lists(st.integers()))
    raise AssertionError(f"no bad values for {key} = {default!r}: add them")


def snapshot(*roots: Path) -> dict[str, tuple[int, str] | None]:
    """Every directory and file under ``roots``: a file's size and SHA-256, a directory's None."""
    return {
        str(path): (path.stat().st_size, hashlib.sha256(path.read_bytes()).hexdigest()) if path.is_file() else None
        for root in roots
        for path in sorted([root, *root.rglob("*")])
    }


def _refuses(app: str, data, tmp: Path, check, existing: Path | None = None, **defaults):
    """A bad value of a drawn key refused naming it; with ``existing``, a run directory the
    check is given as the one it would write in (evaluate's ``run``), left byte for byte as it was."""
    cfg = _defaults(app, tmp, **defaults)
    keys = _keys(cfg)
    key = data.draw(st.sampled_from(sorted(keys)), label="key")
    value = data.draw(_bad(key, keys[key]), label="value")
    plain = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    OmegaConf.update(plain, key, value, merge=False, force_add=True)
    roots = (tmp,) if existing is None else (tmp, existing)
    before = snapshot(*roots)
    COUNTS[app, "generated"] += 1
    cwd = os.getcwd()
    os.chdir(tmp)
    try:
        with pytest.raises(ConfigError) as err:
            check(plain) if existing is None else check(plain, existing)
    finally:
        os.chdir(cwd)
    assert f"'{key}'" in str(err.value) or key in str(err.value), (key, value, str(err.value))
    assert snapshot(*roots) == before, "a refused config wrote or changed a file"
    COUNTS[app, "refused"] += 1


# No shrinking: a failure's key and value are in its message already, and each fit example composes configs.
SETTINGS = dict(
    deadline=None,
    phases=(Phase.explicit, Phase.reuse, Phase.generate),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@pytest.mark.parametrize("app", ["train", "baselines", "evaluate"])
@settings(max_examples=150, **SETTINGS)
@given(data=st.data())
def test_every_key_of_every_app_refuses_bad_values_naming_the_key(app, data, tmp_path, amortized_run):
    """Each bad value given with an existing, finished run as the directory the app would write
    in (evaluate's ``run``): refused, and the run left byte for byte as it was."""
    _refuses(
        app, data, tmp_path, APP_CHECKS[app], existing=amortized_run, agent=amortized_run if app == "evaluate" else None
    )


@pytest.mark.slow  # about a minute: each example composes the trial configs and checks the space
@settings(max_examples=40, **SETTINGS)
@given(data=st.data())
def test_every_fit_key_refuses_bad_values_naming_the_key(data, tmp_path):
    _refuses("fit", data, tmp_path, lambda cfg: check_fit(cfg, compose_config))


@pytest.mark.slow  # about 30 s: as the fit keys' test above
@settings(max_examples=25, **SETTINGS)
@given(data=st.data())
def test_every_key_of_a_discrepancy_fit_refuses_bad_values_naming_the_key(data, tmp_path):
    """+fit=noise: the target and bootstrap keys a return fit (recipe) has not."""
    _refuses("fit", data, tmp_path, lambda cfg: check_fit(cfg, compose_config), fit="noise")


@pytest.fixture(scope="module")
def amortized_run(tmp_path_factory, smoke_runs):
    return smoke_runs.copy("amortized", tmp_path_factory.mktemp("amortized") / "run")


@pytest.mark.parametrize("fit", ["amortized", "amortized_recovery"])
@settings(max_examples=30, **SETTINGS)
@given(data=st.data())
def test_every_key_of_an_amortized_fit_refuses_bad_values_naming_the_key(fit, amortized_run, data, tmp_path):
    _refuses("fit", data, tmp_path, lambda cfg: check_fit(cfg, compose_config), fit=fit, agent=amortized_run)


def test_counts_of_the_property_tests(capsys):
    """Prints how many bad inputs the property tests generated and refused (run it last, with -s)."""
    with capsys.disabled():
        print(
            "\nbad inputs generated/refused:",
            {
                app: (COUNTS[app, "generated"], COUNTS[app, "refused"])
                for app in ("train", "baselines", "evaluate", "fit")
            },
        )
    assert all(COUNTS[a, "generated"] == COUNTS[a, "refused"] for a in ("train", "baselines", "evaluate", "fit"))


def _app(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.slow  # about 19 s: a smoke training, then each app's refused commands as processes
def test_a_refused_command_writes_nothing_not_even_into_an_existing_run(tmp_path):
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text("the run's own\n")
    for bad, key in (("+sed=3", "sed"), ("env.partner_mix={}", "env.partner_mix"), ("env.cell_px=100000", "GiB")):
        done = _app("cogmodel.train", bad, f"hydra.run.dir={run}", cwd=ROOT)
        assert done.returncode != 0 and key in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert sorted(p.name for p in run.rglob("*")) == [".hydra", "config.yaml"]
    assert (run / ".hydra" / "config.yaml").read_text() == "the run's own\n"


@pytest.mark.slow  # about 15 s: two refused commands as processes, on a run of saved config and broken files
def test_a_refused_resume_or_evaluation_as_a_process_prints_one_line_and_writes_nothing(tmp_path):
    """The in-process test (test_a_refused_command_leaves_every_file_as_it_was) as processes:
    a resume from a truncated checkpoint and an evaluation of a truncated model."""
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text("the run's own\n")
    OmegaConf.save(compose_config(["experiment=smoke"]), run / "config.yaml", resolve=True)
    for name in ("metrics.parquet", "checkpoint.pt", "model.pt"):
        (run / name).write_bytes(b"PK\x03\x04 truncated")
    before = snapshot(tmp_path)
    for app, args, names in (
        ("cogmodel.train", ["experiment=smoke", "train.resume=true", f"hydra.run.dir={run}"], "checkpoint.pt"),
        ("cogmodel.evaluate", [f"run={run}"], "model.pt"),
    ):
        done = _app(app, *args, cwd=tmp_path)
        lines = done.stderr.strip().splitlines()
        assert done.returncode != 0 and len(lines) == 2 and f"{names} cannot be loaded" in lines[0], done.stderr
        assert lines[1] == "(refused before any work: nothing was written)"
    assert snapshot(tmp_path) == before


@pytest.mark.slow  # an app process over a multirun's jobs (about 6 s)
def test_a_multirun_checks_every_job_before_the_first(tmp_path):
    done = _app(
        "cogmodel.train",
        "-m",
        "experiment=smoke",
        "cog.rho_ocular=0.01,nan",
        f"hydra.sweep.dir={tmp_path / 'm'}",
        cwd=ROOT,
    )
    assert done.returncode != 0 and "multirun job 1" in done.stderr and "cog.rho_ocular" in done.stderr, done.stderr
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["fit.pruner.name=threshold"], "threshold pruner needs"),
        (["fit.pruner.startup_trials=-1"], "fit.pruner.startup_trials"),
        (["+fit.eval_seed=abc"], "fit.eval_seed"),
        (["+fit.eval_seed=-1"], "fit.eval_seed"),
        (["fit.storage=''"], "fit.storage"),
        (["fit.space.train.lr.log='false'"], "fit.space.train.lr.log"),
        (["fit.space.train.epochs.high=100000"], "draws 99999 integers"),
    ],
)
def test_bad_fit_keys_are_refused_before_any_training(overrides, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        check_fit(compose_config(["+fit=recipe", *overrides], "fit"), compose_config)


def test_every_app_reads_an_integer_written_with_an_exponent_as_that_integer():
    """One rule (schema.whole): 1e2 is 100 in the fit app's hand-read counts as in train's keys."""
    from cogmodel.config import parse_run

    spec = check_fit(compose_config(["+fit=recipe", "fit.n_trials=1e2", "fit.sampler_seed=1e3"], "fit"), compose_config)
    assert (spec.n_trials, spec.sampler_seed) == (100, 1000) and isinstance(spec.n_trials, int)
    assert parse_run(compose_config(["train.total_steps=2e6"])).train.total_steps == 2_000_000
    with pytest.raises(ConfigError, match=r"'train.lr' = -1 .*> 0"):
        parse_run(compose_config(["train.lr=-1"]))
    with pytest.raises(ConfigError, match=r"'train.lr' = 0 .*> 0"):
        parse_run(compose_config(["train.lr=0"]))


def test_a_fit_bound_is_overridden_on_the_command_line():
    spec = check_fit(compose_config(["+fit=recovery", "fit.space.cog.rho_ocular.low=0.02"], "fit"), compose_config)
    assert spec.space["cog.rho_ocular"].low == 0.02 and spec.truth == {"cog.rho_ocular": 0.05, "cog.fixation_ms": 300.0}


@pytest.mark.parametrize(
    "content,message",
    [(b"", "cannot be read"), (b"PAR1 not really", "cannot be read"), (b"episode,length,outcome\n", "0 rows")],
)
def test_an_unreadable_or_empty_target_is_refused_naming_it(tmp_path, content, message):
    target = tmp_path / ("t.csv" if content.startswith(b"episode") or not content else "t.parquet")
    target.write_bytes(content)
    with pytest.raises(ConfigError, match=message):
        check_fit(compose_config(["+fit=noise", f"fit.target={target}"], "fit"), compose_config)


def test_a_truncated_model_or_a_foreign_config_is_refused_naming_the_file(tmp_path):
    from cogmodel.agent.load import load_agent

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("just: a file\n")
    (run / "model.pt").write_bytes(b"\x80\x02trunc")
    with pytest.raises(ConfigError, match="config.yaml is not a training run's config"):
        load_agent(run)
    OmegaConf.save(compose_config(["experiment=smoke"]), run / "config.yaml")
    with pytest.raises(ConfigError, match="model.pt cannot be loaded"):
        load_agent(run)
    with pytest.raises(ConfigError, match="'run'"):
        APP_CHECKS["evaluate"](compose_config([f"run={run / 'model.pt'}"], "evaluate"))


# The refusals of a command on an existing directory, each run as the app itself in this process
# (its Hydra main, the callback included) and checked byte for byte: (class, app, how the
# directory is made from a trained run, the command line, what the one line names).
AMORTIZED = SMOKE_RUNS["amortized"]  # the overrides amortized_run was trained with
SWEEP_JOB = rundir.job_dir([*AMORTIZED, "seed=0"])  # a multirun job's directory: named by its overrides
REFUSALS = [
    ("rerun a finished run (seed=7)", "train", "finished", ["seed=7"], ["'train.resume' = False", "summary.json"]),
    (
        "resume a finished run with another train.lr",
        "train",
        "finished",
        ["train.resume=true", "train.lr=0.01"],
        ["'train.lr' = 0.01", "config.yaml"],
    ),
    ("rerun a killed run without train.resume", "train", "killed", [], ["'train.resume' = False", "metrics.parquet"]),
    ("resume with another train.lr", "train", "killed", ["train.resume=true", "train.lr=0.01"], ["'train.lr' = 0.01"]),
    (
        "resume with another train.threads",
        "train",
        "killed",
        ["train.resume=true", "train.threads=2"],
        ["'train.threads' = 2"],
    ),
    ("resume with another seed", "train", "killed", ["train.resume=true", "seed=7"], ["'seed' = 7", "config.yaml"]),
    (
        "resume from a truncated checkpoint",
        "train",
        "truncated checkpoint",
        ["train.resume=true"],
        ["checkpoint.pt cannot be loaded"],
    ),
    (
        "resume from a random checkpoint",
        "train",
        "random checkpoint",
        ["train.resume=true"],
        ["checkpoint.pt cannot be loaded"],
    ),
    (
        "resume from an empty checkpoint",
        "train",
        "empty checkpoint",
        ["train.resume=true"],
        ["checkpoint.pt cannot be loaded"],
    ),
    (
        "resume with config.yaml missing (train.num_envs=16)",
        "train",
        "no config",
        ["train.resume=true", "train.num_envs=16"],
        ["'train.resume' = True", "config.yaml is missing"],
    ),
    (
        "resume with an unreadable config.yaml",
        "train",
        "bad config",
        ["train.resume=true"],
        ["config.yaml is not a readable config"],
    ),
    ("a multirun over finished jobs", "train", "sweep", ["seed=0,1"], ["multirun job 0", f"{SWEEP_JOB}/summary.json"]),
    (
        "a multirun of two jobs in one directory",
        "train",
        "sweep",
        ["train.resume=true", "train.progress=true,false"],
        ["'hydra.sweep.subdir' = ", "multirun jobs 0 (", "would both write in"],
    ),
    ("evaluate a truncated model.pt", "evaluate", "truncated model", [], ["'run' = ", "model.pt cannot be loaded"]),
    ("evaluate a foreign config.yaml", "evaluate", "foreign config", [], ["'run' = ", "not a training run's config"]),
    (
        "evaluate again with other settings",
        "evaluate",
        "evaluated",
        [],
        ["'replace' = False", "evaluation.json", "episodes = 3"],
    ),
    ("baselines into a directory with results", "baselines", "baselines", [], ["'hydra.run.dir' = ", "baselines.json"]),
    (
        "fit an amortized run with a truncated model.pt",
        "fit",
        "truncated model",
        [],
        ["'fit.agent' = ", "model.pt cannot be loaded"],
    ),
    ("fit a study of the other direction", "fit", "minimised study", [], ["'fit.objective' = 'return'", "journal.log"]),
    ("fit an empty target path", "fit", "finished", ["fit.target=''"], ["'fit.target' = ''", "non-empty path"]),
    ("infer: train before simulate", "infer", "inference", ["step=train"], ["'step' = 'train'", "run step=simulate"]),
    (
        "infer: simulate at another infer.seed",
        "infer",
        "simulated",
        ["step=simulate", "infer.seed=5"],
        ["'step' = 'simulate'", "infer.seed = 5 (the simulations' 2000000000)"],
    ),
    (
        "infer: train on an unreadable simulation file",
        "infer",
        "unreadable simulations",
        ["step=train"],
        ["'step' = 'train'", "00000.parquet cannot be read"],
    ),
    (
        "infer: train over an estimator",
        "infer",
        "estimator",
        ["step=train"],
        ["'step' = 'train'", "estimator.pt exists"],
    ),
    (
        "infer: posterior under a new infer.name",
        "infer",
        "estimator",
        ["step=posterior", "infer.name=new", "hydra.run.dir=infer/new", "target=corrupt.parquet"],
        ["'infer.features' = ", "run step=train first"],
    ),
    (
        "infer: posterior of a truncated estimator",
        "infer",
        "truncated estimator",
        ["step=posterior", "target=corrupt.parquet"],
        ["'infer.features' = ", "estimator.pt cannot be loaded"],
    ),
    (
        "infer: posterior at another infer.estimator.hidden",
        "infer",
        "estimator",
        ["step=posterior", "infer.estimator.hidden=64", "target=corrupt.parquet"],
        ["'infer.estimator' = ", "an estimator of another network"],
    ),
    (
        "infer: posterior of a corrupt Parquet target",
        "infer",
        "estimator",
        ["step=posterior", "target=corrupt.parquet"],
        ["'target' = 'corrupt.parquet'", "cannot be read as parquet"],
    ),
    (
        "infer: posterior of an empty table",
        "infer",
        "estimator",
        ["step=posterior", "target=empty.parquet"],
        ["'target' = 'empty.parquet'", "(0 rows)"],
    ),
    ("infer: posterior of target=''", "infer", "estimator", ["step=posterior", "target=''"], ["'target' = ''"]),
    (
        "infer: recovery of an unreadable recovery.csv",
        "infer",
        "estimator",
        ["step=recovery", "recovery=fit"],
        ["'recovery' = 'fit'", "cannot be read as CSV"],
    ),
    ("infer: infer.agent=''", "infer", "inference", ["step=simulate", "infer.agent=''"], ["'infer.agent' = ''"]),
    ("play: a port in use", "play", "port in use", [], ["'play.port' = ", "a port free on 127.0.0.1"]),
    ("play: play.root a file", "play", "file", [], ["'play.root' = ", "this path is a file"]),
    ("play: an unreadable consent file", "play", "play", ["play.consent=missing.html"], ["'play.consent' = "]),
    ("play: play.root=''", "play", "play", ["play.root=''"], ["'play.root' = ''"]),
    ("ingest: csv=''", "ingest", "ingest", ["csv=''"], ["'csv' = ''", "non-empty path"]),
    ("ingest: out=''", "ingest", "ingest", ["out=''"], ["'out' = ''", "non-empty path"]),
    ("ingest: a missing csv", "ingest", "ingest", ["csv=missing.csv"], ["'csv' = 'missing.csv'", "a readable CSV"]),
    ("ingest: into a session", "ingest", "ingested", [], ["'out' = ", "already holds session(s) ['p01/s1']"]),
    (
        "ingest: a step after the episode's end",
        "ingest",
        "too long",
        [],
        ["column 'step'", "after the engine ended the episode"],
    ),
]
KILLED = ("killed", "truncated checkpoint", "random checkpoint", "empty checkpoint", "no config", "bad config")
REFUSED_COUNT: list[str] = []  # the classes the test below ran


# The infer app's command: an inference of the trained run, small, in the directory made.
INFER = ("+infer=amortized", "infer.simulations=600", "infer.chunk=256", "progress=false")


def _inference(kind: str, trained: Path, where: Path) -> Path:
    """An inference's directory of ``kind`` (made by the code that makes it, not by the steps)."""
    import pandas as pd
    import torch

    from cogmodel.infer.estimator import ESTIMATOR, GaussianEnsemble, columns, estimator_dir
    from cogmodel.infer.simulate import SETTINGS, SIMULATIONS, shaping
    from cogmodel.infer.spec import parse_infer

    (where / "corrupt.parquet").write_bytes(b"PAR1 not really")
    pd.DataFrame({"game": [], "episode": [], "step": []}).to_parquet(where / "empty.parquet")
    (where / "fit").mkdir()
    (where / "fit" / "recovery.csv").write_bytes(b"")
    out = where / "inf"
    if kind == "inference":
        return out
    spec = parse_infer(compose_config([*INFER, f"infer.agent={trained}"], "infer").infer)
    (out / SIMULATIONS).mkdir(parents=True)
    rundir.write_json(shaping(spec), out / SIMULATIONS / SETTINGS)
    if kind == "unreadable simulations":
        for c in range(3):
            (out / SIMULATIONS / f"{c:05d}.parquet").write_bytes(b"PAR1 truncated")
    if kind in ("estimator", "truncated estimator"):
        path = estimator_dir(spec, out) / ESTIMATOR
        path.parent.mkdir(parents=True)
        names = columns(spec)
        low = torch.tensor([d.low for d in spec.space.values()])
        high = torch.tensor([d.high for d in spec.space.values()])
        f = len(names)
        model = GaussianEnsemble(spec.estimator, len(spec.space), f, low, high, torch.zeros(f), torch.ones(f))
        rundir.save({"method": "gaussian", "state": model.state_dict(), "features": list(names)}, path)
        if kind == "truncated estimator":
            path.write_bytes(path.read_bytes()[:100])
    return out


def _ingest(kind: str, where: Path) -> Path:
    """The ingest app's CSV (``steps.csv``: one episode of p01/s1 that stands still, or one step
    too many) and its ``out`` (holding that session already, for ``ingested``)."""
    steps = 31 if kind == "too long" else 3  # the default game ends at step 29 at the latest
    rows = ["participant,session,episode,step,move,gaze_x_deg,gaze_y_deg"]
    rows += [f"p01,s1,0,{t},stand,0.0,0.0" for t in range(steps)]
    (where / "steps.csv").write_text("\n".join(rows) + "\n")
    if kind == "ingested":
        (where / "out" / "p01" / "s1").mkdir(parents=True)
    return where / "out"


def _made(kind: str, trained: Path, where: Path, app: str = "") -> Path:
    """A directory of ``kind`` under ``where``, made from the finished run ``trained``."""
    if app == "infer":
        return _inference(kind, trained, where)
    if app == "ingest":
        return _ingest(kind, where)
    if app == "play":
        if kind == "file":
            (where / "play").write_text("not a directory\n")
        return where / "play"
    run = where / "run"
    if kind == "sweep":
        for seed in (0, 1):
            shutil.copytree(trained, where / "sweep" / rundir.job_dir([*AMORTIZED, f"seed={seed}"]))
        return where / "sweep"
    if kind == "baselines":
        run.mkdir()
        (run / "baselines.json").write_text("{}\n")
        return run
    if kind == "minimised study":
        import optuna

        run.mkdir()
        journal = optuna.storages.journal.JournalFileBackend(str(run / "journal.log"))
        level = optuna.logging.get_verbosity()  # its handler may hold an earlier test's closed stderr
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        try:
            optuna.create_study(study_name="s", storage=optuna.storages.JournalStorage(journal), direction="minimize")
        finally:
            optuna.logging.set_verbosity(level)
        return run
    shutil.copytree(trained, run)
    if kind in KILLED:  # killed after a checkpoint: no model.pt or summary.json yet
        (run / "model.pt").unlink()
        (run / "summary.json").unlink()
    write = {
        "truncated checkpoint": ("checkpoint.pt", (trained / "checkpoint.pt").read_bytes()[:100]),
        "random checkpoint": ("checkpoint.pt", random.Random(0).randbytes(4096)),
        "empty checkpoint": ("checkpoint.pt", b""),
        "bad config": ("config.yaml", b"seed: [unclosed\n"),
        "foreign config": ("config.yaml", b"just: a file\n"),
        "truncated model": ("model.pt", (trained / "model.pt").read_bytes()[:50]),
        "evaluated": ("evaluation.json", b'{"episodes": 3, "policy": "sampled", "seed": 1000000000, "num_envs": 3}'),
    }
    if kind in write:
        name, data = write[kind]
        (run / name).write_bytes(data)
    if kind == "no config":
        (run / "config.yaml").unlink()
    return run


def _command(app: str, kind: str, made: Path, args: list[str], tmp: Path, trained: Path) -> list[str]:
    """The command line of ``app`` on the directory ``made``."""
    if app == "train":
        if kind == "sweep":
            return ["--multirun", *AMORTIZED, f"hydra.sweep.dir={made}", *args]
        return [*AMORTIZED, f"hydra.run.dir={made}", *args]
    if app == "evaluate":
        return [f"run={made}", "episodes=4", "num_envs=4", *args]
    if app == "baselines":
        return [f"hydra.run.dir={made}", "episodes=8", *args]
    if app in ("infer", "play", "ingest"):
        base = {
            "infer": [*INFER, f"infer.agent={trained}", f"hydra.run.dir={made}"],
            "play": [f"play.root={made}"],
            "ingest": [f"csv={tmp / 'steps.csv'}", f"out={made}"],
        }[app]
        given = {a.split("=")[0] for a in args}
        return [b for b in base if b.split("=")[0] not in given] + args  # an override given once
    target = tmp / "target.csv"
    target.write_text("episode,length,outcome\n0,5,stag_together\n1,7,plant\n")
    if kind == "minimised study":
        return ["+fit=recipe", "fit.study=s", f"hydra.run.dir={made}", *args]
    base = ["+fit=amortized", f"fit.agent={made}", f"fit.target={target}", f"hydra.run.dir={tmp / 'fit'}"]
    given = {a.split("=")[0] for a in args}
    return [b for b in base if b.split("=")[0] not in given] + args


def _main(app: str):
    import importlib

    module = {"baselines": "cogmodel.baselines", "ingest": "cogmodel.ingest"}.get(app, f"cogmodel.{app}.__main__")
    return importlib.import_module(module).main


def first_per_app(cases: list[tuple]) -> list:
    """The cases as parameters, each app's first in the fast suite and the rest in the slow checks
    (each case runs its app's Hydra main in-process: about 0.7 s)."""
    apps = [case[1] for case in cases]
    return [
        pytest.param(*case, id=case[0], marks=() if apps.index(case[1]) == i else pytest.mark.slow)
        for i, case in enumerate(cases)
    ]


@pytest.mark.parametrize("name,app,kind,args,fragments", first_per_app(REFUSALS))
def test_a_refused_command_leaves_every_file_as_it_was(
    name, app, kind, args, fragments, amortized_run, tmp_path, capsys, monkeypatch
):
    if "train.threads=2" in args and (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: train.threads=2 is refused as a bad value, not as a changed one")
    made = _made(kind, amortized_run, tmp_path, app)
    command = _command(app, kind, made, args, tmp_path, amortized_run)
    monkeypatch.chdir(tmp_path)
    busy = socket.create_server(("127.0.0.1", 0)) if kind == "port in use" else None  # another server's port
    if busy is not None:
        command.append(f"play.port={busy.getsockname()[1]}")
    before = snapshot(tmp_path)
    monkeypatch.setattr(sys, "argv", [f"cogmodel.{app}", *command])
    try:
        with pytest.raises(SystemExit) as exit:
            _main(app)()
    finally:
        if busy is not None:
            busy.close()
    assert snapshot(tmp_path) == before, f"{name}: a refused command wrote or changed a file"
    message, err = str(exit.value.code), capsys.readouterr().err
    assert "Traceback" not in err and "Error executing job" not in err, err
    first, second = message.split("\n")
    assert second == "(refused before any work: nothing was written)", message
    assert all(f in first for f in fragments), (fragments, first)
    assert "cannot go on" in first or "is invalid" in first, first
    REFUSED_COUNT.append(name)


def test_the_refusal_classes_and_their_count(capsys):
    """Prints how many refusal classes the byte-for-byte test ran, per app (run it after, with -s)."""
    apps = Counter(app for _, app, *_ in REFUSALS)
    ran = Counter(app for name, app, *_ in REFUSALS if name in REFUSED_COUNT)
    with capsys.disabled():
        print(f"\nbyte-for-byte refusals: {len(REFUSED_COUNT)} of {len(REFUSALS)} classes", dict(ran), "of", dict(apps))
    assert set(apps) == set(APP_CHECKS)  # every app's refusals are among them


def _unquoted(key: str, path: Path) -> str:
    """``key=<path>`` as a command line gives it, unquoted; Hydra's override grammar reads back
    the path itself."""
    value = OverridesParser.create().parse_override(f"{key}={path}").value()
    assert value == str(path), (key, str(path), value)
    return f"{key}={path}"


def test_every_directory_the_apps_write_is_passed_back_unquoted(amortized_run, tmp_path):
    """Each kind of directory the apps write, at the name they give it, fed to the app that reads
    it with no quoting: a training run (Hydra's run and multirun job directories, a fit's trial)
    to the evaluate app, the fit app (fit.agent) and the train app again; an evaluation at a
    point of the prior to the fit app (fit.target) and to the analysis' loading."""
    hydra_cfg = compose_config([], "train", return_hydra_config=True)
    runs = {
        "run": tmp_path / str(OmegaConf.select(hydra_cfg, "hydra.run.dir")),  # runs/train/<date_time>
        "multirun job": tmp_path / str(OmegaConf.select(hydra_cfg, "hydra.sweep.dir")) / rundir.job_dir(["seed=0"]),
        "fit trial": tmp_path / "fits" / "recipe" / "trials" / "0000",  # cogmodel/fit/worker.py's run_dir
    }
    for run in runs.values():
        shutil.copytree(amortized_run, run)
        settings = APP_CHECKS["evaluate"](
            compose_config([_unquoted("run", run), "episodes=4", "num_envs=4"], "evaluate")
        )
        again = compose_config([*AMORTIZED, _unquoted("hydra.run.dir", run)], return_hydra_config=True)
        with pytest.raises(SystemExit, match=f"{re.escape(str(run))}/summary.json marks a finished run"):
            CheckConfig().on_run_start(again, "train")  # the train app's check, in its own run directory
    run = runs["run"]
    point = {"rho_ocular": 0.05, "fixation_ms": 300.0}  # the amortized fit searches neither p_stag nor A's mix
    written = evaluate_runs([run], settings, point=point)[0]
    assert written == run / "points" / "rho_ocular-0.05_fixation_ms-300.0"
    assert json.loads((run / "points" / "index.json").read_text()) == {written.name: point}
    target = _unquoted("fit.target", written / "eval_steps.parquet")
    spec = check_fit(compose_config(["+fit=amortized", _unquoted("fit.agent", run), target], "fit"), compose_config)
    assert spec.target == written / "eval_steps.parquet"
    episodes = load([written], "episodes")
    assert len(episodes) == 4 and (episodes.run == str(written)).all() and (episodes["cog.rho_ocular"] == 0.05).all()
    # The name these directories once had stops the grammar at its '='.
    with pytest.raises(HydraException, match="mismatched input '='"):
        _unquoted("fit.target", run / "points" / "rho_ocular=0.05,fixation_ms=300.0" / "eval_steps.parquet")
