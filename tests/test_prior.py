"""Per-game cognitive parameters drawn from a prior: fixed values are today's engine
bit for bit, each game uses its own values only, draws are per game and part of the state, and
bad priors are refused like bad values."""

from __future__ import annotations

import hashlib
import math

import pytest
import torch

from cogmodel.config import load_config, parse, parse_run
from cogmodel.env.engine import StagHunt
from cogmodel.prior import PRIOR_PARAMS, PriorConfig, load_prior
from cogmodel.schema import ConfigError
from cogmodel.vision.glimpse import blur_matrices, blur_matrix

from conftest import compose_smoke, make_game
from test_determinism import actions, assert_same

COL = {name: j for j, name in enumerate(PRIOR_PARAMS)}
# sha256 of a 70-step rollout of 8 games (seed 21), computed with the engine as it was before
# priors existed (commit c31f47e, torch 2.13 on CPU): without a prior the engine must not change.
BEFORE_PRIORS = {
    "default": "5c45db2c1b148e696703b45f131c03173cc3f703b82857f6faa47ae8abc5414f",
    "noisy_even_mix": "67bdce5fa37d30b4753cc42b6ef78b59c8f06f4a5082352ba3664707ca711130",
}
CONFIGS = {
    "default": ({}, {}),
    "noisy_even_mix": ({"partner_mix": {"stag": 0.5, "plant": 0.5}}, {"rho_ocular": 0.05, "rho_smear": 0.7}),
}


# Info entries added after these digests were taken, each a view of what a step already decided
# (every policy's move, of which partner_move is one; each mode's probability of each move; the
# parameters the step was played at): the digests stay those of the play before priors.
LATER_INFO = ("partner_options", "partner_probs", "params")


def digest(game: StagHunt, seed: int = 21, steps: int = 70) -> str:
    """sha256 over every tensor a rollout returns (observations, rewards, ends, info) and the
    games' final random keys."""
    moves, gazes = actions(game.num_envs, steps, seed=5)
    h = hashlib.sha256()

    def add(x):
        if isinstance(x, dict):
            for k in sorted(x):
                if k in LATER_INFO:
                    continue
                h.update(k.encode())
                add(x[k])
        elif isinstance(x, (tuple, list)):
            for v in x:
                add(v)
        else:
            h.update(str(x.dtype).encode())
            h.update(x.contiguous().numpy().tobytes())

    add(game.reset(seed))
    for m, g in zip(moves, gazes):
        add(game.step(m, g))
    add(game.state_dict()["key"])
    return h.hexdigest()


def prior_of(game: StagHunt, **entries) -> PriorConfig:
    return PriorConfig.from_cfg(entries, game.env, game.cog)


def engine(num_envs: int, prior: dict, env: dict | None = None, cog: dict | None = None, **kwargs) -> StagHunt:
    e, c = parse(load_config({"env": env or {}, "cog": cog or {}}))
    return StagHunt(e, c, num_envs, prior=PriorConfig.from_cfg(prior, e, c), **kwargs)


DEFAULT_PRIOR = {
    "rho_ocular": {"dist": "uniform", "low": 0.0, "high": 0.1},
    "rho_smear": {"dist": "uniform", "low": 0.0, "high": 1.0},
    "fixation_ms": {"dist": "log_uniform", "low": 100.0, "high": 400.0},
    "p_stag": {"dist": "uniform", "low": 0.5, "high": 1.0},
}


# ---- fixed values are today's engine --------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_without_a_prior_the_engine_plays_as_before_priors(name):
    env, cog = CONFIGS[name]
    assert digest(make_game(8, env=env, cog=cog)) == BEFORE_PRIORS[name]


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_a_prior_fixing_every_parameter_plays_exactly_as_no_prior(name):
    env, cog = CONFIGS[name]
    game = engine(8, {n: {"dist": "fixed"} for n in PRIOR_PARAMS}, env=env, cog=cog)
    assert digest(game) == BEFORE_PRIORS[name]
    # the same through uniform ranges of width 0 at the config's values
    values = dict(zip(PRIOR_PARAMS, game.params[0].tolist()))
    point = engine(8, {n: {"dist": "uniform", "low": v, "high": v} for n, v in values.items()}, env=env, cog=cog)
    assert digest(point) == BEFORE_PRIORS[name]


def test_without_a_prior_params_hold_the_config_values_and_are_not_state():
    game = make_game(3, env={"partner_mix": {"stag": 0.6, "plant": 0.4}}, cog={"fixation_ms": 250.0})
    assert game.params.shape == (3, len(PRIOR_PARAMS))
    assert game.params[:, COL["fixation_ms"]].tolist() == [250.0] * 3
    assert game.params[:, COL["p_stag"]].tolist() == [0.6] * 3
    assert "params" not in game.state_dict()
    with pytest.raises(ValueError, match="only in an engine with a prior"):
        game.place(params=game.params)


# ---- each game uses its own values ----------------------------------------------------------


def two_games(**values):
    """Two games with a prior over ``values``' parameters, each set per game by hand."""
    game = engine(
        2, {n: {"dist": "uniform", "low": 0.0, "high": 1000.0} for n in values if n != "p_stag"}, autoreset=False
    )
    game.reset(3)
    params = game.params.clone()
    for name, per_game in values.items():
        params[:, COL[name]] = torch.tensor(per_game, dtype=torch.float64)
    game.place(params=params, prev_gaze=[12, 12], gaze_xy=[[0.0, 0.0], [0.0, 0.0]])
    return game


def test_rho_ocular_per_game_zero_lands_exactly_and_the_other_does_not():
    game = two_games(rho_ocular=[0.0, 0.1])
    _, _, _, info = game.step(torch.tensor([4, 4]), torch.tensor([0, 0]))  # a saccade to the corner cell
    aim = game.gaze.cell_xy[0]
    assert torch.equal(info["gaze_xy"][0], aim)
    assert not torch.allclose(info["gaze_xy"][1], aim, atol=1e-4)


def test_gaze_cost_per_game_follows_spec_formula():
    fix, weight, per_deg, icpt = [150.0, 400.0], [0.1, 0.3], [2.7, 4.0], [37.0, 10.0]
    game = two_games(
        rho_ocular=[0.0, 0.0],
        fixation_ms=fix,
        gaze_cost_weight=weight,
        saccade_ms_per_deg=per_deg,
        saccade_ms_intercept=icpt,
    )
    _, _, _, info = game.step(torch.tensor([4, 4]), torch.tensor([0, 12]))  # game 0 saccades, game 1 holds
    amp = math.hypot(1.6, 1.6)  # centre to the corner cell's centre, degrees
    assert info["saccade_amplitude_deg"][0].item() == pytest.approx(amp, rel=1e-6)
    assert info["saccade_ms"][0].item() == pytest.approx(2.7 * amp + 37.0, rel=1e-6)
    assert info["gaze_cost"][0].item() == pytest.approx(0.1 * (2.7 * amp + 37.0 + 150.0) / 1000, rel=1e-6)
    assert info["saccade_ms"][1].item() == 0.0
    assert info["gaze_cost"][1].item() == pytest.approx(0.3 * 400.0 / 1000, rel=1e-6)
    _, _, _, info = game.step(torch.tensor([4, 4]), torch.tensor([12, 0]))  # now game 1 saccades from the centre
    assert info["saccade_ms"][1].item() == pytest.approx(4.0 * amp + 10.0, rel=1e-6)
    assert info["gaze_cost"][1].item() == pytest.approx(0.3 * (4.0 * amp + 10.0 + 400.0) / 1000, rel=1e-6)


def test_p_stag_per_game_gives_each_game_its_own_policy():
    from cogmodel.env.partner import draw_policy

    u = torch.linspace(0.001, 0.999, 500, dtype=torch.float64)
    for names in (("stag", "plant"), ("plant", "stag")):
        p = torch.tensor([1.0, 0.0], dtype=torch.float64).repeat(250)
        drawn = [names[i] for i in draw_policy(names, p, u).tolist()]
        assert drawn == ["stag", "plant"] * 250
    # in the engine: each game hunts as often as its own drawn p_stag says
    game = engine(4000, {"p_stag": {"dist": "uniform", "low": 0.0, "high": 1.0}})
    game.reset(0)
    p, hunts = game.params[:, COL["p_stag"]], game.partner_policy == game.partner_names.index("stag")
    low, high = p < 0.2, p > 0.8
    assert hunts[low].float().mean() < 0.2 and hunts[high].float().mean() > 0.8
    assert abs(hunts.float().mean().item() - 0.5) < 0.05


def test_rho_smear_per_game_blurs_each_glimpse_as_the_shared_blur_at_its_value():
    values = [0.0, 0.3, 0.55, 1.0]
    game = engine(len(values), {"rho_smear": {"dist": "uniform", "low": 0.0, "high": 1.0}}, autoreset=False)
    game.reset(8)
    params = game.params.clone()
    params[:, COL["rho_smear"]] = torch.tensor(values, dtype=torch.float64)
    gaze = torch.tensor([[0.1, -0.3], [0.0, 0.0], [-0.7, 0.9], [0.45, 0.2]])
    obs = game.place(params=params, gaze_xy=gaze)
    image = game.images()
    for i, rho in enumerate(values):
        shared = make_game(1, cog={"rho_smear": rho})
        expect = shared.sensor.from_cells(game.cell_types()[i : i + 1], gaze[i : i + 1])
        torch.testing.assert_close(obs["glimpse"][i : i + 1], expect, rtol=0, atol=1e-6)
        from_image = game.sensor.from_image(image[i : i + 1], gaze[i : i + 1], game.blur[i : i + 1])
        torch.testing.assert_close(
            from_image, shared.sensor.from_image(image[i : i + 1], gaze[i : i + 1]), rtol=0, atol=1e-6
        )
    assert not torch.allclose(obs["glimpse"][0], obs["glimpse"][3])


def test_batched_blur_matrices_are_the_shared_ones_bit_for_bit():
    sigma = torch.tensor([0.0, 0.01, 0.3, 0.6, 1.0, 2.4, 8.0], dtype=torch.float64)
    batched = blur_matrices(16, sigma)
    for s, m in zip(sigma.tolist(), batched):
        assert torch.equal(m, blur_matrix(16, s)), s


# ---- draws: per game, at every reset, deterministic, in the state ---------------------------


def test_draws_lie_in_the_prior_and_fixed_parameters_keep_the_config_value():
    game = engine(3000, DEFAULT_PRIOR)
    game.reset(1)
    for name, entry in DEFAULT_PRIOR.items():
        v = game.params[:, COL[name]]
        assert entry["low"] <= v.min() and v.max() <= entry["high"] and v.std() > 0, name
    fix = game.params[:, COL["fixation_ms"]].log()  # log-uniform: uniform in log
    assert abs(fix.mean().item() - (math.log(100) + math.log(400)) / 2) < 0.03
    assert abs(fix.median().item() - math.log(200)) < 0.05
    for name in ("gaze_cost_weight", "saccade_ms_per_deg", "saccade_ms_intercept"):
        assert game.params[:, COL[name]].eq(getattr(game.cog, name)).all()


def test_edges_put_their_probability_on_the_bounds_and_leave_the_other_draws_as_they_were():
    with_edges = {
        **DEFAULT_PRIOR,
        "p_stag": {**DEFAULT_PRIOR["p_stag"], "edges": 0.4},
        "fixation_ms": {**DEFAULT_PRIOR["fixation_ms"], "edges": 1.0},
    }
    plain, edged = engine(4000, DEFAULT_PRIOR), engine(4000, with_edges)
    plain.reset(3)
    edged.reset(3)
    p, q = plain.params[:, COL["p_stag"]], edged.params[:, COL["p_stag"]]
    at_low, at_high = q.eq(0.5), q.eq(1.0)
    assert abs(at_low.double().mean().item() - 0.2) < 0.03 and abs(at_high.double().mean().item() - 0.2) < 0.03
    inside = ~(at_low | at_high)
    assert torch.equal(q[inside], p[inside])  # a draw not put at a bound is the plain prior's own
    fix = edged.params[:, COL["fixation_ms"]]
    assert set(fix.tolist()) == {100.0, 400.0} and abs(fix.eq(100.0).double().mean().item() - 0.5) < 0.03
    others = [COL[n] for n in ("rho_ocular", "rho_smear")]
    assert torch.equal(edged.params[:, others], plain.params[:, others])


def test_a_game_redraws_at_its_autoreset_only_and_its_draws_do_not_depend_on_the_batch():
    n = 6
    batch = engine(n, DEFAULT_PRIOR, env={"max_steps": 5})
    batch.reset(40)
    single = engine(1, DEFAULT_PRIOR, env={"max_steps": 5})
    for i in range(n):
        single.reset(40 + i)
        assert torch.equal(single.params[0], batch.params[i])
    moves, gazes = actions(n, 12, seed=2)
    ended = 0
    for m, g in zip(moves, gazes):
        before = batch.params.clone()
        _, _, done, _ = batch.step(m, g)
        ended += int(done.sum())
        assert torch.equal(batch.params[~done], before[~done])
        assert not torch.eq(batch.params[done][:, :2], before[done][:, :2]).any()
    assert ended >= n


def test_state_dict_round_trip_with_per_game_blur_goes_on_identically():
    moves, gazes = actions(5, 45, seed=4)
    game = engine(5, DEFAULT_PRIOR)
    game.reset(11)
    for t in range(17):
        game.step(moves[t], gazes[t])
    state = game.state_dict()
    assert torch.equal(state["params"], game.params)
    restored = engine(5, DEFAULT_PRIOR)
    restored.reset(99)  # other draws, other blur matrices: all replaced by the load
    assert_same(restored.load_state_dict(state), game._observe())
    assert_same(
        [game.step(m, g) for m, g in zip(moves[17:], gazes[17:])],
        [restored.step(m, g) for m, g in zip(moves[17:], gazes[17:])],
    )
    with pytest.raises(ValueError, match="with a prior, this engine has none"):
        make_game(5).load_state_dict(state)


def test_same_seed_same_rollout_with_a_prior():
    a, b = engine(6, DEFAULT_PRIOR), engine(6, DEFAULT_PRIOR)
    assert digest(a, steps=40) == digest(b, steps=40)
    assert digest(a, steps=40) != digest(make_game(6), steps=40)


# ---- the prior config -----------------------------------------------------------------------


def test_default_prior_file_covers_the_issue_ranges():
    env, cog = parse(load_config())
    prior = load_prior("default", env, cog)
    assert {n: (prior[n].low, prior[n].high) for n in prior.varying} == {
        "rho_ocular": (0.0, 0.1),
        "rho_smear": (0.0, 1.0),
        "fixation_ms": (100.0, 400.0),
        "p_stag": (0.5, 1.0),
    }
    assert prior["gaze_cost_weight"].low == prior["gaze_cost_weight"].high == cog.gaze_cost_weight
    assert prior.outside(env, cog) == []
    assert prior.outside(env, parse(load_config({"cog": {"rho_ocular": 0.5}}))[1]) == [
        "rho_ocular = 0.5 not in [0.0, 0.1]"
    ]


def test_train_app_composes_the_prior_group():
    assert parse_run(compose_smoke()).prior is None
    assert parse_run(compose_smoke("prior=none")).prior is None
    prior = parse_run(compose_smoke("prior=default", "prior.rho_ocular.high=0.05")).prior
    assert prior["rho_ocular"].high == 0.05 and prior["fixation_ms"].dist == "uniform"


@pytest.mark.parametrize(
    "entries, fragments",
    [
        (
            {"rho_ocular": {"dist": "normal", "low": 0.0, "high": 0.1}},
            ["prior.rho_ocular.dist", "'normal'", "log_uniform"],
        ),
        (
            {"fixation_ms": {"dist": "uniform", "low": 400.0, "high": 100.0}},
            ["prior.fixation_ms", "low=400.0", "low <= high"],
        ),
        ({"rho_smear": {"dist": "log_uniform", "low": 0.0, "high": 1.0}}, ["prior.rho_smear.low", "0.0", "> 0"]),
        ({"rho_ocular": {"dist": "uniform", "low": -0.1, "high": 0.1}}, ["prior.rho_ocular.low", "-0.1", ">= 0"]),
        ({"p_stag": {"dist": "uniform", "low": 0.5, "high": 1.5}}, ["prior.p_stag.high", "1.5", "[0, 1]"]),
        ({"fixation_ms": {"dist": "uniform", "low": 100.0, "high": math.inf}}, ["prior.fixation_ms.high", "inf"]),
        ({"rho_foveal": {"dist": "fixed"}}, ["'prior'", "rho_foveal", "rho_ocular"]),
        ({"rho_ocular": {"dist": "fixed", "value": 0.05}}, ["prior.rho_ocular", "value", "dist"]),
        ({"rho_ocular": {"dist": "uniform", "low": 0.0}}, ["prior.rho_ocular", "high"]),
        ({"rho_ocular": 0.05}, ["prior.rho_ocular", "0.05", "dist"]),
        (
            {"p_stag": {"dist": "uniform", "low": 0.5, "high": 1.0, "edges": 1.5}},
            ["prior.p_stag.edges", "1.5", "[0, 1]"],
        ),
        ({"p_stag": {"dist": "fixed", "edges": 0.2}}, ["prior.p_stag", "edges", "dist"]),
        ({"rho_ocular": {"dist": "fixed", "low": 0.0}}, ["prior.rho_ocular", "high", "it needs"]),
        (
            {"rho_ocular": {"dist": "fixed", "low": 0.02, "high": 0.1}},
            ["prior.rho_ocular", "low=0.02", "holds the config's value 0.01"],
        ),
        ({"rho_ocular": {"dist": "fixed", "low": 0.01, "high": 0.01}}, ["prior.rho_ocular", "low < high"]),
    ],
)
def test_bad_priors_name_key_value_and_what_is_allowed(entries, fragments):
    env, cog = parse(load_config())
    with pytest.raises(ConfigError) as err:
        PriorConfig.from_cfg(entries, env, cog)
    msg = str(err.value)
    for f in fragments:
        assert f in msg, (f, msg)
    assert "allowed" in msg or "it needs" in msg, msg  # a missing key's message lists the keys needed


@pytest.mark.parametrize(
    "override, key",
    [
        ("prior.fixation_ms.low=500", "prior.fixation_ms"),
        ("prior.rho_ocular.dist=normal", "prior.rho_ocular.dist"),
        ("+prior.blink_ms.dist=fixed", "blink_ms"),
    ],
)
def test_the_train_app_refuses_a_bad_prior_before_any_work(tmp_path, override, key):
    from cogmodel.train.loop import train

    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        train(compose_smoke("prior=default", override), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_varying_p_stag_needs_a_stag_and_plant_mix():
    env, cog = parse(load_config({"env": {"partner_mix": {"stag": 1.0}}}))
    with pytest.raises(ConfigError, match=r"prior\.p_stag.*allowed a fixed p_stag unless env\.partner_mix"):
        PriorConfig.from_cfg({"p_stag": {"dist": "uniform", "low": 0.5, "high": 1.0}}, env, cog)
    assert PriorConfig.from_cfg({"p_stag": {"dist": "fixed"}}, env, cog)["p_stag"].low == 1.0


def test_training_over_the_default_prior_draws_per_game_and_evaluates_at_its_point(tmp_path):
    """One update of ``prior=default``: the checkpoint's games hold drawn values, and the
    evaluate app plays the run at its cog point, refusing a point outside its prior."""
    from omegaconf import OmegaConf

    from cogmodel.evaluate.runs import evaluate_runs
    from cogmodel.rundir import CHECKPOINT, CONFIG
    from cogmodel.train.loop import train

    run = tmp_path / "run"
    train(compose_smoke("prior=default", "train.total_steps=1024", "train.eval_episodes=4"), run)
    assert OmegaConf.load(run / CONFIG).prior.fixation_ms.high == 400.0
    params = torch.load(run / CHECKPOINT, weights_only=False)["game"]["params"]
    assert params.shape == (32, len(PRIOR_PARAMS))
    fixation = params[:, COL["fixation_ms"]]
    assert fixation.min() >= 100.0 and fixation.max() <= 400.0 and fixation.std() > 10.0
    settings = {"episodes": 4, "policy": "sampled", "seed": 1_000_000_000, "num_envs": 4}
    assert evaluate_runs([run], settings) == [run]
    cfg = OmegaConf.load(run / CONFIG)
    cfg.cog.rho_ocular = 0.5
    OmegaConf.save(cfg, run / CONFIG)
    with pytest.raises(ConfigError, match=r"rho_ocular = 0\.5 not in \[0\.0, 0\.1\].*allowed"):
        evaluate_runs([run], settings, replace=True)


def test_a_varying_rho_smear_needs_the_pyramid_s_acuity():
    """rho_smear is the pyramid's smear: under cog.acuity=eccentricity a prior that draws it
    would change nothing the agent sees, so it is refused; a fixed one is allowed."""
    env, cog = parse(load_config({"cog": {"acuity": "eccentricity"}}))
    with pytest.raises(
        ConfigError, match=r"prior\.rho_smear.*allowed a fixed rho_smear with cog\.acuity='eccentricity'"
    ):
        PriorConfig.from_cfg({"rho_smear": {"dist": "uniform", "low": 0.0, "high": 1.0}}, env, cog)
    assert PriorConfig.from_cfg(
        {"rho_smear": {"dist": "fixed"}, "rho_ocular": DEFAULT_PRIOR["rho_ocular"]}, env, cog
    ).varying == ("rho_ocular",)


def test_a_fixed_parameter_with_a_scale_plays_its_value_and_is_told_over_the_scale():
    """prior=at_point: every game at the config's point, told over default.yaml's ranges, its
    told scale exactly the default prior's (the amortized agent a fine-tuned one starts from)."""
    env, cog = parse(load_config({"cog": {"rho_ocular": 0.05}}))
    at_point, default = load_prior("at_point", env, cog), load_prior("default", env, cog)
    assert at_point.varying == () and at_point.told == default.varying
    assert at_point.told_scale() == default.told_scale()
    assert at_point["rho_ocular"].low == at_point["rho_ocular"].high == 0.05
    game = StagHunt(env, cog, 16, prior=at_point)
    game.reset(3)
    assert (game.params == torch.tensor([list(game.params[0])] * 16)).all()
    assert game.params[0, COL["rho_ocular"]] == 0.05
