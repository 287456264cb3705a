"""Every parameter of a run, read from the composed config and checked before any work starts.

Each key of the groups ``env``, ``cog``, ``agent`` and ``train`` is defined once, by its dataclass
field here (:func:`key`: its default, type, range, unit and meaning). The group files in
``conf/`` (``env/stag_hunt.yaml``, ``cog/human.yaml``, ``agent/lstm.yaml``, ``train/ppo.yaml``)
are written from those fields by ``python -m cogmodel.config`` and :func:`reference` lists them
for the docs, so neither is typed by hand. ``load_config`` reads the files (for users outside a
Hydra app, such as ``gymnasium.make``), and each section's ``from_cfg`` checks every value and
raises :class:`ConfigError` naming the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

# conf/ of the source tree, installed as the package cogmodel.conf (pyproject.toml's package-dir):
# a directory on disk in the wheel and the editable install alike.
CONF_DIR = Path(str(resources.files("cogmodel.conf")))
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


INT_MAX = 2**63 - 1  # torch.long: every seed, count and step counter is one
FLOAT32_MAX = 3.4028234663852886e38  # the engine's and the network's tensors are float32
FLOAT32_TINY = 2.0**-126  # the least normal float32


SECTION_KEYS = ("env", "cog", "agent", "train", "fit", "play")  # top-level keys that hold a section: null is missing


# Keys added to a section after run directories were first written, each with the value every
# run written before it ran at: a saved config (a run's, a play session's) that lacks one is read
# with that value (:func:`backfill`), so that runs of an earlier version still load, evaluate
# and resume. A composed config must still hold every key.
ADDED_KEYS: dict[str, Any] = {
    "train.anneal_gaze_ent": False,
    "cog.acuity": "pyramid",
    "cog.half_res_deg": 2.3,
    "train.init": None,
    "train.device": "cpu",
}


def backfill(cfg: DictConfig) -> DictConfig:
    """A saved config ``cfg`` with each of :data:`ADDED_KEYS` that its section lacks set to the
    value runs ran at before the key existed (sections it does not hold stay absent)."""
    for dotted, value in ADDED_KEYS.items():
        section, leaf = dotted.rsplit(".", 1)
        node = OmegaConf.select(cfg, section)
        if isinstance(node, DictConfig) and leaf not in node:
            node[leaf] = value
    return cfg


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
        raise _bad(
            _key(prefix, key),
            section[key],
            f"an integer >= {lo}" + (f" and <= {hi}" if hi < INT_MAX else " and < 2**63"),
        )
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


# ---- the schema: each key's default, type, range, unit and meaning, in one place ------------------

CHECKS = ("int", "float", "number", "fraction", "bool", "choice", "mix", "text", "optional_text")


def key(
    default: Any,
    doc: str,
    unit: str = "",
    check: str = "float",
    lo: float | None = None,
    hi: float | None = None,
    strict: bool = False,
    choices: tuple[str, ...] = (),
    name: str = "",
    note: str = "",
) -> Any:
    """A config key's one definition, as a dataclass field's metadata.

    ``default`` is the value ``conf/`` holds (its group YAML is generated from these fields by
    ``python -m cogmodel.config``, never typed by hand), ``doc`` its meaning, ``unit`` its unit.
    ``check`` says how :meth:`check` reads the value: an ``int`` in [lo, hi], a ``float`` >= lo (>
    lo if ``strict``), any finite ``number``, a ``fraction`` in [0, 1], a ``bool``, a ``choice``
    among ``choices``, or A's ``mix``. ``name`` is the key's path inside its section where it
    differs from the field's name (``rewards.plant``); ``note`` names the checks that involve
    other keys, which the section's ``from_cfg`` makes.
    """
    if check not in CHECKS:
        raise ValueError(f"check {check!r} not in {CHECKS}")
    return field(
        metadata=dict(
            default=default,
            doc=doc,
            unit=unit,
            check=check,
            lo=lo,
            hi=hi,
            strict=strict,
            choices=choices,
            name=name,
            note=note,
        )
    )


def _name(f: Any) -> str:
    """A field's key inside its section: ``rewards.plant`` for a nested one."""
    return f.metadata.get("name") or f.name


def _keys(cls: type) -> tuple[str, ...]:
    """The top-level config keys of a section, in order (each key defined once, in its field)."""
    return tuple(dict.fromkeys(_name(f).split(".")[0] for f in fields(cls)))


def _check(section: Mapping, prefix: str, f: Any) -> Any:
    """The value of field ``f`` in ``section``, checked as its metadata says (error: ConfigError)."""
    m = f.metadata
    *path, leaf = _name(f).split(".")
    for part in path:
        section, prefix = section[part], _key(prefix, part)
    kind = m["check"]
    if kind == "int":
        lo, hi = int(m["lo"] if m["lo"] is not None else 0), m["hi"]
        return _int(section, prefix, leaf, lo, INT_MAX if hi is None else int(hi))
    if kind == "float":
        return _float(section, prefix, leaf, m["lo"] or 0.0, m["strict"])
    if kind == "number":
        return _number(section, prefix, leaf)
    if kind == "fraction":
        return _fraction(section, prefix, leaf)
    if kind == "bool":
        return _bool(section, prefix, leaf)
    if kind == "choice":
        if section[leaf] not in m["choices"]:
            raise _bad(_key(prefix, leaf), section[leaf], f"one of {list(m['choices'])}")
        return section[leaf]
    if kind in ("text", "optional_text"):
        value = section[leaf]
        if value is None and kind == "optional_text":
            return None
        if not isinstance(value, str) or not value.strip():
            raise _bad(_key(prefix, leaf), value, _range(m))
        return value
    return _mix(section[leaf], _key(prefix, leaf))


def _checked(cls: type, c: Mapping, prefix: str, **given: Any) -> dict[str, Any]:
    """Every field of ``cls`` read from section ``c`` by :func:`_check`, except those ``given``
    (``c`` holds exactly the section's keys: :func:`_require`)."""
    return {f.name: given[f.name] if f.name in given else _check(c, prefix, f) for f in fields(cls)}


def _range(m: Mapping) -> str:
    """What a key allows, in words, from its metadata."""
    kind = m["check"]
    if kind == "int":
        lo = int(m["lo"] if m["lo"] is not None else 0)
        return f"integer >= {lo}" + (f" and <= {int(m['hi'])}" if m["hi"] is not None else "")
    if kind == "float":
        return f"number {'>' if m['strict'] else '>='} {m['lo'] or 0.0:g}"
    return {
        "number": "any finite number",
        "fraction": "number in [0, 1]",
        "bool": "true or false",
        "choice": " or ".join(m["choices"]),
        "mix": f"mapping from some of {', '.join(PARTNER_POLICIES)} to probabilities summing to 1",
        "text": "a non-empty string",
        "optional_text": "null or a non-empty string",
    }[kind]


def defaults(cls: type) -> dict[str, Any]:
    """A section's default values, nested as its YAML holds them."""
    out: dict[str, Any] = {}
    for f in fields(cls):
        *path, leaf = _name(f).split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = f.metadata["default"]
    return out


def _mix(mix: Any, key: str) -> tuple[tuple[str, float], ...]:
    """A's policy mix: a mapping from names in :data:`PARTNER_POLICIES` to probabilities summing to 1."""
    if not isinstance(mix, Mapping) or not mix:
        raise _bad(key, mix, f"a mapping from {PARTNER_POLICIES} to probabilities")
    for name, p in mix.items():
        if name not in PARTNER_POLICIES:
            raise _bad(f"{key}.{name}", p, f"policy names among {PARTNER_POLICIES}")
        _float(mix, key, name)
    total = sum(float(p) for p in mix.values())
    if abs(total - 1.0) > 1e-6:
        raise _bad(key, mix, f"probabilities summing to 1 (they sum to {total:g})")
    return tuple((str(k), float(v)) for k, v in mix.items())


def _plain(cfg: Any) -> dict:
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return dict(cfg)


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
    partner_mix: tuple[tuple[str, float], ...] = key(
        {"stag": 0.8, "plant": 0.2}, "agent A's policies and the probability of drawing each at reset", "", "mix"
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
        c = _plain(cfg)
        if isinstance(c, Mapping) and "partners" not in c:
            # A run made before A had policies with parameters: its mix names none of them, so
            # the defaults stand in without changing what it computes.
            c = {**c, "partners": defaults(cls)["partners"]}
        _require(c, prefix, _keys(cls))
        width, height, n_plants = (_check(c, prefix, f) for f in fields(cls)[:3])
        # Reset needs the stag and every plant off the two start cells; a respawn needs one cell
        # free of both agents, the stag and the other plants.
        if width * height < n_plants + 3:
            raise _bad(
                f"{prefix}.width x {prefix}.height",
                f"{width} x {height}",
                f"at least {prefix}.n_plants + 3 = {n_plants + 3} cells for 2 agents, the stag and {n_plants} plant(s)",
            )
        _require_nested(c, prefix, cls, "rewards")
        _require_nested(c, prefix, cls, "partners")
        values = _checked(cls, c, prefix, width=width, height=height, n_plants=n_plants)
        longest_px = max(width, height) * values["cell_px"]
        deg_per_image = values["deg_per_image"]
        # A flat image in front of the eye spans less than 180 degrees, and one px must span a
        # normal float32 angle (the gaze is computed in float32 degrees).
        if deg_per_image >= 180.0 or deg_per_image / longest_px < FLOAT32_TINY:
            raise _bad(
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
        c = _plain(cfg)
        _require(c, prefix, _keys(cls))
        f = {x.name: x for x in fields(cls)}
        patch_px = _check(c, prefix, f["patch_px"])
        if patch_px > min(env.image_px):
            raise _bad(
                f"{prefix}.patch_px",
                patch_px,
                f"at most the image's shorter side, {min(env.image_px)} px (env.cell_px x cells)",
            )
        n_scales, scale_factor = _check(c, prefix, f["n_scales"]), _check(c, prefix, f["scale_factor"])
        # Each pyramid level averages whole blocks of a cell's sprite (cogmodel/vision/glimpse.py),
        # so the widest block must tile a cell exactly.
        # (Past cell_px's bit length the power exceeds cell_px: refused without computing it.)
        widest = scale_factor ** min(n_scales - 1, env.cell_px.bit_length())
        if env.cell_px % widest:
            shown = widest if n_scales - 1 <= env.cell_px.bit_length() else f"{scale_factor}**{n_scales - 1}"
            raise _bad(
                f"{prefix}.scale_factor",
                scale_factor,
                f"a value whose power scale_factor**(n_scales-1) = {shown} divides env.cell_px = {env.cell_px}",
            )
        rho_smear = _check(c, prefix, f["rho_smear"])
        if rho_smear * 2.0 ** min(n_scales - 1, 1000) > FLOAT32_MAX:
            raise _bad(
                f"{prefix}.n_scales",
                n_scales,
                f"a count whose widest blur, {prefix}.rho_smear x 2**(n_scales-1), is a float32 "
                f"(at most {FLOAT32_MAX:.3g} px)",
            )
        return cls(
            **_checked(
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
        c = _plain(cfg)
        _require(c, prefix, _keys(cls))
        values = _checked(cls, c, prefix)
        if values["told"] and not values["conditioned"]:
            raise _bad(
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
    lr: float = key(1.0e-3, "Adam's step size at the start", "", note="> 0")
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
    max_grad_norm: float = key(0.5, "gradient norm clip", "", note="> 0")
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
        c = _plain(cfg)
        _require(c, prefix, _keys(cls))
        values = _checked(cls, c, prefix, eval_seed=0)
        values["eval_seed"] = _int(c, prefix, "eval_seed", 0, INT_MAX - values["eval_episodes"])
        for name in ("lr", "max_grad_norm"):  # at 0 the weights never move
            if values[name] == 0.0:
                raise _bad(f"{prefix}.{name}", 0.0, "a finite number > 0")
        if values["total_steps"] < values["num_envs"] * values["rollout_steps"]:
            raise _bad(
                f"{prefix}.total_steps",
                values["total_steps"],
                f"at least one update's steps, {prefix}.num_envs x {prefix}.rollout_steps = "
                f"{values['num_envs'] * values['rollout_steps']}",
            )
        if values["eval_episodes"] > values["total_steps"]:
            raise _bad(
                f"{prefix}.eval_episodes",
                values["eval_episodes"],
                f"at most {prefix}.total_steps = {values['total_steps']} (an evaluation of more episodes "
                f"than the training has steps measures more than it trains)",
            )
        if values["minibatches"] > values["num_envs"]:
            raise _bad(
                f"{prefix}.minibatches",
                values["minibatches"],
                f"at most {prefix}.num_envs = {values['num_envs']} (each holds whole episode segments)",
            )
        return cls(**values)


def _require_nested(c: Mapping, prefix: str, cls: type, node: str, path: tuple[str, ...] = ()) -> None:
    """Subsection ``node.path`` of section ``c`` (``rewards``, ``partners``, ``partners.noisy``)
    holds exactly the keys its fields name, and so does every subsection below it."""
    names = [tuple(_name(f).split(".")) for f in fields(cls)]
    at = (node, *path)
    below = tuple(dict.fromkeys(n[len(at)] for n in names if n[: len(at)] == at and len(n) > len(at)))
    section = c
    for part in at:
        section = section[part]
    _require(section, ".".join((prefix, *at)), below)
    for k in below:
        if any(n[: len(at) + 1] == (*at, k) and len(n) > len(at) + 1 for n in names):
            _require_nested(c, prefix, cls, node, (*path, k))


def _require(section: Any, prefix: str, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    """``section`` is a mapping holding exactly ``keys``, and any of ``optional`` (prefix "": the
    top level of an app's config)."""
    where = f"config section '{prefix}'" if prefix else "the config"
    if not isinstance(section, Mapping):
        raise _bad(prefix, section, f"a mapping with keys {list(keys)}")
    missing = [
        _key(prefix, k)
        for k in keys
        if k not in optional and (k not in section or section[k] is None and k in SECTION_KEYS)
    ]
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
    base = OmegaConf.create(
        {
            "env": OmegaConf.load(CONF_DIR / "env" / f"{DEFAULT_ENV}.yaml"),
            "cog": OmegaConf.load(CONF_DIR / "cog" / f"{DEFAULT_COG}.yaml"),
        }
    )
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
    conf/evaluate.yaml, each with its own defaults)."""

    episodes: int = key(None, "episodes per player (baselines) or per run (evaluate)", "episodes", "int", lo=1)
    num_envs: int = key(None, "games stepped together", "games", "int", lo=1)
    seed: int = key(
        None,
        "evaluation game j is seeded seed + j (cogmodel.train: training game i is seeded "
        "seed x train.num_envs + i, and the network and sampling from seed)",
        "",
        "int",
        lo=0,
        note="seed + episodes < 2**63",
    )
    threads: int = key(None, "torch CPU threads", "threads", "int", lo=1)
    device: str = key(
        None,
        "torch device of the games and the network: cpu, cuda or auto",
        "",
        "choice",
        choices=DEVICES,
    )


def check_play(cfg: Any) -> PlayConfig:
    """``episodes``, ``num_envs`` and ``threads`` at least 1, ``seed`` at least 0, and every
    game's seed ``seed + episodes`` below 2**63 (seeds are torch.long)."""
    values = {f.name: _check(cfg, "", f) for f in fields(PlayConfig) if f.name != "seed"}
    values["seed"] = _int(cfg, "", "seed", 0, INT_MAX - values["episodes"])
    return PlayConfig(**values)


def parse(cfg: Any) -> tuple[EnvConfig, CogConfig]:
    """Checked game and eye parameters from a config holding ``env`` and ``cog`` sections."""
    env = EnvConfig.from_cfg(cfg["env"])
    return env, CogConfig.from_cfg(cfg["cog"], env)


LOOPBACK = ("127.0.0.1", "localhost", "::1")  # play.host values that serve this machine only


@dataclass(frozen=True)
class SessionConfig:
    """People playing B through B's eyes: the play app's server and sessions (cogmodel/play/)."""

    host: str = key(
        "127.0.0.1",
        "address the server listens on; 0.0.0.0 serves a lab network and needs play.token",
        "",
        "text",
        note="a host other than 127.0.0.1, localhost or ::1 needs play.token",
    )
    port: int = key(8765, "TCP port the server listens on (0: any free port, printed)", "", "int", lo=0, hi=65535)
    token: str | None = key(
        None, "experiment token every URL must carry (?token=...); null: none, loopback only", "", "optional_text"
    )
    root: str = key("play", "directory of the sessions: <root>/<participant>/<session>/", "", "text")
    consent: str | None = key(
        None,
        "HTML file of the information and consent screen; null: cogmodel/play/static/consent.html",
        "",
        "optional_text",
    )
    practice: int = key(2, "practice episodes before the recorded ones (never recorded)", "episodes", "int", lo=0)
    episodes: int = key(10, "recorded episodes per session", "episodes", "int", lo=1)
    seed: int = key(
        1000000000,
        "recorded episode j is played on the board seeded seed + j (the evaluate app's game j)",
        "",
        "int",
        lo=0,
        note="seed + episodes < 2**63",
    )
    practice_seed: int = key(
        2000000000, "practice episode j is played on the board seeded practice_seed + j", "", "int", lo=0
    )
    max_request_kb: int = key(
        512, "largest request body the server reads (a step's pointer samples included)", "KiB", "int", lo=1
    )
    max_sessions: int = key(
        1000,
        "sessions one server process creates; one more is refused (429) until the server restarts",
        "sessions",
        "int",
        lo=1,
    )

    @classmethod
    def from_cfg(cls, cfg: Any, prefix: str = "play") -> SessionConfig:
        c = _plain(cfg)
        _require(c, prefix, _keys(cls))
        values = _checked(cls, c, prefix)
        if values["seed"] > INT_MAX - values["episodes"]:
            raise _bad(f"{prefix}.seed", values["seed"], f"an integer <= 2**63 - 1 - {prefix}.episodes")
        if values["practice_seed"] > INT_MAX - values["practice"]:
            raise _bad(
                f"{prefix}.practice_seed", values["practice_seed"], f"an integer <= 2**63 - 1 - {prefix}.practice"
            )
        if values["host"] not in LOOPBACK and values["token"] is None:
            raise _bad(
                f"{prefix}.token",
                None,
                f"a secret string when {prefix}.host = {values['host']!r} serves beyond this machine "
                f"(participants then open the printed URL, which carries it)",
            )
        return cls(**values)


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
    agent, prior = AgentConfig.from_cfg(cfg["agent"]), parse_prior(cfg, env, cog)
    if agent.conditioned and (prior is None or not prior.told):
        raise _bad(
            "agent.conditioned",
            True,
            "false unless a prior draws some parameter per game (prior=default, "
            "or experiment=amortized) or tells a fixed one over a scale (prior=at_point); "
            "there is nothing to tell the agent",
        )
    if agent.conditioned and not prior.varying and train.init is None:
        raise _bad(
            "train.init",
            None,
            "a finished amortized run to fine-tune where the prior varies nothing (prior=at_point): "
            "told only fixed values, a fresh network learns nothing from them",
        )
    return RunConfig(env, cog, agent, train, seed, prior)


# ---- the prior: cognitive parameters drawn per game (conf/prior/) --------------------------------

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
        c = _plain(cfg)
        if not isinstance(c, Mapping):
            raise _bad(prefix, c, f"a mapping from parameter names among {list(PRIOR_PARAMS)} to distributions")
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
            raise _bad(
                f"{prefix}.rho_smear",
                c["rho_smear"],
                f"a fixed rho_smear with cog.acuity={cog.acuity!r} (rho_smear is the pyramid's smear; "
                f"cog.half_res_deg sets the blur there)",
            )
        names = {n for n, _ in env.partner_mix}
        if "p_stag" in prior.varying and names != {"stag", "plant"}:
            raise _bad(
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
        raise _bad(
            key, c, f"a mapping with 'dist' among {list(PRIOR_DISTS)} (and low, high, optionally edges, unless fixed)"
        )
    dist = c["dist"]
    if dist not in PRIOR_DISTS:
        raise _bad(f"{key}.dist", dist, f"one of {list(PRIOR_DISTS)}")
    check = _fraction if name == "p_stag" else _float  # the checks of the parameter's own key
    if dist == "fixed":  # the value lives once, in cog (or env.partner_mix)
        _require(c, key, ("dist", "low", "high"), optional=("low", "high"))
        if "low" not in c and "high" not in c:
            return ParamPrior(dist, value, value)
        _require(c, key, ("dist", "low", "high"))  # a scale has both bounds
        low, high = check(c, key, "low"), check(c, key, "high")
        if not low < high:
            raise _bad(key, f"low={low!r}, high={high!r}", "low < high for a fixed parameter's told scale")
        if not low <= value <= high:
            raise _bad(key, f"low={low!r}, high={high!r}", f"a told scale that holds the config's value {value!r}")
        return ParamPrior(dist, value, value, scale=(low, high))
    _require(c, key, ("dist", "low", "high", "edges"), optional=("edges",))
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
            raise _bad(
                "p_stag",
                value,
                f"null for a run whose env.partner_mix names {sorted(out.env.partner_mix)}, "
                "not exactly 'stag' and 'plant'",
            )
        else:
            out.env.partner_mix = {"stag": value, "plant": 1.0 - value}
    return out


# ---- the group files and the reference, both made from the schema -------------------------------

# Each config group's one file in conf/ and the dataclass that defines its keys.
GROUPS = {
    "env": (DEFAULT_ENV, EnvConfig),
    "cog": (DEFAULT_COG, CogConfig),
    "agent": ("lstm", AgentConfig),
    "train": ("ppo", TrainConfig),
    "play": ("lab", SessionConfig),
}


def _yaml(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, (int, float)) else str(value)


def group_yaml(group: str) -> str:
    """The text of ``conf/<group>/<name>.yaml``, generated from the group's dataclass: each key
    with its default, and its unit and meaning as the comment."""
    name, cls = GROUPS[group]
    lines = [
        f"# Generated from cogmodel/config.py ({cls.__name__}) by `python -m cogmodel.config`:",
        "# change a default, a range or a meaning there, not here.",
        f"# {cls.__doc__.splitlines()[0]}",
    ]
    open_nodes: list[str] = []
    for f in fields(cls):
        m = f.metadata
        *path, leaf = _name(f).split(".")
        if path != open_nodes:
            same = 0  # the nodes this key shares with the last one are open already
            while same < min(len(path), len(open_nodes)) and path[same] == open_nodes[same]:
                same += 1
            lines += [f"{'  ' * i}{part}:" for i, part in enumerate(path) if i >= same]
            open_nodes = path
        indent = "  " * len(path)
        comment = f"  # {m['unit'] + ': ' if m['unit'] else ''}{m['doc']}"
        if isinstance(m["default"], Mapping):
            lines.append(f"{indent}{leaf}:{comment}")
            lines += [f"{indent}  {k}: {_yaml(v)}" for k, v in m["default"].items()]
        else:
            lines.append(f"{indent}{leaf}: {_yaml(m['default'])}{comment}")
    return "\n".join(lines) + "\n"


def write_groups(conf_dir: Path = CONF_DIR) -> list[Path]:
    """Write every group's file (:func:`group_yaml`) under ``conf_dir``; the paths written."""
    out = []
    for group, (name, _) in GROUPS.items():
        path = conf_dir / group / f"{name}.yaml"
        path.write_text(group_yaml(group))
        out.append(path)
    return out


PRIOR_ENTRY = {  # the keys of one prior entry, prior.<name>.<key> (conf/prior/)
    "dist": (
        "one of " + ", ".join(PRIOR_DISTS),
        "fixed: the cog (or env.partner_mix) value; uniform; log_uniform: uniform in log(value)",
    ),
    "low": ("in the range of the parameter's own key", "the lowest value drawn, in the parameter's unit"),
    "high": ("in the range of the parameter's own key, >= low", "the highest value drawn"),
    "edges": ("number in [0, 1], default 0", "the probability that a draw is one of the bounds (half each)"),
}


def _row(key: str, m: Mapping, default: Any) -> dict[str, Any]:
    """One key's row of :func:`reference`, from its field's metadata."""
    rng = _range(m) + (f"; {m['note']}" if m["note"] else "")
    return dict(key=key, default=default, type=m["check"], range=rng, unit=m["unit"], doc=m["doc"])


def reference() -> list[dict[str, Any]]:
    """Every config key, as rows of ``key``, ``default``, ``type``, ``range``, ``unit`` and ``doc``:
    the groups' keys from their dataclasses, the prior's entries, and the keys every playing
    app holds at its top level (their defaults differ by app, so none is given)."""
    rows = [
        _row(f"{group}.{_name(f)}", f.metadata, f.metadata["default"])
        for group, (_, cls) in GROUPS.items()
        for f in fields(cls)
    ]
    rows += [
        dict(
            key=f"prior.{name}.{entry}",
            default=None,
            type="str" if entry == "dist" else "float",
            range=rng,
            unit="",
            doc=doc,
        )
        for name in PRIOR_PARAMS
        for entry, (rng, doc) in PRIOR_ENTRY.items()
    ]
    return rows + [_row(f.name, f.metadata, None) for f in fields(PlayConfig)]


if __name__ == "__main__":
    for written in write_groups():
        print(written)
