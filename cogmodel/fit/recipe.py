"""Recipe tuning (``+fit=recipe``, ``fit.objective: return``): an Optuna search over the PPO
recipe (``train.*`` and ``agent.*`` keys, and any ``cog.*`` one) for the greatest mean return
of the sampled policy.

It is tuning, not inference: it reads no target and gives no intervals, and its ``best.json``
holds the best trial's recipe as training overrides, not an answer to what made some behaviour.
It runs on the fit's trial loop, storage and report (cogmodel/fit/worker.py, storage.py,
report.py): each trial trains at its point and reports :func:`mean_return` after each of the
training's evaluations, pruned where it reports badly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import pandas as pd

from cogmodel.fit.spec import FitSpec


@dataclass(frozen=True)
class RecipeTuning(FitSpec):
    """A checked recipe tuning (sweeps/fit/recipe.yaml): every trial trains agent B at its point."""

    objective: ClassVar[str] = "return"

    overrides: list[str]  # of conf/train.yaml, for every trial


def mean_return(episodes: pd.DataFrame) -> float:
    """A trial's report: its sampled policy's mean return (reward per episode) on the fit's boards."""
    return float(episodes["return"].mean())
