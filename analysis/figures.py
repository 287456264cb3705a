"""The figures, drawn with seaborn from the tables of :mod:`analysis.load`.

Every function takes tidy data and returns a matplotlib Figure; :func:`save` writes it as PNG
and PDF. Means and bands are across trained agents, each run one unit
(:func:`analysis.aggregate.across_runs`): within one configuration the
runs are its seeds; a figure given several configurations pools their agents except along the
axis or hue that separates them.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns

from analysis.aggregate import across_runs, bin_column, long_distances, mix_entropy
from cogmodel.config import NOT_TRAINED, PARTNER_POLICIES
from cogmodel.evaluate.records import OBJECTS

FOVEAL_DEG, PARAFOVEAL_DEG = (1.0, 1.5), (1.5, 3.0)  # the model's section 5: its shaded bands
OBJECT_ORDER = ("stag", "plant nearest B", "agent A", "agent B")
DISTANCES = [f"dist_{o}_deg" for o in OBJECTS]  # the step table's gaze-distance columns
# Line style of each reference policy's return (cogmodel.references.REFERENCE_PLAYERS); observer: dash-dot-dot.
REFERENCE_LINES = {"oracle": "--", "blind_stag": ":", "blind_plant": "-.", "observer": (0, (3, 1, 1, 1, 1, 1))}
# Config keys that say nothing about what was trained: left out when finding what a set of runs varies.
NOT_SWEPT = ("run", "seed", *NOT_TRAINED)

sns.set_theme(context="paper", style="whitegrid")


def save(fig: plt.Figure, out: Path, name: str) -> list[Path]:
    """``fig`` as ``out/name.png`` (150 dpi) and ``out/name.pdf``; closes it."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.png", out / f"{name}.pdf"]
    for p in paths:
        fig.savefig(p, dpi=150, bbox_inches="tight")
    plt.close(fig)
    return paths


def swept(df: pd.DataFrame) -> list[str]:
    """Config columns (``cog.*``, ``env.*``, ``agent.*``, ``train.*``) whose value differs across runs."""
    cols = [c for c in df.columns if c.split(".")[0] in ("cog", "env", "agent", "train") and c not in NOT_SWEPT]
    per_run = df.drop_duplicates("run")
    return [c for c in cols if per_run[c].astype(str).nunique() > 1]


def _band(ax, data: pd.DataFrame, x: str, label: str, colour, **line) -> None:
    ax.plot(data[x], data["mean"], color=colour, label=label, **line)
    if data["ci_low"].notna().any():
        ax.fill_between(data[x], data["ci_low"], data["ci_high"], color=colour, alpha=0.2, linewidth=0)


def _eye_bands(ax) -> None:
    ax.axhspan(*FOVEAL_DEG, color="0.85", zorder=0, label="foveal (1-1.5 deg)")
    ax.axhspan(*PARAFOVEAL_DEG, color="0.93", zorder=0, label="parafoveal (1.5-3 deg)")


def policy_order(policies) -> list[str]:
    """A's policies as the panels show them: plant, stag, then the others in the order of
    :data:`cogmodel.config.PARTNER_POLICIES` (any other name last, sorted)."""
    order = ["plant", "stag", *(p for p in PARTNER_POLICIES if p not in ("plant", "stag"))]
    present = set(policies)
    return [p for p in order if p in present] + sorted(present - set(order))


PANELS_PER_ROW = 3  # A's policies per row of panels: six policies wrap into two rows


def _panel_grid(groups: int, panels: int, width: float, height: float, **kwargs) -> tuple[plt.Figure, list[list]]:
    """A figure of ``panels`` panels for each of ``groups`` groups, at most :data:`PANELS_PER_ROW`
    to a row (each group's panels on rows of their own), and each group's axes in order; the
    grid's unused axes are hidden."""
    cols = min(PANELS_PER_ROW, panels)
    per_group = -(-panels // cols)
    fig, axes = plt.subplots(
        groups * per_group, cols, figsize=(width * cols, height * groups * per_group), squeeze=False, **kwargs
    )
    out = []
    for g in range(groups):
        flat = list(axes[g * per_group : (g + 1) * per_group].flat)
        for ax in flat[panels:]:
            ax.set_visible(False)
        out.append(flat[:panels])
    return fig, out


def _distance_panels(dist: pd.DataFrame, x: str, xlabel: str, title: str, rows: str | None = None) -> plt.Figure:
    """Gaze distance to each object against ``x``, one panel per A's policy (:func:`policy_order`);
    with ``rows`` (a column), a row of panels per value of it, each value's units apart."""
    policies = policy_order(dist.partner_policy)
    groups = [None] if rows is None else list(dict.fromkeys(dist[rows]))
    fig, axes = _panel_grid(len(groups), len(policies), 5.2, 4, sharey=True)
    palette = dict(zip(OBJECT_ORDER, sns.color_palette("deep", len(OBJECT_ORDER))))
    by = ["partner_policy", "object", x] + ([] if rows is None else [rows])
    stats = across_runs(dist, by, "distance_deg")
    letters = iter("abcdefghijklmnopqrstuvwxyz")
    for line, group in zip(axes, groups):
        part_group = stats if group is None else stats[stats[rows] == group]
        for ax, policy in zip(line, policies):
            _eye_bands(ax)
            for obj in OBJECT_ORDER:
                part = part_group[(part_group.partner_policy == policy) & (part_group.object == obj)].sort_values(x)
                if len(part):
                    _band(ax, part, x, obj, palette[obj], marker="o", markersize=3)
            who = "" if group is None else f"{group}: "
            ax.set(
                title=f"({next(letters)}) {who}A follows the {policy} policy",
                xlabel=xlabel,
                ylabel="gaze distance (deg)",
            )
    axes[0][min(PANELS_PER_ROW, len(policies)) - 1].legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
    fig.suptitle(title)
    return fig


def _figure2(steps: pd.DataFrame, column: str, bins: int, label: str, title: str, rows: str | None = None):
    """Figure 2's panels against ``column`` (binned), the steps without it left out."""
    cols = ["run", "partner_policy", column, *DISTANCES] + ([] if rows is None else [rows])
    dist = long_distances(bin_column(steps[cols].dropna(subset=[column]), column, bins))
    return _distance_panels(dist, f"{column}_bin", label, title, rows)


def figure2_entropy(steps: pd.DataFrame, bins: int = 8) -> plt.Figure:
    """The paper's Figure 2, reading (a): distance from the gaze to the stag, the plant nearest B, A and
    B against the intent head's entropy at that step (binned), across seeds. Steps without an
    intent head's reading (a person's, an agent's without the column) are left out."""
    return _figure2(
        steps,
        "intent_entropy",
        bins,
        "intent head entropy (nats, binned)",
        "Where agent B looks as its uncertainty about A changes (within episodes)",
    )


def has_reading(steps: pd.DataFrame, column: str) -> bool:
    """Whether any step holds ``column`` (a person's records have no ``intent_entropy``, an
    evaluation made before the ideal observer no ``ideal_entropy``)."""
    return column in steps.columns and bool(steps[column].notna().any())


def figure2_ideal(steps: pd.DataFrame, bins: int = 8, rows: str | None = None) -> plt.Figure:
    """Figure 2 against the ideal observer's entropy over A's policy given A's moves so far in the
    episode (``ideal_entropy``, nats, binned over one range for all): the same reading for agents
    and people, who have no intent head. ``rows`` (a column, such as agents or people) gives a
    row of panels per value, each value's units (``run``) apart. Steps without it are left out."""
    return _figure2(
        steps,
        "ideal_entropy",
        bins,
        "ideal observer's entropy over A's policy (nats, binned)",
        "Where B looks as what A's moves have told about A changes (within episodes)",
        rows,
    )


def figure2_mix(steps: pd.DataFrame) -> plt.Figure:
    """The paper's Figure 2, reading (b): the same distances against the entropy of A's mix that each
    agent was trained and evaluated at (one point per configuration), across seeds."""
    mix = [c for c in steps.columns if c.startswith("env.partner_mix.")]
    cols = ["run", "partner_policy", *DISTANCES, *mix]
    data = steps[cols].assign(mix_entropy=mix_entropy(steps[cols]).round(4))
    return _distance_panels(
        long_distances(data.drop(columns=mix)),
        "mix_entropy",
        "entropy of A's policy mix (nats)",
        "Where agent B looks as its uncertainty about A changes (across configurations)",
    )


def _label(row: pd.Series, keys: list[str]) -> str:
    return ", ".join(f"{k.split('.')[-1]}={row[k]}" for k in keys) or "default"


def learning_curves(metrics: pd.DataFrame, runs: pd.DataFrame, points: int = 200) -> plt.Figure:
    """Appendix B: the 100-episode mean return against env steps, mean and 95% CI across seeds
    per configuration, with the reference policies' returns as lines."""
    keys = swept(runs)
    labels = runs.set_index("run").apply(lambda r: _label(r, keys), axis=1).rename("config")
    data = metrics[["run", "seed", "env_steps", "return_100"]].join(labels, on="run")
    edges = np.linspace(0, data.env_steps.max(), points + 1)
    data = bin_column(data, "env_steps", edges, "steps")
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for colour, (config, part) in zip(sns.color_palette("deep"), data.groupby("config")):
        n = part.run.nunique()
        _band(ax, across_runs(part, ["steps"], "return_100"), "steps", f"{config} ({n} seed{'s' * (n > 1)})", colour)
    for name, style in REFERENCE_LINES.items():
        col = f"references.{name}.mean_return"
        if col in runs:
            ax.axhline(runs[col].mean(), color="0.3", linestyle=style, linewidth=1, label=name)
    ax.set(
        xlabel="environment steps", ylabel="mean return of the last 100 episodes", title="Learning curves of agent B"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
    return fig


def outcomes_by_parameter(episodes: pd.DataFrame, parameter: str | None) -> plt.Figure:
    """Outcome rates and mean return against ``parameter`` (a swept config column), across seeds;
    with no parameter, one configuration's rates and return."""
    x = parameter or "configuration"
    data = episodes.assign(**{"configuration": "default"} if parameter is None else {})
    outcomes = sorted(set(data.outcome))
    data = data.assign(**{o: (data.outcome == o).astype(float) for o in outcomes})
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    numeric = parameter is not None and pd.api.types.is_numeric_dtype(data[x])
    categories = sorted(data[x].astype(str).unique())
    for k, (colour, o) in enumerate(zip(sns.color_palette("deep"), outcomes)):
        s = across_runs(data, [x], o)
        if numeric:
            _band(left, s.sort_values(x), x, o.replace("_", " "), colour, marker="o")
        else:  # side by side at each configuration, so the outcomes do not hide each other
            at = np.array([categories.index(str(v)) for v in s[x]]) + (k - (len(outcomes) - 1) / 2) * 0.12
            left.errorbar(
                at,
                s["mean"],
                yerr=[s["mean"] - s.ci_low, s.ci_high - s["mean"]],
                fmt="o",
                color=colour,
                label=o.replace("_", " "),
                capsize=3,
            )
    if not numeric:
        left.set_xticks(range(len(categories)), categories)
        left.set_xlim(-0.5, len(categories) - 0.5)
    left.set(xlabel=x, ylabel="rate per episode", title="Episode outcomes", ylim=(-0.02, 1.02))
    left.legend(frameon=False)
    s = across_runs(data, [x], "return")
    if numeric:
        _band(right, s.sort_values(x), x, "return", sns.color_palette("deep")[0], marker="o")
    else:
        right.errorbar(
            s[x].astype(str), s["mean"], yerr=[s["mean"] - s.ci_low, s.ci_high - s["mean"]], fmt="o", capsize=3
        )
    right.set(xlabel=x, ylabel="mean episode return", title="Return")
    fig.suptitle(f"Outcomes and return by {x} (mean and 95% CI across seeds)")
    fig.tight_layout()
    return fig


def gaze_heatmap(
    steps: pd.DataFrame, width_deg: float, height_deg: float, cells: tuple[int, int], rows: str | None = None
) -> plt.Figure:
    """Where the gaze lands on the board (fraction of steps per 0.1 deg square), per A's policy,
    with the grid's cell borders; x right and y down from the image centre. With ``rows`` (a
    column, such as agents or people) a row of panels per value of it."""
    policies = policy_order(steps.partner_policy)
    groups = [None] if rows is None else list(dict.fromkeys(steps[rows]))
    fig, axes = _panel_grid(len(groups), len(policies), 5.2, 4.3, layout="constrained")
    xe = np.arange(-width_deg / 2, width_deg / 2 + 1e-9, 0.1)
    ye = np.arange(-height_deg / 2, height_deg / 2 + 1e-9, 0.1)
    for line, group in zip(axes, groups):
        for ax, policy in zip(line, policies):
            part = steps[(steps.partner_policy == policy) & ((steps[rows] == group) if rows else True)]
            h, _, _ = np.histogram2d(part.gaze_y_deg, part.gaze_x_deg, bins=[ye, xe])
            mesh = ax.pcolormesh(xe, ye, h / max(len(part), 1), cmap="magma", shading="flat")
            for v in np.linspace(-width_deg / 2, width_deg / 2, cells[1] + 1):
                ax.axvline(v, color="white", linewidth=0.5, alpha=0.6)
            for v in np.linspace(-height_deg / 2, height_deg / 2, cells[0] + 1):
                ax.axhline(v, color="white", linewidth=0.5, alpha=0.6)
            who = "" if group is None else f"{group}: "
            ax.set(
                title=f"{who}A follows the {policy} policy",
                xlabel="gaze x (deg)",
                ylabel="gaze y (deg)",
                aspect="equal",
            )
            ax.invert_yaxis()
            fig.colorbar(mesh, ax=ax, label="fraction of steps", shrink=0.8)
    fig.suptitle("Gaze landing points over the board")
    return fig
