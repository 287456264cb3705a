"""Named sweeps: they compose, expand to the expected jobs, and run end to end as Hydra
multiruns with the basic and joblib launchers; the analysis loads what they write."""

import itertools
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser

from analysis.load import load, run_table
from cogmodel.config import parse_run
from cogmodel.rundir import find_runs

from conftest import compose_config

ROOT = Path(__file__).resolve().parent.parent
MIXES = [{"stag": p / 10, "plant": round(1 - p / 10, 1)} for p in range(5, 11)]
SIX = ("stag", "plant", "switcher", "hesitant", "follower", "noisy")
# The partners sweep: each of A's six policies alone, then the even mix of all six.
# The ledger's design: 10 points of torch's scrambled Sobol sequence over the prior's box, rounded.
DESIGN = [
    {
        "rho_ocular": round(0.1 * u[0], 3),
        "rho_smear": round(u[1], 2),
        "fixation_ms": float(round((100 + 300 * u[2]) / 10) * 10),
        "mix": {"stag": round(0.5 + 0.5 * u[3], 2), "plant": round(1 - round(0.5 + 0.5 * u[3], 2), 2)},
    }
    for u in torch.quasirandom.SobolEngine(4, scramble=True, seed=0).draw(10).tolist()
]
PARTNER_MIXES = [{k: float(k == one) for k in SIX} for one in SIX] + [dict.fromkeys(SIX, 0.1666667)]


def _jobs(sweep: str) -> list[dict]:
    cfg = compose_config([f"+sweep={sweep}"], return_hydra_config=True)
    params = [f"{k}={v}" for k, v in cfg.hydra.sweeper.params.items()]
    batches = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(params), None)
    jobs = []
    for overrides in batches[0]:
        job = compose_config([f"+sweep={sweep}", *overrides])
        run = parse_run(job)  # every job is a valid training config
        assert run.train.threads == 1
        jobs.append(
            {
                "seed": job.seed,
                "rho_ocular": job.cog.rho_ocular,
                "rho_smear": job.cog.rho_smear,
                "fixation_ms": job.cog.fixation_ms,
                "mix": dict(job.env.partner_mix),
                "anneal_gaze_ent": job.train.anneal_gaze_ent,
                "n_scales": job.cog.n_scales,
                "gaze": job.agent.gaze,
            }
        )
    return jobs


@pytest.mark.parametrize(
    "sweep, expected",
    [
        (
            "noise",
            [
                {"rho_ocular": o, "rho_smear": s, "seed": seed}
                for o, s, seed in itertools.product([0.0, 0.01, 0.05, 0.1], [0.0, 0.3, 1.0], [0, 1, 2])
            ],
        ),
        (
            "fixation",
            [{"fixation_ms": f, "seed": seed} for f, seed in itertools.product([100, 200, 300, 400], [0, 1, 2])],
        ),
        ("mix", [{"mix": m, "seed": seed} for m, seed in itertools.product(MIXES, [0, 1, 2])]),
        ("partners", [{"mix": m, "seed": seed} for m, seed in itertools.product(PARTNER_MIXES, [0, 1, 2])]),
        (
            "gaze_bonus",
            [{"anneal_gaze_ent": a, "seed": seed} for a, seed in itertools.product([False, True], [0, 1, 2])],
        ),
        (
            "looking_pays",
            [
                {"n_scales": 3, "gaze": g, "seed": seed}
                for g, seed in itertools.product(["learned", "centre"], [0, 1, 2])
            ],
        ),
        pytest.param(  # 30 compositions (8 s): behind the slow marker, for the fast suite's time
            "ledger",
            [{**point, "seed": seed} for point, seed in itertools.product(DESIGN, [0, 1, 2])],
            marks=pytest.mark.slow,
        ),
        (
            "gap",
            [
                {
                    "rho_ocular": o,
                    "rho_smear": s,
                    "fixation_ms": f,
                    "mix": {"stag": p, "plant": round(1 - p, 1)},
                    "seed": seed,
                }
                for (o, s, f, p), seed in itertools.product(
                    [(0.01, 0.3, 200.0, 0.8), (0.0, 0.0, 100.0, 1.0), (0.1, 1.0, 400.0, 0.5), (0.0, 0.0, 400.0, 0.5)],
                    [0, 1, 2],
                )
            ],
        ),
    ],
)
def test_sweeps_expand_to_their_jobs(sweep, expected):
    jobs = _jobs(sweep)
    assert len(jobs) == len(expected)
    got = sorted(repr({k: j[k] for k in expected[0]}) for j in jobs)
    assert got == sorted(repr(e) for e in expected)


# submitit_local: the SLURM plugin, run here. The basic launcher's run is fast; the other two start
# worker processes (10-15 s each), so they wait for the slow checks.
@pytest.mark.parametrize(
    "launcher",
    ["basic", pytest.param("joblib", marks=pytest.mark.slow), pytest.param("submitit_local", marks=pytest.mark.slow)],
)
def test_tiny_multirun_runs_and_loads(tmp_path, launcher):
    out = tmp_path / "sweep"
    cmd = [
        sys.executable,
        "-m",
        "cogmodel.train",
        "--multirun",
        "+sweep=fixation",
        "experiment=smoke",
        "cog.fixation_ms=100,300",
        "seed=0",
        "train.eval_episodes=16",
        f"hydra/launcher={launcher}",
        f"hydra.sweep.dir={out}",
    ]
    if launcher == "joblib":
        cmd.append("hydra.launcher.n_jobs=2")
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    runs = find_runs([out])
    assert [r.name for r in runs] == ["0", "1"]
    table = run_table(runs)
    assert sorted(table["cog.fixation_ms"]) == [100.0, 300.0] and (table["train.threads"] == 1).all()
    assert table["summary.env_steps"].tolist() == [4096, 4096]
    metrics = load([out], "metrics")
    assert len(metrics) == 8 and set(metrics["cog.fixation_ms"]) == {100.0, 300.0}


@pytest.mark.slow  # about 2 minutes (make, a multirun and its figures); .ci/run runs the slow checks
def test_make_sweep_runs_its_jobs_then_draws_their_figures(tmp_path):
    out = tmp_path / "sweep"
    done = subprocess.run(
        [
            "make",
            "--no-print-directory",
            "sweep",
            "SWEEP=fixation",
            f"SWEEP_DIR={out}",
            "ARGS=experiment=smoke cog.fixation_ms=100 seed=0 train.eval_episodes=16",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert [r.name for r in find_runs([out])] == ["0"]
    assert (out / "0" / "eval_steps.parquet").is_file()
    figures = {p.name for p in (out / "figures").iterdir()}
    assert {"learning_curves.png", "figure2_entropy.png", "film.gif"} <= figures


def test_make_sweep_without_a_name_lists_the_sweeps():
    done = subprocess.run(
        ["make", "--no-print-directory", "sweep"], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    listed = done.stdout.split("sweeps:")[-1].split()
    assert done.returncode != 0 and sorted(listed) == sorted(p.stem for p in (ROOT / "sweeps" / "sweep").glob("*.yaml"))
    assert {"ablation", "fixation", "gap", "mix", "noise", "partners"} <= set(listed)


@pytest.mark.parametrize("sweep, jobs", [("atlas_smear", 72), ("atlas_ocular", 24), ("atlas_acuity", 72)])
def test_the_atlas_sweeps_pair_every_cell_and_seed_with_both_gaze_modes(sweep, jobs):
    cfg = compose_config([f"+sweep={sweep}"], return_hydra_config=True)
    params = [f"{k}={v}" for k, v in cfg.hydra.sweeper.params.items()]
    batch = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(params), None)[0]
    assert len(batch) == jobs
    cells = {}
    for overrides in batch:
        key = tuple(sorted(o for o in overrides if not o.startswith("agent.gaze=")))
        cells.setdefault(key, set()).add(next(o for o in overrides if o.startswith("agent.gaze=")))
    assert all(gazes == {"agent.gaze=learned", "agent.gaze=centre"} for gazes in cells.values())
    for overrides in (batch[0], batch[-1]):  # the grid's corners are valid trainings
        run = parse_run(compose_config([f"+sweep={sweep}", *overrides]))
        assert run.train.threads == 1
        assert run.cog.acuity == ("eccentricity" if sweep == "atlas_acuity" else "pyramid")
