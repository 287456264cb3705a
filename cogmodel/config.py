"""The model's sections of a run, read from the composed config and checked before any work starts.

Each key of the groups ``env``, ``cog``, ``agent`` and ``train`` is defined once, by its dataclass
field here (:func:`cogmodel.schema.key`: its default, type, range, unit and meaning). The group
files in ``conf/`` (``env/stag_hunt.yaml``, ``cog/human.yaml``, ``agent/lstm.yaml``,
``train/ppo.yaml``) are written from those fields by ``python -m cogmodel.groups``, which also
lists them for the docs, so neither is typed by hand. ``load_config`` reads the files (for users
outside a Hydra app, such as ``gymnasium.make``), each section's ``from_cfg`` checks every value
and raises :class:`~cogmodel.schema.ConfigError` naming the key, the value and what is allowed,
and :func:`parse_run` checks a training run's whole config (its prior through cogmodel/prior.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from omegaconf import DictConfig, OmegaConf

from cogmodel.prior import PriorConfig, parse_prior
from cogmodel.schema import (
    CONF_DIR,
    FLOAT32_MAX,
    FLOAT32_TINY,
    INT_MAX,
    ConfigError,
    as_dict,
    bad,
    check_key,
    check_keys,
    defaults,
    integer,
    key,
    require,
    require_nested,
    section_keys,
)

DEFAULT_ENV = "stag_hunt"
DEFAULT_COG = "human"

# The names env.partner_mix may use: agent A's scripted policies (cogmodel/env/partner.py
# holds one for each, under these names; their parameters are env.partners.<name>.<key>).
PARTNER_POLICIES = ("stag", "plant", "switcher", "hesitant", "follower", "noisy")
VIEWS = ("glimpse", "board")  # agent.view
GAZES = ("learned", "centre")  # agent.gaze
ACUITIES = ("pyramid", "eccentricity")  # cog.acuity (cogmodel/vision/glimpse.py)
DEVICES = ("cpu", "cuda", "auto")  # train.device and the apps' device (cogmodel/device.py); auto: cuda if any
# Keys that do not change what a run computes, so a resumed run may set them differently.
# train.device is not one: the checkpoint's sampling generator state is of its device's kind
# (the CPU's Mersenne Twister, CUDA's Philox), so a run resumes on the device it started on.
FREE_KEYS = ("train.resume", "train.progress", "train.tensorboard")
# Keys that say how a run was carried out, measured or logged, not what was trained: left out
# when finding what a set of runs varies (seed too, whose runs are replications).
NOT_TRAINED = FREE_KEYS + (
    "train.threads",
    "train.device",
    "train.eval_every",
    "train.eval_episodes",
    "train.eval_seed",
    "train.checkpoint_every",
)


@dataclass(frozen=True)
class EnvConfig:
    """The game (the model, section 1) and its display (section 2)."""

    width: int = key(5, "board width", "cells", "int", lo=2, note="width x height >= n_plants + 3")
    height: int = key(5, "board height", "cells", "int", lo=1)
    n_plants: int = key(2, "plants on the board", "", "int", lo=1)
    max_steps: int = key(
        30,
        "T: the episode ends after this many steps at the latest (a terminal, not a truncation)",
        "steps",
        "int",
        lo=1,
    )
    cell_px: int = key(
        32, "side of a cell; the state image is (cell_px x height) x (cell_px x width) x 3", "px", "int", lo=1
    )
    deg_per_image: float = key(
        4.0,
        "visual angle spanned by the image's longer side (160 px: 40 px/deg)",
        "deg",
        strict=True,
        note="< 180, and one px at least a normal float32 angle",
    )
    reward_stag_together: float = key(
        5.0, "B's payoff for reaching the stag with A there too", "reward", "number", name="rewards.stag_together"
    )
    reward_stag_alone: float = key(
        -5.0, "B's payoff for reaching the stag without A", "reward", "number", name="rewards.stag_alone"
    )
    reward_plant: float = key(1.0, "B's payoff for reaching a plant", "reward", "number", name="rewards.plant")
    move_cost: float = key(0.1, "paid by B for each of UP, DOWN, LEFT, RIGHT; STAND is free", "reward")
    # Every policy is a key, so that a plain override sets any of them; one at null is out of play.
    partner_mix: tuple[tuple[str, float], ...] = key(
        {"stag": 0.8, "plant": 0.2, **{name: None for name in PARTNER_POLICIES[2:]}},
        "agent A's policies and the probability of drawing each at reset; A's policy set (the intent "
        "head's classes, the observer's prior, the step tables' policy columns) is the policies at a "
        "number, 0 included; null: out of play",
        "",
        "mix",
        choices=PARTNER_POLICIES,
    )
    # The parameters of A's policies (the model, section 1), one subsection per policy that has any.
    switcher_hazard: float = key(
        0.1,
        "switcher: probability of switching to its other target before each of its moves after the first, "
        "until it has switched once (mean 1 / hazard steps to the switch)",
        "1/step",
        "fraction",
        name="partners.switcher.hazard",
    )
    switcher_stag_first: float = key(
        0.5,
        "switcher: probability that its first target is the stag (else the plant a forager heads for)",
        "",
        "fraction",
        name="partners.switcher.stag_first",
    )
    hesitant_steps: int = key(
        3,
        "hesitant: the number of steps it STANDs at the start before it commits",
        "steps",
        "int",
        lo=0,
        name="partners.hesitant.steps",
    )
    hesitant_stag: float = key(
        0.5,
        "hesitant: probability that it commits to the stag (else the plant a forager heads for)",
        "",
        "fraction",
        name="partners.hesitant.stag",
    )
    noisy_epsilon: float = key(
        0.2,
        "noisy: probability that a move is uniform over the five moves instead of the stag hunter's",
        "",
        "fraction",
        name="partners.noisy.epsilon",
    )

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
    def from_cfg(cls, cfg: Any, prefix: str = "env") -> EnvConfig:
        c = as_dict(cfg)
        if isinstance(c, Mapping) and "partners" not in c:
            # A run made before A had policies with parameters: its mix names none of them, so
            # the defaults stand in without changing what it computes.
            c = {**c, "partners": defaults(cls)["partners"]}
        require(c, prefix, section_keys(cls))
        width, height, n_plants = (check_key(c, prefix, f) for f in fields(cls)[:3])
        # Reset needs the stag and every plant off the two start cells; a respawn needs one cell
        # free of both agents, the stag and the other plants.
        if width * height < n_plants + 3:
            raise bad(
                f"{prefix}.width x {prefix}.height",
                f"{width} x {height}",
                f"at least {prefix}.n_plants + 3 = {n_plants + 3} cells for 2 agents, the stag and {n_plants} plant(s)",
            )
        require_nested(c, prefix, cls, "rewards")
        require_nested(c, prefix, cls, "partners")
        values = check_keys(cls, c, prefix, width=width, height=height, n_plants=n_plants)
        longest_px = max(width, height) * values["cell_px"]
        deg_per_image = values["deg_per_image"]
        # A flat image in front of the eye spans less than 180 degrees, and one px must span a
        # normal float32 angle (the gaze is computed in float32 degrees).
        if deg_per_image >= 180.0 or deg_per_image / longest_px < FLOAT32_TINY:
            raise bad(
                f"{prefix}.deg_per_image",
                deg_per_image,
                f"a number < 180 (degrees of visual angle) and >= {longest_px} px x {FLOAT32_TINY:.3g} "
                f"(one px a normal float32 angle)",
            )
        return cls(**values)


@dataclass(frozen=True)
class CogConfig:
    """Agent B's eyes (the model, sections 2 and 3): the cognitive parameters a researcher sweeps and fits."""

    rho_ocular: float = key(
        0.01, "ocular motor noise: landing s.d. per axis = rho_ocular x saccade amplitude", "deg/deg"
    )
    saccade_ms_per_deg: float = key(
        2.7, "saccade duration = saccade_ms_per_deg x amplitude + saccade_ms_intercept", "ms/deg"
    )
    saccade_ms_intercept: float = key(37.0, "saccade duration at zero amplitude", "ms")
    fixation_ms: float = key(200.0, "duration of every fixation, paid every step", "ms")
    gaze_cost_weight: float = key(0.1, "gaze cost per step = weight x (saccade_ms + fixation_ms) / 1000", "reward/s")
    patch_px: int = key(
        16, "side of every reduced glimpse patch", "px", "int", lo=1, note="at most the image's shorter side"
    )
    n_scales: int = key(4, "patches in the pyramid", "", "int", lo=1, note="rho_smear x 2**(n_scales-1) a float32")
    scale_factor: int = key(
        2,
        "patch i covers patch_px x scale_factor**i image px",
        "",
        "int",
        lo=1,
        note="scale_factor**(n_scales-1) divides env.cell_px",
    )
    rho_smear: float = key(
        0.3,
        "peripheral smearing: blur sigma of patch i = rho_smear x 2**i (with acuity=pyramid)",
        "px of the reduced patch",
    )
    acuity: str = key(
        "pyramid",
        "how resolution falls away from the gaze: pyramid (each patch blurred at rho_smear x 2**i) or "
        "eccentricity (each px blurred by its eccentricity, Geisler & Perry 1998, at half_res_deg)",
        "",
        "choice",
        choices=ACUITIES,
    )
    half_res_deg: float = key(
        2.3,
        "with acuity=eccentricity: the eccentricity at which resolution halves (Geisler & Perry's e2)",
        "deg",
        strict=True,
    )

    def block_px(self, i: int) -> int:
        """Image px averaged into one px of patch i (per side)."""
        return self.scale_factor**i

    @classmethod
    def from_cfg(cls, cfg: Any, env: EnvConfig, prefix: str = "cog") -> CogConfig:
        c = as_dict(cfg)
        require(c, prefix, section_keys(cls))
        f = {x.name: x for x in fields(cls)}
        patch_px = check_key(c, prefix, f["patch_px"])
        if patch_px > min(env.image_px):
            raise bad(
                f"{prefix}.patch_px",
                patch_px,
                f"at most the image's shorter side, {min(env.image_px)} px (env.cell_px x cells)",
            )
        n_scales, scale_factor = check_key(c, prefix, f["n_scales"]), check_key(c, prefix, f["scale_factor"])
        # Each pyramid level averages whole blocks of a cell's sprite (cogmodel/vision/glimpse.py),
        # so the widest block must tile a cell exactly.
        # (Past cell_px's bit length the power exceeds cell_px: refused without computing it.)
        widest = scale_factor ** min(n_scales - 1, env.cell_px.bit_length())
        if env.cell_px % widest:
            shown = widest if n_scales - 1 <= env.cell_px.bit_length() else f"{scale_factor}**{n_scales - 1}"
            raise bad(
                f"{prefix}.scale_factor",
                scale_factor,
                f"a value whose power scale_factor**(n_scales-1) = {shown} divides env.cell_px = {env.cell_px}",
            )
        rho_smear = check_key(c, prefix, f["rho_smear"])
        if rho_smear * 2.0 ** min(n_scales - 1, 1000) > FLOAT32_MAX:
            raise bad(
                f"{prefix}.n_scales",
                n_scales,
                f"a count whose widest blur, {prefix}.rho_smear x 2**(n_scales-1), is a float32 "
                f"(at most {FLOAT32_MAX:.3g} px)",
            )
        return cls(
            **check_keys(
                cls, c, prefix, patch_px=patch_px, n_scales=n_scales, scale_factor=scale_factor, rho_smear=rho_smear
            )
        )


@dataclass(frozen=True)
class AgentConfig:
    """Agent B's network (the model, section 4; cogmodel/agent/model.py), sized for speed on a 2-core CPU."""

    channels: int = key(16, "output channels of the first layer, per board cell", "", "int", lo=1)
    hidden: int = key(128, "units of the glimpse + location code fed to the memory", "", "int", lo=1)
    memory: int = key(64, "LSTM hidden units", "", "int", lo=1)
    view: str = key(
        "glimpse",
        "what the encoder reads: the glimpse, its patches laid onto the board's cells, or "
        "every cell's type one-hot (board: an ablation, nothing hidden)",
        "",
        "choice",
        choices=VIEWS,
    )
    gaze: str = key(
        "learned",
        "the gaze head chooses, or the gaze is pinned at the centre cell (centre: an ablation, no eye movements)",
        "",
        "choice",
        choices=GAZES,
    )
    memory_norm: bool = key(True, "the heads read the LSTM's output through a LayerNorm", "", "bool")
    conditioned: bool = key(
        False,
        "told each episode's drawn parameters, normalised over the prior: an amortized agent (experiment=amortized)",
        "",
        "bool",
        note="true needs a prior that varies",
    )
    told: bool = key(
        False,
        "the heads read the told values too, beside the memory, and PPO scales each game's "
        "advantages, and weights its gaze entropy bonus, by the advantages' size at its told values "
        "(experiment=amortized)",
        "",
        "bool",
        note="true needs agent.conditioned",
    )

    @classmethod
    def from_cfg(cls, cfg: Any, prefix: str = "agent") -> AgentConfig:
        c = as_dict(cfg)
        require(c, prefix, section_keys(cls))
        values = check_keys(cls, c, prefix)
        if values["told"] and not values["conditioned"]:
            raise bad(
                f"{prefix}.told",
                True,
                f"false unless {prefix}.conditioned is true (experiment=amortized): "
                "only a conditioned agent is told anything",
            )
        return cls(**values)


@dataclass(frozen=True)
class TrainConfig:
    """PPO and the run around it (the model, section 4; cogmodel/train/loop.py)."""

    total_steps: int = key(
        5000000,
        "env steps, all games together (experiment=paper: 17M)",
        "steps",
        "int",
        lo=1,
        note="at least num_envs x rollout_steps",
    )
    num_envs: int = key(256, "games stepped together", "games", "int", lo=1)
    rollout_steps: int = key(8, "steps per game between updates (2,048 steps per update)", "steps", "int", lo=1)
    lr: float = key(1.0e-3, "Adam's step size at the start", "", strict=True)  # at 0 the weights never move
    anneal_lr: bool = key(True, "the step size falls linearly to 0 at the last update", "", "bool")
    gamma: float = key(0.99, "discount per step", "", "fraction")
    gae_lambda: float = key(0.95, "GAE's lambda", "", "fraction")
    clip: float = key(0.1, "ratio clip of the surrogate (and of the value change, if clip_value_loss)", "")
    clip_value_loss: bool = key(True, "clip the value function's change as PPO's ratio", "", "bool")
    ent_coef: float = key(0.03, "weight of the move head's entropy bonus", "")
    gaze_ent_coef: float = key(0.01, "weight of the gaze head's entropy bonus (at the first update)", "")
    anneal_gaze_ent: bool = key(
        False, "the gaze entropy bonus falls linearly to 0 at the last update, as anneal_lr's step size", "", "bool"
    )
    vf_coef: float = key(0.5, "weight of the value loss", "")
    intent_coef: float = key(0.5, "weight of the intent head's cross-entropy against A's drawn policy", "")
    max_grad_norm: float = key(0.5, "gradient norm clip", "", strict=True)  # at 0 no step moves the weights
    epochs: int = key(4, "passes over each rollout", "", "int", lo=1)
    minibatches: int = key(
        4, "minibatches per pass, each of whole episode segments", "", "int", lo=1, note="at most num_envs"
    )
    norm_adv: bool = key(True, "advantages normalised per minibatch", "", "bool")
    eval_every: int = key(100, "updates between evaluations (and one after the last)", "updates", "int", lo=1)
    eval_episodes: int = key(
        1000,
        "episodes per evaluation, for each of the greedy and the sampled policy",
        "episodes",
        "int",
        lo=1,
        note="at most total_steps",
    )
    eval_seed: int = key(
        1000000000,
        "evaluation game i is seeded eval_seed + i in every run (common games across runs)",
        "",
        "int",
        lo=0,
        note="eval_seed + eval_episodes < 2**63",
    )
    checkpoint_every: int = key(25, "updates between checkpoints", "updates", "int", lo=1)
    threads: int = key(
        1, "torch CPU threads (one measured faster than two at the default config)", "threads", "int", lo=1
    )
    device: str = key(
        "cpu",
        "torch device of the games, the glimpse, the network and PPO: cpu, cuda, or auto (cuda where "
        "torch sees one, else cpu); one this machine lacks is refused before any work",
        "",
        "choice",
        choices=DEVICES,
    )
    resume: bool = key(False, "continue the run directory's last checkpoint", "", "bool")
    init: str | None = key(
        None,
        "a finished run whose final network this run starts from (fine-tuning; experiment=finetune): "
        "the same network, told the same parameters on the same scale; null: a fresh network",
        "",
        "optional_text",
    )
    progress: bool = key(True, "progress bar on stderr", "", "bool")
    tensorboard: bool = key(True, "TensorBoard scalars in <run>/tb/ beside the Parquet tables", "", "bool")

    @property
    def batch_steps(self) -> int:
        """Env steps per update."""
        return self.num_envs * self.rollout_steps

    @property
    def num_updates(self) -> int:
        return max(1, self.total_steps // self.batch_steps)

    @classmethod
    def from_cfg(cls, cfg: Any, prefix: str = "train") -> TrainConfig:
        c = as_dict(cfg)
        require(c, prefix, section_keys(cls))
        values = check_keys(cls, c, prefix, eval_seed=0)
        values["eval_seed"] = integer(c, prefix, "eval_seed", 0, INT_MAX - values["eval_episodes"])
        if values["total_steps"] < values["num_envs"] * values["rollout_steps"]:
            raise bad(
                f"{prefix}.total_steps",
                values["total_steps"],
                f"at least one update's steps, {prefix}.num_envs x {prefix}.rollout_steps = "
                f"{values['num_envs'] * values['rollout_steps']}",
            )
        if values["eval_episodes"] > values["total_steps"]:
            raise bad(
                f"{prefix}.eval_episodes",
                values["eval_episodes"],
                f"at most {prefix}.total_steps = {values['total_steps']} (an evaluation of more episodes "
                f"than the training has steps measures more than it trains)",
            )
        if values["minibatches"] > values["num_envs"]:
            raise bad(
                f"{prefix}.minibatches",
                values["minibatches"],
                f"at most {prefix}.num_envs = {values['num_envs']} (each holds whole episode segments)",
            )
        return cls(**values)


def load_config(overrides: Mapping | None = None) -> DictConfig:
    """The default ``env`` and ``cog`` sections from ``conf/``, with ``overrides`` merged on top.

    ``overrides`` is a nested mapping such as ``{"env": {"width": 7}, "cog": {"rho_ocular": 0.05}}``,
    or a composed Hydra config holding those two sections.
    """
    base = OmegaConf.create(
        {
            "env": OmegaConf.load(CONF_DIR / "env" / f"{DEFAULT_ENV}.yaml"),
            "cog": OmegaConf.load(CONF_DIR / "cog" / f"{DEFAULT_COG}.yaml"),
        }
    )
    if overrides:
        extra = {k: v for k, v in as_dict(overrides).items() if k not in ("env", "cog")}
        if extra:
            raise ConfigError(f"config overrides have unknown section(s) {sorted(extra)}; allowed ['env', 'cog']")
        for key in ("env", "cog"):
            if key in overrides:
                section = as_dict(overrides[key])
                if key == "env" and "partner_mix" in section:
                    # A mix replaces the default one whole: a policy left out is out of play.
                    base.env.partner_mix = section["partner_mix"]
                base[key] = OmegaConf.merge(base[key], section)
    return base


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


def parse_run(cfg: Any, game: tuple[EnvConfig, CogConfig] | None = None) -> RunConfig:
    """A checked :class:`RunConfig` from a composed ``conf/train.yaml``; ``game``: its ``env`` and
    ``cog`` sections already parsed (:func:`parse`), by a caller checking many configs of one game."""
    env, cog = parse(cfg) if game is None else game
    train = TrainConfig.from_cfg(cfg["train"])
    # Training game i is seeded seed * num_envs + i, a torch.long.
    seed = integer(cfg, "", "seed", 0, INT_MAX // train.num_envs - 1)
    agent, prior = AgentConfig.from_cfg(cfg["agent"]), parse_prior(cfg, env, cog)
    if agent.conditioned and (prior is None or not prior.told):
        raise bad(
            "agent.conditioned",
            True,
            "false unless a prior draws some parameter per game (prior=default, "
            "or experiment=amortized) or tells a fixed one over a scale (prior=at_point); "
            "there is nothing to tell the agent",
        )
    if agent.conditioned and not prior.varying and train.init is None:
        raise bad(
            "train.init",
            None,
            "a finished amortized run to fine-tune where the prior varies nothing (prior=at_point): "
            "told only fixed values, a fresh network learns nothing from them",
        )
    return RunConfig(env, cog, agent, train, seed, prior)
