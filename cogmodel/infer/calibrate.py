"""Simulation-based calibration (Talts et al. 2018) on held-out truths, and how the posterior's
width falls with the target's size.

Truth ``j`` is drawn from the inference's uniform prior (seeded ``calibrate.seed``) and the
amortized agent plays ``calibrate.episodes`` episodes there (the first ``calibrate.width_draws``
truths ``max(calibrate.widths)``), games seeded ``calibrate.seed + j * num_envs + i``, boards
no simulation plays; its features go to ``infer/<name>/heldout/<j>.parquet`` once, shared by
every estimator. For each truth the posterior of its first ``calibrate.episodes`` episodes
gives the truth's rank among ``calibrate.samples`` posterior samples per parameter. Calibrated
ranks are uniform: their ECDF stays within the Kolmogorov-Smirnov 95% band around the diagonal,
and a central interval of level q covers a share q of the truths. With the discrepancy in
(``infer.discrepancy``), each truth's play is shifted by its own policy offset drawn from the
discrepancy (:func:`policy_offset`): the model a posterior with it assumes. Each truth also passes the gate
(cogmodel/infer/discrepancy.py): on the simulator's own play, the share beyond it is the gate's
false-alarm rate.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import torch  # noqa: E402
from scipy.stats import kstwo  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cogmodel import rundir  # noqa: E402
from cogmodel.agent.load import load_agent  # noqa: E402
from cogmodel.config import parse_run  # noqa: E402
from cogmodel.infer.box import draw_truths  # noqa: E402
from cogmodel.infer.discrepancy import gate  # noqa: E402
from cogmodel.infer.estimator import answers_dir, columns, features_matrix, load_estimator, partners_of  # noqa: E402
from cogmodel.infer.features import episode_features  # noqa: E402
from cogmodel.infer.posterior import grid_posterior, interval  # noqa: E402
from cogmodel.infer.simulator import play_at  # noqa: E402
from cogmodel.infer.spec import InferSpec  # noqa: E402

LEVELS = (0.5, 0.8, 0.95)
BAND = 0.95  # of the ECDF's simultaneous band


def first_episodes(features: pd.DataFrame, n: int) -> pd.DataFrame:
    """The first ``n`` episodes as the evaluation plays them (by episode index, then game)."""
    return features.sort_values(["episode", "game"], ignore_index=True).head(n)


def check_heldout(spec: InferSpec, root: Path) -> None:
    """Every held-out truth's file already played is readable with the features' columns."""
    from cogmodel.infer.check import readable_table

    names = list(columns(spec))
    for path in sorted((root / "heldout").glob("*.parquet")):
        again = "remove it and run step=calibrate again (it plays that truth again)"
        readable_table(path, "step", "calibrate", names, again)


def heldout(spec: InferSpec, root: Path, progress: bool = True) -> list[tuple[dict[str, float], pd.DataFrame]]:
    """(truth, its episodes' features) of every held-out truth, played where not yet on disk."""
    out = root / "heldout"
    out.mkdir(parents=True, exist_ok=True)
    c = spec.calibrate
    agent, cfg = load_agent(spec.agent)
    run = parse_run(cfg)
    partners = partners_of(spec)
    truths = draw_truths(spec.space, c.draws, c.seed)
    found = []
    for j, truth in enumerate(tqdm(truths, desc="held-out truths", unit="truth", disable=not progress)):
        path = out / f"{j:04d}.parquet"
        episodes = max(c.episodes, max(c.widths)) if j < c.width_draws else c.episodes
        if path.is_file() and len(table := rundir.read_table(path)) >= episodes:
            found.append((truth, table))
            continue
        steps = play_at(agent, spec.agent, truth, episodes, c.seed + j * run.train.num_envs)
        table = episode_features(steps, run.env, partners, "infer.agent")
        rundir.write_table(table, path)
        found.append((truth, table))
    return found


def ranks_and_cover(
    estimator, spec: InferSpec, truth: dict[str, float], x, names: tuple[str, ...], seed: int
) -> tuple[np.ndarray, dict, np.ndarray, dict]:
    """(rank per parameter, {level: covered per parameter}, 95% width as a share of the range,
    the gate at the posterior's medians)."""
    samples = grid_posterior(estimator, spec, x, seed)
    checked = gate(estimator, spec, dict(zip(spec.space, map(float, np.median(samples, 0)))), x, names)
    t = np.array([truth[k] for k in spec.space])
    ranges = np.array([d.high - d.low for d in spec.space.values()])
    covered = {}
    for q in LEVELS:
        lo, hi = interval(samples, q)
        covered[q] = (lo <= t) & (t <= hi)
    lo, hi = interval(samples, 0.95)
    return (samples < t).sum(0), covered, (hi - lo) / ranges, checked


def policy_offset(estimator, seed: int) -> torch.Tensor:
    """(F,) a held-out truth's policy offset of its features (their units), drawn from the
    discrepancy N(0, Delta) where the estimator has one (seeded per truth), else 0: with the
    discrepancy in, a player at the truth is the simulator's play shifted by a policy's offset,
    and that is the model whose calibration is checked."""
    if estimator.discrepancy is None:
        return torch.zeros(len(estimator.x_std))
    delta = estimator.discrepancy.double()
    values, vectors = torch.linalg.eigh(delta)
    factor = vectors * values.clamp(min=0.0).sqrt()  # Delta's square root: it may be singular
    z = torch.randn(len(delta), generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    return (factor @ z).float() * estimator.x_std


def calibrate(spec: InferSpec, root: Path, progress: bool = True, estimator=None) -> dict:
    """SBC and the width curve of the estimator of ``spec.features`` (``estimator``, loaded
    already, or loaded here), into its ``calibration/``: ``calibration.json``, ``ranks.csv``,
    ``widths.csv`` and ``calibration.png``."""
    estimator = estimator if estimator is not None else load_estimator(spec, root)
    truths = heldout(spec, root, progress)
    c = spec.calibrate
    # each truth's posterior drawn at calibrate.samples: its rank lies in 0..samples
    spec = dataclasses.replace(spec, posterior=dataclasses.replace(spec.posterior, samples=c.samples))
    names = columns(spec)  # the agent's config read once, not per truth
    keys = list(spec.space)
    rows, width_rows = [], []
    start = time.perf_counter()
    for j, (truth, table) in enumerate(tqdm(truths, desc="posteriors", unit="truth", disable=not progress)):
        offset = policy_offset(estimator, c.seed + j)
        rank, covered, width, checked = ranks_and_cover(
            estimator, spec, truth, features_matrix(first_episodes(table, c.episodes), names) + offset, names, seed=j
        )
        for k, key in enumerate(keys):
            rows.append(
                {
                    "truth": j,
                    "parameter": key,
                    "true": truth[key],
                    "rank": int(rank[k]),
                    "width": float(width[k]),
                    "distance": checked["distance"],
                    "p_value": checked["p_value"],
                    **{f"covered_{int(q * 100)}": bool(covered[q][k]) for q in LEVELS},
                }
            )
        if j < c.width_draws:
            for n in c.widths:
                x = features_matrix(first_episodes(table, n), names) + offset
                _, cov, w, _ = ranks_and_cover(estimator, spec, truth, x, names, seed=j)
                for k, key in enumerate(keys):
                    width_rows.append(
                        {
                            "truth": j,
                            "episodes": n,
                            "parameter": key,
                            "width": float(w[k]),
                            "covered_95": bool(cov[0.95][k]),
                        }
                    )
    wall = time.perf_counter() - start
    ranks = pd.DataFrame(rows)
    widths = pd.DataFrame(width_rows)
    out = answers_dir(spec, root, "calibration")
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_csv(ranks, out / "ranks.csv")
    if len(widths):
        rundir.write_csv(widths, out / "widths.csv")
    band = float(kstwo.ppf(BAND, len(truths)))
    summary = {
        "truths": len(truths),
        "episodes": c.episodes,
        "samples": c.samples,
        "band": band,
        "parameters": {},
        "widths": {},
        "posterior_s": wall / max(1, len(truths) + c.width_draws * len(c.widths)),
        "discrepancy": spec.discrepancy.form,
        "adjust": spec.discrepancy.adjust,  # the per-target adjustments' scale, as the ledger's summary names it
        # the gate on the model's own play: the share of truths it calls beyond (false alarms)
        "gate": {
            "level": spec.posterior.gate,
            "beyond": float((ranks.drop_duplicates("truth")["p_value"] < spec.posterior.gate).mean()),
            "median_distance": float(ranks.drop_duplicates("truth")["distance"].median()),
        },
    }
    for key, g in ranks.groupby("parameter", sort=False):
        u = np.sort((g["rank"].to_numpy() + 0.5) / (c.samples + 1))
        ecdf_gap = float(np.max(np.abs(np.arange(1, len(u) + 1) / len(u) - u)))
        summary["parameters"][key] = {
            "ecdf_max_gap": ecdf_gap,
            "inside_band": ecdf_gap <= band,
            **{f"coverage_{int(q * 100)}": float(g[f"covered_{int(q * 100)}"].mean()) for q in LEVELS},
            "median_width_95": float(g["width"].median()),
        }
    if len(widths):
        for (key, n), g in widths.groupby(["parameter", "episodes"], sort=False):
            summary["widths"].setdefault(key, {})[str(n)] = {
                "median_width_95": float(g["width"].median()),
                "coverage_95": float(g["covered_95"].mean()),
            }
    rundir.write_json(summary, out / "calibration.json")
    plot_calibration(ranks, widths, summary, spec, out / "calibration.png")
    return summary


def plot_calibration(ranks: pd.DataFrame, widths: pd.DataFrame, summary: dict, spec: InferSpec, path: Path) -> None:
    """Per parameter: the ranks' ECDF minus the diagonal with the 95% band, and (where drawn) the
    median 95% width against the target's episodes."""
    keys = list(spec.space)
    fig, axes = plt.subplots(
        2 if len(widths) else 1, len(keys), figsize=(4 * len(keys), 7 if len(widths) else 3.5), squeeze=False
    )
    band = summary["band"]
    for k, key in enumerate(keys):
        ax = axes[0, k]
        g = ranks[ranks.parameter == key]
        u = np.sort((g["rank"].to_numpy() + 0.5) / (spec.calibrate.samples + 1))
        ecdf = np.arange(1, len(u) + 1) / len(u)
        ax.fill_between([0, 1], [-band, -band], [band, band], color="0.85", label="95% band")
        ax.step(u, ecdf - u, where="post", color="C0")
        ax.axhline(0, color="0.4", lw=0.8)
        p = summary["parameters"][key]
        ax.set_title(
            f"{key}\ncoverage 50/80/95%: {p['coverage_50']:.2f}/{p['coverage_80']:.2f}/{p['coverage_95']:.2f}",
            fontsize=9,
        )
        ax.set_xlabel("normalised rank of the truth")
        if k == 0:
            ax.set_ylabel("ECDF - uniform")
            ax.legend(loc="lower left", fontsize=8)
        if len(widths):
            ax = axes[1, k]
            w = widths[widths.parameter == key].groupby("episodes")["width"].median()
            ax.plot(w.index, w.to_numpy(), "o-")
            ax.set_xscale("log")
            ax.set_ylim(0, 1.05)
            ax.set_xlabel("target episodes")
            if k == 0:
                ax.set_ylabel("median 95% width / prior's range")
    fig.suptitle(
        f"simulation-based calibration: {summary['truths']} held-out truths, {summary['episodes']} episodes each"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
