"""An inference's definition (sweeps/infer/<name>.yaml, chosen with ``+infer=<name>``), checked
whole before any work: every bad key is refused naming the key, its value and what is allowed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from cogmodel.agent.load import run_config
from cogmodel.config import RunConfig
from cogmodel.device import resolve_device
from cogmodel.infer.box import Dimension, dim_leaf, flat_keys, prior_keys, prior_space
from cogmodel.infer.features import check_groups
from cogmodel.infer.simulator import amortized_agent
from cogmodel.prior import PRIOR_PARAMS, ParamPrior, PriorConfig, fixed_values
from cogmodel.schema import ConfigError, integer, whole

STEPS = ("simulate", "train", "posterior", "calibrate", "recovery")
METHODS = ("gaussian",)  # cogmodel/infer/estimator.py
MAX = 2**31


@dataclass(frozen=True)
class EstimatorSpec:
    method: str  # one of METHODS
    members: int  # networks in the ensemble
    hidden: int  # units per hidden layer
    layers: int  # hidden layers of each network
    batch: int  # simulations per gradient step
    lr: float  # Adam's step size
    max_epochs: int  # passes over the simulations at most
    patience: int  # epochs without a better validation loss before training stops
    validation: float  # share of the simulations held out to stop on


@dataclass(frozen=True)
class PosteriorSpec:
    samples: int  # posterior samples drawn per target
    grid: int  # points per parameter of each stage's grid
    stages: int  # grids, each over the box that holds the last one's posterior mass
    level: float  # of the reported central intervals


@dataclass(frozen=True)
class CalibrateSpec:
    draws: int  # held-out truths drawn from the prior
    episodes: int  # target episodes per truth
    widths: tuple[int, ...]  # target sizes (episodes) of the width curve
    width_draws: int  # the first this many truths are also played at max(widths) episodes
    samples: int  # posterior samples per truth, for its ranks
    seed: int  # first game seed of the held-out truths' play


@dataclass(frozen=True)
class InferSpec:
    name: str
    agent: Path  # the amortized run
    space: dict[str, Dimension]  # search key (cog.<name>, p_stag) -> its uniform prior's range
    features: tuple[str, ...]  # feature groups (cogmodel/infer/features.py)
    simulations: int  # episodes simulated, each at its own draw from the prior
    chunk: int  # episodes per simulation file (the unit simulate resumes at)
    seed: int  # first game seed of the simulations
    estimator: EstimatorSpec
    posterior: PosteriorSpec
    calibrate: CalibrateSpec
    device: str = "cpu"  # the simulations' torch device (cogmodel/device.py); optional in the file

    @property
    def names(self) -> tuple[str, ...]:
        """The prior's parameter names, in the space's order (``cog.`` dropped)."""
        return tuple(k.removeprefix("cog.") for k in self.space)

    def prior(self, run: RunConfig) -> PriorConfig:
        """The simulations' prior: uniform over each range of the space, every other parameter
        fixed at the agent's own config value."""
        low_high = {k.removeprefix("cog."): (d.low, d.high) for k, d in self.space.items()}
        return PriorConfig(
            tuple(
                ParamPrior("uniform", *low_high[n]) if n in low_high else ParamPrior("fixed", v, v)
                for n, v in zip(PRIOR_PARAMS, fixed_values(run.env, run.cog))
            )
        )


def _bad(key: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"config key 'infer.{key}' = {value!r} is invalid: allowed {allowed}")


def _int(c: dict, key: str, lo: int = 1, hi: int = MAX, prefix: str = "") -> int:
    """The schema's integer (``1e3`` read as 1000, as every app reads an integer key)."""
    return integer(c, f"infer.{prefix}".rstrip("."), key, lo, hi)


def _float(c: dict, key: str, lo: float, hi: float, prefix: str = "") -> float:
    v = c.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo < v < hi:
        raise _bad(prefix + key, v, f"a number > {lo} and < {hi}")
    return float(v)


def _section(plain: dict, name: str, cls: type) -> dict:
    c = plain.get(name)
    keys = [f for f in cls.__dataclass_fields__]
    if not isinstance(c, dict) or set(c) != set(keys):
        raise _bad(name, c, f"a mapping of exactly {keys}")
    return c


def parse_infer(infer: DictConfig | dict) -> InferSpec:
    """``infer`` checked: every key before any work."""
    plain = OmegaConf.to_container(infer, resolve=True) if isinstance(infer, DictConfig) else dict(infer)
    allowed = [k for k in InferSpec.__dataclass_fields__ if k != "device"]
    device = plain.pop("device", "cpu") if isinstance(plain, dict) else "cpu"
    resolve_device(device, "infer.device")  # an unknown name or a device this machine lacks: refused here
    if not isinstance(plain, dict) or set(plain) != set(allowed):
        got = sorted(plain) if isinstance(plain, dict) else plain
        raise ConfigError(f"config section 'infer' = {got!r} is invalid: an inference file names exactly {allowed}")
    name = plain["name"]
    if not isinstance(name, str) or not name or "/" in name:
        raise _bad("name", name, "a non-empty name without '/' (the inference's directory, infer/<name>)")
    agent_dir, _ = amortized_agent(plain["agent"], "infer.agent")
    run = run_config(agent_dir)[1]
    space_cfg = flat_keys(plain["space"] or {}, "infer.space", dim_leaf)
    if not space_cfg:
        raise _bad("space", plain["space"], f"a mapping of some of {sorted(prior_keys(run))} to {{low, high}}")
    for key, dim in space_cfg.items():
        if not isinstance(dim, dict) or set(dim) != {"low", "high"}:
            raise _bad(f"space.{key}", dim, "{low, high}: a uniform prior over that range")
    space = prior_space(space_cfg, agent_dir, run, "infer.space")
    for key, dim in space.items():
        if not dim.low < dim.high:
            raise _bad(f"space.{key}", space_cfg[key], "low < high")
    e = _section(plain, "estimator", EstimatorSpec)
    if e["method"] not in METHODS:
        raise _bad("estimator.method", e["method"], f"one of {list(METHODS)}")
    estimator = EstimatorSpec(
        method=e["method"],
        members=_int(e, "members", 1, 64, "estimator."),
        hidden=_int(e, "hidden", 1, 4096, "estimator."),
        layers=_int(e, "layers", 1, 64, "estimator."),
        batch=_int(e, "batch", 2, 2**20, "estimator."),
        lr=_float(e, "lr", 0.0, 1.0, "estimator."),
        max_epochs=_int(e, "max_epochs", 1, 100_000, "estimator."),
        patience=_int(e, "patience", 1, 100_000, "estimator."),
        validation=_float(e, "validation", 0.0, 1.0, "estimator."),
    )
    p = _section(plain, "posterior", PosteriorSpec)
    posterior = PosteriorSpec(
        samples=_int(p, "samples", 1, 10**7, "posterior."),
        grid=_int(p, "grid", 2, 256, "posterior."),
        stages=_int(p, "stages", 1, 16, "posterior."),
        level=_float(p, "level", 0.0, 1.0, "posterior."),
    )
    c = _section(plain, "calibrate", CalibrateSpec)
    widths = [whole(w) for w in c["widths"]] if isinstance(c["widths"], list) else c["widths"]
    if (
        not isinstance(widths, list)
        or not widths
        or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in widths)
    ):
        raise _bad("calibrate.widths", widths, "a non-empty list of integers >= 1 (target episodes)")
    calibrate = CalibrateSpec(
        draws=_int(c, "draws", 1, 100_000, "calibrate."),
        episodes=_int(c, "episodes", 1, 10**6, "calibrate."),
        widths=tuple(sorted(set(widths))),
        width_draws=_int(c, "width_draws", 0, 100_000, "calibrate."),
        samples=_int(c, "samples", 1, 10**6, "calibrate."),
        seed=_int(c, "seed", 0, 2**62, "calibrate."),
    )
    if calibrate.width_draws > calibrate.draws:
        raise _bad("calibrate.width_draws", calibrate.width_draws, f"at most infer.calibrate.draws = {calibrate.draws}")
    spec = InferSpec(
        name=name,
        agent=agent_dir,
        space=space,
        features=check_groups(plain["features"], "infer.features"),
        simulations=_int(plain, "simulations", 2, 10**9),
        chunk=_int(plain, "chunk", 1, 10**7),
        seed=_int(plain, "seed", 0, 2**62),
        estimator=estimator,
        posterior=posterior,
        calibrate=calibrate,
        device=device,
    )
    return spec
