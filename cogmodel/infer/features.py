"""An episode's features: documented summaries of what B's eyes and moves did in it, one row per
episode, read from per-step records in the evaluation's schema (docs/evaluation.md, "Target
schema"), so an agent's evaluation and a person's session give the same features.

They are behaviour only. The return and the rewards are left out: they hold the gaze cost the
engine computes from ``fixation_ms`` and the saccade law, not what the player did (a person's
rewards hold the config's values, whatever the person's eyes are).

Groups (:data:`FEATURE_GROUPS`; ``infer.features`` chooses among them, ``partner`` is always read):

- ``partner``: A's policy in the episode, one-hot over the agent's policies (the context every
  other feature is read in);
- ``outcome``: how the episode ended, one-hot over the outcomes, and its length (steps);
- ``saccades``: the share of steps with a saccade, the mean saccade amplitude (deg) over them,
  and whether the first step made one;
- ``landing``: the root mean square, per axis and over the episode's saccades, of the offset
  (deg) of each landing point from the centre of the cell it lies in, divided by that
  saccade's amplitude (deg). The offset is what an eye tracker sees of ocular motor noise
  without knowing the aim (for B, the aimed cell's centre: the offset is then its landing noise
  while it stays within the aimed cell, which is ``rho_ocular`` times the amplitude, per axis);
- ``gaze``: the mean distance (deg) from the gaze to the stag, the plant nearest B, A and B over
  the episode, and at its first step.

Each one-hot of the feature vector leaves out its last category, which the others imply.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cogmodel.config import EnvConfig
from cogmodel.env.engine import OUTCOMES
from cogmodel.evaluate.records import OBJECTS
from cogmodel.infer.target import STEP_COLUMNS
from cogmodel.schema import ConfigError

ENDINGS = tuple(o for o in OUTCOMES if o != "running")
# One-hots leave out their last category (it is 1 minus the others), so no feature is a sum of others.
FEATURE_GROUPS = {
    "outcome": (*(f"outcome_{o}" for o in ENDINGS[:-1]), "length"),
    "saccades": ("saccade_rate", "amplitude_deg", "first_saccade"),
    "landing": ("landing_rms_per_deg",),
    "gaze": (*(f"mean_dist_{o}_deg" for o in OBJECTS), *(f"first_dist_{o}_deg" for o in OBJECTS)),
}
NEEDED = (*STEP_COLUMNS, "gaze_x_deg", "gaze_y_deg")
EPISODE_KEYS = ("run", "game", "episode")  # those of them a table has name one episode


def check_groups(groups: list, key: str) -> tuple[str, ...]:
    """``infer.features``: a non-empty list of distinct names among :data:`FEATURE_GROUPS`."""
    if (
        not isinstance(groups, (list, tuple))
        or not groups
        or len(set(map(str, groups))) != len(groups)
        or any(g not in FEATURE_GROUPS for g in groups)
    ):
        raise ConfigError(
            f"config key '{key}' = {groups!r} is invalid: allowed a non-empty list of distinct feature "
            f"groups among {list(FEATURE_GROUPS)}"
        )
    return tuple(groups)


def feature_names(groups: tuple[str, ...], partners: tuple[str, ...]) -> tuple[str, ...]:
    """The columns of the feature vector: A's policy one-hot (but the last policy), then each
    group's, in ``groups`` order."""
    return (*(f"partner_{p}" for p in partners[:-1]), *(c for g in groups for c in FEATURE_GROUPS[g]))


def landing_offset_deg(gaze_deg: np.ndarray, env: EnvConfig) -> np.ndarray:
    """(n, 2) the offset (deg, x right, y down) of each gaze point (n, 2; deg from the image
    centre) from the centre of the board cell it lies in (the nearest one, for a point off the board)."""
    cell_deg = env.cell_px / env.px_per_deg
    cells = np.array([env.width, env.height], dtype=np.float64)
    u = gaze_deg / cell_deg + cells / 2  # in cells from the image's top-left corner
    centre = np.clip(np.floor(u), 0, cells - 1) + 0.5
    return (u - centre) * cell_deg


def episode_features(steps: pd.DataFrame, env: EnvConfig, partners: tuple[str, ...], key: str) -> pd.DataFrame:
    """One row per episode of per-step records ``steps``: its keys (those of ``run``, ``game``,
    ``episode`` the table has) and every feature of :data:`FEATURE_GROUPS` and A's policy one-hot over
    ``partners``. Refused, naming ``key``: a table lacking a needed column, and one whose A plays
    a policy outside ``partners``."""
    missing = [c for c in NEEDED if c not in steps.columns]
    if missing:
        raise ConfigError(
            f"config key '{key}' is invalid: its per-step records lack columns {missing}; allowed "
            f"records with {list(NEEDED)} (docs/evaluation.md#target-schema)"
        )
    foreign = sorted(set(steps["partner_policy"].astype(str)) - set(partners))
    if foreign:
        raise ConfigError(
            f"config key '{key}' is invalid: A plays {foreign} in its records; allowed A's policies of "
            f"the agent's mix {list(partners)}"
        )
    keys = [k for k in EPISODE_KEYS if k in steps.columns]
    steps = steps.sort_values([*keys, "step"], ignore_index=True)
    saccade = steps["saccade"].to_numpy(bool)
    amplitude = steps["saccade_amplitude_deg"].to_numpy(np.float64)
    offset = landing_offset_deg(steps[["gaze_x_deg", "gaze_y_deg"]].to_numpy(np.float64), env)
    # Per axis: (offset / amplitude)^2 summed over both axes, halved; only where the eye moved.
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.where(saccade & (amplitude > 0), (offset**2).sum(1) / (2 * amplitude**2), np.nan)
    per_step = pd.DataFrame(
        {
            **{k: steps[k] for k in keys},
            "step": steps["step"],
            "saccade": saccade.astype(np.float64),
            "amplitude": np.where(saccade, amplitude, np.nan),
            "landing_sq": sq,
            **{f"dist_{o}": steps[f"dist_{o}_deg"].to_numpy(np.float64) for o in OBJECTS},
        }
    )
    grouped = per_step.groupby(keys, sort=True)
    first = grouped.first()  # the rows are sorted by step: an episode's first step
    last = steps.groupby(keys, sort=True).last()
    out = pd.DataFrame(index=first.index)
    policy = last["partner_policy"].astype(str)
    for p in partners:
        out[f"partner_{p}"] = (policy == p).astype(np.float64)
    outcome = last["outcome"].astype(str)
    for o in ENDINGS:
        out[f"outcome_{o}"] = (outcome == o).astype(np.float64)
    out["length"] = grouped["step"].size().astype(np.float64)
    out["saccade_rate"] = grouped["saccade"].mean()
    out["amplitude_deg"] = grouped["amplitude"].mean().fillna(0.0)  # no saccade: 0
    out["first_saccade"] = first["saccade"]
    out["landing_rms_per_deg"] = np.sqrt(grouped["landing_sq"].mean()).fillna(0.0)
    for o in OBJECTS:
        out[f"mean_dist_{o}_deg"] = grouped[f"dist_{o}"].mean()
        out[f"first_dist_{o}_deg"] = first[f"dist_{o}"]
    return out.reset_index()
