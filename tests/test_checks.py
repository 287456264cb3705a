"""Every app's check (cogmodel/apps.py): bad values of every key refused, naming the key, with no
file written (property-based, hypothesis); the refusals the apps make before Hydra writes."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from functools import cache

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from cogmodel.apps import CHECKS, check_fit
from cogmodel.config import ConfigError
from conftest import compose_config

ROOT = Path(__file__).resolve().parent.parent
COUNTS: Counter = Counter()  # (app, "generated" | "refused") -> examples
SIGNED = ("env.rewards.",)  # keys that take any finite number, negative ones too
FRACTIONS = ("train.gamma", "train.gae_lambda")
CHOICES = ("policy", "agent.view", "agent.gaze", "agent.frame", "fit.objective", "fit.pruner.name")
MAPPINGS = ("env.partner_mix", "fit.space")  # a mapping key: perturbed whole
NOT_SCALAR = ("fit.overrides", "fit.truth")  # fit lists and mappings checked elsewhere (test_fit.py)


@cache
def _defaults(app: str, tmp: Path):
    overrides = {"evaluate": [f"run={tmp}"], "fit": ["+fit=recipe"]}.get(app, [])
    return compose_config(overrides, config_name=app)


def _keys(cfg) -> dict[str, object]:
    """Every key of a composed config with its default value: leaves, and MAPPINGS whole."""
    out = {}

    def walk(node, prefix):
        for k, v in node.items():
            key = f"{prefix}{k}"
            if key in NOT_SCALAR:
                continue
            if isinstance(v, dict) and key not in MAPPINGS:
                walk(v, f"{key}.")
            else:
                out[key] = v
    walk(OmegaConf.to_container(cfg, resolve=True), "")
    return out


def _empty():
    return st.sampled_from(["", None, [], {}])


def _wrong_type(default):
    """Values of another type than ``default``'s, as a YAML file or the command line could give."""
    text = st.text(min_size=1, max_size=8).filter(lambda s: not s.strip().lstrip("-").replace(".", "").isdigit())
    options = [text, st.lists(st.integers(), min_size=1, max_size=3), _empty()]
    if not isinstance(default, bool):
        options.append(st.booleans())
    if isinstance(default, bool) or isinstance(default, str) or default is None:
        options.append(st.floats(allow_nan=True, allow_infinity=True))
    return st.one_of(options)


def _bad(key: str, default):
    """Out-of-range, wrong-type, NaN/inf and empty values for ``key`` (default ``default``)."""
    wrong = _wrong_type(default)
    if key in MAPPINGS:
        return st.one_of(_empty(), st.text(max_size=5), st.lists(st.integers(), max_size=2),
                         st.dictionaries(st.sampled_from(["stag", "walker", "cog.nope"]), st.just(-1.0), min_size=1))
    if isinstance(default, bool):
        return wrong
    if isinstance(default, int):
        return st.one_of(wrong, st.integers(max_value=-1), st.integers(min_value=2**63),
                         st.floats(allow_nan=True, allow_infinity=True).filter(lambda f: not (math.isfinite(f) and f.is_integer() and f >= 0)))
    if isinstance(default, float):
        out = [wrong, st.sampled_from([math.nan, math.inf, -math.inf])]
        if not key.startswith(SIGNED):
            out.append(st.floats(max_value=-1e-9, allow_infinity=False))
        if key in FRACTIONS:
            out.append(st.floats(min_value=1.0001, allow_infinity=False))
        return st.one_of(out)
    if key in CHOICES:
        return st.one_of(wrong, st.text(max_size=8))
    if key == "run":
        return st.one_of(_empty(), st.just("/nonexistent/run"), st.integers())
    if key == "fit.storage":
        return st.one_of(st.sampled_from(["", "not a url", "journal.log"]), st.integers(), st.lists(st.integers()))
    if key in ("fit.name", "fit.study"):
        return st.one_of(st.sampled_from(["", "a/b", "../x", "with space"]), st.integers(), st.lists(st.integers()))
    raise AssertionError(f"no bad values for {key} = {default!r}: add them")


def _refuses(app: str, data, tmp: Path, check):
    cfg = _defaults(app, tmp)
    keys = _keys(cfg)
    key = data.draw(st.sampled_from(sorted(keys)), label="key")
    value = data.draw(_bad(key, keys[key]), label="value")
    plain = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    OmegaConf.update(plain, key, value, merge=False, force_add=True)
    before = sorted(tmp.rglob("*"))
    COUNTS[app, "generated"] += 1
    cwd = os.getcwd()
    os.chdir(tmp)
    try:
        with pytest.raises(ConfigError) as err:
            check(plain)
    finally:
        os.chdir(cwd)
    assert f"'{key}'" in str(err.value) or key in str(err.value), (key, value, str(err.value))
    assert sorted(tmp.rglob("*")) == before, "a refused config wrote a file"
    COUNTS[app, "refused"] += 1


# No shrinking: a failure's key and value are in its message already, and each fit example composes configs.
SETTINGS = dict(deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("app", ["train", "baselines", "evaluate"])
@settings(max_examples=150, **SETTINGS)
@given(data=st.data())
def test_every_key_of_every_app_refuses_bad_values_naming_the_key(app, data, tmp_path):
    _refuses(app, data, tmp_path, CHECKS[app])


@settings(max_examples=8, **SETTINGS)  # each composes the trial configs and checks the space: seconds
@given(data=st.data())
def test_every_fit_key_refuses_bad_values_naming_the_key(data, tmp_path):
    _refuses("fit", data, tmp_path, lambda cfg: check_fit(cfg, compose_config))


def test_counts_of_the_property_tests(capsys):
    """Prints how many bad inputs the property tests generated and refused (run it last, with -s)."""
    with capsys.disabled():
        print("\nbad inputs generated/refused:",
              {app: (COUNTS[app, "generated"], COUNTS[app, "refused"]) for app in ("train", "baselines", "evaluate", "fit")})
    assert all(COUNTS[a, "generated"] == COUNTS[a, "refused"] for a in ("train", "baselines", "evaluate", "fit"))
