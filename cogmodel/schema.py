"""The check language: how a config key is defined once and how its value is checked.

A section's keys are the fields of a frozen dataclass, each made by :func:`key` (its default,
type, range, unit and meaning). :func:`check_key` reads one field's value from a section as
its metadata says, :func:`check_keys` every field of a section, and :func:`require` says that a
section holds exactly its keys. Each check kind (:data:`CHECK_KINDS`) has its function here
(:func:`integer`, :func:`floating`, :func:`number`, :func:`fraction`, :func:`boolean`,
:func:`policy_mix`, :func:`path`), public so that the sections (cogmodel/config.py,
cogmodel/prior.py, cogmodel/settings.py) and the apps' checks use them where a check involves
other keys or reads a key by hand: every path an app asks for goes through :func:`path` (an
empty one is never the working directory), and every integer through :func:`whole` (``1e3`` is
1000 in every app). Every refusal is a :class:`ConfigError` naming the key, the value and what
is allowed (:func:`bad`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

# conf/ of the source tree, installed as the package cogmodel.conf (pyproject.toml's package-dir):
# a directory on disk in the wheel and the editable install alike.
CONF_DIR = Path(str(resources.files("cogmodel.conf")))

INT_MAX = 2**63 - 1  # torch.long: every seed, count and step counter is one
FLOAT32_MAX = 3.4028234663852886e38  # the engine's and the network's tensors are float32
FLOAT32_TINY = 2.0**-126  # the least normal float32


SECTION_KEYS = ("env", "cog", "agent", "train", "fit", "play")  # top-level keys that hold a section: null is missing


class ConfigError(ValueError):
    """A config value outside what the model allows; the message names key, value and range."""


def bad(key: str, value: Any, allowed: str) -> ConfigError:
    """The one-line refusal of ``value`` at the full key ``key``, saying what is ``allowed``."""
    return ConfigError(f"config key '{key}' = {value!r} is invalid: allowed {allowed}")


def dotted(prefix: str, key: str) -> str:
    """A key's full name: ``prefix.key``, or ``key`` for a top-level key (prefix "")."""
    return f"{prefix}.{key}" if prefix else key


def whole(value: Any) -> Any:
    """A value as every integer key reads it: a float of integer value (``1e3``, ``2e6``: YAML and
    Hydra read a number written with an exponent as a float) as that integer, any other value as
    it is (to be checked as it is)."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    return value


def path(value: Any, key: str, allowed: str = "a non-empty path") -> str:
    """A path key's value: a string that is neither empty nor blank nor Hydra's ``???`` (an empty
    path would be read as the working directory), refused naming ``key``, the value and what is
    ``allowed``."""
    if not isinstance(value, str) or not value.strip() or value == "???":
        raise bad(key, value, allowed)
    return value


def integer(section: Mapping, prefix: str, key: str, lo: int, hi: int = INT_MAX) -> int:
    """An integer in [lo, hi]; a float of integer value (``2e6``, as YAML and Hydra read it) is
    taken as that integer (:func:`whole`). A key the section lacks is refused as None."""
    value = whole(section.get(key))
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise bad(
            dotted(prefix, key),
            section.get(key),
            f"an integer >= {lo}" + (f" and <= {hi}" if hi < INT_MAX else " and < 2**63"),
        )
    return value


def floating(
    section: Mapping, prefix: str, key: str, lo: float = 0.0, strict: bool = False, hi: float | None = None
) -> float:
    """A finite number >= lo, and <= hi where one is given (> lo and < hi if ``strict``), as a float."""
    value = section[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (lo < value if strict else lo <= value) and (hi is None or (value < hi if strict else value <= hi))
    if not ok:
        above = f" and {'<' if strict else '<='} {hi}" if hi is not None else ""
        raise bad(dotted(prefix, key), value, f"a finite number {'>' if strict else '>='} {lo}{above}")
    return float(value)


def number(section: Mapping, prefix: str, key: str) -> float:
    """Any finite number, as a float."""
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise bad(dotted(prefix, key), value, "a finite number")
    return float(value)


def boolean(section: Mapping, prefix: str, key: str) -> bool:
    """True or false (no other value stands in for one)."""
    value = section[key]
    if not isinstance(value, bool):
        raise bad(dotted(prefix, key), value, "true or false")
    return value


def fraction(section: Mapping, prefix: str, key: str) -> float:
    """A number in [0, 1], as a float."""
    value = floating(section, prefix, key)
    if value > 1.0:
        raise bad(dotted(prefix, key), value, "a number in [0, 1]")
    return value


# ---- the schema: each key's default, type, range, unit and meaning, in one place ------------------

# How a key's value is read (:func:`key`'s ``check``), each by its function above or in :func:`check_key`.
CHECK_KINDS = (
    "int",
    "float",
    "number",
    "fraction",
    "bool",
    "choice",
    "mix",
    "text",
    "optional_text",
    "path",
    "optional_path",
)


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
    ``python -m cogmodel.groups``, never typed by hand), ``doc`` its meaning, ``unit`` its unit.
    ``check`` says how :func:`check_key` reads the value: an ``int`` in [lo, hi], a ``float`` >= lo
    and <= hi where one is given (> lo and < hi if ``strict``), any finite ``number``, a ``fraction`` in [0, 1], a ``bool``, a ``choice``
    among ``choices``, A's ``mix`` of the policies named in ``choices``, a non-empty string
    (``text``) or a non-empty ``path`` (:func:`path`), either of them ``optional_`` (null
    allowed). ``name`` is the key's path inside its section where it differs from the field's
    name (``rewards.plant``); ``note`` names the checks that involve other keys, which the
    section's ``from_cfg`` makes.
    """
    if check not in CHECK_KINDS:
        raise ValueError(f"check {check!r} not in {CHECK_KINDS}")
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


def key_name(f: Any) -> str:
    """A field's key inside its section: ``rewards.plant`` for a nested one."""
    return f.metadata.get("name") or f.name


@functools.cache
def section_keys(cls: type) -> tuple[str, ...]:
    """The top-level config keys of a section, in order (each key defined once, in its field)."""
    return tuple(dict.fromkeys(key_name(f).split(".")[0] for f in fields(cls)))


# A fit's checks read every key of thousands of configs: a section's fields and each field's key
# path are read once per process.
section_fields = functools.cache(fields)


@functools.cache
def key_path(f: Any) -> tuple[str, ...]:
    """A field's key inside its section, split at its dots: ``("rewards", "plant")``."""
    return tuple(key_name(f).split("."))


def check_key(section: Mapping, prefix: str, f: Any) -> Any:
    """The value of field ``f`` in ``section``, checked as its metadata says (error: ConfigError)."""
    m = f.metadata
    *parts, leaf = key_path(f)
    for part in parts:
        section, prefix = section[part], dotted(prefix, part)
    kind = m["check"]
    if kind == "int":
        lo, hi = int(m["lo"] if m["lo"] is not None else 0), m["hi"]
        return integer(section, prefix, leaf, lo, INT_MAX if hi is None else int(hi))
    if kind == "float":
        return floating(section, prefix, leaf, m["lo"] or 0.0, m["strict"], m["hi"])
    if kind == "number":
        return number(section, prefix, leaf)
    if kind == "fraction":
        return fraction(section, prefix, leaf)
    if kind == "bool":
        return boolean(section, prefix, leaf)
    if kind == "choice":
        if section[leaf] not in m["choices"]:
            raise bad(dotted(prefix, leaf), section[leaf], f"one of {list(m['choices'])}")
        return section[leaf]
    if kind in ("text", "optional_text"):
        value = section[leaf]
        if value is None and kind == "optional_text":
            return None
        if not isinstance(value, str) or not value.strip():
            raise bad(dotted(prefix, leaf), value, describe(m))
        return value
    if kind in ("path", "optional_path"):
        value = section[leaf]
        return None if value is None and kind == "optional_path" else path(value, dotted(prefix, leaf), describe(m))
    return policy_mix(section[leaf], dotted(prefix, leaf), m["choices"])


def check_keys(cls: type, c: Mapping, prefix: str, **given: Any) -> dict[str, Any]:
    """Every field of ``cls`` read from section ``c`` by :func:`check_key`, except those ``given``
    (``c`` holds exactly the section's keys: :func:`require`)."""
    return {f.name: given[f.name] if f.name in given else check_key(c, prefix, f) for f in section_fields(cls)}


def describe(m: Mapping) -> str:
    """What a key allows, in words, from its metadata."""
    kind = m["check"]
    if kind == "int":
        lo = int(m["lo"] if m["lo"] is not None else 0)
        return f"integer >= {lo}" + (f" and <= {int(m['hi'])}" if m["hi"] is not None else "")
    if kind == "float":
        above = f" and {'<' if m['strict'] else '<='} {m['hi']:g}" if m["hi"] is not None else ""
        return f"number {'>' if m['strict'] else '>='} {m['lo'] or 0.0:g}{above}"
    return {
        "number": "any finite number",
        "fraction": "number in [0, 1]",
        "bool": "true or false",
        "choice": " or ".join(m["choices"]),
        "mix": f"mapping from {', '.join(m['choices'])} to probabilities summing to 1, or null (out of play)",
        "text": "a non-empty string",
        "optional_text": "null or a non-empty string",
        "path": "a non-empty path",
        "optional_path": "null or a non-empty path",
    }[kind]


def defaults(cls: type) -> dict[str, Any]:
    """A section's default values, nested as its YAML holds them."""
    out: dict[str, Any] = {}
    for f in fields(cls):
        *path, leaf = key_name(f).split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = f.metadata["default"]
    return out


def policy_mix(mix: Any, key: str, policies: tuple[str, ...]) -> tuple[tuple[str, float], ...]:
    """A's policy mix: a mapping from names among ``policies`` (the config's
    :data:`cogmodel.config.PARTNER_POLICIES`) to probabilities summing to 1, or to null. The
    result, A's policy set with each policy's probability in the mapping's order, holds the
    policies at a number (0 included: in play, never drawn) and leaves out those at null (out of
    play), as it leaves out a policy the mapping does not name (a config saved before every
    policy was a key)."""
    if not isinstance(mix, Mapping) or not mix:
        raise bad(key, mix, f"a mapping from {policies} to probabilities")
    for name, p in mix.items():
        if name not in policies:
            raise bad(f"{key}.{name}", p, f"policy names among {policies}")
        if p is not None:
            floating(mix, key, name)
    played = {k: v for k, v in mix.items() if v is not None}
    if not played:
        raise bad(key, mix, f"a mapping from {policies} to probabilities, at least one of them a number")
    total = sum(float(p) for p in played.values())
    if abs(total - 1.0) > 1e-6:
        raise bad(key, mix, f"probabilities summing to 1 (they sum to {total:g})")
    return tuple((str(k), float(v)) for k, v in played.items())


def as_dict(cfg: Any) -> dict:
    """A section as a plain mapping (a DictConfig resolved into containers; any other mapping copied)."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return dict(cfg)


def require_nested(c: Mapping, prefix: str, cls: type, node: str, path: tuple[str, ...] = ()) -> None:
    """Subsection ``node.path`` of section ``c`` (``rewards``, ``partners``, ``partners.noisy``)
    holds exactly the keys its fields name, and so does every subsection below it."""
    names = [key_path(f) for f in section_fields(cls)]
    at = (node, *path)
    below = tuple(dict.fromkeys(n[len(at)] for n in names if n[: len(at)] == at and len(n) > len(at)))
    section = c
    for part in at:
        section = section[part]
    require(section, ".".join((prefix, *at)), below)
    for k in below:
        if any(n[: len(at) + 1] == (*at, k) and len(n) > len(at) + 1 for n in names):
            require_nested(c, prefix, cls, node, (*path, k))


def require(section: Any, prefix: str, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    """``section`` is a mapping holding exactly ``keys``, and any of ``optional`` (prefix "": the
    top level of an app's config)."""
    where = f"config section '{prefix}'" if prefix else "the config"
    if not isinstance(section, Mapping):
        raise bad(prefix, section, f"a mapping with keys {list(keys)}")
    missing = [
        dotted(prefix, k)
        for k in keys
        if k not in optional and (k not in section or section[k] is None and k in SECTION_KEYS)
    ]
    if missing:
        raise ConfigError(f"{where} lacks key(s) {missing}; it needs {list(keys)}")
    unknown = [dotted(prefix, k) for k in section if k not in keys]
    if unknown:
        raise ConfigError(f"{where} has unknown key(s) {unknown}; allowed {list(keys)}")


def require_top(cfg: Any, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    """An app's composed config holds exactly ``keys`` at its top level (``+foo=1`` is refused,
    ``cog=null`` too), of which ``optional`` may be absent (a defaults list's ``null`` group)."""
    require(cfg, "", keys, optional)
