"""The model's discrepancy, measured on the ledger's specialists, and the gate every posterior
passes.

The simulator is one agent. The model at a point is every agent trained there: other seeds,
budgets and recipes play differently (docs/inference.md, "The ledger"). A likelihood that
treats the simulator as the model shrinks every interval as one over the square root of the
target's episodes, down to certainty about any one policy's own offset. So the likelihood adds
the between-policy covariance of the mean features (Kennedy & O'Hagan 2001; Rougier et al. 2013
for an ensemble of exchangeable models), measured where the truth is known:

- ``step=discrepancy`` reads every evaluated specialist of ``infer.discrepancy.ledger`` whose
  point the inference can play (inside the space, the rest at the simulator's own values).
  Specialist i at point theta_i gives the offset d_i of its mean standardised features from
  the estimator's mean there, and V_i, the covariance the estimator gives that offset without
  any discrepancy (its n_i episodes' sampling, the members' spread). They are written to the
  estimator's ``discrepancy.json``.
- :func:`covariance` pools them into Delta = mean_i (d_i d_i^T - V_i): what the offsets hold
  beyond sampling, the same at every point. ``infer.discrepancy.form`` ``diagonal`` keeps its
  diagonal, floored at 0 (each feature's own excess variance: a few dozen specialists cannot
  estimate a 17 x 17 covariance's correlations), ``group`` gives each feature its group's mean
  diagonal (features.py's groups: fewer numbers, each from more offsets), ``full`` keeps it whole
  with its negative eigenvalues set to 0, ``shrunk`` is the whole one shrunk towards the grouped
  diagonal by the weight its own sampling error asks for (:func:`shrinkage`: the correlations
  where the offsets agree on them), ``none`` leaves the likelihood the simulator's alone.
- ``step=ledger`` checks it where it matters, on players the simulator is not: each point of the
  ledger's specialists is left out in turn, Delta pooled from the other points', and each
  specialist there inferred (:func:`leave_one_point_out`).

The gate (:func:`gate`) states how far a target lies from what the simulator and the ledger
would produce at the posterior's medians: the squared Mahalanobis distance of its mean
features under the likelihood's covariance (Delta included), its p-value under the null that
the model itself played it at the target's episode count (chi-square with one degree per
feature: the parameters are fitted, so the null's own distances run a little smaller and the
p-value errs towards trusting), the verdict at ``infer.posterior.gate``, and the features that
drive the distance (each one's squared residual over its own variance).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from scipy.stats import chi2

from cogmodel import rundir
from cogmodel.agent.load import run_config
from cogmodel.infer.answer import recovery_rows, recovery_table
from cogmodel.infer.estimator import columns, estimator_dir, features_matrix, partners_of
from cogmodel.infer.features import FEATURE_GROUPS, episode_features
from cogmodel.infer.spec import InferSpec
from cogmodel.prior import PRIOR_PARAMS, fixed_values
from cogmodel.schema import ConfigError

DISCREPANCY = "discrepancy.json"
DRIVERS = 3  # features named as driving a target's distance


def playable(spec: InferSpec, point: dict[str, float], fixed: dict[str, float]) -> dict[str, float] | None:
    """The truth (per search key) of a ledger point the inference plays: inside the space, every
    parameter it leaves out at the simulator's own value (``fixed``); None for a point it cannot play."""
    truth = {k: float(point[k.removeprefix("cog.")]) for k in spec.space}
    inside = all(d.low <= truth[k] <= d.high for k, d in spec.space.items())
    left = [n for n in point if f"cog.{n}" not in spec.space and n not in spec.space]
    return truth if inside and all(np.isclose(point[n], fixed[n]) for n in left) else None


def specialists(spec: InferSpec) -> list[tuple[Path, dict, dict[str, float]]]:
    """(entry, its entry.json, its truth) of every evaluated specialist of the ledger the
    inference plays (:func:`playable`), in the ledger's order."""
    from cogmodel import ledger

    root = Path(spec.discrepancy.ledger)
    run = run_config(spec.agent)[1]
    fixed = dict(zip(PRIOR_PARAMS, fixed_values(run.env, run.cog)))
    found = []
    for entry_dir in ledger.entries(root):
        e = ledger.read_entry(entry_dir)
        if e["kind"] != "specialist" or not (entry_dir / rundir.SETTINGS).is_file():
            continue
        truth = playable(spec, e["point"], fixed)
        if truth is not None:
            found.append((entry_dir, e, truth))
    return found


def entry_features(spec: InferSpec, entry_dir: Path) -> torch.Tensor:
    """(n, F) the features of a ledger entry's evaluation, in the estimator's columns."""
    env = run_config(spec.agent)[1].env
    steps = rundir.read_table(entry_dir / rundir.STEPS)
    return features_matrix(episode_features(steps, env, partners_of(spec), str(entry_dir)), columns(spec))


def check_measurable(spec: InferSpec) -> None:
    """step=discrepancy's refusal before any work: a ledger with no specialist the inference plays."""
    if not specialists(spec):
        raise ConfigError(
            f"config key 'infer.discrepancy.ledger' = '{spec.discrepancy.ledger}' is invalid: it holds no "
            f"evaluated specialist at a point of infer.space (the rest at the simulator's values); allowed a "
            f"ledger with some (python -m cogmodel.ledger list)"
        )


@torch.no_grad()
def measure(spec: InferSpec, root: Path, estimator, report=print) -> Path:
    """Each playable specialist's offset from the estimator's mean at its truth and that
    offset's covariance without a discrepancy, into the estimator's ``discrepancy.json``."""
    rows = []
    for entry_dir, e, truth in specialists(spec):
        x = entry_features(spec, entry_dir)
        law = estimator.mean_law(
            torch.tensor([[truth[k] for k in spec.space]], dtype=torch.float32), len(x), discrepancy=False
        )
        offset = estimator.standardise(x).mean(0).double() - law.loc[0]
        rows.append(
            {
                "entry": entry_dir.name,
                "point": json.dumps(e["point"], sort_keys=True),
                "truth": truth,
                "seed": e["seed"],
                "episodes": len(x),
                "offset": offset.tolist(),
                "sampling": law.covariance_matrix[0].tolist(),
            }
        )
        report(
            f"{entry_dir.name}: squared distance {float(offset @ torch.linalg.solve(law.covariance_matrix[0], offset)):.1f}"
        )
    out = estimator_dir(spec, root) / DISCREPANCY
    rundir.write_json({"ledger": str(spec.discrepancy.ledger), "features": list(columns(spec)), "entries": rows}, out)
    return out


def read_offsets(spec: InferSpec, root: Path) -> list[dict]:
    """The entries of the estimator's ``discrepancy.json``; refused where step=discrepancy has not
    run, or ran on other features."""
    path = estimator_dir(spec, root) / DISCREPANCY
    if not path.is_file():
        raise ConfigError(
            f"config key 'infer.discrepancy.form' = {spec.discrepancy.form!r} is invalid: {path} does not "
            f"exist; run step=discrepancy first, or give infer.discrepancy.form=none"
        )
    try:
        saved = json.loads(path.read_text())
        features, entries = saved["features"], saved["entries"]
    except Exception as error:  # truncated or foreign
        raise ConfigError(
            f"config key 'infer.discrepancy.form' = {spec.discrepancy.form!r} is invalid: {path} cannot be "
            f"read ({rundir.one_line(error)}); remove it and run step=discrepancy again"
        ) from None
    if features != list(columns(spec)):
        raise ConfigError(
            f"config key 'infer.features' = {list(spec.features)} is invalid: {path} was measured on features "
            f"{features}; run step=discrepancy again"
        )
    return entries


def group_of(name: str) -> str:
    """The feature group (cogmodel/infer/features.py) a feature column belongs to; ``partner``
    for A's policy."""
    return next((g for g, cols in FEATURE_GROUPS.items() if name in cols), "partner")


def covariance(entries: list[dict], form: str, names: tuple[str, ...] = ()) -> torch.Tensor | None:
    """Delta (F, F), standardised units, pooled over ``entries`` in ``form`` (``group`` needs the
    feature ``names``); None for ``none`` or no entries."""
    if form == "none" or not entries:
        return None
    d = np.array([e["offset"] for e in entries])
    v = np.array([e["sampling"] for e in entries])
    each = d[:, :, None] * d[:, None, :] - v  # (k, F, F): each offset's excess over its sampling
    excess = each.mean(0)
    if form == "diagonal":
        return torch.tensor(np.diag(np.clip(np.diag(excess), 0.0, None)), dtype=torch.float64)
    if form in ("group", "shrunk"):  # each feature its group's mean excess variance: fewer numbers from few agents
        groups = np.array([group_of(n) for n in names])
        own = np.diag(excess)
        grouped = np.diag(np.clip([own[groups == g].mean() for g in groups], 0.0, None))
        if form == "group":
            return torch.tensor(grouped, dtype=torch.float64)
        weight = shrinkage(each, grouped)
        excess = weight * grouped + (1 - weight) * excess
    values, vectors = np.linalg.eigh((excess + excess.T) / 2)
    return torch.tensor((vectors * np.clip(values, 0.0, None)) @ vectors.T, dtype=torch.float64)


def shrinkage(each: np.ndarray, target: np.ndarray) -> float:
    """The weight on ``target`` that minimises the expected squared error of the pooled excess
    ``each.mean(0)`` shrunk towards it (Schäfer & Strimmer 2005): the summed sampling variance of
    its entries over their summed squared distance from the target, in [0, 1]; 1 from one entry."""
    k = len(each)
    if k < 2:
        return 1.0
    spread = k / (k - 1) ** 3 * ((each - each.mean(0)) ** 2).sum(0)
    gap = ((each.mean(0) - target) ** 2).sum()
    return float(np.clip(spread.sum() / gap, 0.0, 1.0)) if gap > 0 else 1.0


def with_discrepancy(estimator, spec: InferSpec, root: Path):
    """The estimator with the ledger's Delta set (all its entries), where the form asks for one,
    and the per-target adjustments' scale."""
    estimator.adjust = spec.discrepancy.adjust
    if spec.discrepancy.form != "none":
        estimator.discrepancy = covariance(read_offsets(spec, root), spec.discrepancy.form, columns(spec))
    return estimator


@torch.no_grad()
def gate(estimator, spec: InferSpec, point: dict[str, float], x: torch.Tensor, names: tuple[str, ...]) -> dict:
    """How far episodes ``x`` (columns ``names``) lie from the model's play at ``point`` (per search
    key): the squared distance, its p-value, the verdict (``within`` or ``beyond``) and the
    driving features."""
    d2, per_feature = estimator.residuals(torch.tensor([[point[k] for k in spec.space]], dtype=torch.float32), x)
    d2, per_feature = float(d2[0]), per_feature[0].numpy()
    p = float(chi2.sf(d2, len(names)))
    top = np.argsort(-per_feature)[:DRIVERS]
    return {
        "distance": d2,
        "features": len(names),
        "p_value": p,
        "level": spec.posterior.gate,
        "verdict": "within" if p >= spec.posterior.gate else "beyond",
        "discrepancy": spec.discrepancy.form,
        "drivers": {names[i]: float(per_feature[i]) for i in top},
    }


def gate_line(g: dict) -> str:
    """The gate in one line, as the command line prints it."""
    drivers = ", ".join(f"{k} ({v:.0f})" for k, v in g["drivers"].items())
    verdict = "within the gate" if g["verdict"] == "within" else "BEYOND THE GATE: not to be trusted"
    return (
        f"gate: distance {g['distance']:.1f} over {g['features']} features, p = {g['p_value']:.3g} "
        f"(level {g['level']}, discrepancy {g['discrepancy']}): {verdict}; largest: {drivers}"
    )


def held_out(entries: list[dict], form: str, names: tuple[str, ...]):
    """(point, its entries, Delta pooled from every other point's entries) for each point of
    ``entries``, in sorted order: a point's own specialists never inform the discrepancy they
    are checked against."""
    for point in sorted({e["point"] for e in entries}):
        others = [e for e in entries if e["point"] != point]
        yield point, [e for e in entries if e["point"] == point], covariance(others, form, names)


def leave_one_point_out(spec: InferSpec, root: Path, estimator, progress: bool = True) -> dict:
    """Each point of the measured specialists left out in turn: Delta pooled from the other
    points' entries (``infer.discrepancy.form``), and each specialist at the point inferred and
    gated. Into the estimator's ``ledger/<likelihood>/`` (``DiscrepancySpec.likelihood``):
    ``recovery.csv`` (the recovery table, with each target's distance, p-value and verdict) and
    ``recovery.json`` (per parameter: coverage of the intervals, median width and median absolute
    error as shares of the range; the share of targets beyond the gate; the median wall time of a
    posterior)."""
    from cogmodel.infer.posterior import grid_posterior, summarise

    entries = read_offsets(spec, root)
    names = columns(spec)
    ledger_root = Path(spec.discrepancy.ledger)
    rows, walls = [], []
    estimator.adjust = spec.discrepancy.adjust
    for point, held, delta in held_out(entries, spec.discrepancy.form, names):
        estimator.discrepancy = delta
        for e in held:
            start = time.perf_counter()
            x = entry_features(spec, ledger_root / e["entry"])
            samples = grid_posterior(estimator, spec, x, seed=0)
            answer = summarise(samples, spec, len(x), 0.0)
            g = gate(estimator, spec, answer["point"], x, names)
            walls.append(time.perf_counter() - start)
            rows += recovery_rows(
                e["entry"],
                str(ledger_root / e["entry"]),
                "infer",
                spec.space,
                e["truth"],
                answer["point"],
                answer["intervals"],
                point=point,
                distance=g["distance"],
                p_value=g["p_value"],
                verdict=g["verdict"],
            )
            if progress:
                print(f"{e['entry']}: {gate_line(g)}", flush=True)
    table = recovery_table(rows)
    out = estimator_dir(spec, root) / "ledger" / spec.discrepancy.likelihood
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_csv(table, out / "recovery.csv")
    targets = table.drop_duplicates("truth")
    summary = {
        "form": spec.discrepancy.form,
        "adjust": spec.discrepancy.adjust,
        "level": spec.posterior.level,
        "targets": len(targets),
        "points": int(targets["point"].nunique()),
        "beyond_gate": float((targets["verdict"] == "beyond").mean()),
        "median_distance": float(targets["distance"].median()),
        "posterior_s": float(np.median(walls)),
        "parameters": {
            key: {
                "coverage": float(g["covered"].astype(float).mean()),
                "median_width": float(g["interval_width"].median()),
                "median_range_error": float(g["range_error"].abs().median()),
            }
            for key, g in table.groupby("parameter", sort=False)
        },
    }
    rundir.write_json(summary, out / "recovery.json")
    plot_recovery(table, summary, spec, out / "recovery.png")
    return summary


def plot_recovery(table, summary: dict, spec: InferSpec, path: Path) -> None:
    """Per parameter: each held-out specialist's posterior median and interval against its truth,
    the diagonal where they agree, a target beyond the gate hollow."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(spec.space)
    fig, axes = plt.subplots(1, len(keys), figsize=(3.6 * len(keys), 3.6), squeeze=False)
    for ax, key in zip(axes[0], keys):
        g = table[table.parameter == key]
        dim = spec.space[key]
        ax.plot([dim.low, dim.high], [dim.low, dim.high], color="0.6", lw=0.8)
        for beyond, face in ((False, "C0"), (True, "none")):
            h = g[(g.verdict == "beyond") == beyond]
            err = [h.recovered - h.interval_low, h.interval_high - h.recovered]
            ax.errorbar(h.true, h.recovered, yerr=err, fmt="o", mfc=face, mec="C0", ecolor="C0", ms=5, lw=1)
        p = summary["parameters"][key]
        ax.set_title(f"{key}\ncoverage {p['coverage']:.2f}, median width {p['median_width']:.2f}", fontsize=9)
        ax.set_xlim(dim.low, dim.high)
        ax.set_ylim(dim.low, dim.high)
        ax.set_xlabel("truth")
    axes[0, 0].set_ylabel(f"posterior median, {int(spec.posterior.level * 100)}% interval")
    fig.suptitle(
        f"specialists, each point left out ({summary['targets']} agents, {summary['points']} points; "
        f"likelihood {spec.discrepancy.likelihood}; hollow: beyond the gate)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
