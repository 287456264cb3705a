"""An Optuna study over a run's config: its spec, its trials, its workers, its report.

Every trial trains agent B at one point of the search space (``cog.*``, ``train.*`` and
``agent.*`` keys; Hydra's compose API builds the config), reports its objective on a short
evaluation after each of the training's evaluations, and is pruned when it reports badly. The
objective (``fit.objective``) is either the discrepancy (cogmodel/fit/discrepancy.py) to target
behaviour, minimised (fitting cognitive parameters), or the sampled policy's mean return,
maximised (tuning the training recipe). The study lives in an Optuna storage, so any number of
worker processes, on one machine (the default journal file) or several (an RDB URL), can run
it together by name.
"""

from __future__ import annotations

import copy
import fcntl
import fnmatch
import functools
import itertools
import math
import os
import re
import socket
import time
import warnings
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Callable

import optuna
import pandas as pd
import sqlalchemy.exc
import torch
from omegaconf import DictConfig, OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import load_agent, run_config
from cogmodel.agent.model import Agent
from cogmodel.config import PRIOR_PARAMS, ConfigError, fixed_values, parse, parse_run
from cogmodel.evaluate.runs import check_point
from cogmodel.evaluate.records import evaluation_tables
from cogmodel.fit.bootstrap import STATS, bootstrap, stats_attr
from cogmodel.fit.discrepancy import Moments, discrepancy, moments, read_target, statistics
from cogmodel.train.loop import train

Compose = Callable[[list[str]], DictConfig]  # overrides -> a composed conf/train.yaml
PRUNERS = ("median", "threshold", "none")
FINISHED = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
TARGET_STEPS = "target_steps.parquet"
OBJECTIVES = {"discrepancy": "minimize", "return": "maximize"}  # fit.objective -> the study's direction
# Fit keys only a discrepancy reads.
DISCREPANCY_ONLY = ("target", "truth", "target_episodes", "curve_steps", "bootstrap", "truths", "specialists")
SECTIONS = ("cog", "train", "agent")  # config sections a search space may name
# Keys that change how a run is carried out or measured but not what it learns, each with why:
# searching them would only fit evaluation noise or speed (patterns as fnmatch reads them).
NOT_LEARNED = {
    "seed": "it draws the games and the initial weights, so searching it fits luck; set it in fit.overrides",
    "train.threads": "CPU threads change the speed of a run, not what it learns",
    "train.progress": "it only shows a progress bar",
    "train.tensorboard": "it only writes TensorBoard scalars beside the run's tables",
    "train.resume": "a resumed run ends with the same weights as an uninterrupted one",
    "train.checkpoint_every": "a resumed run ends with the same weights as an uninterrupted one",
    "train.eval_*": "the in-training evaluation measures the agent, it does not train it",
}
INT_CHECKS = 1024  # most values of an integer range: each is checked (divisibility rules); a wider one needs a step
GRID_CHECKS = 4096  # most points of a space checked as a full grid of every key's check points
KIND_NAMES = {bool: "true or false", int: "integers", float: "numbers", str: "strings"}  # what a search can draw
# Times a trial whose worker died is run again; a trial that kills its worker every time (say, out of
# memory) is then left FAIL and the study goes on with new points.
MAX_RETRIES = 3
SCHEMA_TRIES = 5  # opening an RDB storage, at most, while other workers create its tables
MAX_TRUTHS = 1000  # of an amortized recovery (each is a study of its own)
MAX_RESAMPLES = 100_000  # bootstrap resamples (each a pass over the trials' statistics)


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
        most ``INT_CHECKS``, :func:`_dimension` refuses more), both ends of a number range."""
        if self.choices is not None:
            return self.choices
        if self.integer:
            return tuple(range(self.low, self.high + 1, self.step))
        return self.low, self.high


def _not_learned(key: str) -> str | None:
    """Why ``key`` may not be searched, or None if it may."""
    return next((why for pattern, why in NOT_LEARNED.items() if fnmatch.fnmatchcase(key, pattern)), None)


def _kind(run: Any, base: DictConfig, section: str, name: str) -> type:
    """bool, int, float or str: the type config.py parses a key to (the composed value's type for a
    key config.py names otherwise)."""
    value = getattr(getattr(run, section), name, base[section][name])
    return next((t for t in (bool, int, float, str) if isinstance(value, t)), object)


def _is(value: Any, kind: type) -> bool:
    """``value`` is a ``kind`` value as config.py reads one (a number key also takes an integer)."""
    if isinstance(value, bool):
        return kind is bool
    if kind is float:
        return isinstance(value, (int, float)) and math.isfinite(value)
    return isinstance(value, kind)


def _dimension(key: str, dim: Any, kind: type) -> Dimension:
    """The checked search-space entry ``fit.space.<key>`` of a key parsed to ``kind``."""
    if kind not in KIND_NAMES:
        raise ConfigError(f"config key 'fit.space' names '{key}', which holds neither a number, true or false nor a "
                          f"string: a search draws only those")
    if isinstance(dim, dict) and set(dim) == {"choices"}:
        choices = dim["choices"]
        if not isinstance(choices, list) or not choices or not all(_is(c, kind) for c in choices):
            raise ConfigError(f"config key 'fit.space.{key}.choices' = {choices!r} is invalid: allowed a non-empty "
                              f"list of {KIND_NAMES[kind]} ({key}'s type)")
        if len(set(choices)) < len(choices):
            raise ConfigError(f"config key 'fit.space.{key}.choices' = {choices!r} is invalid: allowed distinct values")
        numbers = kind in (int, float)
        return Dimension(min(choices) if numbers else None, max(choices) if numbers else None, False,
                         kind is int, tuple(choices))
    if not isinstance(dim, dict) or set(dim) - {"low", "high", "log", "step"} or not {"low", "high"} <= set(dim):
        raise ConfigError(f"config key 'fit.space.{key}' = {dim!r} is invalid: allowed {{low, high, log}} "
                          f"(an integer key also step) or {{choices: [...]}}")
    if kind not in (int, float):
        raise ConfigError(f"config key 'fit.space.{key}' = {dim!r} is invalid: {key} takes "
                          f"{KIND_NAMES[kind]}, so allowed {{choices: [...]}}")
    low, high, log = dim["low"], dim["high"], dim.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"config key 'fit.space.{key}.log' = {log!r} is invalid: allowed true or false")
    if not all(_is(v, float) for v in (low, high)) or low >= high:
        raise ConfigError(f"config key 'fit.space.{key}' = {dim!r} is invalid: allowed finite numbers low < high")
    if kind is int and not all(isinstance(v, int) for v in (low, high)):
        raise ConfigError(f"config key 'fit.space.{key}' = {dim!r} is invalid: {key} is an integer key, so allowed "
                          f"integers low < high (drawn as integers)")
    if log and low <= 0:
        raise ConfigError(f"config key 'fit.space.{key}.low' = {low!r} is invalid: a log scale needs low > 0")
    if kind is int:
        step = dim.get("step", 1)
        if not _is(step, int) or step < 1 or log and step != 1:
            raise ConfigError(f"config key 'fit.space.{key}.step' = {step!r} is invalid: allowed an integer >= 1 "
                              f"(1 on a log scale)")
        values = (high - low) // step + 1
        if values > INT_CHECKS:
            raise ConfigError(f"config key 'fit.space.{key}' = {dim!r} is invalid: it draws {values} integers, and "
                              f"each is checked before any training; allowed at most {INT_CHECKS} (give a step of "
                              f"at least {-(-(high - low) // (INT_CHECKS - 1))}, or choices)")
        return Dimension(low, high, log, True, step=step)
    if "step" in dim:
        raise ConfigError(f"config key 'fit.space.{key}.step' = {dim['step']!r} is invalid: {key} is a number key, "
                          f"drawn from the whole range; allowed only for integer keys")
    return Dimension(float(low), float(high), log, False)


def _flat(mapping: Any, key: str, leaf: Callable[[Any], bool]) -> dict[str, Any]:
    """``fit.space`` or ``fit.truth`` as ``{"<section>.<key>": value}``: the files and the command
    line may nest it (``cog: {rho_ocular: ...}``, so ``fit.space.cog.rho_ocular.low=0.2``
    overrides one bound) or name ``cog.rho_ocular`` in one key; ``leaf`` tells a value from a
    section."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"config key '{key}' = {mapping!r} is invalid: allowed a mapping of <section>.<key> "
                          f"(sections {list(SECTIONS)})")
    flat: dict[str, Any] = {}
    for name, value in mapping.items():
        name = str(name)
        if "." not in name and isinstance(value, dict) and not leaf(value):
            for inner, v in _flat(value, f"{key}.{name}", leaf).items():
                flat[f"{name}.{inner}"] = v
        elif name in flat:
            raise ConfigError(f"config key '{key}' names '{name}' twice (nested and dotted); allowed once")
        else:
            flat[name] = value
    return flat


def _dim_leaf(value: Any) -> bool:
    return isinstance(value, dict) and bool(set(value) & {"low", "high", "log", "step", "choices"})


def check_space(space: dict[str, Dimension], overrides: list[str], base: DictConfig, compose: Compose) -> None:
    """Raise ConfigError unless every point the space can draw passes config.py's checks.

    Every combination of the keys' check points (:meth:`Dimension.check_points`) is checked,
    which covers every point: config.py's limits on a number are bounds, met by a whole range
    once met at its ends, and its rules on divisors (agent.kernel_px, cog.scale_factor) are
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
        grid = (c[:i] + (v,) + c[i + 1:] for c in corners for i, p in enumerate(points) for v in p)
    # A plain copy updated in place, point by point: parse_run reads plain mappings as well, and
    # OmegaConf's own update and conversion cost about 1 ms a point, most of a large grid's time.
    scratch = OmegaConf.to_container(base, resolve=True)
    for values in grid:
        for k, v in zip(keys, values):
            *path, name = k.split(".")
            functools.reduce(dict.__getitem__, path, scratch)[name] = v
        try:
            parse_run(scratch)
        except ConfigError as error:
            raise ConfigError(f"config key 'fit.space' can draw {dict(zip(keys, values))}, which is refused: "
                              f"{error}") from None
    for corner in (0, -1):
        parse_run(compose(at_point(overrides, {k: p[corner] for k, p in zip(keys, points)})))


@dataclass(frozen=True)
class FitSpec:
    """A checked fit definition (sweeps/fit/<name>.yaml, under the key ``fit``)."""

    name: str
    study: str
    objective: str  # "discrepancy" (to the target, minimised) or "return" (sampled policy's mean, maximised)
    target: Path | None  # None: generated from ``truth`` (parameter recovery), or no target (objective return)
    truth: dict[str, Any]
    space: dict[str, Dimension]
    overrides: list[str]  # of conf/train.yaml, for every trial and the truth's training
    n_trials: int  # finished (complete or pruned) trials wanted in the study, all workers together
    eval_episodes: int  # per report
    eval_seed: int
    target_episodes: int | None  # episodes of the generated target; None for objective return
    curve_steps: int | None  # steps of the gaze-distance curves; None for objective return
    storage: str | None  # None: a journal file in the fit directory
    heartbeat_s: int  # seconds between a running trial's heartbeats (RDB), and between a waiting worker's looks
    grace_s: int  # seconds without a heartbeat (RDB) or owner (journal) after which a running trial is retried
    sampler_seed: int
    pruner: dict[str, Any]
    bootstrap: dict[str, Any] | None = None  # {resamples, level} of the intervals; None for objective return
    agent: Path | None = None  # an amortized run: trials evaluate it at their point instead of training
    truths: int = 0  # amortized recovery: this many truths drawn from the agent's prior, each fitted
    specialists: tuple[Path, ...] = ()  # amortized recovery: runs trained at one point, each a truth

    @property
    def direction(self) -> str:
        """The study's direction: "minimize" a discrepancy, "maximize" a return."""
        return OBJECTIVES[self.objective]

    @classmethod
    def from_cfg(cls, fit: DictConfig, compose: Compose) -> "FitSpec":
        """Check every key before any work; ``compose`` builds trial configs to check the space."""
        plain = OmegaConf.to_container(fit, resolve=True)
        allowed = {f.name for f in cls.__dataclass_fields__.values()}
        unknown = sorted(set(plain) - allowed)
        if unknown:
            raise ConfigError(f"config section 'fit' has unknown key(s) {unknown}; allowed {sorted(allowed)}")
        # Every fit file names these; the code keeps no second default for them.
        required = ("name", "objective", "space", "n_trials", "eval_episodes", "storage", "heartbeat_s", "grace_s",
                    "sampler_seed", "pruner")
        missing = [k for k in required if k not in plain]
        if missing:
            raise ConfigError(f"config section 'fit' lacks key(s) {missing}; a fit file names {list(required)}")
        objective = plain["objective"]
        if not isinstance(objective, str) or objective not in OBJECTIVES:
            raise ConfigError(f"config key 'fit.objective' = {objective!r} is invalid: allowed {list(OBJECTIVES)}")
        if "agent" in plain and plain["agent"] is None:  # a fit file that names the key is an amortized fit
            raise _fit_bad("agent", None, f"{AMORTIZED} (a fit that trains its trials names no fit.agent)")
        if plain.get("agent") is not None and objective != "discrepancy":
            raise _fit_bad("objective", objective, "'discrepancy' with fit.agent (an amortized fit fits a target)")
        discrepancy_keys = objective == "discrepancy"
        if not discrepancy_keys:
            given = [f"fit.{k}" for k in DISCREPANCY_ONLY if plain.get(k) not in (None, {}, [], 0)]
            if given:
                raise ConfigError(f"config key(s) {given} only apply to fit.objective 'discrepancy': objective "
                                  f"'return' reads no target; remove them or set them to null")
        counts = ("n_trials", "eval_episodes", "heartbeat_s", "grace_s") + (
            ("target_episodes", "curve_steps") if discrepancy_keys else ())
        for key in counts:
            v = plain.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v < 2**62:
                raise ConfigError(f"config key 'fit.{key}' = {v!r} is invalid: allowed an integer >= 1 and < 2**62")
        if plain["grace_s"] <= plain["heartbeat_s"]:
            raise ConfigError(f"config key 'fit.grace_s' = {plain['grace_s']!r} is invalid: allowed an integer greater "
                              f"than fit.heartbeat_s = {plain['heartbeat_s']!r} (a live trial misses no heartbeat "
                              f"for a grace period)")
        overrides = list(plain.get("overrides") or [])
        agent_dir = plain.get("agent")
        space_cfg = _flat(plain.get("space") or {}, "fit.space", _dim_leaf)
        if not space_cfg:
            raise ConfigError(f"config key 'fit.space' = {space_cfg!r} is invalid: allowed a mapping of cog, train or "
                              f"agent keys to {{low, high, log}} or {{choices: [...]}}, e.g. "
                              f"{{cog.rho_ocular: {{low: 0.0, high: 0.1}}}}")
        truth = _flat(plain.get("truth") or {}, "fit.truth", lambda v: not isinstance(v, dict))
        if agent_dir is not None:  # an amortized fit: its trials evaluate the agent, none trains
            agent_dir, base = _amortized_agent(agent_dir)
            run = parse_run(base)
            if overrides:
                raise _fit_bad("overrides", overrides, "[] with fit.agent: its trials play the agent's own game and "
                                                       "eyes at the point drawn and train nothing")
            space = _prior_space(space_cfg, agent_dir, run)
            if truth:
                _amortized_point(agent_dir, truth, "fit.truth")
        else:
            base = compose(overrides)
            run = parse_run(base)  # the trials' common settings, checked, and each key's type
            space = {}
            for key, dim in space_cfg.items():
                why = _not_learned(key)
                if why:
                    raise ConfigError(f"config key 'fit.space' names '{key}', which is not a setting of what a trial "
                                      f"learns ({why}): a search may not name {sorted(NOT_LEARNED)}")
                section, _, name = key.partition(".")
                if section not in SECTIONS or name not in base[section]:
                    allowed = {s: [n for n in base[s] if not _not_learned(f"{s}.{n}")] for s in SECTIONS}
                    raise ConfigError(f"config key 'fit.space' names '{key}': allowed <section>.<key> for sections "
                                      f"{list(SECTIONS)}, keys {allowed}")
                space[key] = _dimension(key, dim, _kind(run, base, section, name))
            check_space(space, overrides, base, compose)
            if truth:
                parse_run(compose(at_point(overrides, truth)))
        truths, specialists = _recoveries(plain, agent_dir, base, space)
        target = plain.get("target")
        if target is not None and not isinstance(target, str):
            raise _fit_bad("target", target, "a .parquet or .csv file of records, or null")
        if discrepancy_keys and target is None and not truth and not truths and not specialists:
            raise ConfigError("config key 'fit.target' = None is invalid: allowed a .parquet or .csv file of "
                              "records, or give fit.truth to generate one (parameter recovery)")
        if target is not None:
            if truths or specialists:
                raise _fit_bad("target", target, "null with fit.truths or fit.specialists (a recovery makes its "
                                                 "own targets)")
            read_target(target)  # its errors now, not after the first training
        if truth:
            missing = sorted(set(space) - set(truth))
            if missing:
                raise ConfigError(f"config key 'fit.truth' lacks {missing}: a recovery needs a true value for every "
                                  f"key of fit.space")
        pruner = _pruner(plain["pruner"])
        if agent_dir is not None and pruner["name"] != "none":
            raise _fit_bad("pruner.name", pruner["name"], "'none' with fit.agent: an amortized fit evaluates each "
                                                          "trial once, with nothing to prune")
        bootstrap = _bootstrap(plain.get("bootstrap")) if discrepancy_keys else None
        eval_seed = plain.get("eval_seed", run.train.eval_seed)  # the trials' own boards unless the fit names others
        checked = {"eval_seed": eval_seed, "sampler_seed": plain["sampler_seed"]}
        for key, v in checked.items():
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 2**63 - 1 - plain["eval_episodes"]:
                raise ConfigError(f"config key 'fit.{key}' = {v!r} is invalid: allowed an integer >= 0 and < 2**63")
        if agent_dir is not None and eval_seed + plain["eval_episodes"] + plain["target_episodes"] > 2**63 - 1:
            raise ConfigError(f"config key 'fit.eval_seed' = {eval_seed!r} is invalid: an amortized recovery's targets "
                              f"are seeded from fit.eval_seed + fit.eval_episodes on; allowed an integer < 2**63 - "
                              f"fit.eval_episodes - fit.target_episodes")
        storage = plain["storage"]
        if storage is not None and not (isinstance(storage, str) and re.fullmatch(r"[a-z][a-z0-9+]*://.+", storage)):
            raise ConfigError(f"config key 'fit.storage' = {storage!r} is invalid: allowed null (a journal file in "
                              f"the fit directory) or an RDB URL such as postgresql://user@host/db or "
                              f"sqlite:///fit.db")
        for key in ("name", "study"):
            v = plain.get(key, "name")
            if v is not None and (not isinstance(v, str) or not re.fullmatch(r"[A-Za-z0-9._-]+", v)):
                raise ConfigError(f"config key 'fit.{key}' = {v!r} is invalid: allowed a non-empty name of letters, "
                                  f"digits, '.', '_' and '-' (it names the fit's directory)")
        return cls(name=plain["name"], study=plain.get("study") or plain["name"], objective=objective,
                   target=Path(target) if target is not None else None, truth=truth, space=space,
                   overrides=overrides, n_trials=plain["n_trials"], eval_episodes=plain["eval_episodes"],
                   eval_seed=eval_seed,
                   target_episodes=plain.get("target_episodes"), curve_steps=plain.get("curve_steps"),
                   storage=storage, heartbeat_s=plain["heartbeat_s"], grace_s=plain["grace_s"],
                   sampler_seed=plain["sampler_seed"], pruner=pruner, bootstrap=bootstrap, agent=agent_dir,
                   truths=truths, specialists=specialists)


def _fit_bad(key: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"config key 'fit.{key}' = {value!r} is invalid: allowed {allowed}")


AMORTIZED = "an amortized run (python -m cogmodel.train experiment=amortized): a directory with model.pt and " \
            "config.yaml, trained over a prior and told its parameters (agent.conditioned)"


def _trained_run(path: Any, key: str, amortized: bool = False) -> tuple[Path, DictConfig]:
    """A finished training run's directory and saved config (``amortized``: of a run trained
    over a prior and told its parameters), refused naming ``key``."""
    if not isinstance(path, str) or not path.strip() or path == "???":
        raise ConfigError(f"config key '{key}' = {path!r} is invalid: allowed the directory of a trained run"
                          + (f" ({AMORTIZED})" if key == "fit.agent" else ""))
    run_dir = Path(path)
    if not (run_dir / rundir.MODEL).is_file():
        raise ConfigError(f"config key '{key}' = '{path}' is invalid: it holds no {rundir.MODEL} (no trained run "
                          f"there); allowed the directory of a trained run")
    try:
        cfg, run = run_config(run_dir)
        if amortized and (run.prior is None or not run.agent.conditioned):
            why = "trained at one point (no prior)" if run.prior is None else \
                "not told its parameters (agent.conditioned false)"
            raise ConfigError(f"that run was {why}; allowed {AMORTIZED}")
        load_agent(run_dir)  # the network loads: its errors now, not in the first trial
    except ConfigError as error:
        raise ConfigError(f"config key '{key}' = '{path}' is invalid: {error}") from None
    return run_dir, cfg


def _amortized_agent(path: Any) -> tuple[Path, DictConfig]:
    """``fit.agent``: the run directory and saved config of an amortized run."""
    return _trained_run(path, "fit.agent", amortized=True)


def prior_keys(run: Any) -> dict[str, str]:
    """The search keys of an amortized run's prior, each with its parameter name: ``cog.<name>``
    for the eyes' parameters its prior varies, ``p_stag`` for A's mix."""
    return {("p_stag" if n == "p_stag" else f"cog.{n}"): n for n in run.prior.varying}


def point_of(params: dict[str, Any]) -> dict[str, float]:
    """A point of a prior (cogmodel.config.parse_point's form) from search keys and values."""
    return {k.removeprefix("cog."): float(v) for k, v in params.items()}


def _prior_space(space_cfg: dict[str, Any], agent_dir: Path, run: Any) -> dict[str, Dimension]:
    """An amortized fit's space: the parameters the agent's prior varies, each within its prior."""
    keys = prior_keys(run)
    space = {}
    for key, dim in space_cfg.items():
        if key not in keys:
            raise ConfigError(f"config key 'fit.space' names '{key}': an amortized fit searches the parameters its "
                              f"agent's prior varies ({agent_dir}); allowed {sorted(keys)}")
        d = _dimension(key, dim, float)
        p = run.prior[keys[key]]
        if not p.low <= d.low <= d.high <= p.high:
            raise ConfigError(f"config key 'fit.space.{key}' = {dim!r} is invalid: it leaves the prior fit.agent "
                              f"was trained over ({keys[key]} in [{p.low!r}, {p.high!r}]); allowed a range within it")
        space[key] = d
    return space


def _amortized_point(agent_dir: Path, params: dict[str, Any], key: str) -> DictConfig:
    """The agent's config at a point given as search keys (``fit.truth``, a specialist's point)."""
    keys = prior_keys(run_config(agent_dir)[1])
    bad = [k for k, v in params.items() if k not in keys or isinstance(v, bool) or not isinstance(v, (int, float))]
    if bad:
        raise ConfigError(f"config key '{key}' = {params!r} is invalid: allowed numbers for some of {sorted(keys)}")
    try:
        return check_point(agent_dir, point_of(params))
    except ConfigError as error:
        raise ConfigError(f"config key '{key}' = {params!r} is invalid: {error}") from None


def trial_config(spec: "FitSpec", params: dict[str, Any]) -> DictConfig:
    """An amortized fit's config of one point: the agent's own, moved there (checked in its prior)."""
    return check_point(spec.agent, point_of(params))


def target_seed(spec: "FitSpec") -> int:
    """The first game seed of a generated amortized target: past every game the trials play
    (seeded ``eval_seed`` + i, i < eval_episodes), so no trial shares a board or a draw with it."""
    return spec.eval_seed + spec.eval_episodes


def _recoveries(plain: dict, agent_dir: Path | None, base: DictConfig, space: dict) -> tuple[int, tuple[Path, ...]]:
    """``fit.truths`` and ``fit.specialists`` checked: an amortized recovery's truths drawn from
    the prior, and runs trained at one point each (of the agent's game and eyes, inside the space)."""
    truths, specialists = plain.get("truths", 0), plain.get("specialists") or []
    if isinstance(truths, bool) or not isinstance(truths, int) or not 0 <= truths <= MAX_TRUTHS:
        raise _fit_bad("truths", truths, f"an integer >= 0 and <= {MAX_TRUTHS} (truths drawn from fit.agent's prior)")
    if not isinstance(specialists, list):
        raise _fit_bad("specialists", specialists, "a list of run directories, each trained at one point")
    if (truths or specialists) and agent_dir is None:
        raise _fit_bad("truths" if truths else "specialists", truths or specialists,
                       "0 and [] without fit.agent (they recover an amortized agent's parameters)")
    if (truths or specialists) and plain.get("truth"):
        raise _fit_bad("truth", plain["truth"], "{} with fit.truths or fit.specialists (each truth is made there)")
    out = []
    for i, path in enumerate(specialists):
        key = f"fit.specialists[{i}]"
        run_dir, cfg = _trained_run(path, key)
        if cfg.get("prior") is not None:
            raise ConfigError(f"config key '{key}' = '{path}' is invalid: it was trained over a prior; allowed a run "
                              f"trained at one point (a specialist)")
        point = specialist_truth(cfg, space)
        searched = {("env", "partner_mix") if k == "p_stag" else ("cog", k.removeprefix("cog.")) for k in space}
        for section in ("env", "cog"):  # the agent's game and eyes, but for the space's parameters
            for name, value in base[section].items():
                if (section, name) not in searched and cfg[section].get(name) != value:
                    raise ConfigError(f"config key '{key}' = '{path}' is invalid: its {section}.{name} = "
                                      f"{cfg[section].get(name)!r} differs from fit.agent's {value!r}, and the fit "
                                      f"does not search it; allowed runs of fit.agent's game and eyes")
        bad = [f"{k} = {v!r} not in [{space[k].low!r}, {space[k].high!r}]" for k, v in point.items()
               if not space[k].low <= v <= space[k].high]
        if bad:
            raise ConfigError(f"config key '{key}' = '{path}' is invalid: its point lies outside fit.space "
                              f"({'; '.join(bad)}); allowed runs trained inside it")
        out.append(run_dir)
    return truths, tuple(out)


def specialist_truth(cfg: DictConfig, space: dict) -> dict[str, float]:
    """A specialist's own point, as search keys: its ``cog`` values and its mix's stag share."""
    values = dict(zip(PRIOR_PARAMS, fixed_values(*parse(cfg))))
    return {k: values[k.removeprefix("cog.")] for k in space}


def _bootstrap(given: Any) -> dict[str, Any]:
    """``fit.bootstrap``: {resamples: integer >= 0 (0: no intervals), level: in (0, 1), model:
    true or false (redraw each trial's own episodes too)}."""
    if not isinstance(given, dict) or set(given) != {"resamples", "level", "model"}:
        raise _fit_bad("bootstrap", given, "{resamples: <integer >= 0>, level: <number in (0, 1)>, model: <true or "
                                           "false>}, e.g. {resamples: 200, level: 0.95, model: true}")
    resamples, level, model = given["resamples"], given["level"], given["model"]
    if not isinstance(model, bool):
        raise _fit_bad("bootstrap.model", model, "true (redraw each trial's own evaluation episodes too) or false "
                                                 "(the target's alone)")
    if isinstance(resamples, bool) or not isinstance(resamples, int) or not 0 <= resamples <= MAX_RESAMPLES:
        raise _fit_bad("bootstrap.resamples", resamples, f"an integer >= 0 (0: no intervals) and <= {MAX_RESAMPLES}")
    if not _is(level, float) or not 0.0 < level < 1.0:
        raise _fit_bad("bootstrap.level", level, "a number in (0, 1), e.g. 0.95")
    return {"resamples": resamples, "level": float(level), "model": model}


PRUNER_KEYS = {"median": {"startup_trials": "trials before any is pruned", "warmup_steps": "env steps"},
               "threshold": {"lower": "prunes a return below it", "upper": "prunes a discrepancy above it"},
               "none": {}}


def _pruner(given: Any) -> dict[str, Any]:
    """The checked ``fit.pruner``: its name and exactly that pruner's keys, counts >= 0 or finite bounds."""
    pruner = dict(given) if isinstance(given, dict) else {"name": given}
    name = pruner.get("name")
    if name not in PRUNERS:
        raise ConfigError(f"config key 'fit.pruner.name' = {name!r} is invalid: allowed {list(PRUNERS)}")
    keys = PRUNER_KEYS[name]
    # Another pruner's keys are left unread, so fit.pruner.name=threshold can switch a file's median pruner.
    known = {k for ks in PRUNER_KEYS.values() for k in ks}
    unknown = sorted(set(pruner) - {"name"} - known)
    if unknown:
        raise ConfigError(f"config key 'fit.pruner' = {pruner!r} is invalid: no pruner has key(s) {unknown}; "
                          f"allowed name and {sorted(known)}")
    if name == "median":
        for key in keys:
            v = pruner.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**62:
                raise ConfigError(f"config key 'fit.pruner.{key}' = {v!r} is invalid: allowed an integer >= 0 and "
                                  f"< 2**62 ({keys[key]})")
    if name == "threshold":
        bounds = {k: pruner[k] for k in keys if pruner.get(k) is not None}
        if not bounds:
            raise ConfigError(f"config key 'fit.pruner' = {pruner!r} is invalid: a threshold pruner needs a number "
                              f"'lower' (prunes a return below it) or 'upper' (a discrepancy above it)")
        for key, v in bounds.items():
            if not _is(v, float):
                raise ConfigError(f"config key 'fit.pruner.{key}' = {v!r} is invalid: allowed a finite number")
    return pruner


def make_pruner(spec: FitSpec) -> optuna.pruners.BasePruner:
    p = spec.pruner
    if p["name"] == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=int(p["startup_trials"]),
                                           n_warmup_steps=int(p["warmup_steps"]))
    if p["name"] == "threshold":
        return optuna.pruners.ThresholdPruner(**{k: float(p[k]) for k in ("lower", "upper") if p.get(k) is not None})
    return optuna.pruners.NopPruner()


@contextmanager
def _experimental():
    """Optuna's heartbeat, its stale-trial check and retry callback are experimental in Optuna
    5.1: their warnings are silenced where this module relies on them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        yield


def _retry() -> optuna.storages.RetryHeartbeatStaleTrialCallback:
    """Optuna's retry of a trial whose worker died: a WAITING copy of it (same parameters, its
    reports so far) that the next worker to ask for a trial takes up."""
    with _experimental():
        return optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRIES,
                                                                inherit_intermediate_values=True)


def make_storage(spec: FitSpec, fit_dir: Path) -> optuna.storages.BaseStorage:
    """The fit's storage: a journal file ``<fit_dir>/journal.log`` (workers on this machine), or
    the RDB at ``fit.storage`` (workers on any machine) with Optuna's heartbeat: each running
    trial records one every ``heartbeat_s`` seconds, and a trial with none for ``grace_s``
    seconds (by the database's clock) is failed and retried by the next worker that looks."""
    if spec.storage is None:
        fit_dir.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(fit_dir / "journal.log")))
    try:
        for attempt in range(SCHEMA_TRIES):
            try:
                with _experimental():  # heartbeat_interval among them
                    return optuna.storages.RDBStorage(spec.storage, heartbeat_interval=spec.heartbeat_s,
                                                      grace_period=spec.grace_s,
                                                      heartbeat_stale_trial_callback=_retry())
            except (sqlalchemy.exc.ProgrammingError, sqlalchemy.exc.IntegrityError):
                # Workers started together on an empty database all create Optuna's tables; the
                # losers fail ("relation already exists") and find the tables made on a second try.
                if attempt == SCHEMA_TRIES - 1:
                    raise
                time.sleep(1.0 + attempt)
    except (sqlalchemy.exc.ArgumentError, sqlalchemy.exc.OperationalError, ModuleNotFoundError) as error:
        raise ConfigError(f"config key 'fit.storage' = {spec.storage!r} cannot be opened: {error}; allowed null (a "
                          f"journal file) or the URL of a reachable database, e.g. "
                          f"postgresql+psycopg://user:password@host/db") from None


def open_study(spec: FitSpec, fit_dir: Path) -> tuple[optuna.Study, optuna.storages.BaseStorage]:
    """The study by name in its storage (:func:`make_storage`), created by the first worker,
    joined by the others.

    The worker that creates the study seeds its sampler with ``sampler_seed``, so a fit run by
    one process is reproducible; a joining worker adds its process id, so workers do not
    propose the same points. A study found in storage must have the fit's direction: a
    discrepancy study cannot go on as a return study, nor the other way round."""
    storage = make_storage(spec, fit_dir)

    def study(seed: int, load: bool) -> optuna.Study:
        return optuna.create_study(study_name=spec.study, storage=storage, direction=spec.direction,
                                   load_if_exists=load, sampler=optuna.samplers.TPESampler(seed=seed),
                                   pruner=make_pruner(spec))

    try:
        return study(spec.sampler_seed, load=False), storage
    except optuna.exceptions.DuplicatedStudyError:
        pass
    found = study(spec.sampler_seed + os.getpid(), load=True)
    # Optuna loads a study by name whatever direction it is asked for, so the check is here.
    stored = found.direction.name.lower()
    if stored != spec.direction:
        was = next(o for o, d in OBJECTIVES.items() if d == stored)
        where = spec.storage or fit_dir / "journal.log"
        raise ConfigError(f"config key 'fit.objective' = {spec.objective!r} is invalid for study '{spec.study}' in "
                          f"{where}: that study was made to {stored} (objective {was!r}); allowed {was!r}, "
                          f"or another fit.study")
    return found, storage


def model_records(agent: Agent, cfg: DictConfig, spec: FitSpec, episodes: int):
    """(steps, episodes) of ``agent`` on the fit's evaluation boards, sampled policy."""
    run = parse_run(cfg)
    return evaluation_tables(agent, run, episodes, spec.eval_seed, run.train.num_envs)


def ensure_target(spec: FitSpec, fit_dir: Path, compose: Compose) -> Path:
    """The target records: the given file, or (recovery) the records of an agent trained at
    ``truth`` (an amortized fit: of its agent at ``truth``, on boards no trial plays,
    :func:`target_seed`), generated once under a lock so workers starting together share it."""
    if spec.target is not None:
        return spec.target

    def make() -> pd.DataFrame:
        if spec.agent is not None:
            agent = load_agent(spec.agent)[0]
            return target_records(agent, trial_config(spec, spec.truth), spec)
        cfg = compose(at_point(spec.overrides, spec.truth))
        truth_dir = fit_dir / "truth"
        if not (truth_dir / rundir.SUMMARY).is_file():
            cfg.train.resume = (truth_dir / rundir.CHECKPOINT).is_file()  # a killed fit goes on where it stopped
            train(cfg, truth_dir)
        agent, _ = load_agent(truth_dir)
        return model_records(agent, cfg, spec, spec.target_episodes)[0]

    return locked_target(fit_dir, make)


def locked_target(fit_dir: Path, make: Callable[[], pd.DataFrame]) -> Path:
    """``<fit_dir>/target_steps.parquet``, made by ``make`` (per-step records) by the first
    worker to get the lock; the others wait and read it."""
    fit_dir.mkdir(parents=True, exist_ok=True)
    path = fit_dir / TARGET_STEPS
    with open(fit_dir / "target.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.is_file():
            rundir.write_table(make(), path)
    return path


def target_records(agent: Agent, cfg: DictConfig, spec: FitSpec) -> pd.DataFrame:
    """A generated target of an amortized recovery (``agent`` the amortized one, or a
    specialist at its own point): per-step records of ``fit.target_episodes`` episodes at
    ``cfg``'s point, from :func:`target_seed` on."""
    run = parse_run(cfg)
    return evaluation_tables(agent, run, spec.target_episodes, target_seed(spec), run.train.num_envs)[0]


def run_number(trial: optuna.trial.FrozenTrial) -> int:
    """The number of the trial whose run directory ``trial`` trains in: its own, or for a retry
    (of a retry, ...) the first trial of its series, so every retry goes on from the latest
    checkpoint of the series."""
    with _experimental():
        first = optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(trial)
    return trial.number if first is None else first


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this machine runs; a zombie (killed, its parent not yet told)
    does not."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    try:
        # /proc/<pid>/stat: "pid (command) state ...", the command may hold spaces and brackets
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"
    except (FileNotFoundError, IndexError):  # gone since, or a system without /proc (then kill's answer stands)
        return not Path("/proc/self").exists()


def _reap(study: optuna.Study, storage: optuna.storages.BaseStorage, grace_s: int) -> None:
    """A journal file's recovery of trials left RUNNING by a dead worker (the journal keeps no
    heartbeat in Optuna 5.1): a trial whose ``worker`` (``host:pid``, on this host) is no longer
    a process, or that has had no ``worker`` for ``grace_s`` seconds since it started (its
    worker died between taking it and naming itself), is failed and retried as the RDB's
    heartbeat would (:func:`_retry`). Of workers reaping together, only the one whose FAIL
    lands first retries it."""
    host = socket.gethostname()
    study_id = storage.get_study_id_from_name(study.study_name)
    now = datetime.now()  # the journal's times are this machine's local times
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        h, _, pid = t.user_attrs.get("worker", "").rpartition(":")
        if "worker" in t.user_attrs:
            if h != host or not pid.isdigit() or _alive(int(pid)):
                continue
        elif t.datetime_start is None or (now - t.datetime_start).total_seconds() < grace_s:
            continue
        try:
            storage.set_trial_state_values(storage.get_trial_id_from_study_id_trial_number(study_id, t.number),
                                           optuna.trial.TrialState.FAIL)
        except optuna.exceptions.UpdateFinishedTrialError:  # another worker reaped it first
            continue
        dead = copy.deepcopy(t)
        dead.state = optuna.trial.TrialState.FAIL
        # The retry names its own worker when taken; the dead one's name on it would get it reaped.
        dead.user_attrs = {k: v for k, v in dead.user_attrs.items() if k != "worker"}
        _retry()(study, dead)


def _recover(study: optuna.Study, storage: optuna.storages.BaseStorage, spec: FitSpec) -> None:
    """Fail and retry the trials of dead workers: Optuna's heartbeat check for an RDB, the
    journal's own (:func:`_reap`) for a journal file."""
    if spec.storage is None:
        _reap(study, storage, spec.grace_s)
        return
    with _experimental():
        optuna.storages.fail_stale_trials(study)


def _trial_due(study: optuna.Study, storage: optuna.storages.BaseStorage, spec: FitSpec) -> bool:
    """Wait until this worker has a trial to run (True: a retry waits, or the finished and
    running trials leave room for another) or the study holds ``n_trials`` finished ones
    (False). While other workers' running trials fill the room, look again every
    ``heartbeat_s`` seconds: one of them may die, and its trial is then retried here."""
    while True:
        _recover(study, storage, spec)
        count = Counter(t.state for t in study.get_trials(deepcopy=False))
        finished = sum(count[s] for s in FINISHED)
        if finished >= spec.n_trials:
            return False
        if count[optuna.trial.TrialState.WAITING] or finished + count[optuna.trial.TrialState.RUNNING] < spec.n_trials:
            return True
        time.sleep(spec.heartbeat_s)


class Surplus(Exception):
    """A trial asked for when the trials before it already make ``n_trials``."""


def run_worker(spec: FitSpec, fit_dir: Path, compose: Compose) -> optuna.Study:
    """Run trials until the study holds ``n_trials`` finished ones (complete or pruned), all
    workers together, with Optuna's ``Study.optimize`` (which keeps an RDB trial's heartbeat).

    A worker whose next trial would be one too many waits while other workers' trials run, and
    takes up the retry of any whose worker dies (:func:`_trial_due`), so a survivor finishes
    the study alone. A trial asked for when the trials before it (running, waiting or finished)
    already make ``n_trials`` (two workers asked at once) is told FAIL at once with user
    attribute ``surplus``. A retry trains in its series' first run directory
    (:func:`run_number`) from the latest checkpoint there.

    Each report is the objective of one ``eval_episodes``-episode evaluation of the sampled
    policy on the fit's boards: its discrepancy to the target, or its mean return (reward per
    episode)."""
    study, storage = open_study(spec, fit_dir)  # a study of the other direction is refused before any training
    if spec.objective == "discrepancy":
        target_steps, target_episodes = read_target(ensure_target(spec, fit_dir, compose))
        target = statistics(target_steps, target_episodes, spec.curve_steps)
    active = FINISHED + (optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)
    if spec.agent is not None:
        amortized, agent_cfg = load_agent(spec.agent)
        torch.set_num_threads(parse_run(agent_cfg).train.threads)

    def objective(trial: optuna.Trial) -> float:
        trial.set_user_attr("worker", _worker())  # first, so the journal's reaper knows the trial's owner
        trials = study.get_trials(deepcopy=False)
        if sum(t.number < trial.number and t.state in active for t in trials) >= spec.n_trials:
            trial.set_user_attr("surplus", True)
            raise Surplus(f"trial {trial.number}: the trials before it already make fit.n_trials = {spec.n_trials}")
        params = {k: d.suggest(trial, k) for k, d in spec.space.items()}
        last_stats: list[dict] = []

        def measure(agent: Agent, cfg: DictConfig) -> float:
            steps, episodes = model_records(agent, cfg, spec, spec.eval_episodes)
            if spec.objective == "return":
                return float(episodes["return"].mean())
            stats = statistics(steps, episodes, spec.curve_steps)
            last_stats[:] = [stats_attr(stats)]  # the final report's, for the bootstrap
            if spec.bootstrap["model"]:  # the last report's episodes, for the bootstrap to redraw
                moments(steps, episodes, spec.curve_steps).save(moments_path(fit_dir, trial.number))
            return discrepancy(stats, target)

        if spec.agent is not None:  # evaluate the amortized agent at the point: no training, no reports
            value = measure(amortized, trial_config(spec, params))
            trial.set_user_attr(STATS, last_stats[0])
            print(f"trial {trial.number} {params}: {spec.objective} {value:.3f}", flush=True)
            return value
        cfg = compose(at_point(spec.overrides, params))
        total_steps = parse_run(cfg).train.total_steps
        reported: list[float] = []

        def on_eval(agent: Agent, update: int, env_steps: int) -> None:
            value = measure(agent, cfg)
            reported.append(value)
            trial.report(value, env_steps)
            if trial.should_prune():
                print(f"trial {trial.number} {params}: pruned, {spec.objective} {value:.3f} at {env_steps} steps",
                      flush=True)
                raise optuna.TrialPruned(f"{spec.objective} {value:.3f} at {env_steps} steps")

        run_dir = fit_dir / "trials" / f"{run_number(next(t for t in trials if t.number == trial.number)):04d}"
        cfg.train.resume = (run_dir / rundir.CHECKPOINT).is_file()
        if not (run_dir / rundir.SUMMARY).is_file():
            train(cfg, run_dir, on_eval)
        if not reported:
            # Trained to its end before its worker was killed (while writing model.pt, or after):
            # the final evaluation is that of the saved model.
            on_eval(load_agent(run_dir)[0], -1, total_steps)
        if last_stats:
            trial.set_user_attr(STATS, last_stats[0])
        print(f"trial {trial.number} {params}: {spec.objective} {reported[-1]:.3f}", flush=True)
        return reported[-1]

    def next_or_stop(study: optuna.Study, _: optuna.trial.FrozenTrial) -> None:
        if not _trial_due(study, storage, spec):
            study.stop()

    if _trial_due(study, storage, spec):
        study.optimize(objective, callbacks=[next_or_stop], catch=(Surplus,))
    return study


MOMENTS = "moments"  # a fit directory's folder of each trial's evaluation moments (<number>.npz)


def moments_path(fit_dir: Path, number: int) -> Path:
    return fit_dir / MOMENTS / f"{number:04d}.npz"


def intervals(complete: list, spec: FitSpec, fit_dir: Path) -> tuple[dict | None, dict]:
    """The best point's intervals (cogmodel/fit/bootstrap.py), each parameter's [low, high] (or
    choices), and what made them; writes each resample's best trial to ``bootstrap.csv`` and
    each trial's membership of the confidence set to ``confidence_set.csv``. None with
    the reason where there are none (``fit.bootstrap.resamples`` 0, or no trial recorded its
    statistics)."""
    about = {**spec.bootstrap, "unit": "target episodes, drawn with replacement",
             "refit": "every completed trial's discrepancy to the resample (no new evaluation)",
             "interval": "the values of the trials the resamples cannot rule out as the best (confidence_set.csv), "
                         "on to the nearest trial ruled out for this key's value alone, or the space's bound"}
    if not spec.bootstrap["resamples"]:
        return None, {**about, "note": "fit.bootstrap.resamples = 0: no intervals"}
    steps, episodes = read_target(spec.target or fit_dir / TARGET_STEPS)
    own = None
    if spec.bootstrap["model"]:
        paths = {t.number: moments_path(fit_dir, t.number) for t in complete if STATS in t.user_attrs}
        if all(p.is_file() for p in paths.values()):
            own = {n: Moments.load(p) for n, p in paths.items()}
        if own and len({m.count.shape[0] for m in own.values()}) > 1:
            own = None  # trials of different fit.eval_episodes: their episodes are not one draw's
        if own is None:
            about["model"] = False
            about["note"] = (f"the trials' own episodes were not redrawn: some completed trials saved no moments "
                             f"in {fit_dir / MOMENTS} (a worker on another machine, or trials run before) or they "
                             f"played different numbers of episodes")
        else:
            about["unit"] = "target episodes and each trial's own episodes (the same draw for every trial), " \
                            "drawn with replacement"
    found, rows, held = bootstrap(complete, spec.space, moments(steps, episodes, spec.curve_steps),
                                  spec.bootstrap["resamples"], spec.bootstrap["level"], spec.sampler_seed, own)
    if not found:
        return None, {**about, "note": "no completed trial recorded its statistics (trials run before intervals "
                                       "existed): no intervals"}
    rundir.write_csv(rows, fit_dir / "bootstrap.csv")
    rundir.write_csv(held, fit_dir / "confidence_set.csv")
    best = min(complete, key=lambda t: t.value) if spec.direction == "minimize" else None
    about.update(trials=len(held), set_trials=int(held.in_set.sum()),
                 best_share=float((rows.number == best.number).mean()) if best is not None else None)
    return found, about


def write_report(study: optuna.Study, spec: FitSpec, fit_dir: Path) -> dict:
    """trials.csv, best.json, Optuna's history and importance plots, and for a recovery
    recovery.csv and recovery.png; returns best.json's content.

    best.json names the objective and the study's direction, and holds the best completed trial
    (least discrepancy, or greatest return): its number, its final value under the objective's
    name, its parameters and the same as training overrides (``key=value``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trials = study.trials_dataframe()
    rundir.write_csv(trials, fit_dir / "trials.csv")
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    states = trials.state.value_counts().to_dict() if len(trials) else {}
    best = {"study": spec.study, "objective": spec.objective, "direction": spec.direction, "trials": states,
            "best": None}
    if complete:
        b = study.best_trial
        best["best"] = {"number": b.number, spec.objective: b.value, "params": b.params,
                        "overrides": at_point([], b.params)}
        if spec.bootstrap is not None:
            best["best"]["interval"], best["bootstrap"] = intervals(complete, spec, fit_dir)
    rundir.write_json(best, fit_dir / "best.json")
    plots = [("history.png", optuna.visualization.matplotlib.plot_optimization_history)]
    if len(complete) >= 2:
        # PED-ANOVA: Optuna's importance evaluator that needs no scikit-learn (fANOVA does).
        plots.append(("importance.png", lambda st: optuna.visualization.matplotlib.plot_param_importances(
            st, evaluator=optuna.importance.PedAnovaImportanceEvaluator())))
    for name, plot in plots:
        with plt.style.context("default"):  # Optuna's plots switch the global style; keep it theirs alone
            ax = plot(study)
            ax.figure.savefig(fit_dir / name, dpi=120, bbox_inches="tight")
            plt.close(ax.figure)
    if spec.truth and best["best"]:
        found = best["best"].get("interval") or {}
        rows = [{"parameter": k, "true": spec.truth[k], "recovered": best["best"]["params"][k],
                 "interval_low": found[k][0] if k in found else None,
                 "interval_high": found[k][-1] if k in found else None,
                 "covered": found[k][0] <= spec.truth[k] <= found[k][-1] if k in found else None,
                 "error": best["best"]["params"][k] - spec.truth[k],
                 "relative_error": (best["best"]["params"][k] - spec.truth[k]) / spec.truth[k] if spec.truth[k] else None,
                 "range_low": spec.space[k].low, "range_high": spec.space[k].high} for k in spec.space]
        table = pd.DataFrame(rows)
        rundir.write_csv(table, fit_dir / "recovery.csv")
        # Each completed trial's final discrepancy against its value of each parameter: how
        # sharply the behaviour pins the parameter down, beside the true and recovered values.
        done = trials[trials.state == "COMPLETE"]
        fig, axes = plt.subplots(1, len(rows), figsize=(4 * len(rows), 3.4), squeeze=False, layout="constrained")
        for ax, row in zip(axes[0], rows):
            ax.scatter(done[f"params_{row['parameter']}"], done["value"], s=18, color="0.4", label="completed trial")
            ax.axvline(row["true"], color="k", linewidth=1.5, label="true")
            ax.axvline(row["recovered"], color="tab:red", linestyle="--", linewidth=1.5, label="recovered (best)")
            if row["interval_low"] is not None:
                level = round(100 * spec.bootstrap["level"])
                ax.axvspan(row["interval_low"], row["interval_high"], color="tab:red", alpha=0.15, linewidth=0,
                           label=f"{level}% interval (bootstrap)")
            ax.set(xlim=(row["range_low"], row["range_high"]), xlabel=f"{row['parameter']} (search range)",
                   ylabel="discrepancy (mean squared z)")
        axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
        fig.suptitle(f"Parameter recovery, study {study.study_name}: {len(complete)} completed trials")
        fig.savefig(fit_dir / "recovery.png", dpi=120, bbox_inches="tight")
        plt.close(fig)
    return best
