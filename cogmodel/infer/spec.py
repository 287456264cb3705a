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
from cogmodel.schema import ConfigError, bad, check_keys, integer, key, require, section_keys

STEPS = ("simulate", "train", "discrepancy", "posterior", "calibrate", "recovery", "ledger")
METHODS = ("gaussian",)  # cogmodel/infer/estimator.py
FORMS = ("none", "diagonal", "group", "full", "shrunk")  # cogmodel/infer/discrepancy.py


@dataclass(frozen=True)
class EstimatorSpec:
    method: str = key(None, "the likelihood's estimator (cogmodel/infer/estimator.py)", "", "choice", choices=METHODS)
    members: int = key(None, "networks in the ensemble, each on a bootstrap resample", "networks", "int", lo=1, hi=64)
    hidden: int = key(None, "units per hidden layer", "units", "int", lo=1, hi=4096)
    layers: int = key(None, "hidden layers of each network", "layers", "int", lo=1, hi=64)
    batch: int = key(None, "simulations per gradient step", "episodes", "int", lo=2, hi=2**20)
    lr: float = key(None, "Adam's step size", "", "float", lo=0.0, hi=1.0, strict=True)
    max_epochs: int = key(None, "passes over the simulations at most", "epochs", "int", lo=1, hi=100_000)
    patience: int = key(
        None, "epochs without a better validation loss before training stops", "epochs", "int", lo=1, hi=100_000
    )
    validation: float = key(
        None, "share of the simulations held out to stop on", "", "float", lo=0.0, hi=1.0, strict=True
    )


@dataclass(frozen=True)
class PosteriorSpec:
    samples: int = key(None, "posterior samples drawn per target", "samples", "int", lo=1, hi=10**7)
    grid: int = key(None, "points per parameter of each stage's grid", "points", "int", lo=2, hi=256)
    stages: int = key(
        None, "grids, each over the box that holds the last one's posterior mass", "grids", "int", lo=1, hi=16
    )
    level: float = key(None, "probability of the reported central intervals", "", "float", lo=0.0, hi=1.0, strict=True)
    gate: float = key(
        None,
        "p-value below which a target lies beyond the gate (not to be trusted)",
        "",
        "float",
        lo=0.0,
        hi=1.0,
        strict=True,
    )


@dataclass(frozen=True)
class DiscrepancySpec:
    form: str = key(
        None,
        "the between-policy covariance added to the likelihood: none (the simulator is the model), "
        "its diagonal, each feature group's mean diagonal, full, or full shrunk towards the groups' diagonal",
        "",
        "choice",
        choices=FORMS,
    )
    ledger: Path = key(None, "the ledger whose specialists measure it (step=discrepancy, step=ledger)", "", "path")
    adjust: float = key(
        None,
        "the Laplace prior's scale of each feature's mean adjustment, fitted per target (robust synthetic "
        "likelihood); 0: none",
        "standard deviations of the mean feature under the likelihood",
        "float",
        lo=0.0,
    )

    @property
    def likelihood(self) -> str:
        """The likelihood's name in answer directories: the form, then ``-adjust<scale>`` where
        each target's features are adjusted."""
        return self.form + (f"-adjust{self.adjust:g}" if self.adjust else "")


@dataclass(frozen=True)
class CalibrateSpec:
    draws: int = key(None, "held-out truths drawn from the prior", "truths", "int", lo=1, hi=100_000)
    episodes: int = key(None, "target episodes per truth", "episodes", "int", lo=1, hi=10**6)
    widths: tuple[int, ...] = key(
        None,
        "target sizes of the width curve",
        "episodes",
        "int",
        lo=1,
        note="a non-empty list, each checked as an integer",
    )
    width_draws: int = key(
        None, "the first this many truths are also played at max(widths) episodes", "truths", "int", lo=0, hi=100_000
    )
    samples: int = key(None, "posterior samples per truth, for its ranks", "samples", "int", lo=1, hi=10**6)
    seed: int = key(None, "first game seed of the held-out truths' play", "", "int", lo=0, hi=2**62)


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
    discrepancy: DiscrepancySpec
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
    return bad(f"infer.{key}", value, allowed)


def _section(plain: dict, name: str, cls: type, **given: Any) -> Any:
    """Section ``infer.<name>`` read into ``cls``: exactly its keys, each checked as its field says."""
    require(plain[name], f"infer.{name}", section_keys(cls))
    return cls(**check_keys(cls, plain[name], f"infer.{name}", **given))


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
    for dim_key, dim in space_cfg.items():
        if not isinstance(dim, dict) or set(dim) != {"low", "high"}:
            raise _bad(f"space.{dim_key}", dim, "{low, high}: a uniform prior over that range")
    space = prior_space(space_cfg, agent_dir, run, "infer.space")
    for dim_key, dim in space.items():
        if not dim.low < dim.high:
            raise _bad(f"space.{dim_key}", space_cfg[dim_key], "low < high")
    estimator = _section(plain, "estimator", EstimatorSpec)
    posterior = _section(plain, "posterior", PosteriorSpec)
    discrepancy = _section(plain, "discrepancy", DiscrepancySpec)
    discrepancy = DiscrepancySpec(discrepancy.form, Path(discrepancy.ledger), discrepancy.adjust)
    require(plain["calibrate"], "infer.calibrate", section_keys(CalibrateSpec))
    widths = plain["calibrate"]["widths"]
    if not isinstance(widths, list) or not widths:
        raise _bad("calibrate.widths", widths, "a non-empty list of integers >= 1 (target episodes)")
    widths = [integer({"widths": w}, "infer.calibrate", "widths", 1) for w in widths]
    calibrate = _section(plain, "calibrate", CalibrateSpec, widths=tuple(sorted(set(widths))))
    if calibrate.width_draws > calibrate.draws:
        raise _bad("calibrate.width_draws", calibrate.width_draws, f"at most infer.calibrate.draws = {calibrate.draws}")
    spec = InferSpec(
        name=name,
        agent=agent_dir,
        space=space,
        features=check_groups(plain["features"], "infer.features"),
        simulations=integer(plain, "infer", "simulations", 2, 10**9),
        chunk=integer(plain, "infer", "chunk", 1, 10**7),
        seed=integer(plain, "infer", "seed", 0, 2**62),
        estimator=estimator,
        posterior=posterior,
        discrepancy=discrepancy,
        calibrate=calibrate,
        device=device,
    )
    return spec
