"""The atlas: what B's eyes do, and what looking is worth, across a grid of cognitive parameters.

A cell of the atlas is one setting of the swept config keys other than ``agent.gaze`` and the
seed. Each cell is trained with the learned gaze and with the gaze pinned at the centre
(``agent.gaze=centre``), at the same seeds, and at each cell:

- ``return``: the mean evaluation return of the learned gaze;
- ``value_of_looking``: the learned gaze's return minus the pinned gaze's, per seed, then
  averaged (what moving the eyes earns once the gaze costs are paid);
- ``saccades``: saccades per episode of the learned gaze;
- ``intent_accuracy_3``: the share of evaluation episodes whose intent head names A's policy
  at step 3 (0-based, the fourth step);
- ``on_<object>_<phase>``: the share of steps the gaze lands on A, the stag or B itself in the
  early, middle and late third of each episode.

Every figure is a mean over the cell's seeds (each trained agent one unit), with the default
config's point marked.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns

from cogmodel.config import PARTNER_POLICIES, load_config

GAZE = "agent.gaze"
PHASES = ("early", "middle", "late")  # thirds of each episode's steps
LOOKED_AT = ("a", "stag", "b")  # the step table's on_<object> columns the atlas reads
INTENT_STEP = 3
SHARES = tuple(f"on_{o}_{p}" for o in LOOKED_AT for p in PHASES)  # the gaze's share on each object by phase
MEASURES = ("return", "value_of_looking", "saccades", "intent_accuracy_3", *SHARES)
TITLES = {
    "return": "return (learned gaze)",
    "value_of_looking": "value of looking (learned - pinned)",
    "saccades": "saccades per episode",
    "intent_accuracy_3": f"intent accuracy at step {INTENT_STEP}",
    **{f"on_{o}_{p}": f"gaze on {dict(a='A', stag='the stag', b='B')[o]}, {p}" for o in LOOKED_AT for p in PHASES},
}


def is_atlas(table: pd.DataFrame) -> bool:
    """Whether a run table holds both gaze modes, the atlas's pairing."""
    return GAZE in table.columns and {"learned", "centre"} <= set(table[GAZE].astype(str))


def per_run(steps: pd.DataFrame, episodes: pd.DataFrame) -> pd.DataFrame:
    """One row per run: its mean return and saccades per episode, its intent accuracy at step
    :data:`INTENT_STEP` (NaN without an intent head) and its gaze shares by phase."""
    by_run = episodes.groupby("run")[["return", "saccades"]].mean()
    length = episodes.set_index(["run", "game", "episode"])["length"]  # episode counts within a game
    steps = steps.join(length, on=["run", "game", "episode"])
    phase = np.minimum((3 * steps["step"] // steps["length"]).astype(int), 2)
    shares = (
        steps.assign(phase=np.asarray(PHASES)[phase])
        .groupby(["run", "phase"])[[f"on_{o}" for o in LOOKED_AT]]
        .mean()
        .unstack("phase")
    )
    shares.columns = [f"{column}_{p}" for column, p in shares.columns]
    # A phase no step of a run falls in (every episode shorter than 3 steps) is NaN, not absent.
    out = by_run.join(shares.reindex(columns=list(SHARES)))
    intent = [f"intent_p_{p}" for p in PARTNER_POLICIES if f"intent_p_{p}" in steps.columns]
    at = steps[steps["step"] == INTENT_STEP]
    if intent and at[intent].notna().all(axis=None):
        named = np.asarray([c.removeprefix("intent_p_") for c in intent])[at[intent].to_numpy().argmax(1)]
        out = out.join(
            (at.assign(hit=named == at["partner_policy"].to_numpy()).groupby("run")["hit"].mean()).rename(
                "intent_accuracy_3"
            )
        )
    else:
        out["intent_accuracy_3"] = np.nan
    return out.reset_index()


def cells(table: pd.DataFrame, measures: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    """One row per cell (``axes``' values): the mean over seeds of each of :data:`MEASURES` with
    the learned gaze (``<measure>``), its s.d. across seeds (``<measure>_sd``) and the seeds
    (``seeds``). The value of looking pairs each learned run with the pinned run of its cell
    and seed; a learned run without its pair leaves it NaN."""
    runs = table[["run", "seed", GAZE, *axes]].merge(measures, on="run")
    learned = runs[runs[GAZE] == "learned"].drop(columns=GAZE)
    pinned = runs[runs[GAZE] == "centre"][[*axes, "seed", "return"]].rename(columns={"return": "pinned_return"})
    learned = learned.merge(pinned, on=[*axes, "seed"], how="left")
    learned["value_of_looking"] = learned["return"] - learned["pinned_return"]
    grouped = learned.groupby(axes, dropna=False)
    out = grouped[list(MEASURES)].mean()
    out = out.join(grouped[list(MEASURES)].std().add_suffix("_sd")).join(grouped["seed"].nunique().rename("seeds"))
    return out.reset_index()


def default_point(table: pd.DataFrame, axes: list[str]) -> dict[str, object] | None:
    """The default config's value of each of ``axes`` (``cog.rho_smear``, ...), the paper's
    point, where every other ``cog`` key of the runs in ``table`` is at its default too (None
    otherwise: an atlas at ``cog.acuity=eccentricity`` has no paper's point)."""
    cog = load_config().cog
    others = [c for c in table.columns if c.startswith("cog.") and c not in axes]
    if any((table[c] != cog[c.removeprefix("cog.")]).any() for c in others):
        return None
    return {a: cog[a.removeprefix("cog.")] for a in axes} if all(a.startswith("cog.") for a in axes) else None


def heatmaps(
    grid: pd.DataFrame, axes: list[str], measures: tuple[str, ...], point: dict[str, object] | None = None
) -> plt.Figure:
    """A heat-map of each of ``measures`` over the cells ``grid`` (from :func:`cells`): the first
    of ``axes`` across, the second (if any) down, the cell at ``point`` (:func:`default_point`)
    outlined."""
    x, y = axes[0], axes[1] if len(axes) > 1 else None
    cols = min(3, len(measures))
    rows = -(-len(measures) // cols)
    fig, panels = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    data = grid.assign(_row=grid[y] if y else "")
    for ax, m in zip(panels.flat, measures):
        wide = data.pivot_table(index="_row", columns=x, values=m, aggfunc="mean", dropna=False)
        centred = m == "value_of_looking"
        sns.heatmap(
            wide,
            ax=ax,
            annot=True,
            fmt=".2f",
            cmap="RdBu" if centred else "viridis",
            center=0.0 if centred else None,
            cbar=False,
        )
        cols_, rows_ = list(wide.columns), list(wide.index)
        if point is not None and point[x] in cols_ and (y is None or point[y] in rows_):
            j, i = cols_.index(point[x]), rows_.index(point[y]) if y else 0
            ax.add_patch(plt.Rectangle((j, i), 1, 1, fill=False, edgecolor="black", linewidth=2.5))
        ax.set(title=TITLES[m], xlabel=x, ylabel=y or "")
    for ax in list(panels.flat)[len(measures) :]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig
