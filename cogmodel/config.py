"""Every parameter of a run, read from the composed config and checked before any work starts.

Every default lives in ``conf/`` (``env/stag_hunt.yaml``, ``cog/human.yaml``, ``agent/lstm.yaml``,
``train/ppo.yaml``); the dataclasses here hold no second default. ``load_config`` reads those files (for users outside a Hydra app,
such as ``gymnasium.make``), and ``EnvConfig.from_cfg`` / ``CogConfig.from_cfg`` check every
value and raise :class:`ConfigError` naming the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from omegaconf import DictConfig, OmegaConf

# conf/ of the source tree, installed as the package cogmodel.conf (pyproject.toml's package-dir):
# a directory on disk in the wheel and the editable install alike.
CONF_DIR = Path(str(resources.files("cogmodel.conf")))
DEFAULT_ENV = "stag_hunt"
DEFAULT_COG = "human"

# The names env.partner_mix may use: agent A's scripted policies (cogmodel/env/partner.py
# holds one function for each, under these names).
PARTNER_POLICIES = ("stag", "plant")
VIEWS = ("glimpse", "board")  # agent.view
GAZES = ("learned", "centre")  # agent.gaze
FRAMES = ("retinotopic", "spatiotopic")  # agent.frame
# Keys that do not change what a run computes, so a resumed run may set them differently.
FREE_KEYS = ("train.resume", "train.progress", "train.tensorboard")
# Keys that say how a run was carried out, measured or logged, not what was trained: left out
# when finding what a set of runs varies (seed too, whose runs are replications).
NOT_TRAINED = FREE_KEYS + ("train.threads", "train.eval_every", "train.eval_episodes", "train.eval_seed",
                           "train.checkpoint_every")


INT_MAX = 2**63 - 1  # torch.long: every seed, count and step counter is one
FLOAT32_MAX = 3.4028234663852886e38  # the engine's and the network's tensors are float32
FLOAT32_TINY = 2.0**-126  # the least normal float32


SECTION_KEYS = ("env", "cog", "agent", "train", "fit")  # top-level keys that hold a section: null is missing


class ConfigError(ValueError):
    """A config value outside what the model allows; the message names key, value and range."""


def _bad(key: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"config key '{key}' = {value!r} is invalid: allowed {allowed}")


def _key(prefix: str, key: str) -> str:
    """A key's full name: ``prefix.key``, or ``key`` for a top-level key (prefix "")."""
    return f"{prefix}.{key}" if prefix else key


def _int(section: Mapping, prefix: str, key: str, lo: int, hi: int = INT_MAX) -> int:
    """An integer in [lo, hi]; a float of integer value (``2e6``, as YAML and Hydra read it) is
    taken as that integer."""
    value = section[key]
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise _bad(_key(prefix, key), section[key], f"an integer >= {lo}" + (f" and <= {hi}" if hi < INT_MAX else
                                                                              f" and < 2**63"))
    return value


def _float(section: Mapping, prefix: str, key: str, lo: float = 0.0, strict: bool = False) -> float:
    value = section[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < lo or (strict and value == lo):
        raise _bad(_key(prefix, key), value, f"a finite number {'>' if strict else '>='} {lo}")
    return float(value)


def _number(section: Mapping, prefix: str, key: str) -> float:
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _bad(_key(prefix, key), value, "a finite number")
    return float(value)


def _bool(section: Mapping, prefix: str, key: str) -> bool:
    value = section[key]
    if not isinstance(value, bool):
        raise _bad(_key(prefix, key), value, "true or false")
    return value


def _fraction(section: Mapping, prefix: str, key: str) -> float:
    value = _float(section, prefix, key)
    if value > 1.0:
        raise _bad(_key(prefix, key), value, "a number in [0, 1]")
    return value


def _keys(cls: type) -> tuple[str, ...]:
    """The config keys of a section: its dataclass's fields, in order (each key named once, there)."""
    return tuple(f.name for f in fields(cls))


def _plain(cfg: Any) -> dict:
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return dict(cfg)


@dataclass(frozen=True)
class EnvConfig:
    """The game (SPEC section 1) and its display (section 2)."""

    width: int  # cells
    height: int  # cells
    n_plants: int
    max_steps: int  # T, steps
    cell_px: int  # px
    deg_per_image: float  # degrees spanned by the image's longer side
    reward_stag_together: float
    reward_stag_alone: float
    reward_plant: float
    move_cost: float
    partner_mix: tuple[tuple[str, float], ...]  # (policy name, probability), in config order

    @property
    def image_px(self) -> tuple[int, int]:
        """(height, width) of the state image in px."""
        return self.height * self.cell_px, self.width * self.cell_px

    @property
    def px_per_deg(self) -> float:
        return max(self.image_px) / self.deg_per_image

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    @classmethod
    def from_cfg(cls, cfg: Any, prefix: str = "env") -> "EnvConfig":
        c = _plain(cfg)
        # The three reward_<outcome> fields are read from one mapping, env.rewards.<outcome>.
        rewards_keys = tuple(k.removeprefix("reward_") for k in _keys(cls) if k.startswith("reward_"))
        _require(c, prefix, tuple(dict.fromkeys("rewards" if k.startswith("reward_") else k for k in _keys(cls))))
        width = _int(c, prefix, "width", 2)
        height = _int(c, prefix, "height", 1)
        n_plants = _int(c, prefix, "n_plants", 1)
        # Reset needs the stag and every plant off the two start cells; a respawn needs one cell
        # free of both agents, the stag and the other plants.
        if width * height < n_plants + 3:
            raise _bad(f"{prefix}.width x {prefix}.height", f"{width} x {height}",
                       f"at least {prefix}.n_plants + 3 = {n_plants + 3} cells for 2 agents, "
                       f"the stag and {n_plants} plant(s)")
        rewards = c["rewards"]
        _require(rewards, f"{prefix}.rewards", rewards_keys)
        mix = c["partner_mix"]
        if not isinstance(mix, Mapping) or not mix:
            raise _bad(f"{prefix}.partner_mix", mix, f"a mapping from {PARTNER_POLICIES} to probabilities")
        for name, p in mix.items():
            if name not in PARTNER_POLICIES:
                raise _bad(f"{prefix}.partner_mix.{name}", p, f"policy names among {PARTNER_POLICIES}")
            _float(mix, f"{prefix}.partner_mix", name)
        total = sum(float(p) for p in mix.values())
        if abs(total - 1.0) > 1e-6:
            raise _bad(f"{prefix}.partner_mix", mix, f"probabilities summing to 1 (they sum to {total:g})")
        cell_px = _int(c, prefix, "cell_px", 1)
        deg_per_image = _float(c, prefix, "deg_per_image", strict=True)
        longest_px = max(width, height) * cell_px
        # A flat image in front of the eye spans less than 180 degrees, and one px must span a
        # normal float32 angle (the gaze is computed in float32 degrees).
        if deg_per_image >= 180.0 or deg_per_image / longest_px < FLOAT32_TINY:
            raise _bad(f"{prefix}.deg_per_image", deg_per_image,
                       f"a number < 180 (degrees of visual angle) and >= {longest_px} px x {FLOAT32_TINY:.3g} "
                       f"(one px a normal float32 angle)")
        return cls(
            width=width,
            height=height,
            n_plants=n_plants,
            max_steps=_int(c, prefix, "max_steps", 1),
            cell_px=cell_px,
            deg_per_image=deg_per_image,
            reward_stag_together=_number(rewards, f"{prefix}.rewards", "stag_together"),
            reward_stag_alone=_number(rewards, f"{prefix}.rewards", "stag_alone"),
            reward_plant=_number(rewards, f"{prefix}.rewards", "plant"),
            move_cost=_float(c, prefix, "move_cost"),
            partner_mix=tuple((str(k), float(v)) for k, v in mix.items()),
        )


@dataclass(frozen=True)
class CogConfig:
    """Agent B's eyes (SPEC sections 2 and 3)."""

    rho_ocular: float  # landing s.d. per unit amplitude (deg/deg)
    saccade_ms_per_deg: float  # ms/deg
    saccade_ms_intercept: float  # ms
    fixation_ms: float  # ms
    gaze_cost_weight: float  # reward per second of gaze time
    patch_px: int  # px
    n_scales: int
    scale_factor: int
    rho_smear: float  # blur sigma of patch i = rho_smear * 2**i, px of the reduced patch

    def block_px(self, i: int) -> int:
        """Image px averaged into one px of patch i (per side)."""
        return self.scale_factor**i

    @classmethod
    def from_cfg(cls, cfg: Any, env: EnvConfig, prefix: str = "cog") -> "CogConfig":
        c = _plain(cfg)
        _require(c, prefix, _keys(cls))
        patch_px = _int(c, prefix, "patch_px", 1)
        if patch_px > min(env.image_px):
            raise _bad(f"{prefix}.patch_px", patch_px,
                       f"at most the image's shorter side, {min(env.image_px)} px (env.cell_px x cells)")
        n_scales = _int(c, prefix, "n_scales", 1)
        scale_factor = _int(c, prefix, "scale_factor", 1)
        # Each pyramid level averages whole blocks of a cell's sprite (cogmodel/vision/glimpse.py),
        # so the widest block must tile a cell exactly.
        # (Past cell_px's bit length the power exceeds cell_px: refused without computing it.)
        widest = scale_factor ** min(n_scales - 1, env.cell_px.bit_length())
        if env.cell_px % widest:
            shown = widest if n_scales - 1 <= env.cell_px.bit_length() else f"{scale_factor}**{n_scales - 1}"
            raise _bad(f"{prefix}.scale_factor", scale_factor,
                       f"a value whose power scale_factor**(n_scales-1) = {shown} divides "
                       f"env.cell_px = {env.cell_px}")
        rho_smear = _float(c, prefix, "rho_smear")
        if rho_smear * 2.0 ** min(n_scales - 1, 1000) > FLOAT32_MAX:
            raise _bad(f"{prefix}.n_scales", n_scales,
                       f"a count whose widest blur, {prefix}.rho_smear x 2**(n_scales-1), is a float32 "
                       f"(at most {FLOAT32_MAX:.3g} px)")
        return cls(
            rho_ocular=_float(c, prefix, "rho_ocular"),
            saccade_ms_per_deg=_float(c, prefix, "saccade_ms_per_deg"),
            saccade_ms_intercept=_float(c, prefix, "saccade_ms_intercept"),
            fixation_ms=_float(c, prefix, "fixation_ms"),
            gaze_cost_weight=_float(c, prefix, "gaze_cost_weight"),
            patch_px=patch_px,
            n_scales=n_scales,
            scale_factor=scale_factor,
            rho_smear=rho_smear,
        )


@dataclass(frozen=True)
class AgentConfig:
    """Widths of agent B's network (SPEC section 4; cogmodel/agent/model.py)."""

    kernel_px: int  # side of the encoder's square convolution kernel, also its stride, px of a patch
    channels: int  # convolution output channels
    hidden: int  # width of the combined glimpse + location code
    memory: int  # LSTM hidden units
    view: str  # what the encoder reads: "glimpse" (SPEC's eyes) or "board" (every cell, an ablation)
    gaze: str  # "learned" (the gaze head chooses) or "centre" (eye movements disabled, an ablation)
    memory_norm: bool  # the heads read the LSTM's output through a LayerNorm
    frame: str  # where the encoder places each tile: "retinotopic" (patch position) or "spatiotopic" (board cell)
    conditioned: bool  # told the episode's drawn parameters (normalised over the prior): an amortized agent
    told_heads: bool  # the heads read the told parameters too, beside the memory (conditioned agents only)
    told_memory: bool  # an episode's memory starts from the told parameters, not zeros (conditioned agents only)

    @classmethod
    def from_cfg(cls, cfg: Any, cog: CogConfig, prefix: str = "agent") -> "AgentConfig":
        c = _plain(cfg)
        _require(c, prefix, _keys(cls))
        kernel_px = _int(c, prefix, "kernel_px", 1)
        if cog.patch_px % kernel_px:
            raise _bad(f"{prefix}.kernel_px", kernel_px, f"a divisor of cog.patch_px = {cog.patch_px}")
        for key, allowed in (("view", VIEWS), ("gaze", GAZES), ("frame", FRAMES)):
            if c[key] not in allowed:
                raise _bad(f"{prefix}.{key}", c[key], f"one of {list(allowed)}")
        conditioned = _bool(c, prefix, "conditioned")
        told = {key: _bool(c, prefix, key) for key in ("told_heads", "told_memory")}
        for key, value in told.items():
            if value and not conditioned:
                raise _bad(f"{prefix}.{key}", True, f"false unless {prefix}.conditioned is true (experiment=amortized): "
                                                    "only a conditioned agent is told anything")
        return cls(kernel_px=kernel_px, channels=_int(c, prefix, "channels", 1),
                   hidden=_int(c, prefix, "hidden", 1), memory=_int(c, prefix, "memory", 1),
                   view=c["view"], gaze=c["gaze"], memory_norm=_bool(c, prefix, "memory_norm"),
                   frame=c["frame"], conditioned=conditioned, **told)


@dataclass(frozen=True)
class TrainConfig:
    """PPO and the run around it (SPEC section 4; cogmodel/train/loop.py)."""

    total_steps: int  # env steps over all games
    num_envs: int  # games stepped together
    rollout_steps: int  # steps per game between updates
    lr: float  # Adam step size at the start
    anneal_lr: bool  # linearly to 0 over the run
    gamma: float
    gae_lambda: float
    clip: float  # PPO ratio clip
    clip_value_loss: bool
    ent_coef: float  # weight of the move head's entropy
    gaze_ent_coef: float  # weight of the gaze head's entropy
    vf_coef: float
    intent_coef: float  # weight of the intent head's cross-entropy
    max_grad_norm: float
    epochs: int
    minibatches: int
    norm_adv: bool
    told_advantages: bool  # advantages scaled by their size at the game's told values (conditioned agents only)
    told_gaze_entropy: bool  # gaze entropy bonus weighted by the advantages' size at the told values (conditioned only)
    eval_every: int  # updates between evaluations (and one at the end)
    eval_episodes: int  # per evaluation and mode (greedy, sampled)
    eval_seed: int  # evaluation game i is seeded eval_seed + i, the same for every run
    checkpoint_every: int  # updates between checkpoints
    threads: int  # torch CPU threads
    resume: bool  # continue the run directory's last checkpoint
    progress: bool  # show a progress bar
    tensorboard: bool  # write TensorBoard scalars into the run directory

    @property
    def batch_steps(self) -> int:
        """Env steps per update."""
        return self.num_envs * self.rollout_steps

    @property
    def num_updates(self) -> int:
        return max(1, self.total_steps // self.batch_steps)

    @classmethod
    def from_cfg(cls, cfg: Any, prefix: str = "train") -> "TrainConfig":
        c = _plain(cfg)
        ints = ("total_steps", "num_envs", "rollout_steps", "epochs", "minibatches", "eval_every",
                "eval_episodes", "checkpoint_every", "threads")
        floats = ("lr", "clip", "ent_coef", "gaze_ent_coef", "vf_coef", "intent_coef", "max_grad_norm")
        fractions = ("gamma", "gae_lambda")
        bools = ("anneal_lr", "clip_value_loss", "norm_adv", "told_advantages", "told_gaze_entropy", "resume", "progress",
                 "tensorboard")
        _require(c, prefix, _keys(cls))
        values = {k: _int(c, prefix, k, 1) for k in ints}
        values.update({k: _float(c, prefix, k) for k in floats})
        values.update({k: _fraction(c, prefix, k) for k in fractions})
        values.update({k: _bool(c, prefix, k) for k in bools})
        values["eval_seed"] = _int(c, prefix, "eval_seed", 0, INT_MAX - values["eval_episodes"])
        for key in ("lr", "max_grad_norm"):  # at 0 the weights never move
            if values[key] == 0.0:
                raise _bad(f"{prefix}.{key}", 0.0, "a finite number > 0")
        if values["total_steps"] < values["num_envs"] * values["rollout_steps"]:
            raise _bad(f"{prefix}.total_steps", values["total_steps"],
                       f"at least one update's steps, {prefix}.num_envs x {prefix}.rollout_steps = "
                       f"{values['num_envs'] * values['rollout_steps']}")
        if values["eval_episodes"] > values["total_steps"]:
            raise _bad(f"{prefix}.eval_episodes", values["eval_episodes"],
                       f"at most {prefix}.total_steps = {values['total_steps']} (an evaluation of more episodes "
                       f"than the training has steps measures more than it trains)")
        if values["minibatches"] > values["num_envs"]:
            raise _bad(f"{prefix}.minibatches", values["minibatches"],
                       f"at most {prefix}.num_envs = {values['num_envs']} (each holds whole episode segments)")
        return cls(**values)


def _require(section: Any, prefix: str, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    """``section`` is a mapping holding exactly ``keys``, and any of ``optional`` (prefix "": the
    top level of an app's config)."""
    where = f"config section '{prefix}'" if prefix else "the config"
    if not isinstance(section, Mapping):
        raise _bad(prefix, section, f"a mapping with keys {list(keys)}")
    missing = [_key(prefix, k) for k in keys
               if k not in optional and (k not in section or section[k] is None and k in SECTION_KEYS)]
    if missing:
        raise ConfigError(f"{where} lacks key(s) {missing}; it needs {list(keys)}")
    unknown = [_key(prefix, k) for k in section if k not in keys]
    if unknown:
        raise ConfigError(f"{where} has unknown key(s) {unknown}; allowed {list(keys)}")


def require_top(cfg: Any, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    """An app's composed config holds exactly ``keys`` at its top level (``+foo=1`` is refused,
    ``cog=null`` too), of which ``optional`` may be absent (a defaults list's ``null`` group)."""
    _require(cfg, "", keys, optional)


def load_config(overrides: Mapping | None = None) -> DictConfig:
    """The default ``env`` and ``cog`` sections from ``conf/``, with ``overrides`` merged on top.

    ``overrides`` is a nested mapping such as ``{"env": {"width": 7}, "cog": {"rho_ocular": 0.05}}``,
    or a composed Hydra config holding those two sections.
    """
    base = OmegaConf.create({
        "env": OmegaConf.load(CONF_DIR / "env" / f"{DEFAULT_ENV}.yaml"),
        "cog": OmegaConf.load(CONF_DIR / "cog" / f"{DEFAULT_COG}.yaml"),
    })
    if overrides:
        extra = {k: v for k, v in _plain(overrides).items() if k not in ("env", "cog")}
        if extra:
            raise ConfigError(f"config overrides have unknown section(s) {sorted(extra)}; allowed ['env', 'cog']")
        for key in ("env", "cog"):
            if key in overrides:
                section = _plain(overrides[key])
                if key == "env" and "partner_mix" in section:
                    # A mix replaces the default one whole: a policy left out has probability 0.
                    base.env.partner_mix = section["partner_mix"]
                base[key] = OmegaConf.merge(base[key], section)
    return base


@dataclass(frozen=True)
class PlayConfig:
    """The keys every app that plays episodes has at its top level (conf/baselines.yaml,
    conf/evaluate.yaml)."""

    episodes: int  # per player (baselines) or per run (evaluate)
    num_envs: int  # games stepped together
    seed: int  # game j is seeded seed + j
    threads: int  # torch CPU threads


def check_play(cfg: Any) -> PlayConfig:
    """``episodes``, ``num_envs`` and ``threads`` at least 1, ``seed`` at least 0, and every
    game's seed ``seed + episodes`` below 2**63 (seeds are torch.long)."""
    values = {k: _int(cfg, "", k, 1) for k in ("episodes", "num_envs", "threads")}
    values["seed"] = _int(cfg, "", "seed", 0, INT_MAX - values["episodes"])
    return PlayConfig(**values)


def parse(cfg: Any) -> tuple[EnvConfig, CogConfig]:
    """Checked game and eye parameters from a config holding ``env`` and ``cog`` sections."""
    env = EnvConfig.from_cfg(cfg["env"])
    return env, CogConfig.from_cfg(cfg["cog"], env)


@dataclass(frozen=True)
class RunConfig:
    """Everything a training run reads, checked: the game, the eyes, the network and PPO."""

    env: EnvConfig
    cog: CogConfig
    agent: AgentConfig
    train: TrainConfig
    seed: int  # training game i is seeded seed * train.num_envs + i; also seeds the network and sampling
    prior: PriorConfig | None  # per-game draws of the eyes and A's mix (conf/prior/); None: every game at cog's values


def parse_run(cfg: Any) -> RunConfig:
    """A checked :class:`RunConfig` from a composed ``conf/train.yaml``."""
    env, cog = parse(cfg)
    train = TrainConfig.from_cfg(cfg["train"])
    # Training game i is seeded seed * num_envs + i, a torch.long.
    seed = _int(cfg, "", "seed", 0, INT_MAX // train.num_envs - 1)
    agent, prior = AgentConfig.from_cfg(cfg["agent"], cog), parse_prior(cfg, env, cog)
    if agent.conditioned and (prior is None or not prior.varying):
        raise _bad("agent.conditioned", True, "false unless a prior draws some parameter per game (prior=default, "
                                              "or experiment=amortized); there is nothing to tell the agent")
    if train.told_advantages and not agent.conditioned:
        raise _bad("train.told_advantages", True, "false unless agent.conditioned is true (experiment=amortized): "
                                                  "the advantages are scaled by what the agent is told")
    if train.told_gaze_entropy and not agent.conditioned:
        raise _bad("train.told_gaze_entropy", True, "false unless agent.conditioned is true (experiment=amortized): "
                                                    "the gaze entropy is weighted by what the agent is told")
    return RunConfig(env, cog, agent, train, seed, prior)


# ---- the prior: cognitive parameters drawn per game (conf/prior/) --------------------------------

# What a prior may draw, one value per game at each reset, in the order of the engine's (B, n)
# table of drawn values (``StagHunt.params``): five eye parameters of ``cog`` and A's stag probability.
PRIOR_PARAMS = ("rho_ocular", "rho_smear", "fixation_ms", "gaze_cost_weight", "saccade_ms_per_deg",
                "saccade_ms_intercept", "p_stag")
PRIOR_DISTS = ("fixed", "uniform", "log_uniform")


def fixed_values(env: EnvConfig, cog: CogConfig) -> tuple[float, ...]:
    """Each of :data:`PRIOR_PARAMS` at the config's own value: ``cog.<name>``, and for ``p_stag``
    the stag probability of ``env.partner_mix`` (0 where the mix leaves the stag policy out)."""
    return tuple(dict(env.partner_mix).get("stag", 0.0) if name == "p_stag" else float(getattr(cog, name))
                 for name in PRIOR_PARAMS)


@dataclass(frozen=True)
class ParamPrior:
    """One parameter's distribution over [low, high], in the parameter's own unit (ms, deg/deg, px,
    reward per second, a probability). ``fixed``: low == high, the config's own value."""

    dist: str  # one of PRIOR_DISTS; log_uniform is uniform in log(value), low > 0
    low: float
    high: float
    edges: float = 0.0  # probability that a draw is a bound itself (low or high, half each), not from dist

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

    def outside(self, env: EnvConfig, cog: CogConfig) -> list[str]:
        """The parameters whose config value lies outside this prior, as ``name = value not in
        [low, high]`` (empty where the config's point is one the prior draws)."""
        return [f"{n} = {v!r} not in [{p.low!r}, {p.high!r}]"
                for n, v, p in zip(PRIOR_PARAMS, fixed_values(env, cog), self.params) if not p.low <= v <= p.high]

    @classmethod
    def from_cfg(cls, cfg: Any, env: EnvConfig, cog: CogConfig, prefix: str = "prior") -> "PriorConfig":
        c = _plain(cfg)
        if not isinstance(c, Mapping):
            raise _bad(prefix, c, f"a mapping from parameter names among {list(PRIOR_PARAMS)} to distributions")
        unknown = [k for k in c if k not in PRIOR_PARAMS]
        if unknown:
            raise ConfigError(f"config section '{prefix}' has unknown key(s) {unknown}; allowed {list(PRIOR_PARAMS)}")
        params = []
        for name, value in zip(PRIOR_PARAMS, fixed_values(env, cog)):
            params.append(_param_prior(c[name], f"{prefix}.{name}", name, value) if name in c
                          else ParamPrior("fixed", value, value))
        prior = cls(tuple(params))
        names = {n for n, _ in env.partner_mix}
        if "p_stag" in prior.varying and names != {"stag", "plant"}:
            raise _bad(f"{prefix}.p_stag", c["p_stag"], f"a fixed p_stag unless env.partner_mix names exactly 'stag' "
                                                         f"and 'plant' (it names {sorted(names)})")
        return prior


def _param_prior(c: Any, key: str, name: str, value: float) -> ParamPrior:
    """One entry of a prior: ``{dist: fixed}`` (at the config's ``value``) or ``{dist: uniform |
    log_uniform, low: .., high: .., edges: ..}``, each bound in the range the parameter's own key
    allows; ``edges`` (optional, in [0, 1], default 0) puts that probability on the two bounds."""
    if not isinstance(c, Mapping) or "dist" not in c:
        raise _bad(key, c, f"a mapping with 'dist' among {list(PRIOR_DISTS)} (and low, high, optionally edges, unless fixed)")
    dist = c["dist"]
    if dist not in PRIOR_DISTS:
        raise _bad(f"{key}.dist", dist, f"one of {list(PRIOR_DISTS)}")
    if dist == "fixed":  # the value lives once, in cog (or env.partner_mix)
        _require(c, key, ("dist",))
        return ParamPrior(dist, value, value)
    _require(c, key, ("dist", "low", "high", "edges"), optional=("edges",))
    check = _fraction if name == "p_stag" else _float  # the checks of the parameter's own key
    low, high = check(c, key, "low"), check(c, key, "high")
    edges = _fraction(c, key, "edges") if "edges" in c else 0.0
    if low > high:
        raise _bad(key, f"low={low!r}, high={high!r}", "low <= high")
    if dist == "log_uniform" and low <= 0.0:
        raise _bad(f"{key}.low", low, "a number > 0 for a log_uniform prior")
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
    cog = _plain(cog) if isinstance(cog, (Mapping, DictConfig)) else cog
    if cog is not None and not isinstance(cog, Mapping):
        raise _bad("cog", cog, f"a mapping of some of {list(PRIOR_PARAMS[:-1])} to values (null: the run's own)")
    for name in PRIOR_PARAMS[:-1]:
        if cog is not None and cog.get(name) is not None:
            point[name] = _float(cog, "cog", name)
    if cfg.get("p_stag") is not None:
        point["p_stag"] = _fraction(cfg, "", "p_stag")
    return point


def config_at(cfg: DictConfig, point: Mapping[str, float]) -> DictConfig:
    """A copy of a training run's composed ``cfg`` moved to ``point`` (:func:`parse_point`): its
    ``cog`` values replaced, and ``p_stag`` as the mix {stag: p_stag, plant: 1 - p_stag}."""
    out = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    for name, value in point.items():
        if name != "p_stag":
            out.cog[name] = value
        elif set(out.env.partner_mix) != {"stag", "plant"}:
            raise _bad("p_stag", value, f"null for a run whose env.partner_mix names {sorted(out.env.partner_mix)}, "
                                        "not exactly 'stag' and 'plant'")
        else:
            out.env.partner_mix = {"stag": value, "plant": 1.0 - value}
    return out
