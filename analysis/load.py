"""Loading any set of run directories and Hydra multirun directories into DataFrames.

Runs are found by :func:`cogmodel.rundir.find_runs` (``config.yaml`` beside the table asked
for), so single runs, multiruns, directories of both, and an amortized run's evaluations at
points of its prior (``<run>/points/*/``, cogmodel/evaluate/runs.py) load alike. Every table gets
the run's id (its directory) and its whole composed config flattened into columns named by
their keys (``seed``, ``cog.rho_ocular``, ``env.partner_mix.stag``, ``train.total_steps``, ...).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.rundir import find_runs

TABLES = {"metrics": rundir.METRICS, "eval": rundir.EVAL, "steps": rundir.STEPS, "episodes": rundir.EPISODES}


def run_table(runs: Iterable[Path]) -> pd.DataFrame:
    """One row per run: ``run`` (its directory), the flattened config, and its summary (``summary.*``)
    and references (``references.<policy>.<figure>``) where written."""
    rows = []
    for run in runs:
        row = {
            "run": str(run),
            **pd.json_normalize(OmegaConf.to_container(rundir.read_config(run / rundir.CONFIG), resolve=True), sep=".")
            .iloc[0]
            .to_dict(),
        }
        for name, prefix in ((rundir.SUMMARY, "summary"), (rundir.REFERENCES, "references")):
            if (run / name).is_file():
                flat = pd.json_normalize(json.loads((run / name).read_text()), sep=".").iloc[0].to_dict()
                row.update({f"{prefix}.{k}": v for k, v in flat.items()})
        rows.append(row)
    return pd.DataFrame(rows)


def load(roots: Iterable[str | Path], table: str) -> pd.DataFrame:
    """``table`` (one of :data:`TABLES`) of every run under ``roots``, with the run's config as
    columns. Runs that lack the table (an evaluation not yet made) are left out."""
    if table not in TABLES:
        raise ValueError(f"table {table!r} is unknown: allowed {sorted(TABLES)}")
    runs = find_runs(roots, holding=TABLES[table])
    if not runs:
        return pd.DataFrame()
    config = run_table(runs)
    frames = []
    for run in runs:
        frame = rundir.read_table(run / TABLES[table])  # a training may be replacing it
        frame = frame.drop(columns=[c for c in frame.columns if c in config.columns and c != "run"])
        frame["run"] = str(run)
        frames.append(frame)
    return pd.concat(frames, ignore_index=True).merge(config, on="run", how="left")
