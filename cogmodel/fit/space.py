"""A fit's search space: each key's range or list of choices (:class:`Dimension`), read from
``fit.space`` and checked, before any training, so that every point it can draw passes
config.py's checks.
"""

from __future__ import annotations

import fnmatch
import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf

from cogmodel.config import parse, parse_run
from cogmodel.schema import ConfigError

Compose = Callable[[list[str]], DictConfig]  # overrides -> a composed conf/train.yaml
SECTIONS = ("cog", "train", "agent")  # config sections a search space may name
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
INT_CHECKS = 1024  # most values of an integer range: each is checked (divisibility rules); a wider one needs a step
GRID_CHECKS = 4096  # most points of a space checked as a full grid of every key's check points
KIND_NAMES = {bool: "true or false", int: "integers", float: "numbers", str: "strings"}  # what a search can draw


def at_point(overrides: list[str], params: dict[str, Any]) -> list[str]:
    """The training overrides of one point of a search space: the fit's, then ``key=value`` each."""
    return [*overrides, *(f"{k}={v!r}" for k, v in params.items())]


@dataclass(frozen=True)
class Dimension:
    """One key of a search space: the range [low, high], drawn as integers for an integer key and
    on a log scale if ``log``, or (``choices`` not None) one of a list of values; for choices
    ``low`` and ``high`` are their least and greatest where they are numbers (else None)."""

    low: Any
    high: Any
    log: bool
    integer: bool
    choices: tuple | None = None
    step: int = 1  # of an integer range: drawn from low, low + step, ... <= high

    def suggest(self, trial: optuna.Trial, key: str) -> Any:
        if self.choices is not None:
            return trial.suggest_categorical(key, list(self.choices))
        if self.integer:
            return trial.suggest_int(key, self.low, self.high, log=self.log, step=self.step)
        return trial.suggest_float(key, self.low, self.high, log=self.log)

    def check_points(self) -> tuple:
        """The values the space's checks try: every choice, every value of an integer range (at
        most ``INT_CHECKS``, :func:`dimension` refuses more), both ends of a number range."""
        if self.choices is not None:
            return self.choices
        if self.integer:
            return tuple(range(self.low, self.high + 1, self.step))
        return self.low, self.high


def not_learned(key: str) -> str | None:
    """Why ``key`` may not be searched, or None if it may."""
    return next((why for pattern, why in NOT_LEARNED.items() if fnmatch.fnmatchcase(key, pattern)), None)


def kind_of(run: Any, base: DictConfig, section: str, name: str) -> type:
    """bool, int, float or str: the type config.py parses a key to (the composed value's type for a
    key config.py names otherwise)."""
    value = getattr(getattr(run, section), name, base[section][name])
    return next((t for t in (bool, int, float, str) if isinstance(value, t)), object)


def is_kind(value: Any, kind: type) -> bool:
    """``value`` is a ``kind`` value as config.py reads one (a number key also takes an integer)."""
    if isinstance(value, bool):
        return kind is bool
    if kind is float:
        return isinstance(value, (int, float)) and math.isfinite(value)
    return isinstance(value, kind)


def dimension(key: str, dim: Any, kind: type) -> Dimension:
    """The checked search-space entry ``fit.space.<key>`` of a key parsed to ``kind``."""
    if kind not in KIND_NAMES:
        raise ConfigError(
            f"config key 'fit.space' names '{key}', which holds neither a number, true or false nor a "
            f"string: a search draws only those"
        )
    if isinstance(dim, dict) and set(dim) == {"choices"}:
        choices = dim["choices"]
        if not isinstance(choices, list) or not choices or not all(is_kind(c, kind) for c in choices):
            raise ConfigError(
                f"config key 'fit.space.{key}.choices' = {choices!r} is invalid: allowed a non-empty "
                f"list of {KIND_NAMES[kind]} ({key}'s type)"
            )
        if len(set(choices)) < len(choices):
            raise ConfigError(f"config key 'fit.space.{key}.choices' = {choices!r} is invalid: allowed distinct values")
        numbers = kind in (int, float)
        return Dimension(
            min(choices) if numbers else None, max(choices) if numbers else None, False, kind is int, tuple(choices)
        )
    if not isinstance(dim, dict) or set(dim) - {"low", "high", "log", "step"} or not {"low", "high"} <= set(dim):
        raise ConfigError(
            f"config key 'fit.space.{key}' = {dim!r} is invalid: allowed {{low, high, log}} "
            f"(an integer key also step) or {{choices: [...]}}"
        )
    if kind not in (int, float):
        raise ConfigError(
            f"config key 'fit.space.{key}' = {dim!r} is invalid: {key} takes "
            f"{KIND_NAMES[kind]}, so allowed {{choices: [...]}}"
        )
    low, high, log = dim["low"], dim["high"], dim.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"config key 'fit.space.{key}.log' = {log!r} is invalid: allowed true or false")
    if not all(is_kind(v, float) for v in (low, high)) or low >= high:
        raise ConfigError(f"config key 'fit.space.{key}' = {dim!r} is invalid: allowed finite numbers low < high")
    if kind is int and not all(isinstance(v, int) for v in (low, high)):
        raise ConfigError(
            f"config key 'fit.space.{key}' = {dim!r} is invalid: {key} is an integer key, so allowed "
            f"integers low < high (drawn as integers)"
        )
    if log and low <= 0:
        raise ConfigError(f"config key 'fit.space.{key}.low' = {low!r} is invalid: a log scale needs low > 0")
    if kind is int:
        step = dim.get("step", 1)
        if not is_kind(step, int) or step < 1 or log and step != 1:
            raise ConfigError(
                f"config key 'fit.space.{key}.step' = {step!r} is invalid: allowed an integer >= 1 (1 on a log scale)"
            )
        values = (high - low) // step + 1
        if values > INT_CHECKS:
            raise ConfigError(
                f"config key 'fit.space.{key}' = {dim!r} is invalid: it draws {values} integers, and "
                f"each is checked before any training; allowed at most {INT_CHECKS} (give a step of "
                f"at least {-(-(high - low) // (INT_CHECKS - 1))}, or choices)"
            )
        return Dimension(low, high, log, True, step=step)
    if "step" in dim:
        raise ConfigError(
            f"config key 'fit.space.{key}.step' = {dim['step']!r} is invalid: {key} is a number key, "
            f"drawn from the whole range; allowed only for integer keys"
        )
    return Dimension(float(low), float(high), log, False)


def flat_keys(mapping: Any, key: str, leaf: Callable[[Any], bool]) -> dict[str, Any]:
    """``fit.space`` or ``fit.truth`` as ``{"<section>.<key>": value}``: the files and the command
    line may nest it (``cog: {rho_ocular: ...}``, so ``fit.space.cog.rho_ocular.low=0.2``
    overrides one bound) or name ``cog.rho_ocular`` in one key; ``leaf`` tells a value from a
    section."""
    if not isinstance(mapping, dict):
        raise ConfigError(
            f"config key '{key}' = {mapping!r} is invalid: allowed a mapping of <section>.<key> "
            f"(sections {list(SECTIONS)})"
        )
    flat: dict[str, Any] = {}
    for name, value in mapping.items():
        name = str(name)
        if "." not in name and isinstance(value, dict) and not leaf(value):
            for inner, v in flat_keys(value, f"{key}.{name}", leaf).items():
                flat[f"{name}.{inner}"] = v
        elif name in flat:
            raise ConfigError(f"config key '{key}' names '{name}' twice (nested and dotted); allowed once")
        else:
            flat[name] = value
    return flat


def dim_leaf(value: Any) -> bool:
    return isinstance(value, dict) and bool(set(value) & {"low", "high", "log", "step", "choices"})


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
