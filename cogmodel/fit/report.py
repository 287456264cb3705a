"""A fit's report, written when its study holds its finished trials: ``trials.csv``,
``best.json`` (the best trial, with each parameter's bootstrap interval,
cogmodel/fit/bootstrap.py), Optuna's history and importance plots, and for a recovery
``recovery.csv`` and ``recovery.png``; and where each trial's evaluation moments are kept for
the bootstrap to redraw.
"""

from __future__ import annotations

import math
from pathlib import Path

import optuna

from cogmodel import rundir
from cogmodel.fit.bootstrap import STATS, bootstrap
from cogmodel.fit.space import at_point
from cogmodel.fit.spec import DiscrepancyFit, FitSpec
from cogmodel.infer.answer import recovery_rows, recovery_table
from cogmodel.infer.summaries import Moments, moments
from cogmodel.infer.target import TARGET_STEPS, read_target

MOMENTS = "moments"  # a fit directory's folder of each trial's evaluation moments (<number>.npz)


def moments_path(fit_dir: Path, number: int) -> Path:
    return fit_dir / MOMENTS / f"{number:04d}.npz"


def intervals(complete: list, spec: DiscrepancyFit, fit_dir: Path) -> tuple[dict | None, dict]:
    """The best point's intervals (cogmodel/fit/bootstrap.py), each parameter's [low, high] (or
    choices), and what made them; writes each resample's best trial to ``bootstrap.csv`` and
    each trial's membership of the confidence set to ``confidence_set.csv``. None with
    the reason where there are none (``fit.bootstrap.resamples`` 0, or no trial recorded its
    statistics)."""
    about = {
        **spec.bootstrap,
        "unit": "target episodes, drawn with replacement",
        "refit": "every completed trial's discrepancy to the resample (no new evaluation)",
        "interval": "the values of the trials the resamples cannot rule out as the best (confidence_set.csv), "
        "on to the nearest trial ruled out for this key's value alone, or the space's bound",
    }
    if not spec.bootstrap["resamples"]:
        return None, {**about, "note": "fit.bootstrap.resamples = 0: no intervals"}
    steps, episodes = read_target(spec.target or fit_dir / TARGET_STEPS)
    own = None
    if spec.bootstrap["model"]:
        paths = {t.number: moments_path(fit_dir, t.number) for t in complete if STATS in t.user_attrs}
        if all(p.is_file() for p in paths.values()):
            own = {n: Moments.load(p) for n, p in paths.items()}
        if own and len({m.count.shape[0] for m in own.values()}) > 1:
            own = None  # trials of different fit.eval_episodes: their episodes are not one draw's
        if own is None:
            about["model"] = False
            about["note"] = (
                f"the trials' own episodes were not redrawn: some completed trials saved no moments "
                f"in {fit_dir / MOMENTS} (a worker on another machine, or trials run before) or they "
                f"played different numbers of episodes"
            )
        else:
            about["unit"] = (
                "target episodes and each trial's own episodes (the same draw for every trial), drawn with replacement"
            )
    found, rows, held = bootstrap(
        complete,
        spec.space,
        moments(steps, episodes, spec.curve_steps),
        spec.bootstrap["resamples"],
        spec.bootstrap["level"],
        spec.sampler_seed,
        own,
    )
    if not found:
        return None, {
            **about,
            "note": "no completed trial recorded its statistics (trials run before intervals existed): no intervals",
        }
    rundir.write_csv(rows, fit_dir / "bootstrap.csv")
    rundir.write_csv(held, fit_dir / "confidence_set.csv")
    best = min(complete, key=lambda t: t.value) if spec.direction == "minimize" else None
    about.update(
        trials=len(held),
        set_trials=int(held.in_set.sum()),
        best_share=float((rows.number == best.number).mean()) if best is not None else None,
    )
    return found, about


def write_report(study: optuna.Study, spec: FitSpec, fit_dir: Path) -> dict:
    """trials.csv, best.json, Optuna's history and importance plots, and for a recovery
    recovery.csv and recovery.png; returns best.json's content.

    best.json names the objective and the study's direction, and holds the best completed trial
    (least discrepancy, or greatest return): its number, its final value under the objective's
    name, its parameters and the same as training overrides (``key=value``). A discrepancy
    fit's also holds the keys every method answers in (cogmodel/infer/answer.py): ``method``
    ``fit``, ``point`` (the best trial's parameters), ``intervals`` and their ``level``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trials = study.trials_dataframe()
    rundir.write_csv(trials, fit_dir / "trials.csv")
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    states = trials.state.value_counts().to_dict() if len(trials) else {}
    best = {
        "study": spec.study,
        "objective": spec.objective,
        "direction": spec.direction,
        "trials": states,
        "best": None,
    }
    if complete:
        b = study.best_trial
        best["best"] = {
            "number": b.number,
            spec.objective: b.value,
            "params": b.params,
            "overrides": at_point([], b.params),
        }
        if spec.objective == "discrepancy":
            best["best"]["interval"], best["bootstrap"] = intervals(complete, spec, fit_dir)
    if spec.objective == "discrepancy":  # an answer to what made the target: the schema every method answers in
        found = (best["best"] or {}).get("interval")
        best.update(
            method="fit",
            level=spec.bootstrap["level"] if found else None,
            point=best["best"]["params"] if best["best"] else None,
            intervals=found,
        )
    rundir.write_json(best, fit_dir / "best.json")
    plots = [("history.png", optuna.visualization.matplotlib.plot_optimization_history)]
    if len(complete) >= 2:
        # PED-ANOVA: Optuna's importance evaluator that needs no scikit-learn (fANOVA does).
        plots.append(
            (
                "importance.png",
                lambda st: optuna.visualization.matplotlib.plot_param_importances(
                    st, evaluator=optuna.importance.PedAnovaImportanceEvaluator()
                ),
            )
        )
    for name, plot in plots:
        with plt.style.context("default"):  # Optuna's plots switch the global style; keep it theirs alone
            ax = plot(study)
            ax.figure.savefig(fit_dir / name, dpi=120, bbox_inches="tight")
            plt.close(ax.figure)
    if spec.objective == "discrepancy" and spec.truth and best["best"]:
        if spec.target is not None:  # a specialist's play (an amortized recovery), or records given
            source = str(spec.target)
        else:
            source = "agent" if spec.amortized else str(fit_dir / "truth")
        rows = recovery_rows(
            ".", source, "fit", spec.space, spec.truth, best["best"]["params"], best["best"].get("interval")
        )
        rundir.write_csv(recovery_table(rows), fit_dir / "recovery.csv")
        # Each completed trial's final discrepancy against its value of each parameter: how
        # sharply the behaviour pins the parameter down, beside the true and recovered values.
        done = trials[trials.state == "COMPLETE"]
        fig, axes = plt.subplots(1, len(rows), figsize=(4 * len(rows), 3.4), squeeze=False, layout="constrained")
        for ax, row in zip(axes[0], rows):
            ax.scatter(done[f"params_{row['parameter']}"], done["value"], s=18, color="0.4", label="completed trial")
            ax.axvline(row["true"], color="k", linewidth=1.5, label="true")
            ax.axvline(row["recovered"], color="tab:red", linestyle="--", linewidth=1.5, label="recovered (best)")
            if not math.isnan(row["interval_low"]):
                level = round(100 * spec.bootstrap["level"])
                ax.axvspan(
                    row["interval_low"],
                    row["interval_high"],
                    color="tab:red",
                    alpha=0.15,
                    linewidth=0,
                    label=f"{level}% interval (bootstrap)",
                )
            ax.set(
                xlim=(spec.space[row["parameter"]].low, spec.space[row["parameter"]].high),
                xlabel=f"{row['parameter']} (search range)",
                ylabel="discrepancy (mean squared z)",
            )
        axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
        fig.suptitle(f"Parameter recovery, study {study.study_name}: {len(complete)} completed trials")
        fig.savefig(fit_dir / "recovery.png", dpi=120, bbox_inches="tight")
        plt.close(fig)
    return best
