"""Priors and points: the cognitive parameters drawn per game (conf/prior/), and a point of a
prior, where an amortized agent is evaluated (conf/evaluate.yaml, fits).

A prior is checked against a run's game and eyes (its ``env`` and ``cog`` sections,
cogmodel/config.py), which this module reads but does not import, so that the run's config
(:class:`cogmodel.config.RunConfig`) can hold a prior.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig, OmegaConf

from cogmodel.schema import CONF_DIR, ConfigError, as_dict, bad, floating, fraction, require

if TYPE_CHECKING:
    from cogmodel.config import CogConfig, EnvConfig

# What a prior may draw, one value per game at each reset, in the order of the engine's (B, n)
# table of drawn values (``StagHunt.params``): five eye parameters of ``cog`` and A's stag probability.
PRIOR_PARAMS = (
    "rho_ocular",
    "rho_smear",
    "fixation_ms",
    "gaze_cost_weight",
    "saccade_ms_per_deg",
    "saccade_ms_intercept",
    "p_stag",
)
PRIOR_DISTS = ("fixed", "uniform", "log_uniform")


def fixed_values(env: EnvConfig, cog: CogConfig) -> tuple[float, ...]:
    """Each of :data:`PRIOR_PARAMS` at the config's own value: ``cog.<name>``, and for ``p_stag``
    the stag probability of ``env.partner_mix`` (0 where the mix leaves the stag policy out)."""
    return tuple(
        dict(env.partner_mix).get("stag", 0.0) if name == "p_stag" else float(getattr(cog, name))
        for name in PRIOR_PARAMS
    )


@dataclass(frozen=True)
class ParamPrior:
    """One parameter's distribution over [low, high], in the parameter's own unit (ms, deg/deg, px,
    reward per second, a probability). ``fixed``: low == high, the config's own value."""

    dist: str  # one of PRIOR_DISTS; log_uniform is uniform in log(value), low > 0
    low: float
    high: float
    edges: float = 0.0  # probability that a draw is a bound itself (low or high, half each), not from dist
    # A fixed parameter a conditioned agent is still told, over this (low, high): the scale of the
    # amortized agent a fine-tuned one starts from (conf/prior/at_point.yaml); None: not told.
    scale: tuple[float, float] | None = None

    @property
    def told_range(self) -> tuple[float, float] | None:
        """The range a conditioned agent is told this parameter over, or None where it is not told."""
        return self.scale if self.fixed else (self.low, self.high)

    @property
    def fixed(self) -> bool:
        """Every game gets the same value (so the engine may keep the shared, cheaper code)."""
        return self.low == self.high


@dataclass(frozen=True)
class PriorConfig:
    """A distribution for each of :data:`PRIOR_PARAMS`, drawn per game at each reset (conf/prior/).
    A parameter the config leaves out is fixed at its ``cog`` (or ``env.partner_mix``) value."""

    params: tuple[ParamPrior, ...]  # one per PRIOR_PARAMS name, in that order

    def __getitem__(self, name: str) -> ParamPrior:
        return self.params[PRIOR_PARAMS.index(name)]

    @property
    def varying(self) -> tuple[str, ...]:
        """The names whose values differ between games."""
        return tuple(n for n, p in zip(PRIOR_PARAMS, self.params) if not p.fixed)

    @property
    def told(self) -> tuple[str, ...]:
        """The names a conditioned agent is told: those that vary, and fixed ones given a scale."""
        return tuple(n for n, p in zip(PRIOR_PARAMS, self.params) if p.told_range is not None)

    def told_scale(self) -> dict[str, tuple[str, float, float]]:
        """What a conditioned agent's told values mean: each told name's (dist, low, high) over which
        it is mapped to [-1, 1] (a fixed one's scale as uniform)."""
        return {
            n: ("log_uniform" if p.dist == "log_uniform" else "uniform", *p.told_range)
            for n, p in zip(PRIOR_PARAMS, self.params)
            if p.told_range is not None
        }

    def outside(self, env: EnvConfig, cog: CogConfig) -> list[str]:
        """The parameters whose config value lies outside this prior, as ``name = value not in
        [low, high]`` (empty where the config's point is one the prior draws)."""
        return [
            f"{n} = {v!r} not in [{p.low!r}, {p.high!r}]"
            for n, v, p in zip(PRIOR_PARAMS, fixed_values(env, cog), self.params)
            if not p.low <= v <= p.high
        ]

    @classmethod
    def from_cfg(cls, cfg: Any, env: EnvConfig, cog: CogConfig, prefix: str = "prior") -> PriorConfig:
        c = as_dict(cfg)
        if not isinstance(c, Mapping):
            raise bad(prefix, c, f"a mapping from parameter names among {list(PRIOR_PARAMS)} to distributions")
        unknown = [k for k in c if k not in PRIOR_PARAMS]
        if unknown:
            raise ConfigError(f"config section '{prefix}' has unknown key(s) {unknown}; allowed {list(PRIOR_PARAMS)}")
        params = []
        for name, value in zip(PRIOR_PARAMS, fixed_values(env, cog)):
            params.append(
                _param_prior(c[name], f"{prefix}.{name}", name, value)
                if name in c
                else ParamPrior("fixed", value, value)
            )
        prior = cls(tuple(params))
        if "rho_smear" in prior.varying and cog.acuity != "pyramid":
            raise bad(
                f"{prefix}.rho_smear",
                c["rho_smear"],
                f"a fixed rho_smear with cog.acuity={cog.acuity!r} (rho_smear is the pyramid's smear; "
                f"cog.half_res_deg sets the blur there)",
            )
        names = {n for n, _ in env.partner_mix}
        if "p_stag" in prior.varying and names != {"stag", "plant"}:
            raise bad(
                f"{prefix}.p_stag",
                c["p_stag"],
                f"a fixed p_stag unless env.partner_mix names exactly 'stag' and 'plant' (it names {sorted(names)})",
            )
        return prior


def _param_prior(c: Any, key: str, name: str, value: float) -> ParamPrior:
    """One entry of a prior: ``{dist: fixed}`` (at the config's ``value``; with ``low`` and
    ``high``, a conditioned agent is still told it, over that range, which must hold ``value``) or
    ``{dist: uniform | log_uniform, low: .., high: .., edges: ..}``, each bound in the range the
    parameter's own key allows; ``edges`` (optional, in [0, 1], default 0) puts that probability
    on the two bounds."""
    if not isinstance(c, Mapping) or "dist" not in c:
        raise bad(
            key, c, f"a mapping with 'dist' among {list(PRIOR_DISTS)} (and low, high, optionally edges, unless fixed)"
        )
    dist = c["dist"]
    if dist not in PRIOR_DISTS:
        raise bad(f"{key}.dist", dist, f"one of {list(PRIOR_DISTS)}")
    check = fraction if name == "p_stag" else floating  # the checks of the parameter's own key
    if dist == "fixed":  # the value lives once, in cog (or env.partner_mix)
        require(c, key, ("dist", "low", "high"), optional=("low", "high"))
        if "low" not in c and "high" not in c:
            return ParamPrior(dist, value, value)
        require(c, key, ("dist", "low", "high"))  # a scale has both bounds
        low, high = check(c, key, "low"), check(c, key, "high")
        if not low < high:
            raise bad(key, f"low={low!r}, high={high!r}", "low < high for a fixed parameter's told scale")
        if not low <= value <= high:
            raise bad(key, f"low={low!r}, high={high!r}", f"a told scale that holds the config's value {value!r}")
        return ParamPrior(dist, value, value, scale=(low, high))
    require(c, key, ("dist", "low", "high", "edges"), optional=("edges",))
    low, high = check(c, key, "low"), check(c, key, "high")
    edges = fraction(c, key, "edges") if "edges" in c else 0.0
    if low > high:
        raise bad(key, f"low={low!r}, high={high!r}", "low <= high")
    if dist == "log_uniform" and low <= 0.0:
        raise bad(f"{key}.low", low, "a number > 0 for a log_uniform prior")
    return ParamPrior(dist, low, high, edges)


def parse_prior(cfg: Any, env: EnvConfig, cog: CogConfig) -> PriorConfig | None:
    """The checked ``prior`` section of a composed config; None where it has none (``prior: null``,
    the default, and every run made before priors existed)."""
    prior = cfg.get("prior") if isinstance(cfg, (Mapping, DictConfig)) else None
    return None if prior is None else PriorConfig.from_cfg(prior, env, cog)


def load_prior(name: str, env: EnvConfig, cog: CogConfig) -> PriorConfig:
    """The checked prior ``conf/prior/<name>.yaml`` around ``env`` and ``cog`` (outside a Hydra app)."""
    return PriorConfig.from_cfg(OmegaConf.load(CONF_DIR / "prior" / f"{name}.yaml"), env, cog)


# ---- a point of a prior: where an amortized agent is evaluated (conf/evaluate.yaml, fits) -------


def parse_point(cfg: Any) -> dict[str, float]:
    """The point a config names: each of :data:`PRIOR_PARAMS` it sets, ``cog.<name>`` for the
    eye parameters and the top-level ``p_stag`` for A's mix, checked as the parameter's own key
    (null or absent: left out, the run's own value)."""
    point = {}
    cog = cfg.get("cog")
    cog = as_dict(cog) if isinstance(cog, (Mapping, DictConfig)) else cog
    if cog is not None and not isinstance(cog, Mapping):
        raise bad("cog", cog, f"a mapping of some of {list(PRIOR_PARAMS[:-1])} to values (null: the run's own)")
    for name in PRIOR_PARAMS[:-1]:
        if cog is not None and cog.get(name) is not None:
            point[name] = floating(cog, "cog", name)
    if cfg.get("p_stag") is not None:
        point["p_stag"] = fraction(cfg, "", "p_stag")
    return point


def config_at(cfg: DictConfig, point: Mapping[str, float]) -> DictConfig:
    """A copy of a training run's composed ``cfg`` moved to ``point`` (:func:`parse_point`): its
    ``cog`` values replaced, and ``p_stag`` as the mix {stag: p_stag, plant: 1 - p_stag}."""
    out = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    for name, value in point.items():
        if name != "p_stag":
            out.cog[name] = value
        elif set(in_play := [k for k, p in out.env.partner_mix.items() if p is not None]) != {"stag", "plant"}:
            raise bad(
                "p_stag",
                value,
                f"null for a run whose env.partner_mix names {sorted(in_play)}, not exactly 'stag' and 'plant'",
            )
        else:
            out.env.partner_mix.stag, out.env.partner_mix.plant = value, 1.0 - value
    return out
