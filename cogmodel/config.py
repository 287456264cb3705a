"""The game and eye parameters, read from the composed config and checked before any game starts.

Every default lives in ``conf/env/stag_hunt.yaml`` and ``conf/cog/human.yaml``; the dataclasses
here hold no second default. ``load_config`` reads those files (for users outside a Hydra app,
such as ``gymnasium.make``), and ``EnvConfig.from_cfg`` / ``CogConfig.from_cfg`` check every
value and raise :class:`ConfigError` naming the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from omegaconf import DictConfig, OmegaConf

from cogmodel.env.partner import POLICIES

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
DEFAULT_ENV = "stag_hunt"
DEFAULT_COG = "human"

PARTNER_POLICIES = tuple(POLICIES)  # the names a mix may use


class ConfigError(ValueError):
    """A config value outside what the model allows; the message names key, value and range."""


def _bad(key: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"config key '{key}' = {value!r} is invalid: allowed {allowed}")


def _int(section: Mapping, prefix: str, key: str, lo: int) -> int:
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise _bad(f"{prefix}.{key}", value, f"an integer >= {lo}")
    return value


def _float(section: Mapping, prefix: str, key: str, lo: float = 0.0, strict: bool = False) -> float:
    value = section[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < lo or (strict and value == lo):
        raise _bad(f"{prefix}.{key}", value, f"a finite number {'>' if strict else '>='} {lo}")
    return float(value)


def _number(section: Mapping, prefix: str, key: str) -> float:
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _bad(f"{prefix}.{key}", value, "a finite number")
    return float(value)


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
        _require(c, prefix, ("width", "height", "n_plants", "max_steps", "cell_px", "deg_per_image",
                             "rewards", "move_cost", "partner_mix"))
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
        _require(rewards, f"{prefix}.rewards", ("stag_together", "stag_alone", "plant"))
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
        return cls(
            width=width,
            height=height,
            n_plants=n_plants,
            max_steps=_int(c, prefix, "max_steps", 1),
            cell_px=_int(c, prefix, "cell_px", 1),
            deg_per_image=_float(c, prefix, "deg_per_image", strict=True),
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
        _require(c, prefix, ("rho_ocular", "saccade_ms_per_deg", "saccade_ms_intercept", "fixation_ms",
                             "gaze_cost_weight", "patch_px", "n_scales", "scale_factor", "rho_smear"))
        patch_px = _int(c, prefix, "patch_px", 1)
        if patch_px > min(env.image_px):
            raise _bad(f"{prefix}.patch_px", patch_px,
                       f"at most the image's shorter side, {min(env.image_px)} px (env.cell_px x cells)")
        n_scales = _int(c, prefix, "n_scales", 1)
        scale_factor = _int(c, prefix, "scale_factor", 1)
        # Each pyramid level averages whole blocks of a cell's sprite (cogmodel/vision/glimpse.py),
        # so the widest block must tile a cell exactly.
        widest = scale_factor ** (n_scales - 1)
        if env.cell_px % widest:
            raise _bad(f"{prefix}.scale_factor", scale_factor,
                       f"a value whose power scale_factor**(n_scales-1) = {widest} divides "
                       f"env.cell_px = {env.cell_px}")
        return cls(
            rho_ocular=_float(c, prefix, "rho_ocular"),
            saccade_ms_per_deg=_float(c, prefix, "saccade_ms_per_deg"),
            saccade_ms_intercept=_float(c, prefix, "saccade_ms_intercept"),
            fixation_ms=_float(c, prefix, "fixation_ms"),
            gaze_cost_weight=_float(c, prefix, "gaze_cost_weight"),
            patch_px=patch_px,
            n_scales=n_scales,
            scale_factor=scale_factor,
            rho_smear=_float(c, prefix, "rho_smear"),
        )


def _require(section: Any, prefix: str, keys: tuple[str, ...]) -> None:
    if not isinstance(section, Mapping):
        raise _bad(prefix, section, f"a mapping with keys {keys}")
    missing = [k for k in keys if k not in section]
    if missing:
        raise ConfigError(f"config section '{prefix}' lacks key(s) {missing}; it needs {list(keys)}")
    unknown = [k for k in section if k not in keys]
    if unknown:
        raise ConfigError(f"config section '{prefix}' has unknown key(s) {unknown}; allowed {list(keys)}")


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


def parse(cfg: Any) -> tuple[EnvConfig, CogConfig]:
    """Checked game and eye parameters from a config holding ``env`` and ``cog`` sections."""
    env = EnvConfig.from_cfg(cfg["env"])
    return env, CogConfig.from_cfg(cfg["cog"], env)
