"""A checked fit definition (sweeps/fit/<name>.yaml under the key ``fit``), one class per mode:
:class:`TrainedFit` (each trial trains at its point), :class:`AmortizedFit` (each trial evaluates
an amortized agent there), :class:`AmortizedRecovery` (one amortized fit per truth) and recipe
tuning (cogmodel/fit/recipe.py's :class:`~cogmodel.fit.recipe.RecipeTuning`, ``fit.objective:
return``), each holding only its own keys beside those of every search (:class:`FitSpec`).

Every key is checked before any work, each refused with the key, its value and what is allowed:
the objective, the counts and seeds, the search space (cogmodel/fit/space.py), the target or
the truth it is generated from, the storage, the pruner and the bootstrap; and for an amortized
fit (``fit.agent``) its agent, the agent's prior the space must lie in, and a recovery's truths
and specialists.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

from omegaconf import DictConfig, OmegaConf

from cogmodel import schema
from cogmodel.config import parse_run
from cogmodel.fit.space import NOT_LEARNED, Compose, at_point, check_space, kind_of, not_learned
from cogmodel.infer.box import SECTIONS, Dimension, dim_leaf, dimension, flat_keys, is_kind, prior_space
from cogmodel.infer.simulator import (
    AMORTIZED,
    amortized_agent,
    amortized_point,
    config_at,
    specialist_truth,
    trained_run,
)
from cogmodel.infer.target import TARGET_FORMS, check_target_game, read_target
from cogmodel.schema import INT_MAX, ConfigError, check_keys, integer, require, section_keys, whole

PRUNERS = ("median", "threshold", "none")
OBJECTIVES = {"discrepancy": "minimize", "return": "maximize"}  # fit.objective -> the study's direction
# Fit keys only a discrepancy reads.
DISCREPANCY_ONLY = ("target", "truth", "target_episodes", "curve_steps", "bootstrap", "truths", "specialists")
MAX_TRUTHS = 1000  # of an amortized recovery (each is a study of its own)
MAX_RESAMPLES = 100_000  # bootstrap resamples (each a pass over the trials' statistics)
MAX_COUNT = 2**62 - 1  # of trials, episodes, seconds and steps


# Every key a fit file may name, whatever its mode.
FIT_KEYS = (
    "name",
    "study",
    "objective",
    "target",
    "truth",
    "space",
    "overrides",
    "n_trials",
    "eval_episodes",
    "eval_seed",
    "target_episodes",
    "curve_steps",
    "storage",
    "heartbeat_s",
    "grace_s",
    "sampler_seed",
    "pruner",
    "bootstrap",
    "agent",
    "truths",
    "specialists",
)


@dataclass(frozen=True)
class FitSpec:
    """What every Optuna search over a run's config holds (sweeps/fit/<name>.yaml, under the key
    ``fit``); :meth:`from_cfg` gives the mode's own: :class:`TrainedFit`, :class:`AmortizedFit`,
    :class:`AmortizedRecovery` or :class:`cogmodel.fit.recipe.RecipeTuning`."""

    objective: ClassVar[str] = "discrepancy"  # to the target, minimised; a recipe's: "return", maximised
    amortized: ClassVar[bool] = False  # its trials evaluate an amortized agent instead of training

    name: str
    study: str
    space: dict[str, Dimension]
    n_trials: int  # finished (complete or pruned) trials wanted in the study, all workers together
    eval_episodes: int  # per report
    eval_seed: int
    storage: str | None  # None: a journal file in the fit directory
    heartbeat_s: int  # seconds between a running trial's heartbeats (RDB), and between a waiting worker's looks
    grace_s: int  # seconds without a heartbeat (RDB) or owner (journal) after which a running trial is retried
    sampler_seed: int
    pruner: dict[str, Any]

    @property
    def direction(self) -> str:
        """The study's direction: "minimize" a discrepancy, "maximize" a return."""
        return OBJECTIVES[self.objective]

    @classmethod
    def from_cfg(cls, fit: DictConfig, compose: Compose) -> FitSpec:
        """Check every key before any work; ``compose`` builds trial configs to check the space."""
        plain = OmegaConf.to_container(fit, resolve=True)
        allowed = set(FIT_KEYS)
        unknown = sorted(set(plain) - allowed)
        if unknown:
            raise ConfigError(f"config section 'fit' has unknown key(s) {unknown}; allowed {sorted(allowed)}")
        # Every fit file names these; the code keeps no second default for them.
        required = (
            "name",
            "objective",
            "space",
            "n_trials",
            "eval_episodes",
            "storage",
            "heartbeat_s",
            "grace_s",
            "sampler_seed",
            "pruner",
        )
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
                raise ConfigError(
                    f"config key(s) {given} only apply to fit.objective 'discrepancy': objective "
                    f"'return' reads no target; remove them or set them to null"
                )
        counts = ("n_trials", "eval_episodes", "heartbeat_s", "grace_s") + (
            ("target_episodes", "curve_steps") if discrepancy_keys else ()
        )
        for key in counts:
            plain[key] = integer(plain, "fit", key, 1, MAX_COUNT)
        if plain["grace_s"] <= plain["heartbeat_s"]:
            raise ConfigError(
                f"config key 'fit.grace_s' = {plain['grace_s']!r} is invalid: allowed an integer greater "
                f"than fit.heartbeat_s = {plain['heartbeat_s']!r} (a live trial misses no heartbeat "
                f"for a grace period)"
            )
        overrides = list(plain.get("overrides") or [])
        agent_dir = plain.get("agent")
        space_cfg = flat_keys(plain.get("space") or {}, "fit.space", dim_leaf)
        if not space_cfg:
            raise ConfigError(
                f"config key 'fit.space' = {space_cfg!r} is invalid: allowed a mapping of cog, train or "
                f"agent keys to {{low, high, log}} or {{choices: [...]}}, e.g. "
                f"{{cog.rho_ocular: {{low: 0.0, high: 0.1}}}}"
            )
        truth = flat_keys(plain.get("truth") or {}, "fit.truth", lambda v: not isinstance(v, dict))
        if agent_dir is not None:  # an amortized fit: its trials evaluate the agent, none trains
            agent_dir, base = amortized_agent(agent_dir)
            run = parse_run(base)
            if overrides:
                raise _fit_bad(
                    "overrides",
                    overrides,
                    "[] with fit.agent: its trials play the agent's own game and "
                    "eyes at the point drawn and train nothing",
                )
            space = prior_space(space_cfg, agent_dir, run)
            if truth:
                amortized_point(agent_dir, truth, "fit.truth")
        else:
            base = compose(overrides)
            run = parse_run(base)  # the trials' common settings, checked, and each key's type
            space = {}
            for key, dim in space_cfg.items():
                why = not_learned(key)
                if why:
                    raise ConfigError(
                        f"config key 'fit.space' names '{key}', which is not a setting of what a trial "
                        f"learns ({why}): a search may not name {sorted(NOT_LEARNED)}"
                    )
                section, _, name = key.partition(".")
                if section not in SECTIONS or name not in base[section]:
                    allowed = {s: [n for n in base[s] if not not_learned(f"{s}.{n}")] for s in SECTIONS}
                    raise ConfigError(
                        f"config key 'fit.space' names '{key}': allowed <section>.<key> for sections "
                        f"{list(SECTIONS)}, keys {allowed}"
                    )
                space[key] = dimension(key, dim, kind_of(run, base, section, name))
            check_space(space, overrides, base, compose)
            if truth:
                parse_run(compose(at_point(overrides, truth)))
        truths, specialists = _recoveries(plain, agent_dir, base, space)
        target = plain.get("target")
        if target is not None and not isinstance(target, str):
            raise _fit_bad("target", target, f"{TARGET_FORMS}, or null")
        if discrepancy_keys and target is None and not truth and not truths and not specialists:
            raise ConfigError(
                f"config key 'fit.target' = None is invalid: allowed {TARGET_FORMS}, or give "
                f"fit.truth to generate one (parameter recovery)"
            )
        if target is not None:
            if truths or specialists:
                raise _fit_bad(
                    "target", target, "null with fit.truths or fit.specialists (a recovery makes its own targets)"
                )
            read_target(target)  # its errors now, not after the first training
            check_target_game(target, run.env, space, "fit.agent's" if agent_dir is not None else "the trials'")
        if truth:
            missing = sorted(set(space) - set(truth))
            if missing:
                raise ConfigError(
                    f"config key 'fit.truth' lacks {missing}: a recovery needs a true value for every key of fit.space"
                )
        pruner = _pruner(plain["pruner"])
        if agent_dir is not None and pruner["name"] != "none":
            raise _fit_bad(
                "pruner.name",
                pruner["name"],
                "'none' with fit.agent: an amortized fit evaluates each trial once, with nothing to prune",
            )
        bootstrap = _bootstrap(plain.get("bootstrap")) if discrepancy_keys else None
        # The trials' own boards unless the fit names others; a report's episodes are seeded from here on.
        seeds = {"eval_seed": plain.get("eval_seed", run.train.eval_seed), "sampler_seed": plain["sampler_seed"]}
        eval_seed, plain["sampler_seed"] = (
            integer(seeds, "fit", k, 0, INT_MAX - plain["eval_episodes"]) for k in seeds
        )
        if agent_dir is not None and eval_seed + plain["eval_episodes"] + plain["target_episodes"] > 2**63 - 1:
            raise ConfigError(
                f"config key 'fit.eval_seed' = {eval_seed!r} is invalid: an amortized recovery's targets "
                f"are seeded from fit.eval_seed + fit.eval_episodes on; allowed an integer < 2**63 - "
                f"fit.eval_episodes - fit.target_episodes"
            )
        storage = plain["storage"]
        if storage is not None and not (isinstance(storage, str) and re.fullmatch(r"[a-z][a-z0-9+]*://.+", storage)):
            raise ConfigError(
                f"config key 'fit.storage' = {storage!r} is invalid: allowed null (a journal file in "
                f"the fit directory) or an RDB URL such as postgresql://user@host/db or "
                f"sqlite:///fit.db"
            )
        for key in ("name", "study"):
            v = plain.get(key, "name")
            if v is not None and (not isinstance(v, str) or not re.fullmatch(r"[A-Za-z0-9._-]+", v)):
                raise ConfigError(
                    f"config key 'fit.{key}' = {v!r} is invalid: allowed a non-empty name of letters, "
                    f"digits, '.', '_' and '-' (it names the fit's directory)"
                )
        common = dict(
            name=plain["name"],
            study=plain.get("study") or plain["name"],
            space=space,
            n_trials=plain["n_trials"],
            eval_episodes=plain["eval_episodes"],
            eval_seed=eval_seed,
            storage=storage,
            heartbeat_s=plain["heartbeat_s"],
            grace_s=plain["grace_s"],
            sampler_seed=plain["sampler_seed"],
            pruner=pruner,
        )
        if objective == "return":
            from cogmodel.fit.recipe import RecipeTuning

            return RecipeTuning(**common, overrides=overrides)
        found = dict(target_episodes=plain["target_episodes"], curve_steps=plain["curve_steps"], bootstrap=bootstrap)
        target = Path(target) if target is not None else None
        if agent_dir is None:
            return TrainedFit(**common, **found, target=target, truth=truth, overrides=overrides)
        if truths or specialists:
            return AmortizedRecovery(**common, **found, agent=agent_dir, truths=truths, specialists=specialists)
        return AmortizedFit(**common, **found, agent=agent_dir, target=target, truth=truth)


@dataclass(frozen=True)
class DiscrepancyFit(FitSpec):
    """A fit to target behaviour: the least discrepancy to its target, with intervals."""

    target_episodes: int  # episodes of a generated target
    curve_steps: int  # steps of the gaze-distance curves
    bootstrap: dict[str, Any]  # {resamples, level, model} of the intervals


@dataclass(frozen=True)
class TrainedFit(DiscrepancyFit):
    """A fit whose every trial trains agent B at its point (``fit.overrides`` for all of them)."""

    target: Path | None  # a file or directory of records; None: made from ``truth`` (a recovery)
    truth: dict[str, Any]  # true values of the space's keys, where the target is made from them
    overrides: list[str]  # of conf/train.yaml, for every trial and the truth's training


@dataclass(frozen=True)
class AmortizedFit(DiscrepancyFit):
    """A fit whose trials evaluate an amortized agent at their point of its prior (``fit.agent``)."""

    amortized: ClassVar[bool] = True

    agent: Path  # the amortized run
    target: Path | None  # a file or directory of records; None: the agent's play at ``truth``
    truth: dict[str, Any]


@dataclass(frozen=True)
class AmortizedRecovery(DiscrepancyFit):
    """An amortized agent's recovery: one :class:`AmortizedFit` per truth, drawn from its prior or
    a specialist's own point (cogmodel/fit/recovery.py)."""

    amortized: ClassVar[bool] = True

    agent: Path  # the amortized run
    truths: int  # truths drawn from the agent's prior, each fitted
    specialists: tuple[Path, ...]  # runs trained at one point, each a truth

    def fit_of(self, study: str, truth: dict[str, float], target: Path | None = None) -> AmortizedFit:
        """The fit of one truth: study ``study``, its target the records ``target`` or (None)
        the agent's own play at ``truth``."""
        common = {f.name: getattr(self, f.name) for f in fields(AmortizedFit) if f.name not in ("target", "truth")}
        return AmortizedFit(**{**common, "study": study, "target": target, "truth": truth})


def _fit_bad(key: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"config key 'fit.{key}' = {value!r} is invalid: allowed {allowed}")


def trial_config(spec: AmortizedFit, params: dict[str, Any]) -> DictConfig:
    """An amortized fit's config of one point: the agent's own, moved there (checked in its prior)."""
    return config_at(spec.agent, params)


def _recoveries(plain: dict, agent_dir: Path | None, base: DictConfig, space: dict) -> tuple[int, tuple[Path, ...]]:
    """``fit.truths`` and ``fit.specialists`` checked: an amortized recovery's truths drawn from
    the prior, and runs trained at one point each (of the agent's game and eyes, inside the space)."""
    truths, specialists = whole(plain.get("truths", 0)), plain.get("specialists") or []
    if isinstance(truths, bool) or not isinstance(truths, int) or not 0 <= truths <= MAX_TRUTHS:
        raise _fit_bad("truths", truths, f"an integer >= 0 and <= {MAX_TRUTHS} (truths drawn from fit.agent's prior)")
    if not isinstance(specialists, list):
        raise _fit_bad("specialists", specialists, "a list of run directories, each trained at one point")
    if (truths or specialists) and agent_dir is None:
        raise _fit_bad(
            "truths" if truths else "specialists",
            truths or specialists,
            "0 and [] without fit.agent (they recover an amortized agent's parameters)",
        )
    if (truths or specialists) and plain.get("truth"):
        raise _fit_bad("truth", plain["truth"], "{} with fit.truths or fit.specialists (each truth is made there)")
    out = []
    for i, path in enumerate(specialists):
        key = f"fit.specialists[{i}]"
        run_dir, cfg = trained_run(path, key)
        if cfg.get("prior") is not None:
            raise ConfigError(
                f"config key '{key}' = '{path}' is invalid: it was trained over a prior; allowed a run "
                f"trained at one point (a specialist)"
            )
        point = specialist_truth(cfg, space)
        searched = {("env", "partner_mix") if k == "p_stag" else ("cog", k.removeprefix("cog.")) for k in space}
        for section in ("env", "cog"):  # the agent's game and eyes, but for the space's parameters
            for name, value in base[section].items():
                if (section, name) not in searched and cfg[section].get(name) != value:
                    raise ConfigError(
                        f"config key '{key}' = '{path}' is invalid: its {section}.{name} = "
                        f"{cfg[section].get(name)!r} differs from fit.agent's {value!r}, and the fit "
                        f"does not search it; allowed runs of fit.agent's game and eyes"
                    )
        bad = [
            f"{k} = {v!r} not in [{space[k].low!r}, {space[k].high!r}]"
            for k, v in point.items()
            if not space[k].low <= v <= space[k].high
        ]
        if bad:
            raise ConfigError(
                f"config key '{key}' = '{path}' is invalid: its point lies outside fit.space "
                f"({'; '.join(bad)}); allowed runs trained inside it"
            )
        out.append(run_dir)
    return truths, tuple(out)


@dataclass(frozen=True)
class Bootstrap:
    """``fit.bootstrap``: the intervals of a discrepancy fit's best point (cogmodel/fit/bootstrap.py)."""

    resamples: int = schema.key(
        200, "resamples of the trials' statistics (0: no intervals)", "resamples", "int", hi=MAX_RESAMPLES
    )
    level: float = schema.key(0.95, "probability of the intervals", "", "float", lo=0.0, hi=1.0, strict=True)
    model: bool = schema.key(
        True, "redraw each trial's own evaluation episodes too (false: the target's alone)", "", "bool"
    )


def _bootstrap(given: Any) -> dict[str, Any]:
    """``fit.bootstrap`` checked as its fields say, as a mapping."""
    require(given, "fit.bootstrap", section_keys(Bootstrap))
    return check_keys(Bootstrap, given, "fit.bootstrap")


PRUNER_KEYS = {
    "median": {"startup_trials": "trials before any is pruned", "warmup_steps": "env steps"},
    "threshold": {"lower": "prunes a return below it", "upper": "prunes a discrepancy above it"},
    "none": {},
}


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
        raise ConfigError(
            f"config key 'fit.pruner' = {pruner!r} is invalid: no pruner has key(s) {unknown}; "
            f"allowed name and {sorted(known)}"
        )
    if name == "median":
        for key in keys:
            pruner[key] = integer(pruner, "fit.pruner", key, 0, MAX_COUNT)
    if name == "threshold":
        bounds = {k: pruner[k] for k in keys if pruner.get(k) is not None}
        if not bounds:
            raise ConfigError(
                f"config key 'fit.pruner' = {pruner!r} is invalid: a threshold pruner needs a number "
                f"'lower' (prunes a return below it) or 'upper' (a discrepancy above it)"
            )
        for key, v in bounds.items():
            if not is_kind(v, float):
                raise ConfigError(f"config key 'fit.pruner.{key}' = {v!r} is invalid: allowed a finite number")
    return pruner
