"""An amortized agent's parameter recovery over many truths (``+fit=amortized_recovery``).

``fit.truths`` points are drawn from the agent's prior over the space's keys (within the
space; seeded ``fit.sampler_seed``, so every worker draws the same), and each ``fit.specialists``
run (trained at one point) adds its own point. Each truth is one fit of its own, run and
reported as any fit is (cogmodel/fit/worker.py, cogmodel/fit/report.py) in ``truths/<i>/`` or
``specialists/<i>/``, study ``<study>-truth<i>`` or ``<study>-specialist<i>``: its target is the
agent's own play at the truth (for a specialist, the specialist's play at its own point,
behaviour the agent did not make), ``fit.target_episodes`` episodes on boards no trial plays.
Over all of them the fit directory gets ``recovery.csv`` (one row per truth and parameter: true,
recovered, interval, error; the recovery table of cogmodel/infer/answer.py, as an inference
writes it), ``recovery.json`` (per parameter: median relative error, coverage of the intervals,
whether the behaviour identifies it) and ``recovery.png`` (true against recovered, with the
intervals).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from cogmodel import rundir
from cogmodel.agent.load import load_agent, run_config
from cogmodel.fit.report import write_report
from cogmodel.fit.space import Compose
from cogmodel.fit.spec import AmortizedFit, AmortizedRecovery
from cogmodel.fit.target import target_records
from cogmodel.fit.worker import run_worker
from cogmodel.infer import box
from cogmodel.infer.answer import recovery_rows, recovery_table
from cogmodel.infer.simulator import specialist_truth
from cogmodel.infer.target import TARGET_STEPS, locked_target

# A parameter the behaviour identifies: its recovered values follow the truths (Pearson r at
# least this) and its intervals are narrower than this share of its range (median).
IDENTIFIED_R = 0.5
IDENTIFIED_WIDTH = 0.5


def draw_truths(spec: AmortizedRecovery) -> list[dict[str, float]]:
    """``fit.truths`` points of the agent's prior over the space's keys, each drawn as the prior
    draws it (uniform, or uniform in log for a log-uniform prior) within the space's range,
    seeded ``fit.sampler_seed`` (cogmodel/infer/box.py)."""
    run = run_config(spec.agent)[1]
    return box.draw_truths(spec.space, spec.truths, spec.sampler_seed, box.log_keys(run, spec.space))


def recovery_fits(spec: AmortizedRecovery, fit_dir: Path) -> list[tuple[str, AmortizedFit, Path]]:
    """(source, the fit of one truth, its directory) of every truth: the agent's (``truths/<i>``)
    then each specialist's (``specialists/<i>``, its target file named in its spec)."""
    fits = [
        ("agent", spec.fit_of(f"{spec.study}-truth{i:02d}", truth), fit_dir / "truths" / f"{i:02d}")
        for i, truth in enumerate(draw_truths(spec))
    ]
    for i, run_dir in enumerate(spec.specialists):
        sub_dir = fit_dir / "specialists" / f"{i:02d}"
        truth = specialist_truth(run_config(run_dir)[0], spec.space)
        fits.append(
            (str(run_dir), spec.fit_of(f"{spec.study}-specialist{i:02d}", truth, sub_dir / TARGET_STEPS), sub_dir)
        )
    return fits


def specialist_target(run_dir: Path, spec: AmortizedFit, sub_dir: Path) -> Path:
    """A specialist's own play at its own point, ``fit.target_episodes`` episodes from
    :func:`cogmodel.fit.target.target_seed` on, made once under the fit's lock."""
    return locked_target(sub_dir, lambda: target_records(*load_agent(run_dir), spec))


def run_recovery(spec: AmortizedRecovery, fit_dir: Path, compose: Compose) -> dict:
    """Fit every truth (each a study, :func:`recovery_fits`), then write the recovery's table,
    summary and plot over all of them; returns the summary (recovery.json)."""
    rows = []
    for source, sub, sub_dir in recovery_fits(spec, fit_dir):
        if source != "agent":
            specialist_target(Path(source), sub, sub_dir)
        best = write_report(run_worker(sub, sub_dir, compose), sub, sub_dir)
        if best["best"] is None:
            continue
        rows += recovery_rows(
            sub_dir.relative_to(fit_dir).as_posix(),
            source,
            "fit",
            sub.space,
            sub.truth,
            best["best"]["params"],
            best["best"].get("interval"),
            discrepancy=best["best"]["discrepancy"],
        )
    table = recovery_table(rows)
    rundir.write_csv(table, fit_dir / "recovery.csv")
    summary = {
        "study": spec.study,
        "agent": str(spec.agent),
        "truths": spec.truths,
        "specialists": [str(s) for s in spec.specialists],
        "level": spec.bootstrap["level"],
        "parameters": summarise(table, spec),
    }
    rundir.write_json(summary, fit_dir / "recovery.json")
    plot_recovery(table, spec, fit_dir / "recovery.png")
    return summary


def summarise(table: pd.DataFrame, spec: AmortizedRecovery) -> dict:
    """Per parameter and source (the agent's own truths, the specialists'): the truths fitted,
    the median relative error |recovered - true| / true (truths at 0 left out), the median error
    as a share of the range, the coverage of the intervals, their median width as a share of
    the range, Pearson's r of recovered on true, and whether the behaviour identifies it
    (r >= IDENTIFIED_R and median width <= IDENTIFIED_WIDTH)."""
    out = {}
    if not len(table):
        return out
    table = table.assign(kind=np.where(table.source == "agent", "agent", "specialists"))
    for key in spec.space:
        out[key] = {}
        for kind, t in table[table.parameter == key].groupby("kind"):
            r = (
                float(np.corrcoef(t["true"], t["recovered"])[0, 1])
                if len(t) > 2 and t["recovered"].std() > 0
                else math.nan
            )
            width = float(t.interval_width.median())
            covered = t.covered.dropna()
            out[key][kind] = {
                "truths": int(len(t)),
                "median_relative_error": _number(t.relative_error.abs().median()),
                "median_range_error": _number(t.range_error.abs().median()),
                "coverage": _number(covered.astype(float).mean()) if len(covered) else None,
                "median_interval_width": _number(width),
                "r": _number(r),
                "identified": bool(r >= IDENTIFIED_R and width <= IDENTIFIED_WIDTH)
                if math.isfinite(r) and math.isfinite(width)
                else None,
            }
    return out


def _number(x: float) -> float | None:
    """A JSON number, None for NaN (too few truths, or none with an interval)."""
    return float(x) if math.isfinite(x) else None


def plot_recovery(table: pd.DataFrame, spec: AmortizedRecovery, path: Path) -> None:
    """True against recovered per parameter, the intervals as bars, the identity line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(spec.space)
    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.8), squeeze=False, layout="constrained")
    level = round(100 * spec.bootstrap["level"])
    for ax, key in zip(axes[0], keys):
        dim = spec.space[key]
        ax.plot([dim.low, dim.high], [dim.low, dim.high], color="0.6", linewidth=1, label="recovered = true")
        t = table[table.parameter == key] if len(table) else table
        for kind, colour, marker in (("agent", "tab:blue", "o"), ("specialists", "tab:orange", "s")):
            part = t[(t.source == "agent") == (kind == "agent")] if len(t) else t
            if not len(part):
                continue
            err = np.abs(np.vstack([part.recovered - part.interval_low, part.interval_high - part.recovered]))
            ax.errorbar(
                part["true"],
                part["recovered"],
                yerr=np.nan_to_num(err),
                fmt=marker,
                color=colour,
                markersize=4,
                elinewidth=1,
                capsize=2,
                label=f"{'agent' if kind == 'agent' else 'specialist'} truths ({level}% interval)",
            )
        pad = 0.03 * (dim.high - dim.low)  # a truth at an end of the range stays in view
        ax.set(
            xlim=(dim.low - pad, dim.high + pad),
            ylim=(dim.low - pad, dim.high + pad),
            xlabel=f"true {key}",
            ylabel=f"recovered {key}",
        )
    axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
    fig.suptitle(f"Amortized recovery, study {spec.study}: {table.truth.nunique() if len(table) else 0} truths")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
