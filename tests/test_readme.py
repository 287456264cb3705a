"""The command lines of the README and of every docs page compose and pass their app's checks, so
they cannot drift from the config (nothing is trained: each job's config is composed and checked,
as the apps' Hydra callback does before any work)."""

from __future__ import annotations

import re
import shlex
from functools import cache
from pathlib import Path

import pytest
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser

from cogmodel import rundir
from cogmodel.callback import APP_CHECKS, check_overrides
from cogmodel.fit.check import check_fit
from cogmodel.infer.target import TARGET_STEPS
from cogmodel.ledger.__main__ import parser

from conftest import compose_config

ROOT = Path(__file__).resolve().parent.parent
APPS = {
    "cogmodel.train": "train",
    "cogmodel.baselines": "baselines",
    "cogmodel.evaluate": "evaluate",
    "cogmodel.fit": "fit",
    "cogmodel.play": "play",
    "cogmodel.ingest": "ingest",
    "cogmodel.infer": "infer",
    "cogmodel.ledger": "ledger",
}


PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def readme_commands() -> list[str]:
    """Every ``python -m cogmodel.<app>`` or ``make`` line of the code blocks of the README and
    the docs pages, with its continuation lines joined, each line once."""
    blocks = [b for page in PAGES for b in re.findall(r"```[a-z]*\n(.*?)```", page.read_text(), re.S)]
    lines = [line.strip() for b in blocks for line in b.replace("\\\n", " ").splitlines()]
    return list(
        dict.fromkeys(
            line for line in lines if re.match(r"(\S*python -m cogmodel\.\w+|make (run|sweep|fit|baselines)\b)", line)
        )
    )


def app_and_overrides(line: str, target: Path, runs: dict[str, Path] | None = None) -> tuple[str, list[str], bool]:
    """(app, overrides, multirun) of a README line; ``make`` targets as the Makefile runs them,
    placeholders (``<run>``, ``...``) replaced by a real target file, real runs (``runs``: an
    amortized agent for ``fit.agent``, a specialist for ``fit.specialists``) or a name."""
    for key, run in (runs or {}).items():
        line = re.sub(rf"fit\.{key}=(\[?)[^\s\]\"']*<\w+>[^\s\]\"']*", rf"fit.{key}=\g<1>{run}", line)
        if key == "agent":  # an inference's simulator, and a fine-tuning's start, are amortized agents too
            line = re.sub(r"(infer\.agent|train\.init)=\S*<\w+>\S*", rf"\g<1>={run}", line)
    words = shlex.split(line.replace("fit.target=...", f"fit.target={target}"), comments=True)
    words = [re.sub(r"^(fit\.)?target=\S*<\w+>\S*", lambda m: f"{m.group(1) or ''}target={target}", w) for w in words]
    words = [re.sub(r"<\w+>", "x", w) for w in words]
    if words[0] == "make":
        make = dict(w.split("=", 1) for w in words[2:])
        args = shlex.split(make.get("ARGS", ""))
        if words[1] == "sweep":
            return "train", [f"+sweep={make['SWEEP']}", f"hydra/launcher={make.get('LAUNCHER', 'basic')}", *args], True
        if words[1] == "fit":
            return "fit", [f"+fit={make['FIT']}", *args], False
        return {"run": "train", "baselines": "baselines"}[words[1]], args, False
    app = APPS[words[words.index("-m") + 1]]
    rest = words[words.index("-m") + 2 :]
    multi = any(w in ("-m", "--multirun") for w in rest)
    return app, [w for w in rest if w not in ("-m", "--multirun")], multi


def jobs(app: str, overrides: list[str], multirun: bool) -> list[list[str]]:
    """The overrides of each job the command runs: one, or a multirun's, as Hydra's basic sweeper splits them."""
    if not multirun:
        return [overrides]
    parser = OverridesParser.create()
    fixed = [o for o, p in zip(overrides, parser.parse_overrides(overrides)) if not p.is_sweep_override()]
    params = compose_config(fixed, app, return_hydra_config=True).hydra.sweeper.get("params") or {}
    return BasicSweeper.split_arguments(
        parser.parse_overrides([*(f"{k}={v}" for k, v in params.items()), *overrides]), None
    )[0]


def test_the_readme_has_commands_to_check():
    lines = readme_commands()
    assert len(lines) >= 15 and any(line.startswith("make sweep") for line in lines), lines


@pytest.fixture(scope="module")
def trained_runs(tmp_path_factory, smoke_runs) -> dict[str, Path]:
    """A smoke amortized agent and a smoke specialist of its game and eyes, for the fit lines
    that name runs."""
    root = tmp_path_factory.mktemp("readme_runs")
    return {
        "agent": smoke_runs.copy("amortized", root / "agent"),
        "specialists": smoke_runs.copy("specialist_0", root / "specialist"),
    }


@cache
def _played(agent: Path):
    """Per-step records of a few episodes of the amortized agent, as step=posterior reads them."""
    from cogmodel.agent.load import load_agent
    from cogmodel.config import parse_run
    from cogmodel.evaluate.records import evaluation_tables
    from cogmodel.evaluate.runs import check_point

    truth = {"rho_ocular": 0.05, "rho_smear": 0.5, "fixation_ms": 250.0}
    return evaluation_tables(load_agent(agent)[0], parse_run(check_point(agent, truth)), 4, 11, 4)[0]


@pytest.mark.parametrize("line", readme_commands())
def test_a_readme_command_composes_and_passes_its_checks(line, tmp_path, request):
    target = tmp_path / "target.csv"
    target.write_text("episode,length,outcome\n0,5,stag_together\n1,7,plant\n")
    runs = (
        request.getfixturevalue("trained_runs") if re.search(r"(fit\.agent|infer\.agent|train\.init)=", line) else None
    )
    app, overrides, multirun = app_and_overrides(line, target, runs)
    if app == "ledger":  # not a Hydra app: its command line parses (tests/test_ledger.py runs it)
        parser().parse_args(overrides)
        return
    if app == "evaluate":
        pytest.skip("evaluate needs a trained run: tests/test_evaluate.py runs it")
    if app == "ingest":  # the CSV the line names, as a real one of one step
        csv = tmp_path / "steps.csv"
        csv.write_text("participant,session,episode,step,move,gaze_x_deg,gaze_y_deg\np01,s1,0,0,stand,0.1,-0.2\n")
        overrides = [f"csv={csv}" if o.startswith("csv=") else o for o in overrides]
    if app == "infer" and runs:  # per-step records, and a recovery fit's directory as +fit=amortized_recovery leaves it
        steps = tmp_path / "target.parquet"
        rundir.write_table(_played(runs["agent"]), steps)
        truth = tmp_path / "fit" / "truths" / "0"
        truth.mkdir(parents=True)
        rundir.write_table(_played(runs["agent"]), truth / TARGET_STEPS)
        rows = [f"truths/0,cog.{k},0.05,0.05,0.0,0.1" for k in ("rho_ocular", "rho_smear", "fixation_ms")]
        (tmp_path / "fit" / "recovery.csv").write_text(
            "truth,parameter,true,recovered,interval_low,interval_high\n" + "\n".join(rows) + "\n"
        )
        overrides = [f"recovery={tmp_path / 'fit'}" if o.startswith("recovery=") else o for o in overrides]
        overrides = [f"target={steps}" if o.startswith("target=") else o for o in overrides]
    every = jobs(app, overrides, multirun)
    # A multirun's first and last jobs (its grid's corners): tests/test_sweeps.py composes every
    # job of each named sweep, and a line's own overrides apply to all of its jobs alike.
    for job in every if len(every) <= 2 else [every[0], every[-1]]:
        check_overrides(job)
        cfg = compose_config(job, app)
        APP_CHECKS[app](cfg) if app != "fit" else check_fit(cfg, compose_config)
