"""The parameter-conditioned (amortized) agent of issue 11: what it is told, that its unrolls
equal its steps, that it trains and resumes through the app, and that it is evaluated at any
point of its prior (and nowhere else) into the same tables as a run of its own."""

from __future__ import annotations

import json
import math

import pytest
import torch
from omegaconf import OmegaConf

from analysis.load import load
from cogmodel.agent.model import Agent, Heads, load_agent
from cogmodel.apps import CHECKS
from cogmodel.config import PRIOR_PARAMS, AgentConfig, ConfigError, PriorConfig, config_at, load_config, parse, parse_point, parse_run
from cogmodel.env.engine import StagHunt
from cogmodel.evaluate.runs import evaluate_runs, trained_runs
from cogmodel.train.loop import train
from cogmodel.train.segments import pack, segments
from conftest import UNTOLD, compose_config, compose_smoke

PRIOR = {"rho_ocular": {"dist": "uniform", "low": 0.0, "high": 0.1},
         "fixation_ms": {"dist": "log_uniform", "low": 100.0, "high": 400.0},
         "p_stag": {"dist": "uniform", "low": 0.5, "high": 1.0}}
WIDTHS = {"kernel_px": 4, "channels": 8, "hidden": 32, "memory": 16, "view": "glimpse", "gaze": "learned",
          "memory_norm": True, "frame": "spatiotopic", "conditioned": True, "told_heads": False,
          "told_memory": False}
SETTINGS = {"episodes": 24, "policy": "sampled", "seed": 1_000_000_000, "num_envs": 8}


def _setup(conditioned: bool = True, told_heads: bool = False, told_memory: bool = False):
    env, cog = parse(load_config())
    prior = PriorConfig.from_cfg(PRIOR, env, cog)
    torch.manual_seed(0)
    widths = {**WIDTHS, "conditioned": conditioned, "told_heads": told_heads, "told_memory": told_memory}
    agent = Agent(env, cog, AgentConfig.from_cfg(widths, cog), prior)
    return agent, StagHunt(env, cog, 3, prior=prior)


def _set(game: StagHunt, **values) -> None:
    params = game.params.clone()
    for name, per_game in values.items():
        params[:, PRIOR_PARAMS.index(name)] = torch.tensor(per_game, dtype=torch.float64)
    game.place(params=params)


def test_the_agent_is_told_the_varying_parameters_mapped_from_the_prior_to_minus_one_one():
    agent, game = _setup()
    game.reset(0)
    _set(game, rho_ocular=[0.0, 0.05, 0.1], fixation_ms=[100.0, 200.0, 400.0], p_stag=[1.0, 0.75, 0.5])
    told = agent.conditions(game)
    # rho_ocular, fixation_ms (log-uniform: 200 ms is log2 of the way from 100 to 400: the middle), p_stag
    want = torch.tensor([[-1.0, -1.0, 1.0], [0.0, 0.0, 0.0], [1.0, 1.0, -1.0]])
    assert told.dtype == torch.float32 and torch.allclose(told, want, atol=1e-6)
    assert agent.condition.in_features == 3  # the parameters the prior fixes carry nothing and are left out


@pytest.mark.parametrize("told_heads", [False, True])
def test_what_the_agent_is_told_changes_its_heads_only_when_it_is_conditioned(told_heads):
    loc = torch.zeros(3, 2)
    for conditioned in (True, False):
        agent, game = _setup(conditioned, told_heads and conditioned)
        x = torch.rand(3, *agent.tile_shape)
        game.reset(0)
        heads = []
        for fixation in ([100.0] * 3, [400.0] * 3):
            _set(game, fixation_ms=fixation)
            with torch.no_grad():
                heads.append(agent.step(x, loc, agent.initial_state(3), torch.ones(3, dtype=torch.bool),
                                        agent.conditions(game))[0])
        same = torch.equal(heads[0].move, heads[1].move) and torch.equal(heads[0].value, heads[1].value)
        assert same != conditioned


@pytest.mark.parametrize("told", [{}, {"told_heads": True}, {"told_memory": True}])
def test_conditioned_unrolls_equal_the_step_by_step_recurrence(told):
    agent = _setup(**told)[0]
    T, B, shape = 7, 4, agent.tile_shape
    x, loc = torch.rand(T, B, *shape), torch.rand(T, B, 2) * 2 - 1
    cond = torch.rand(T, B, 3) * 2 - 1
    first = torch.rand(T, B) < 0.3
    first[0] = True
    with torch.no_grad():
        s, stepped = agent.initial_state(B), []
        for t in range(T):
            heads, s = agent.step(x[t], loc[t], s, first[t], cond[t])
            stepped.append(heads)
        seg = segments(first)
        mb = pack(seg, torch.arange(len(seg.game)), B)
        # every segment starts an episode (first[0] is all True): from the episode's first memory
        starts = cond.reshape(T * B, 3)[seg.start[mb.segments] * B + seg.game[mb.segments]]
        unrolled = agent.unroll(x.reshape(T * B, *shape)[mb.index], loc.reshape(T * B, 2)[mb.index],
                                mb.batch_sizes, agent.start_state(starts, len(mb.segments)),
                                cond.reshape(T * B, 3)[mb.index])
    for field in Heads._fields:
        want = torch.stack([getattr(h, field) for h in stepped]).reshape(T * B, -1)[mb.index]
        assert torch.allclose(getattr(unrolled, field).reshape(len(mb.index), -1), want, atol=1e-5), field


def test_told_heads_give_the_heads_the_told_values_beside_the_memory():
    h = torch.randn(3, WIDTHS["memory"])
    told = torch.tensor([[-1.0, 0.0, 1.0], [-1.0, 0.0, -1.0], [1.0, 1.0, 1.0]])
    plain, direct = _setup()[0], _setup(told_heads=True)[0]
    with torch.no_grad():
        a, b = plain.heads(h, told), plain.heads(h, told.flip(0))
        assert torch.equal(a.move, b.move) and torch.equal(a.value, b.value)  # only through the LSTM
        a, b = direct.heads(h, told), direct.heads(h, told.flip(0))
        assert not torch.allclose(a.move, b.move) and not torch.allclose(a.value, b.value)
    with pytest.raises(ConfigError, match=r"'agent.told_heads' = True .*agent.conditioned"):
        parse_run(compose_smoke("agent.told_heads=true"))
    assert parse_run(compose_config(["experiment=amortized", "agent.told_heads=true"])).agent.told_heads


def test_told_memory_starts_each_episode_from_the_told_values_not_zeros():
    plain, told = _setup()[0], _setup(told_memory=True)[0]
    cond = torch.tensor([[-1.0, 0.0, 1.0], [1.0, 1.0, -1.0]])
    with torch.no_grad():
        assert all(torch.equal(s, torch.zeros(2, WIDTHS["memory"])) for s in plain.start_state(cond, 2))
        h, c = told.start_state(cond, 2)
        assert not torch.allclose(h[0], h[1]) and not torch.allclose(c[0], c[1]) and h.abs().max() < 1
        # a step that starts an episode replaces the memory it is given; one that goes on keeps it
        x, loc, old = torch.rand(2, *told.tile_shape), torch.zeros(2, 2), (torch.randn(2, 16), torch.randn(2, 16))
        started = told.step(x, loc, old, torch.tensor([True, False]), cond)[1]
        fresh = told.step(x, loc, (h, c), torch.tensor([False, False]), cond)[1]
        kept = told.step(x, loc, old, torch.tensor([False, False]), cond)[1]
        assert torch.equal(started[0][0], fresh[0][0]) and torch.equal(started[0][1], kept[0][1])
    with pytest.raises(ConfigError, match=r"'agent.told_memory' = True .*agent.conditioned"):
        parse_run(compose_smoke("agent.told_memory=true"))


def test_told_advantages_need_a_conditioned_agent():
    with pytest.raises(ConfigError, match=r"'train.told_advantages' = True .*agent.conditioned"):
        parse_run(compose_smoke("train.told_advantages=true"))
    assert parse_run(compose_config(["experiment=amortized", "train.told_advantages=true"])).train.told_advantages


def test_told_gaze_entropy_needs_a_conditioned_agent():
    with pytest.raises(ConfigError, match=r"'train.told_gaze_entropy' = True .*agent.conditioned"):
        parse_run(compose_smoke("train.told_gaze_entropy=true"))
    assert parse_run(compose_config(["experiment=amortized", "train.told_gaze_entropy=true"])).train.told_gaze_entropy


def test_a_conditioned_agent_needs_a_prior_that_varies_something():
    for overrides in ([], ["prior=none"], ["prior=default", "~prior.rho_ocular", "~prior.rho_smear",
                                          "~prior.fixation_ms", "~prior.p_stag"]):
        with pytest.raises(ConfigError, match=r"'agent.conditioned' = True .*prior=default"):
            parse_run(compose_smoke("agent.conditioned=true", *overrides))
    run = parse_run(compose_config(["experiment=amortized"]))
    assert run.agent.conditioned and set(run.prior.varying) == {"rho_ocular", "rho_smear", "fixation_ms", "p_stag"}


def test_the_amortized_experiment_trains_the_measured_recipe():
    """experiment=amortized: a quarter of the games at each bound of every varied parameter, the
    told values in the heads, the advantages and gaze entropy scaled at them (docs/decisions.md,
    sessions 15-16); each can still be switched off."""
    run = parse_run(compose_config(["experiment=amortized"]))
    assert [run.prior[n].edges for n in ("rho_ocular", "rho_smear", "fixation_ms", "p_stag")] == [0.5, 0.5, 0.5, 0.5]
    assert run.agent.told_heads and run.train.told_advantages and run.train.told_gaze_entropy
    plain = parse_run(compose_config(["experiment=amortized", *UNTOLD, "~prior.rho_ocular.edges"]))
    assert not (plain.agent.told_heads or plain.train.told_advantages or plain.train.told_gaze_entropy)
    assert plain.prior["rho_ocular"].edges == 0.0 and plain.prior["p_stag"].edges == 0.5


def test_points_are_checked_as_their_own_keys_and_move_a_config():
    base = compose_config(["experiment=amortized"])
    assert parse_point(compose_config(["run=x"], "evaluate")) == {}
    point = parse_point(OmegaConf.create({"cog": {"rho_ocular": 0.05, "fixation_ms": None}, "p_stag": 0.7}))
    assert point == {"rho_ocular": 0.05, "p_stag": 0.7}
    moved = config_at(base, point)
    assert moved.cog.rho_ocular == 0.05 and dict(moved.env.partner_mix) == {"stag": 0.7, "plant": pytest.approx(0.3)}
    assert base.cog.rho_ocular != 0.05  # a copy
    for bad, key in (({"cog": {"rho_ocular": -1.0}}, "cog.rho_ocular"), ({"p_stag": 1.5}, "p_stag"),
                     ({"cog": {"fixation_ms": math.nan}}, "cog.fixation_ms"), ({"cog": 3}, "cog")):
        with pytest.raises(ConfigError, match=f"'{key}'"):
            parse_point(OmegaConf.create(bad))


@pytest.fixture(scope="module")
def amortized(tmp_path_factory):
    """A smoke-sized amortized training (experiment=amortized)."""
    root = tmp_path_factory.mktemp("amortized")
    cfg = compose_config(["experiment=amortized", "+experiment@_global_=smoke", "train.eval_episodes=16"])
    train(cfg, root / "run")
    return root / "run"


def test_an_amortized_model_holds_its_prior_and_loads_as_the_conditioned_agent(amortized):
    """(Its training resumes exactly: tests/test_train_app.py, the resume test's amortized case.)"""
    saved = torch.load(amortized / "model.pt", weights_only=True)
    assert saved["config"]["agent"]["conditioned"] and saved["config"]["prior"]["rho_ocular"]["high"] == 0.1
    agent = load_agent(amortized)[0]
    assert agent.condition is not None and agent.condition.in_features == 4


def test_an_amortized_run_is_evaluated_at_points_of_its_prior_into_tables_of_their_own(amortized):
    runs = trained_runs(amortized)
    low = {"rho_ocular": 0.0, "fixation_ms": 100.0, "p_stag": 1.0}
    high = {"rho_ocular": 0.1, "fixation_ms": 400.0, "p_stag": 0.5}
    written = [evaluate_runs(runs, SETTINGS, point=p)[0] for p in (low, high)]
    assert written[0] == amortized / "points" / "rho_ocular=0.0,fixation_ms=100.0,p_stag=1.0"
    assert evaluate_runs(runs, SETTINGS, point=low) == []  # done already: skipped
    episodes = load([amortized], "episodes")
    assert sorted(episodes.run.unique()) == sorted(str(w) for w in written)
    at_low = episodes[episodes.run == str(written[0])]
    assert (at_low["cog.rho_ocular"] == 0.0).all() and (at_low["cog.fixation_ms"] == 100.0).all()
    assert (at_low.partner_policy == "stag").all() and len(at_low) == SETTINGS["episodes"]
    at_high = episodes[episodes.run == str(written[1])]
    assert (at_high["env.partner_mix.stag"] == 0.5).all() and (at_high.partner_policy == "plant").any()
    # Each step's gaze cost (SPEC: 0.1 * (saccade_ms + fixation_ms) / 1000) is at the point's
    # fixation; what is left of a running step's reward is the move cost, 0 or -0.1.
    steps = load([amortized], "steps")
    for where, fixation in ((written[0], 100.0), (written[1], 400.0)):
        s = steps[(steps.run == str(where)) & (steps.outcome == "running")]
        left = s.reward + 0.1 * (s.saccade_ms + fixation) / 1000
        assert len(s) and ((left.abs() < 1e-6) | ((left + 0.1).abs() < 1e-6)).all()
    assert json.loads((written[0] / "evaluation.json").read_text()) == SETTINGS


@pytest.mark.parametrize("overrides, fragments", [
    (["cog.rho_ocular=0.5"], ["does not hold the point", "rho_ocular = 0.5 not in [0.0, 0.1]"]),
    (["p_stag=0.2"], ["p_stag = 0.2 not in [0.5, 1.0]"]),
    (["cog.fixation_ms=-3"], ["'cog.fixation_ms' = -3", ">= 0"]),
    # the prior fixes it at the run's 0.1: the agent never played at another value
    (["cog.gaze_cost_weight=0.5"], ["does not hold the point", "gaze_cost_weight = 0.5 not in [0.1, 0.1]"]),
])
def test_the_evaluate_app_refuses_points_outside_the_prior(amortized, overrides, fragments):
    cfg = compose_config([f"run={amortized}", *overrides], "evaluate")
    with pytest.raises(ConfigError) as err:
        CHECKS["evaluate"](cfg)
    assert all(f in str(err.value) for f in fragments), str(err.value)


def test_a_run_trained_at_one_point_is_evaluated_there_only(tmp_path):
    train(compose_smoke("train.total_steps=1024", "train.eval_episodes=4"), tmp_path)
    with pytest.raises(ConfigError, match=r"'cog.rho_ocular' = 0.05 .*trained at one point .*experiment=amortized"):
        CHECKS["evaluate"](compose_config([f"run={tmp_path}", "cog.rho_ocular=0.05"], "evaluate"))
    assert not (tmp_path / "points").exists()
