"""Config checking (every error is a ConfigError naming key, value and range) and the model's defaults."""

from __future__ import annotations

import copy

import pytest
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import run_config
from cogmodel.config import load_config, parse
from cogmodel.env.engine import StagHunt
from cogmodel.migrate import ADDED_KEYS
from cogmodel.schema import ConfigError

from conftest import compose_config, compose_smoke


def assert_error(overrides: dict, *fragments: str):
    """parse and StagHunt.from_config both raise ConfigError; the message holds each fragment
    and says what is allowed."""
    with pytest.raises(ConfigError) as err:
        parse(load_config(overrides))
    msg = str(err.value)
    for f in fragments:
        assert f in msg, (f, msg)
    assert "allowed" in msg, msg
    with pytest.raises(ConfigError):
        StagHunt.from_config(load_config(overrides), num_envs=2)
    return msg


def test_default_config_parses():
    env, cog = parse(load_config())
    game = StagHunt.from_config(load_config(), num_envs=2)
    game.reset(0)


def test_defaults_are_spec_numbers():
    env, cog = parse(load_config())
    assert (env.width, env.height, env.n_plants, env.max_steps) == (5, 5, 2, 30)
    assert env.cell_px == 32 and env.image_px == (160, 160)
    assert env.deg_per_image == 4.0 and env.px_per_deg == 40.0
    assert (env.reward_stag_together, env.reward_stag_alone, env.reward_plant) == (5.0, -5.0, 1.0)
    assert env.move_cost == 0.1
    assert dict(env.partner_mix) == {"stag": 0.8, "plant": 0.2}
    assert cog.rho_ocular == 0.01
    assert (cog.saccade_ms_per_deg, cog.saccade_ms_intercept, cog.fixation_ms) == (2.7, 37.0, 200.0)
    assert cog.gaze_cost_weight == 0.1
    assert (cog.patch_px, cog.n_scales, cog.scale_factor, cog.rho_smear) == (16, 4, 2, 0.3)
    # the widest patch covers 128 px = 3.2 deg
    assert cog.patch_px * cog.block_px(cog.n_scales - 1) == 128
    assert cog.patch_px * cog.block_px(cog.n_scales - 1) / env.px_per_deg == pytest.approx(3.2)


@pytest.mark.parametrize("w,h", [(3, 3), (3, 4), (4, 3), (9, 9)])
def test_any_grid_from_3x3_up_works(w, h):
    game = StagHunt.from_config(load_config({"env": {"width": w, "height": h}}), num_envs=4)
    game.reset(0)
    for _ in range(35):
        game.step(game.partner_policy * 0 + 4, game.partner_policy * 0)


@pytest.mark.parametrize(
    "env",
    [
        {"width": 2, "height": 2, "n_plants": 2},
        {"width": 3, "height": 3, "n_plants": 7},
        {"width": 3, "height": 1, "n_plants": 1},
    ],
)
def test_grid_too_small_for_the_objects(env):
    msg = assert_error({"env": env}, "width", "height", f"{env['width']} x {env['height']}")
    assert str(env["n_plants"] + 3) in msg


def test_mix_not_summing_to_one():
    assert_error({"env": {"partner_mix": {"stag": 0.5, "plant": 0.4}}}, "env.partner_mix", "0.5", "0.4", "sum")


def test_mix_naming_an_unknown_policy():
    assert_error({"env": {"partner_mix": {"stag": 0.5, "walker": 0.5}}}, "walker", "0.5", "stag", "plant")


def test_mix_negative_probability():
    assert_error({"env": {"partner_mix": {"stag": 1.2, "plant": -0.2}}}, "env.partner_mix.plant", "-0.2")


def test_mix_empty():
    assert_error({"env": {"partner_mix": {}}}, "env.partner_mix")


@pytest.mark.parametrize(
    "key,value",
    [
        ("rho_ocular", -0.01),
        ("rho_smear", -0.3),
        ("fixation_ms", -200.0),
        ("saccade_ms_per_deg", -2.7),
        ("saccade_ms_intercept", -37.0),
        ("gaze_cost_weight", -0.1),
    ],
)
def test_negative_cog_values(key, value):
    assert_error({"cog": {key: value}}, f"cog.{key}", repr(value), ">= 0")


@pytest.mark.parametrize(
    "key,value", [("rho_ocular", float("nan")), ("rho_smear", float("inf")), ("fixation_ms", "200")]
)
def test_non_finite_or_non_number_cog_values(key, value):
    assert_error({"cog": {key: value}}, f"cog.{key}")


def test_negative_move_cost():
    assert_error({"env": {"move_cost": -0.1}}, "env.move_cost", "-0.1")


@pytest.mark.parametrize(
    "key,value",
    [
        ("width", 0),
        ("height", 0),
        ("n_plants", 0),
        ("max_steps", 0),
        ("cell_px", 0),
        ("width", 2.5),
        ("max_steps", True),
    ],
)
def test_bad_integers(key, value):
    assert_error({"env": {key: value}}, f"env.{key}", repr(value), "integer")


def test_bad_deg_per_image():
    assert_error({"env": {"deg_per_image": 0.0}}, "env.deg_per_image", "0.0", "> 0")


def test_patch_larger_than_image():
    assert_error({"cog": {"patch_px": 200}}, "cog.patch_px", "200", "160")
    assert_error({"env": {"width": 3, "height": 4}, "cog": {"patch_px": 97}}, "cog.patch_px", "97", "96")


def test_patch_as_large_as_image_is_fine():
    parse(load_config({"env": {"width": 3, "height": 3}, "cog": {"patch_px": 96}}))


@pytest.mark.parametrize(
    "cog,widest",
    [
        ({"n_scales": 7}, 64),  # 2**6 does not divide 32
        ({"scale_factor": 3, "n_scales": 2}, 3),
        ({"scale_factor": 4, "n_scales": 4}, 64),
    ],
)
def test_widest_block_must_divide_cell_px(cog, widest):
    assert_error({"cog": cog}, "scale_factor", str(widest), "32")


def test_widest_block_dividing_cell_px_is_fine():
    parse(load_config({"cog": {"n_scales": 6}}))  # 2**5 = 32
    parse(load_config({"env": {"cell_px": 48}, "cog": {"scale_factor": 3, "n_scales": 2}}))


@pytest.mark.parametrize(
    "overrides,key",
    [
        ({"env": {"colour": 1}}, "colour"),
        ({"cog": {"rho_ocular_typo": 0.1}}, "rho_ocular_typo"),
        ({"env": {"rewards": {"stag_together": 5.0, "bonus": 1.0}}}, "bonus"),
    ],
)
def test_unknown_key(overrides, key):
    assert_error(overrides, key)


def test_unknown_section():
    with pytest.raises(ConfigError) as err:
        load_config({"agent": {"lr": 1e-3}})
    assert "agent" in str(err.value) and "allowed" in str(err.value)


def test_error_raised_before_any_game_starts(monkeypatch):
    # the engine is never built: from_config raises before __init__ runs
    calls = []
    orig = StagHunt.__init__

    def spy(self, *a, **k):
        calls.append(1)
        orig(self, *a, **k)

    monkeypatch.setattr(StagHunt, "__init__", spy)
    with pytest.raises(ConfigError):
        StagHunt.from_config(load_config({"cog": {"rho_ocular": -1.0}}))
    assert calls == []
    StagHunt.from_config(load_config())
    assert calls == [1]  # the spy works


def test_gym_make_raises_config_error():
    import gymnasium as gym

    import cogmodel  # noqa: F401

    with pytest.raises(ConfigError):
        gym.make("cogmodel/StagHunt-v0", config={"env": {"partner_mix": {"stag": 0.9}}})


def test_a_saved_config_from_before_a_key_existed_reads_with_the_value_it_ran_at(tmp_path):
    """A run directory written before one of ADDED_KEYS existed loads with that key at its old
    value, and resumes under today's composed config; any other missing key is still refused."""
    composed = OmegaConf.to_container(compose_smoke(), resolve=True)
    old = copy.deepcopy(composed)
    for dotted in ADDED_KEYS:
        *path, leaf = dotted.split(".")
        node = old
        for part in path:
            node = node[part]
        del node[leaf]
    rundir.write_config(old, tmp_path / rundir.CONFIG)
    rundir.write_table([{"update": 1}], tmp_path / rundir.METRICS)  # results, so a resume compares configs
    _, run = run_config(tmp_path)
    assert run.train.anneal_gaze_ent is False
    assert rundir.check_run(tmp_path, composed, resume=True) is None  # no checkpoint yet: starts afresh
    with pytest.raises(ConfigError, match="train.anneal_gaze_ent"):
        rundir.check_run(tmp_path, {**composed, "train": {**composed["train"], "anneal_gaze_ent": True}}, True)
    del old["train"]["ent_coef"]
    rundir.write_config(old, tmp_path / rundir.CONFIG)
    with pytest.raises(ConfigError, match="train.ent_coef"):
        run_config(tmp_path)


@pytest.mark.parametrize(
    "overrides, policy_set",
    [
        ([], {"stag": 0.8, "plant": 0.2}),
        (
            ["env.partner_mix={stag:0.2,plant:0.2,switcher:0.15,hesitant:0.15,follower:0.15,noisy:0.15}"],
            {"stag": 0.2, "plant": 0.2, "switcher": 0.15, "hesitant": 0.15, "follower": 0.15, "noisy": 0.15},
        ),
        (["env.partner_mix.switcher=0.5", "env.partner_mix.stag=0.3"], {"stag": 0.3, "plant": 0.2, "switcher": 0.5}),
        (["env.partner_mix={stag:1.0,plant:0.0}"], {"stag": 1.0, "plant": 0.0}),  # 0: in play, never drawn
        (
            ["++env.partner_mix={stag:0.0,plant:0.0,switcher:1.0,hesitant:0.0,follower:0.0,noisy:0.0}"],
            {"stag": 0.0, "plant": 0.0, "switcher": 1.0, "hesitant": 0.0, "follower": 0.0, "noisy": 0.0},
        ),
        (["env.partner_mix.plant=null", "env.partner_mix.stag=1"], {"stag": 1.0}),  # null: out of play
    ],
)
def test_every_policy_of_a_is_a_key_and_a_s_policy_set_is_the_policies_at_a_number(overrides, policy_set):
    """conf/env/stag_hunt.yaml names all six policies, so a plain override sets any; the parsed
    mix (the engine's draw, the intent head's classes, the step tables' columns) holds the
    policies at a number, in the config's order, and leaves out those at null."""
    from cogmodel.config import PARTNER_POLICIES

    cfg = compose_config(overrides)
    assert list(cfg.env.partner_mix) == list(PARTNER_POLICIES)
    env = parse(cfg)[0]
    assert env.partner_mix == tuple(policy_set.items())
    assert StagHunt(env, parse(cfg)[1], 2).partner_names == tuple(policy_set)


def test_a_saved_mix_that_names_some_policies_reads_as_it_ran(tmp_path):
    """A run saved before every policy was a key (its mix names some of them, zeros included)
    has the policy set it was trained with; a mix with no policy at a number is refused."""
    composed = OmegaConf.to_container(compose_smoke(), resolve=True)
    for saved, policy_set in (
        ({"stag": 1.0, "plant": 0.0}, ("stag", "plant")),
        ({"stag": 0.5, "plant": 0.0, "noisy": 0.5}, ("stag", "plant", "noisy")),
    ):
        rundir.write_config({**composed, "env": {**composed["env"], "partner_mix": saved}}, tmp_path / rundir.CONFIG)
        assert tuple(n for n, _ in run_config(tmp_path)[1].env.partner_mix) == policy_set
    assert_error({"env": {"partner_mix": {"stag": None, "plant": None}}}, "env.partner_mix", "at least one")
