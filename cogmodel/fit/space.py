"""A trained fit's search space: which keys a search may name, and the check, before any
training, that every point the space can draw (its :class:`cogmodel.infer.box.Dimension` each)
passes config.py's checks.
"""

from __future__ import annotations

import fnmatch
import functools
import itertools
import math
from collections.abc import Callable
from typing import Any

from omegaconf import DictConfig, OmegaConf

from cogmodel.config import parse, parse_run
from cogmodel.infer.box import Dimension
from cogmodel.schema import ConfigError

Compose = Callable[[list[str]], DictConfig]  # overrides -> a composed conf/train.yaml
# Keys that change how a run is carried out or measured but not what it learns, each with why:
# searching them would only fit evaluation noise or speed (patterns as fnmatch reads them).
NOT_LEARNED = {
    "seed": "it draws the games and the initial weights, so searching it fits luck; set it in fit.overrides",
    "train.threads": "CPU threads change the speed of a run, not what it learns",
    "train.device": "the torch device changes the speed of a run and its random draws, not what it learns",
    "train.progress": "it only shows a progress bar",
    "train.tensorboard": "it only writes TensorBoard scalars beside the run's tables",
    "train.resume": "a resumed run ends with the same weights as an uninterrupted one",
    "train.checkpoint_every": "a resumed run ends with the same weights as an uninterrupted one",
    "train.eval_*": "the in-training evaluation measures the agent, it does not train it",
}
GRID_CHECKS = 4096  # most points of a space checked as a full grid of every key's check points


def at_point(overrides: list[str], params: dict[str, Any]) -> list[str]:
    """The training overrides of one point of a search space: the fit's, then ``key=value`` each."""
    return [*overrides, *(f"{k}={v!r}" for k, v in params.items())]


def not_learned(key: str) -> str | None:
    """Why ``key`` may not be searched, or None if it may."""
    return next((why for pattern, why in NOT_LEARNED.items() if fnmatch.fnmatchcase(key, pattern)), None)


def kind_of(run: Any, base: DictConfig, section: str, name: str) -> type:
    """bool, int, float or str: the type config.py parses a key to (the composed value's type for a
    key config.py names otherwise)."""
    value = getattr(getattr(run, section), name, base[section][name])
    return next((t for t in (bool, int, float, str) if isinstance(value, t)), object)


def check_space(space: dict[str, Dimension], overrides: list[str], base: DictConfig, compose: Compose) -> None:
    """Raise ConfigError unless every point the space can draw passes config.py's checks.

    Every combination of the keys' check points (:meth:`Dimension.check_points`) is checked,
    which covers every point: config.py's limits on a number are bounds, met by a whole range
    once met at its ends, and its rules on divisors (cog.scale_factor) are
    checked at every value of a narrow integer range. A space of more than ``GRID_CHECKS``
    combinations is checked one key at a time, each key's points with the other keys at their
    lows and then at their highs, which can miss a refused mix of several keys' extremes. The
    two extreme corners are also composed by Hydra, as a trial is, so the override strings
    themselves are checked."""
    keys = list(space)
    points = [space[k].check_points() for k in keys]
    if math.prod(len(p) for p in points) <= GRID_CHECKS:
        grid = itertools.product(*points)
    else:
        corners = [tuple(p[0] for p in points), tuple(p[-1] for p in points)]
        grid = (c[:i] + (v,) + c[i + 1 :] for c in corners for i, p in enumerate(points) for v in p)
    # A plain copy updated in place, point by point: parse_run reads plain mappings as well, and
    # OmegaConf's own update and conversion cost about 1 ms a point, most of a large grid's time.
    scratch = OmegaConf.to_container(base, resolve=True)
    games: dict[str, tuple] = {}  # the game and eyes parsed once per distinct env and cog: most spaces keep them
    for values in grid:
        for k, v in zip(keys, values):
            *path, name = k.split(".")
            functools.reduce(dict.__getitem__, path, scratch)[name] = v
        try:
            game = repr((scratch["env"], scratch["cog"]))
            if game not in games:
                games[game] = parse(scratch)
            parse_run(scratch, games[game])
        except ConfigError as error:
            raise ConfigError(
                f"config key 'fit.space' can draw {dict(zip(keys, values))}, which is refused: {error}"
            ) from None
    for corner in (0, -1):
        parse_run(compose(at_point(overrides, {k: p[corner] for k, p in zip(keys, points)})))
