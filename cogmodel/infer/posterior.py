"""A target's posterior: the prior's box, a grid over it, the estimator's log likelihood of the
target's episodes at each grid point (cogmodel/infer/estimator.py), and samples drawn from the grid.

The prior is uniform on a box, so the log posterior at a point is the log likelihood up to a
constant. Each of ``posterior.stages`` grids has ``posterior.grid`` points per parameter; the
next spans the cells whose log posterior lies within :data:`KEEP` of the best, one cell wider
on every side and cut to the prior's box, so a posterior narrower than a cell of the first grid
is still resolved. Samples are the last grid's cells drawn in proportion to their posterior,
each uniform within its cell. Intervals are central ones of the samples.
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402
import torch  # noqa: E402

from cogmodel import rundir  # noqa: E402
from cogmodel.infer.spec import InferSpec  # noqa: E402

KEEP = 20.0  # nats below the best grid point still counted as posterior mass (e^-20 of it)


def grid_posterior(estimator, spec: InferSpec, x: torch.Tensor, seed: int) -> np.ndarray:
    """(samples, d) posterior samples, in the parameters' units, given episodes' features ``x`` (n, F)."""
    low = np.array([d.low for d in spec.space.values()], dtype=np.float64)
    high = np.array([d.high for d in spec.space.values()], dtype=np.float64)
    lo, hi = low.copy(), high.copy()
    g = spec.posterior.grid
    for stage in range(spec.posterior.stages):
        width = (hi - lo) / g
        axes = [lo[k] + width[k] * (np.arange(g) + 0.5) for k in range(len(lo))]
        points = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(lo))
        logp = estimator.log_likelihood(torch.tensor(points, dtype=torch.float32), x).numpy()
        if stage == spec.posterior.stages - 1:
            break
        kept = points[logp >= logp.max() - KEEP]
        lo = np.maximum(low, kept.min(0) - 1.5 * width)  # the kept cells' edges, one cell wider
        hi = np.minimum(high, kept.max(0) + 1.5 * width)
    rng = np.random.default_rng(seed)
    w = np.exp(logp - logp.max())
    cells = rng.choice(len(points), size=spec.posterior.samples, p=w / w.sum())
    jitter = rng.uniform(-0.5, 0.5, size=(spec.posterior.samples, len(lo))) * width
    return np.clip(points[cells] + jitter, low, high)


def interval(samples: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) per column: the central ``level`` interval of ``samples``."""
    return np.quantile(samples, (1 - level) / 2, axis=0), np.quantile(samples, (1 + level) / 2, axis=0)


def summarise(samples: np.ndarray, spec: InferSpec, episodes: int, wall_s: float) -> dict:
    """``best.json``'s form: the keys every method answers in (cogmodel/infer/answer.py:
    ``method`` ``infer``, the posterior medians as ``point``, the central ``intervals`` and their
    ``level``); per parameter the posterior median and mean, the central interval and its width
    as a share of the prior's range; the episodes read and the wall time."""
    low, high = interval(samples, spec.posterior.level)
    params = {}
    for k, (key, dim) in enumerate(spec.space.items()):
        params[key] = {
            "median": float(np.median(samples[:, k])),
            "mean": float(samples[:, k].mean()),
            "interval": [float(low[k]), float(high[k])],
            "width": float((high[k] - low[k]) / (dim.high - dim.low)),
            "prior": [dim.low, dim.high],
        }
    return {
        "method": "infer",
        "level": spec.posterior.level,
        "point": {k: p["median"] for k, p in params.items()},
        "intervals": {k: p["interval"] for k, p in params.items()},
        "episodes": episodes,
        "params": params,
        "wall_s": wall_s,
    }


def pair_plot(samples: np.ndarray, spec: InferSpec, path: Path, truth: dict[str, float] | None = None) -> None:
    """The samples' pair plot over the prior's box, the truth marked where it is known."""
    keys = list(spec.space)
    grid = sns.pairplot(pd.DataFrame(samples, columns=keys), kind="hist", corner=True, diag_kind="hist", height=2.2)
    for i, ki in enumerate(keys):
        for j, kj in enumerate(keys[: i + 1]):
            ax = grid.axes[i, j]
            ax.set_xlim(spec.space[kj].low, spec.space[kj].high)
            if i != j:
                ax.set_ylim(spec.space[ki].low, spec.space[ki].high)
            if truth is not None:
                ax.axvline(truth[kj], color="crimson", lw=1)
                if i != j:
                    ax.axhline(truth[ki], color="crimson", lw=1)
    grid.figure.suptitle(f"posterior, {spec.posterior.samples} samples" + (" (truth in red)" if truth else ""))
    grid.figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(grid.figure)


def write_posterior(
    estimator, spec: InferSpec, x: torch.Tensor, out: Path, target: str, names: tuple[str, ...], seed: int = 0
) -> dict:
    """Samples (``samples.parquet``), the summary (``best.json``, with ``target`` and the ``gate``
    of its features ``names``, cogmodel/infer/discrepancy.py) and the pair plot (``pairplot.png``) of one target's posterior,
    into ``out``."""
    from cogmodel.infer.discrepancy import gate

    start = time.perf_counter()
    samples = grid_posterior(estimator, spec, x, seed)
    summary = {"target": target, **summarise(samples, spec, len(x), time.perf_counter() - start)}
    summary["gate"] = gate(estimator, spec, summary["point"], x, names)
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_table(pd.DataFrame(samples, columns=list(spec.space)), out / "samples.parquet")
    rundir.write_json(summary, out / "best.json")
    pair_plot(samples, spec, out / "pairplot.png")
    return summary


def slug(path: str) -> str:
    """A directory name for a target path: its parts joined by '_', at most 120 characters."""
    parts = [p for p in Path(path).with_suffix("").parts if p not in ("/", "..", ".")]
    return "_".join(parts)[-120:] or "target"


def target_features(spec: InferSpec, target: str, report=print):
    """The episodes' features of a target in the evaluation's schema (a file, or a directory of
    ``eval_steps.parquet`` files: interrupted episodes dropped, as a fit drops them); refused
    naming ``target`` where it cannot be read or holds no per-step records with the gaze."""
    from cogmodel.agent.load import run_config
    from cogmodel.infer.estimator import partners_of
    from cogmodel.infer.features import episode_features
    from cogmodel.infer.target import read_target
    from cogmodel.schema import ConfigError

    steps, _ = read_target(target, "target", report)
    if steps is None:
        raise ConfigError(
            f"config key 'target' = '{target}' is invalid: it holds per-episode records; allowed per-step "
            f"records (docs/evaluation.md#target-schema), whose gaze the features read"
        )
    return episode_features(steps, run_config(spec.agent)[1].env, partners_of(spec), "target")


def target_posterior(
    spec: InferSpec, root: Path, target: str, report=print, estimator=None, features=None
) -> tuple[Path, dict]:
    """The posterior of a target (:func:`target_features`, or its ``features`` read already) by
    the trained estimator (``estimator``, loaded already, or loaded here), into the estimator's
    ``posteriors/<target as a name>/``."""
    from cogmodel.infer.estimator import answers_dir, columns, features_matrix, load_estimator

    estimator = estimator if estimator is not None else load_estimator(spec, root)
    features = features if features is not None else target_features(spec, target, report)
    out = answers_dir(spec, root, "posteriors") / slug(target)
    names = columns(spec)
    return out, write_posterior(estimator, spec, features_matrix(features, names), out, str(target), names)
