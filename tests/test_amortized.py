"""The parameter-conditioned (amortized) agent: what it is told, that its unrolls equal its steps, that it trains and resumes through the app, and that it is evaluated at any
point of its prior (and nowhere else) into the same tables as a run of its own."""

from __future__ import annotations

import json
import math

import pytest
import torch
from omegaconf import OmegaConf

from analysis.load import load
from cogmodel.agent.load import load_agent, run_config
from cogmodel.agent.model import Agent, Heads
from cogmodel.callback import APP_CHECKS
from cogmodel.config import AgentConfig, load_config, parse, parse_run
from cogmodel.env.engine import StagHunt
from cogmodel.evaluate.runs import evaluate_runs, trained_runs
from cogmodel.prior import PRIOR_PARAMS, PriorConfig, config_at, parse_point
from cogmodel.schema import ConfigError
from cogmodel.train.loop import train
from cogmodel.train.segments import pack, segments

from conftest import UNTOLD, compose_config, compose_smoke

PRIOR = {
    "rho_ocular": {"dist": "uniform", "low": 0.0, "high": 0.1},
    "fixation_ms": {"dist": "log_uniform", "low": 100.0, "high": 400.0},
    "p_stag": {"dist": "uniform", "low": 0.5, "high": 1.0},
}
WIDTHS = {
    "channels": 8,
    "hidden": 32,
    "memory": 16,
    "view": "glimpse",
    "gaze": "learned",
    "memory_norm": True,
    "conditioned": True,
    "told": False,
}
SETTINGS = {"episodes": 24, "policy": "sampled", "seed": 1_000_000_000, "num_envs": 8}


def _setup(conditioned: bool = True, told: bool = False):
    env, cog = parse(load_config())
    prior = PriorConfig.from_cfg(PRIOR, env, cog)
    torch.manual_seed(0)
    agent = Agent(env, cog, AgentConfig.from_cfg({**WIDTHS, "conditioned": conditioned, "told": told}), prior)
    return agent, StagHunt(env, cog, 3, prior=prior, observe=agent.observes)


def _set(game: StagHunt, **values) -> dict[str, torch.Tensor]:
    """The observation of the games' boards at the parameters ``values`` (name: one value per game)."""
    params = game.params.clone()
    for name, per_game in values.items():
        params[:, PRIOR_PARAMS.index(name)] = torch.tensor(per_game, dtype=torch.float64)
    return game.place(params=params)


def test_the_agent_is_told_the_varying_parameters_mapped_from_the_prior_to_minus_one_one():
    agent, game = _setup()
    game.reset(0)
    obs = _set(game, rho_ocular=[0.0, 0.05, 0.1], fixation_ms=[100.0, 200.0, 400.0], p_stag=[1.0, 0.75, 0.5])
    told = agent.conditions(obs)
    # rho_ocular, fixation_ms (log-uniform: 200 ms is log2 of the way from 100 to 400: the middle), p_stag
    want = torch.tensor([[-1.0, -1.0, 1.0], [0.0, 0.0, 0.0], [1.0, 1.0, -1.0]])
    assert told.dtype == torch.float32 and torch.allclose(told, want, atol=1e-6)
    assert agent.condition.in_features == 3  # the parameters the prior fixes carry nothing and are left out


@pytest.mark.parametrize("told", [False, True])
def test_what_the_agent_is_told_changes_its_heads_only_when_it_is_conditioned(told):
    loc = torch.zeros(3, 2)
    for conditioned in (True, False):
        agent, game = _setup(conditioned, told and conditioned)
        x = torch.rand(3, *agent.tile_shape)
        game.reset(0)
        heads = []
        for fixation in ([100.0] * 3, [400.0] * 3):
            obs = _set(game, fixation_ms=fixation)
            with torch.no_grad():
                heads.append(
                    agent.step(x, loc, agent.initial_state(3), torch.ones(3, dtype=torch.bool), agent.conditions(obs))[
                        0
                    ]
                )
        same = torch.equal(heads[0].move, heads[1].move) and torch.equal(heads[0].value, heads[1].value)
        assert same != conditioned


@pytest.mark.parametrize("told", [False, True])
def test_conditioned_unrolls_equal_the_step_by_step_recurrence(told):
    agent = _setup(told=told)[0]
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
        unrolled = agent.unroll(
            x.reshape(T * B, *shape)[mb.index],
            loc.reshape(T * B, 2)[mb.index],
            mb.batch_sizes,
            agent.initial_state(len(mb.segments)),
            cond.reshape(T * B, 3)[mb.index],
        )
    for field in Heads._fields:
        want = torch.stack([getattr(h, field) for h in stepped]).reshape(T * B, -1)[mb.index]
        assert torch.allclose(getattr(unrolled, field).reshape(len(mb.index), -1), want, atol=1e-5), field


def test_a_told_agent_s_heads_read_the_told_values_beside_the_memory():
    h = torch.randn(3, WIDTHS["memory"])
    told = torch.tensor([[-1.0, 0.0, 1.0], [-1.0, 0.0, -1.0], [1.0, 1.0, 1.0]])
    plain, direct = _setup()[0], _setup(told=True)[0]
    with torch.no_grad():
        a, b = plain.heads(h, told), plain.heads(h, told.flip(0))
        assert torch.equal(a.move, b.move) and torch.equal(a.value, b.value)  # only through the LSTM
        a, b = direct.heads(h, told), direct.heads(h, told.flip(0))
        assert not torch.allclose(a.move, b.move) and not torch.allclose(a.value, b.value)
    with pytest.raises(ConfigError, match=r"'agent.told' = True .*agent.conditioned"):
        parse_run(compose_smoke("agent.told=true"))
    assert parse_run(compose_config(["experiment=amortized", "agent.told=true"])).agent.told


def test_a_conditioned_agent_needs_a_prior_that_varies_something():
    for overrides in (
        [],
        ["prior=none"],
        ["prior=default", "~prior.rho_ocular", "~prior.rho_smear", "~prior.fixation_ms", "~prior.p_stag"],
    ):
        with pytest.raises(ConfigError, match=r"'agent.conditioned' = True .*prior=default"):
            parse_run(compose_smoke("agent.conditioned=true", *overrides))
    run = parse_run(compose_config(["experiment=amortized"]))
    assert run.agent.conditioned and set(run.prior.varying) == {"rho_ocular", "rho_smear", "fixation_ms", "p_stag"}


def test_the_amortized_experiment_trains_the_measured_recipe():
    """experiment=amortized: a quarter of the games at each bound of every varied parameter, the
    told values in the heads, the advantages and gaze entropy scaled at them (agent.told,
    docs/decisions.md); each can still be switched off."""
    run = parse_run(compose_config(["experiment=amortized"]))
    assert [run.prior[n].edges for n in ("rho_ocular", "rho_smear", "fixation_ms", "p_stag")] == [0.5, 0.5, 0.5, 0.5]
    assert run.agent.told
    plain = parse_run(compose_config(["experiment=amortized", UNTOLD, "~prior.rho_ocular.edges"]))
    assert not plain.agent.told
    assert plain.prior["rho_ocular"].edges == 0.0 and plain.prior["p_stag"].edges == 0.5


def test_points_are_checked_as_their_own_keys_and_move_a_config():
    base = compose_config(["experiment=amortized"])
    assert parse_point(compose_config(["run=x"], "evaluate")) == {}
    point = parse_point(OmegaConf.create({"cog": {"rho_ocular": 0.05, "fixation_ms": None}, "p_stag": 0.7}))
    assert point == {"rho_ocular": 0.05, "p_stag": 0.7}
    moved = config_at(base, point)
    assert moved.cog.rho_ocular == 0.05 and {k: p for k, p in moved.env.partner_mix.items() if p is not None} == {
        "stag": 0.7,
        "plant": pytest.approx(0.3),
    }
    assert base.cog.rho_ocular != 0.05  # a copy
    for bad, key in (
        ({"cog": {"rho_ocular": -1.0}}, "cog.rho_ocular"),
        ({"p_stag": 1.5}, "p_stag"),
        ({"cog": {"fixation_ms": math.nan}}, "cog.fixation_ms"),
        ({"cog": 3}, "cog"),
    ):
        with pytest.raises(ConfigError, match=f"'{key}'"):
            parse_point(OmegaConf.create(bad))


@pytest.fixture(scope="module")
def amortized(tmp_path_factory, smoke_runs):
    """A smoke-sized amortized training (experiment=amortized)."""
    return smoke_runs.copy("amortized", tmp_path_factory.mktemp("amortized") / "run")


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
    assert written[0] == amortized / "points" / "rho_ocular-0.0_fixation_ms-100.0_p_stag-1.0"
    assert evaluate_runs(runs, SETTINGS, point=low) == []  # done already: skipped
    episodes = load([amortized], "episodes")
    assert sorted(episodes.run.unique()) == sorted(str(w) for w in written)
    at_low = episodes[episodes.run == str(written[0])]
    assert (at_low["cog.rho_ocular"] == 0.0).all() and (at_low["cog.fixation_ms"] == 100.0).all()
    assert (at_low.partner_policy == "stag").all() and len(at_low) == SETTINGS["episodes"]
    at_high = episodes[episodes.run == str(written[1])]
    assert (at_high["env.partner_mix.stag"] == 0.5).all() and (at_high.partner_policy == "plant").any()
    # Each step's gaze cost (the model: 0.1 * (saccade_ms + fixation_ms) / 1000) is at the point's
    # fixation; what is left of a running step's reward is the move cost, 0 or -0.1.
    steps = load([amortized], "steps")
    for where, fixation in ((written[0], 100.0), (written[1], 400.0)):
        s = steps[(steps.run == str(where)) & (steps.outcome == "running")]
        left = s.reward + 0.1 * (s.saccade_ms + fixation) / 1000
        assert len(s) and ((left.abs() < 1e-6) | ((left + 0.1).abs() < 1e-6)).all()
    assert json.loads((written[0] / "evaluation.json").read_text()) == SETTINGS


@pytest.mark.parametrize(
    "overrides, fragments",
    [
        (["cog.rho_ocular=0.5"], ["does not hold the point", "rho_ocular = 0.5 not in [0.0, 0.1]"]),
        (["p_stag=0.2"], ["p_stag = 0.2 not in [0.5, 1.0]"]),
        (["cog.fixation_ms=-3"], ["'cog.fixation_ms' = -3", ">= 0"]),
        # the prior fixes it at the run's 0.1: the agent never played at another value
        (["cog.gaze_cost_weight=0.5"], ["does not hold the point", "gaze_cost_weight = 0.5 not in [0.1, 0.1]"]),
    ],
)
def test_the_evaluate_app_refuses_points_outside_the_prior(amortized, overrides, fragments):
    cfg = compose_config([f"run={amortized}", *overrides], "evaluate")
    with pytest.raises(ConfigError) as err:
        APP_CHECKS["evaluate"](cfg)
    assert all(f in str(err.value) for f in fragments), str(err.value)


def test_a_run_trained_at_one_point_is_evaluated_there_only(tmp_path):
    train(compose_smoke("train.total_steps=1024", "train.eval_episodes=4"), tmp_path)
    with pytest.raises(ConfigError, match=r"'cog.rho_ocular' = 0.05 .*trained at one point .*experiment=amortized"):
        APP_CHECKS["evaluate"](compose_config([f"run={tmp_path}", "cog.rho_ocular=0.05"], "evaluate"))
    assert not (tmp_path / "points").exists()


def test_a_fine_tuned_run_starts_from_its_amortized_network_told_its_point_on_the_same_scale(amortized, tmp_path):
    """experiment=finetune: the network starts as train.init's ended (the optimiser afresh), and
    at the point it is told what the amortized agent is told there."""
    from cogmodel.train.loop import begin

    point = ["cog.rho_ocular=0.05", "cog.rho_smear=0.7", "cog.fixation_ms=300.0"]
    cfg = compose_config(["experiment=finetune", "+experiment@_global_=smoke", f"train.init={amortized}", *point])
    run = parse_run(cfg)
    ts, _ = begin(cfg, run, tmp_path / "run")
    init = load_agent(amortized)[0]
    assert all(torch.equal(a, b) for a, b in zip(ts.agent.state_dict().values(), init.state_dict().values()))
    game = StagHunt(run.env, run.cog, 1, prior=run_config(amortized)[1].prior, observe=("params",))
    game.reset(0)
    obs = _set(game, rho_ocular=[0.05], rho_smear=[0.7], fixation_ms=[300.0], p_stag=[0.8])
    assert torch.equal(ts.agent.conditions(ts.obs)[:1], init.conditions(obs))


@pytest.mark.parametrize(
    "overrides, fragments",
    [
        (["train.init=MISSING"], ["'train.init' = 'MISSING'", "holds no model.pt"]),
        (["agent.hidden=64"], ["does not load as this run's", "size mismatch"]),
        (["prior.rho_ocular.high=0.2"], ["is told {'rho_ocular': ('uniform', 0.0, 0.1)", "same scale"]),
        (["~train.init"], ["'train.init' = None", "amortized run to fine-tune", "prior=at_point"]),
    ],
)
def test_fine_tuning_refuses_a_network_it_cannot_start_from(amortized, tmp_path, overrides, fragments):
    from cogmodel.train.check import check_train

    given = [o.replace("MISSING", str(tmp_path / "none")) for o in overrides]
    init = [] if "~train.init" in overrides else [f"train.init={amortized}"]
    cfg = compose_config(
        ["experiment=finetune", "+experiment@_global_=smoke", *init, *[o for o in given if o != "~train.init"]]
    )
    with pytest.raises(ConfigError) as err:
        check_train(cfg)
    for f in fragments:
        assert f.replace("MISSING", str(tmp_path / "none")) in str(err.value), (f, str(err.value))
