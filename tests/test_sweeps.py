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
from cogmodel.rundir import find_runs, job_dir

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
                "mix": dict(run.env.partner_mix),  # A's policy set: the policies at a number
                "anneal_gaze_ent": job.train.anneal_gaze_ent,
                "n_scales": job.cog.n_scales,
                "gaze": job.agent.gaze,
            }
        )
    return jobs


@pytest.mark.parametrize(
    "sweep, expected",
    [
        pytest.param(  # 36 compositions (10 s): the large sweeps' expansions wait for the slow checks
            "noise",
            [
                {"rho_ocular": o, "rho_smear": s, "seed": seed}
                for o, s, seed in itertools.product([0.0, 0.01, 0.05, 0.1], [0.0, 0.3, 1.0], [0, 1, 2])
            ],
            marks=pytest.mark.slow,
        ),
        pytest.param(  # 12 compositions (5 s)
            "fixation",
            [{"fixation_ms": f, "seed": seed} for f, seed in itertools.product([100, 200, 300, 400], [0, 1, 2])],
            marks=pytest.mark.slow,
        ),
        pytest.param(  # 15 compositions (5 s)
            "mix",
            [{"mix": m, "seed": seed} for m, seed in itertools.product(MIXES, [0, 1, 2])],
            marks=pytest.mark.slow,
        ),
        pytest.param(
            "partners",
            [{"mix": m, "seed": seed} for m, seed in itertools.product(PARTNER_MIXES, [0, 1, 2])],
            marks=pytest.mark.slow,
        ),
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
        pytest.param(  # 30 compositions (8 s)
            "ledger",
            [{**point, "seed": seed} for point, seed in itertools.product(DESIGN, [0, 1, 2])],
            marks=pytest.mark.slow,
        ),
        pytest.param(  # 12 compositions (4 s)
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
            marks=pytest.mark.slow,
        ),
    ],
)
def test_sweeps_expand_to_their_jobs(sweep, expected):
    jobs = _jobs(sweep)
    assert len(jobs) == len(expected)
    got = sorted(repr({k: j[k] for k in expected[0]}) for j in jobs)
    assert got == sorted(repr(e) for e in expected)


FIXATION = ["+sweep=fixation", "experiment=smoke", "seed=0", "train.eval_episodes=16"]


# submitit_local: the SLURM plugin, run here. Each is a real multirun of two trainings (20 s with
# the basic launcher), so all three wait for the slow checks.
@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["basic", "joblib", "submitit_local"])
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
    assert [r.name for r in runs] == [job_dir([*FIXATION, f"cog.fixation_ms={ms}"]) for ms in (100, 300)]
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
    (run,) = find_runs([out])
    assert run.name == job_dir(
        ["+sweep=fixation", "cog.fixation_ms=100", "experiment=smoke", "seed=0", "train.eval_episodes=16"]
    )
    assert (run / "eval_steps.parquet").is_file()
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


@pytest.mark.parametrize(
    "overrides,name",
    [
        (["seed=1", "experiment=smoke"], "experiment-smoke_seed-1"),  # sorted by key
        (["experiment=smoke", "seed=1", "train.resume=true", "train.progress=false"], "experiment-smoke_seed-1"),
        (["train.lr=1e-4", "train.lr=0.001"], "train.lr-0.001"),  # the last of a key, as Hydra reads it
        (["+experiment@_global_=smoke", "agent.gaze='centre'"], "+experiment@_global_-smoke_agent.gaze-centre"),
        (["env.partner_mix={stag:0.5,plant:0.5}"], "env.partner_mix-stag-0.5-plant-0.5-43ca4dd5"),
        (["env.partner_mix={stag: 5e-1, plant: .5}"], "env.partner_mix-stag-0.5-plant-0.5-43ca4dd5"),
        (["env.partner_mix={plant:0.5,stag:0.5}"], "env.partner_mix-plant-0.5-stag-0.5-2cfb3721"),
        (["fit.target=a/b c.csv"], "fit.target-a-b-c.csv-fef5f26f"),
        ([], "defaults"),
    ],
)
def test_a_jobs_directory_is_named_by_its_overrides_safely(overrides, name):
    """A multirun job's directory name (conf/hydra/default.yaml's hydra.sweep.subdir): stable
    however the overrides are written, without the keys that change nothing (train.resume), and
    every name read back whole by Hydra's grammar as an unquoted value and a path component."""
    assert job_dir(overrides) == name
    parsed = OverridesParser.create().parse_override(f"run=multirun/train/x/{name}").value()
    assert parsed == f"multirun/train/x/{name}" and "/" not in name and len(name) <= 130
    long = job_dir([f"cog.k{i}={'x' * 40}" for i in range(10)])
    assert len(long) == 129 and long == job_dir([f"cog.k{i}={'x' * 40}" for i in reversed(range(10))])


def test_a_sweeps_jobs_are_named_and_found_by_their_overrides():
    """The composed sweep subdir resolves to each job's name (Hydra's launchers resolve it so)."""
    cfg = compose_config(["experiment=smoke", "seed=3"], return_hydra_config=True)
    assert str(cfg.hydra.sweep.subdir) == "experiment-smoke_seed-3" and cfg.hydra.job.name == "train"


@pytest.mark.slow  # five smoke trainings and two multiruns a launcher
@pytest.mark.parametrize("launcher", ["basic", "joblib", "submitit_local"])
def test_a_sweep_finishes_in_place_widened(tmp_path, launcher):
    """A sweep whose one job was killed after its last checkpoint, rerun into its directory
    with train.resume=true and a value more: the finished job is left byte for byte and gives
    its summary, the killed one goes on, the new one runs in a directory of its own."""
    out = tmp_path / "sweep"

    def sweep(values: str, *more: str) -> subprocess.CompletedProcess:
        cmd = [sys.executable, "-m", "cogmodel.train", "--multirun", *FIXATION, f"cog.fixation_ms={values}"]
        cmd += [f"hydra/launcher={launcher}", f"hydra.sweep.dir={out}", *more]
        return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)

    assert (done := sweep("100,300")).returncode == 0, done.stderr
    first, killed = (out / job_dir([*FIXATION, f"cog.fixation_ms={ms}"]) for ms in (100, 300))
    (killed / "summary.json").unlink()  # as a kill after the last checkpoint leaves it
    (killed / "model.pt").unlink()
    kept = {p.name: p.read_bytes() for p in first.iterdir() if p.is_file() and p.suffix != ".log"}
    refused = sweep("100,300")
    assert refused.returncode != 0 and "'train.resume' = False" in refused.stderr
    assert (done := sweep("100,200,300", "train.resume=true")).returncode == 0, done.stderr
    assert {p.name: p.read_bytes() for p in first.iterdir() if p.is_file() and p.suffix != ".log"} == kept
    runs = find_runs([out], holding="summary.json")
    assert [r.name for r in runs] == sorted(job_dir([*FIXATION, f"cog.fixation_ms={ms}"]) for ms in (100, 200, 300))
