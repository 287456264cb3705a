"""The prior's box: each parameter's range or list of choices (:class:`Dimension`), read from a
file's ``space`` and checked, the keys of an amortized agent's prior and a box within it, and
truths drawn from it. A fit searches such a box (cogmodel/fit/space.py checks a trained fit's
box against config.py), an inference puts its uniform prior on one, and a recovery draws its
truths from one (:func:`draw_truths`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cogmodel.schema import ConfigError

if TYPE_CHECKING:
    import optuna

SECTIONS = ("cog", "train", "agent")  # config sections a search space may name
INT_CHECKS = 1024  # most values of an integer range: each is checked (divisibility rules); a wider one needs a step
KIND_NAMES = {bool: "true or false", int: "integers", float: "numbers", str: "strings"}  # what a search can draw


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


def is_kind(value: Any, kind: type) -> bool:
    """``value`` is a ``kind`` value as config.py reads one (a number key also takes an integer)."""
    if isinstance(value, bool):
        return kind is bool
    if kind is float:
        return isinstance(value, (int, float)) and math.isfinite(value)
    return isinstance(value, kind)


def dimension(key: str, dim: Any, kind: type, where: str = "fit.space") -> Dimension:
    """The checked entry ``<where>.<key>`` (a fit's ``fit.space``, an inference's
    ``infer.space``) of a key parsed to ``kind``."""
    if kind not in KIND_NAMES:
        raise ConfigError(
            f"config key '{where}' names '{key}', which holds neither a number, true or false nor a "
            f"string: a search draws only those"
        )
    if isinstance(dim, dict) and set(dim) == {"choices"}:
        choices = dim["choices"]
        if not isinstance(choices, list) or not choices or not all(is_kind(c, kind) for c in choices):
            raise ConfigError(
                f"config key '{where}.{key}.choices' = {choices!r} is invalid: allowed a non-empty "
                f"list of {KIND_NAMES[kind]} ({key}'s type)"
            )
        if len(set(choices)) < len(choices):
            raise ConfigError(f"config key '{where}.{key}.choices' = {choices!r} is invalid: allowed distinct values")
        numbers = kind in (int, float)
        return Dimension(
            min(choices) if numbers else None, max(choices) if numbers else None, False, kind is int, tuple(choices)
        )
    if not isinstance(dim, dict) or set(dim) - {"low", "high", "log", "step"} or not {"low", "high"} <= set(dim):
        raise ConfigError(
            f"config key '{where}.{key}' = {dim!r} is invalid: allowed {{low, high, log}} "
            f"(an integer key also step) or {{choices: [...]}}"
        )
    if kind not in (int, float):
        raise ConfigError(
            f"config key '{where}.{key}' = {dim!r} is invalid: {key} takes "
            f"{KIND_NAMES[kind]}, so allowed {{choices: [...]}}"
        )
    low, high, log = dim["low"], dim["high"], dim.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"config key '{where}.{key}.log' = {log!r} is invalid: allowed true or false")
    if not all(is_kind(v, float) for v in (low, high)) or low >= high:
        raise ConfigError(f"config key '{where}.{key}' = {dim!r} is invalid: allowed finite numbers low < high")
    if kind is int and not all(isinstance(v, int) for v in (low, high)):
        raise ConfigError(
            f"config key '{where}.{key}' = {dim!r} is invalid: {key} is an integer key, so allowed "
            f"integers low < high (drawn as integers)"
        )
    if log and low <= 0:
        raise ConfigError(f"config key '{where}.{key}.low' = {low!r} is invalid: a log scale needs low > 0")
    if kind is int:
        step = dim.get("step", 1)
        if not is_kind(step, int) or step < 1 or log and step != 1:
            raise ConfigError(
                f"config key '{where}.{key}.step' = {step!r} is invalid: allowed an integer >= 1 (1 on a log scale)"
            )
        values = (high - low) // step + 1
        if values > INT_CHECKS:
            raise ConfigError(
                f"config key '{where}.{key}' = {dim!r} is invalid: it draws {values} integers, and "
                f"each is checked before any training; allowed at most {INT_CHECKS} (give a step of "
                f"at least {-(-(high - low) // (INT_CHECKS - 1))}, or choices)"
            )
        return Dimension(low, high, log, True, step=step)
    if "step" in dim:
        raise ConfigError(
            f"config key '{where}.{key}.step' = {dim['step']!r} is invalid: {key} is a number key, "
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


def prior_keys(run: Any) -> dict[str, str]:
    """The search keys of an amortized run's prior, each with its parameter name: ``cog.<name>``
    for the eyes' parameters its prior varies, ``p_stag`` for A's mix."""
    return {("p_stag" if n == "p_stag" else f"cog.{n}"): n for n in run.prior.varying}


def point_of(params: dict[str, Any]) -> dict[str, float]:
    """A point of a prior (cogmodel.prior.parse_point's form) from search keys and values."""
    return {k.removeprefix("cog."): float(v) for k, v in params.items()}


def prior_space(space_cfg: dict[str, Any], agent_dir: Path, run: Any, where: str = "fit.space") -> dict[str, Dimension]:
    """An amortized fit's space (or inference's prior, ``where``): the parameters the agent's prior
    varies, each within its prior."""
    keys = prior_keys(run)
    space = {}
    for key, dim in space_cfg.items():
        if key not in keys:
            raise ConfigError(
                f"config key '{where}' names '{key}': an amortized agent is read at the parameters its "
                f"prior varies ({agent_dir}); allowed {sorted(keys)}"
            )
        d = dimension(key, dim, float, where)
        p = run.prior[keys[key]]
        if not p.low <= d.low <= d.high <= p.high:
            raise ConfigError(
                f"config key '{where}.{key}' = {dim!r} is invalid: it leaves the prior the agent "
                f"was trained over ({keys[key]} in [{p.low!r}, {p.high!r}]); allowed a range within it"
            )
        space[key] = d
    return space


def log_keys(run: Any, space: dict[str, Dimension]) -> tuple[str, ...]:
    """The keys of ``space`` that an amortized run's prior draws log-uniform."""
    names = prior_keys(run)
    return tuple(k for k in space if run.prior[names[k]].dist == "log_uniform")


def draw_truths(space: dict[str, Dimension], n: int, seed: int, log: Collection[str] = ()) -> list[dict[str, float]]:
    """``n`` points of the box ``space``, seeded ``seed`` (every worker and every step draws the
    same): each key's value one of its choices, uniform in log for a key of ``log`` (a
    log-uniform prior's), and otherwise uniform over its range; key after key, point after point."""
    rng = np.random.default_rng(seed)
    truths = []
    for _ in range(n):
        point = {}
        for key, dim in space.items():
            if dim.choices is not None:
                point[key] = float(dim.choices[rng.integers(len(dim.choices))])
            elif key in log:
                point[key] = float(math.exp(rng.uniform(math.log(dim.low), math.log(dim.high))))
            else:
                point[key] = float(rng.uniform(dim.low, dim.high))
        truths.append(point)
    return truths
