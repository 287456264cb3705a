"""Each config key is defined once, in cogmodel/config.py or cogmodel/settings.py: the group files in
conf/ are generated from it (cogmodel/groups.py), and the reference lists every key an app composes."""

from __future__ import annotations

from dataclasses import dataclass, fields

import pytest
from omegaconf import OmegaConf

from cogmodel.groups import CONFIG_GROUPS, group_yaml, reference
from cogmodel.schema import CONF_DIR, ConfigError, check_keys, defaults, describe, key
from cogmodel.settings import PlayConfig

from conftest import compose_config


@pytest.mark.parametrize("group", sorted(CONFIG_GROUPS))
def test_group_file_is_generated_from_the_schema(group):
    name, cls = CONFIG_GROUPS[group]
    text = (CONF_DIR / group / f"{name}.yaml").read_text()
    assert text == group_yaml(group), f"conf/{group}/{name}.yaml differs from the schema: run python -m cogmodel.groups"
    assert OmegaConf.to_container(OmegaConf.create(text)) == defaults(cls)


def _leaves(node, prefix=""):
    for k, v in node.items():
        if isinstance(v, dict) and k != "partner_mix":
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}"


def test_reference_lists_every_key_the_apps_compose():
    rows = reference()
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys))
    assert all(r["doc"] and r["range"] and r["type"] for r in rows)
    cfg = OmegaConf.to_container(compose_config(["prior=default"], "train"), resolve=True)
    composed = {k for k in _leaves(cfg) if not k.startswith("prior.")} | {
        f"prior.{name}.{entry}" for name in cfg["prior"] for entry in ("dist", "low", "high", "edges")
    }
    composed -= {"seed"}
    assert composed <= set(keys), sorted(composed - set(keys))
    assert {f.name for f in fields(PlayConfig)} <= set(keys)


def test_a_default_is_typed_once():
    # The default of cog.rho_ocular, as the reference gives it, is the group file's.
    row = next(r for r in reference() if r["key"] == "cog.rho_ocular")
    assert row["default"] == OmegaConf.load(CONF_DIR / "cog" / "human.yaml").rho_ocular == 0.01
    assert row["unit"] == "deg/deg" and row["range"] == "number >= 0"


@pytest.mark.parametrize(
    "strict, value, ok",
    [
        (False, 0.0, True),
        (False, 1.0, True),
        (False, 1.5, False),
        (True, 0.0, False),
        (True, 1.0, False),
        (True, 0.5, True),
    ],
)
def test_a_float_key_s_upper_bound_holds_as_its_refusal_states(strict, value, ok):
    """A ``float`` key with ``hi``: [lo, hi], or (lo, hi) if ``strict``; the refusal states that range."""

    @dataclass(frozen=True)
    class Section:
        share: float = key(0.5, "a share", "", "float", lo=0.0, hi=1.0, strict=strict)

    rule = describe(fields(Section)[0].metadata)
    assert rule == ("number > 0 and < 1" if strict else "number >= 0 and <= 1")
    if ok:
        assert check_keys(Section, {"share": value}, "s") == {"share": value}
    else:
        with pytest.raises(ConfigError, match=r"'s.share' = .* allowed a finite number " + (">" if strict else ">=")):
            check_keys(Section, {"share": value}, "s")
