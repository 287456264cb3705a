"""``python -m cogmodel.groups``: the group files in ``conf/`` and the configuration reference,
both made from the schema (each key's field in cogmodel/config.py and cogmodel/settings.py).

:func:`write_groups` writes each group's file (:func:`group_yaml`), which nobody edits by hand
(tests/test_schema.py compares them); :func:`reference` lists every key for the docs
(docs/hooks/config_reference.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

from cogmodel.config import DEFAULT_COG, DEFAULT_ENV, AgentConfig, CogConfig, EnvConfig, TrainConfig
from cogmodel.prior import PRIOR_DISTS, PRIOR_PARAMS
from cogmodel.schema import CONF_DIR, describe, key_name
from cogmodel.settings import PlayConfig, SessionConfig

# Each config group's one file in conf/ and the dataclass that defines its keys.
CONFIG_GROUPS = {
    "env": (DEFAULT_ENV, EnvConfig),
    "cog": (DEFAULT_COG, CogConfig),
    "agent": ("lstm", AgentConfig),
    "train": ("ppo", TrainConfig),
    "play": ("lab", SessionConfig),
}


def _yaml(value: Any) -> str:
    """A default as YAML writes it."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, (int, float)) else str(value)


def group_yaml(group: str) -> str:
    """The text of ``conf/<group>/<name>.yaml``, generated from the group's dataclass: each key
    with its default, and its unit and meaning as the comment."""
    name, cls = CONFIG_GROUPS[group]
    lines = [
        f"# Generated from {cls.__module__.replace('.', '/')}.py ({cls.__name__}) by `python -m cogmodel.groups`:",
        "# change a default, a range or a meaning there, not here.",
        f"# {cls.__doc__.splitlines()[0]}",
    ]
    open_nodes: list[str] = []
    for f in fields(cls):
        m = f.metadata
        *path, leaf = key_name(f).split(".")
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
    for group, (name, _) in CONFIG_GROUPS.items():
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
    rng = describe(m) + (f"; {m['note']}" if m["note"] else "")
    return dict(key=key, default=default, type=m["check"], range=rng, unit=m["unit"], doc=m["doc"])


def reference() -> list[dict[str, Any]]:
    """Every config key, as rows of ``key``, ``default``, ``type``, ``range``, ``unit`` and ``doc``:
    the groups' keys from their dataclasses, the prior's entries, and the keys every playing
    app holds at its top level (their defaults differ by app, so none is given)."""
    rows = [
        _row(f"{group}.{key_name(f)}", f.metadata, f.metadata["default"])
        for group, (_, cls) in CONFIG_GROUPS.items()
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
