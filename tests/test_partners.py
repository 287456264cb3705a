"""A's library of policies (the model, section 1): each policy against a plain-Python simulation
of its rule, the mix drawing every one, seeded and batch-independent randomness, the ideal
observer's exact posterior over all six against a plain-Python filter, the reference players
under the even mix, and the config keys of the policies' parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cogmodel.config import PARTNER_POLICIES, EnvConfig, load_config, parse
from cogmodel.env import streams
from cogmodel.env.paths import STAND
from cogmodel.episodes import play, summarise
from cogmodel.evaluate.records import StepRecorder
from cogmodel.references import REFERENCE_PLAYERS, reference_player
from cogmodel.schema import ConfigError

from conftest import DELTA, make_game, nearest_plant, reference_move

EVEN_SIX = {name: 1.0 / 6 for name in PARTNER_POLICIES}
PARAMS = {
    "switcher": {"hazard": 0.1, "stag_first": 0.5},
    "hesitant": {"steps": 3, "stag": 0.5},
    "noisy": {"epsilon": 0.2},
}


def _tuples(x) -> list:
    return [tuple(v) for v in x.tolist()]


class PlainA:
    """One game's A, by the rules of the model's section 1 written out in plain Python: it reads
    the engine's board and its drawn uniforms (the plan at reset, the noise per step), never the
    package's policies."""

    def __init__(self, game, i: int, policy: str):
        env = game.env
        self.h, self.w, self.policy = env.height, env.width, policy
        self.hazard, self.stag_first = env.switcher_hazard, env.switcher_stag_first
        self.steps, self.commit_stag, self.eps, self.max_steps = (
            env.hesitant_steps,
            env.hesitant_stag,
            env.noisy_epsilon,
            env.max_steps,
        )
        plan = streams.uniform(game.key[i : i + 1], 0, streams.PLAN, 2)[0].tolist()
        self.u_target, self.u_switch = plan
        self.target = nearest_plant(_tuples(game.a_pos)[i], _tuples(game.plants[i]), self.w)

    def switch_step(self) -> int:
        if self.hazard == 0.0:
            return self.max_steps
        if self.hazard == 1.0:
            return 1
        return min(self.max_steps, 1 + math.floor(math.log(self.u_switch) / math.log(1.0 - self.hazard)))

    def hunt(self, a, stag, plants) -> int:
        return reference_move(self.h, self.w, a, stag, set(plants))

    def to_plant(self, a, stag, plants, plant) -> int:
        return reference_move(self.h, self.w, a, plant, {stag, *(p for p in plants if p != plant)})

    def modes(self, t, a, b, stag, plants) -> dict:
        """{mode: {move: probability}} on this board, the plain likelihoods."""
        hunt, forage = self.hunt(a, stag, plants), self.to_plant(a, stag, plants, self.target)
        if self.policy == "switcher":
            return {m: {mv: 1.0} for m, mv in zip(("s1", "p2", "p1", "s2"), (hunt, forage, forage, hunt))}
        if self.policy == "hesitant":
            return {"s": {STAND if t < self.steps else hunt: 1.0}, "p": {STAND if t < self.steps else forage: 1.0}}
        if self.policy == "follower":
            d = lambda c: abs(c[0] - b[0]) + abs(c[1] - b[1])  # noqa: E731
            plant = min(plants, key=lambda p: (d(p), p[0] * self.w + p[1]))
            move = hunt if d(stag) <= d(plant) else self.to_plant(a, stag, plants, plant)
            return {"f": {move: 1.0}}
        if self.policy == "noisy":
            out = {m: self.eps / 5 for m in range(5)}
            out[hunt] += 1.0 - self.eps
            return {"n": out}
        return {"only": {hunt if self.policy == "stag" else forage: 1.0}}

    def move(self, key, t, a, b, stag, plants) -> int:
        """A's move at step ``t``, its noise drawn from the episode stream ``key`` (a 1-tensor)."""
        modes = self.modes(t, a, b, stag, plants)
        if self.policy == "switcher":
            first = "s1" if self.u_target < self.stag_first else "p1"
            switched = t >= self.switch_step()
            mode = {("s1", False): "s1", ("s1", True): "p2", ("p1", False): "p1", ("p1", True): "s2"}[first, switched]
            return next(iter(modes[mode]))
        if self.policy == "hesitant":
            return next(iter(modes["s" if self.u_target < self.commit_stag else "p"]))
        if self.policy == "noisy":
            u0, u1 = streams.uniform(key, t, streams.PARTNER_NOISE, 2)[0].tolist()
            hunt = self.hunt(a, stag, plants)
            return min(4, int(u1 * 5)) if u0 < self.eps else hunt
        return next(iter(next(iter(modes.values()))))


def _play_checking(game, episodes: int, seed: int, each_step) -> int:
    """Step ``game`` with random moves of B until every game has played ``episodes`` episodes,
    calling ``each_step(i, plain, board, info)`` per game and step, ``plain`` a :class:`PlainA`
    per policy of the mix, made at the game's reset; returns the steps checked."""
    rng = np.random.default_rng(seed)
    game.reset(seed)
    n = game.num_envs
    names = game.partner_names
    plain = [{k: PlainA(game, i, k) for k in names} for i in range(n)]
    count, checked = [0] * n, 0
    while min(count) < episodes:
        board = (game.t.tolist(), _tuples(game.a_pos), _tuples(game.b_pos), _tuples(game.stag))
        plants = [_tuples(p) for p in game.plants]
        move = torch.as_tensor(rng.integers(0, 5, n))
        gaze = torch.as_tensor(rng.integers(0, game.env.n_cells, n))
        keys = game.key.clone()
        _, reward, done, info = game.step(move, gaze)
        info = {**info, "reward": reward, "done": done, "move": move, "gaze": gaze, "keys": keys}
        for i in range(n):
            t, a, b, stag = (x[i] for x in board)
            each_step(i, plain[i], (t, a, b, stag, plants[i]), info)
            after = _tuples(info["plants"][i])
            if after != plants[i]:  # A harvested: a forager's next plant is the nearest now
                for one in plain[i].values():
                    one.target = nearest_plant(_tuples(info["a_pos"])[i], after, game.env.width)
            checked += 1
        for i in done.nonzero().squeeze(1).tolist():
            count[i] += 1
            plain[i] = {k: PlainA(game, i, k) for k in names}
    return checked


@pytest.mark.parametrize("policy", PARTNER_POLICIES)
def test_each_policy_moves_as_its_plain_rule(policy):
    # hazard 0.3 and epsilon 0.4: switches and noisy moves within the episodes checked
    env = {
        "partner_mix": {policy: 1.0},
        "max_steps": 14,
        "partners": {**PARAMS, "switcher": {"hazard": 0.3, "stag_first": 0.5}, "noisy": {"epsilon": 0.4}},
    }
    game = make_game(8, env=env)

    def check(i, plain, board, info):
        t, a, b, stag, plants = board
        expected = plain[policy].move(info["keys"][i : i + 1], t, a, b, stag, plants)
        assert int(info["partner_move"][i]) == expected, (policy, i, board)
        d = DELTA[expected]
        want = (min(max(a[0] + d[0], 0), game.env.height - 1), min(max(a[1] + d[1], 0), game.env.width - 1))
        assert _tuples(info["a_pos"])[i] == want

    assert _play_checking(game, 3, 7, check) >= 8 * 3


def test_a_hesitant_a_stands_its_steps_then_walks():
    env = {"partner_mix": {"hesitant": 1.0}, "partners": {**PARAMS, "hesitant": {"steps": 4, "stag": 0.5}}}
    game = make_game(64, env=env, autoreset=False)
    game.reset(3)
    moves = []
    for _ in range(5):
        _, _, _, info = game.step(torch.full((64,), STAND), torch.full((64,), 12))
        moves.append(info["partner_move"])
    moves = torch.stack(moves, 1)
    assert (moves[:, :4] == STAND).all() and (moves[:, 4] != STAND).all()  # A starts off its targets


def test_the_even_mix_draws_every_policy_at_its_share():
    game = make_game(3000, env={"partner_mix": EVEN_SIX})
    game.reset(0)
    share = torch.bincount(game.partner_policy, minlength=6).double() / 3000
    assert (share - 1 / 6).abs().max() < 0.03, share  # 4.4 standard errors


@pytest.mark.parametrize("policy", ["noisy", "switcher", "hesitant"])
def test_a_random_policy_is_the_same_per_seed_in_any_batch(policy):
    env = {"partner_mix": {policy: 1.0}, "max_steps": 10}
    batch, twin = make_game(5, env=env), make_game(5, env=env)
    singles = [make_game(1, env=env) for _ in range(5)]
    batch.reset(40)
    twin.reset(40)
    for i, s in enumerate(singles):
        s.reset(40 + i)
    moves = torch.tensor([0, 1, 2, 3, 4])
    for _ in range(25):  # across autoresets
        _, _, _, info = batch.step(moves, torch.full((5,), 12))
        _, _, _, same = twin.step(moves, torch.full((5,), 12))
        assert torch.equal(info["partner_move"], same["partner_move"])
        for i, s in enumerate(singles):
            _, _, _, one = s.step(moves[i : i + 1], torch.tensor([12]))
            assert int(one["partner_move"][0]) == int(info["partner_move"][i])


def test_a_random_policy_draws_differ_between_seeds():
    env = {"partner_mix": {"noisy": 1.0}, "partners": {**PARAMS, "noisy": {"epsilon": 1.0}}}
    game = make_game(200, env=env, autoreset=False)
    game.reset(0)
    _, _, _, info = game.step(torch.full((200,), STAND), torch.full((200,), 12))
    counts = torch.bincount(info["partner_move"], minlength=5)
    assert (counts > 20).all(), counts  # uniform over the five moves


@pytest.mark.parametrize("hazard", [0.1, 0.5])
def test_the_ideal_observer_matches_a_plain_filter_under_the_even_mix(hazard):
    env = {
        "partner_mix": EVEN_SIX,
        "max_steps": 12,
        "partners": {**PARAMS, "switcher": {"hazard": hazard, "stag_first": 0.3}},
    }
    game = make_game(6, env=env)
    recorder = StepRecorder(game)
    names = game.partner_names
    belief: dict[int, dict] = {}
    start = {"switcher": {"s1": 0.3, "p2": 0.0, "p1": 0.7, "s2": 0.0}, "hesitant": {"s": 0.5, "p": 0.5}}

    def check(i, plain, board, info):
        t, a, b, stag, plants = board
        if t == 0:  # the prior: the mix times each policy's own over its modes
            belief[i] = {(k, m): (1 / 6) * p for k in names for m, p in start.get(k, {"x": 1.0}).items()}
        seen = int(info["partner_move"][i])
        joint = {}
        for (k, m), p in belief[i].items():
            modes = plain[k].modes(t, a, b, stag, plants)
            dist = modes[m] if m in modes else next(iter(modes.values()))
            joint[k, m] = p * dist.get(seen, 0.0)
        total = sum(joint.values())
        post = {km: v / total for km, v in joint.items()}
        row = recorder.chunks[-1]
        j = list(row["game"]).index(i)
        for k in names:
            want = sum(v for (kk, _), v in post.items() if kk == k)
            assert row[f"ideal_p_{k}"][j] == pytest.approx(want, abs=1e-12), (i, t, k)
        # between moves a switcher that has not switched switches with the hazard
        nxt = dict(post)
        for first, second in (("s1", "p2"), ("p1", "s2")):
            moved = post["switcher", first] * hazard
            nxt["switcher", first] -= moved
            nxt["switcher", second] += moved
        belief[i] = nxt

    def record_then_check(i, plain, board, info):
        if i == 0:
            recorder(info["move"], info["gaze"], info["reward"], info["done"], {**info, "game": torch.arange(6)})
        check(i, plain, board, info)

    assert _play_checking(game, 3, 2, record_then_check) >= 6 * 3


def test_the_default_mix_still_has_one_mode_per_policy():
    game = make_game(2)
    assert game.partners.n_modes == 2 and game.partners.transition is None


@pytest.mark.parametrize("name", sorted(REFERENCE_PLAYERS))
def test_references_play_the_even_mix_of_six(name):
    out = play(make_game(24, env={"partner_mix": EVEN_SIX}), reference_player(name), 240, seed=0)
    s = summarise(out)
    assert s["episodes"] == 240 and set(out["partner_policy"]) == set(PARTNER_POLICIES)
    assert sum(s[f"rate_{o}"] for o in ("stag_together", "stag_alone", "plant", "time_limit")) == pytest.approx(1.0)
    assert math.isfinite(s["mean_return"])


@pytest.mark.parametrize("policy", ["stag", "hesitant", "follower", "switcher"])
def test_the_oracle_never_hunts_alone_with_a_deterministic_partner(policy):
    # Told A's mode, it steps onto the stag only in the step A does (a switcher may leave a
    # stag B is waiting beside, but never in the step B steps on: B knows A's move then).
    out = play(make_game(24, env={"partner_mix": {policy: 1.0}}), reference_player("oracle"), 240, seed=1)
    assert (out["outcome"] != "stag_alone").all()
    if policy in ("stag", "hesitant", "follower"):
        assert (out["outcome"] == "stag_together").mean() > 0.4


def test_the_observer_reads_single_policies_among_six_names():
    # Told only the six names, with the ideal observer's likelihoods its belief comes to the truth:
    # it hunts with a hunter as the oracle does, forages with a forager, and leads a follower to
    # the stag in most episodes (the follower first looks like a forager while B stands far from
    # the stag); against none of them does it hunt alone.
    def outcomes(policy: str, name: str) -> np.ndarray:
        env = {"partner_mix": {**{k: 0.0 for k in PARTNER_POLICIES}, policy: 1.0}}
        return play(make_game(24, env=env), reference_player(name), 120, seed=2)["outcome"]

    assert (outcomes("stag", "observer") == outcomes("stag", "oracle")).all()
    assert (outcomes("plant", "observer") == "plant").all()
    follower = outcomes("follower", "observer")
    assert (follower != "stag_alone").all() and (follower == "stag_together").mean() > 0.6


def test_partner_parameters_are_checked_by_key():
    with pytest.raises(ConfigError, match=r"env\.partners\.switcher\.hazard' = 1\.5 .*\[0, 1\]"):
        parse(load_config({"env": {"partners": {"switcher": {"hazard": 1.5}}}}))
    with pytest.raises(ConfigError, match=r"env\.partners\.hesitant\.steps' = -1"):
        parse(load_config({"env": {"partners": {"hesitant": {"steps": -1}}}}))
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['env\.partners\.noisy\.eps'\]"):
        parse(load_config({"env": {"partners": {"noisy": {"eps": 0.1}}}}))
    with pytest.raises(ConfigError, match=r"env\.partner_mix\.sneaky.*among"):
        parse(load_config({"env": {"partner_mix": {"sneaky": 1.0}}}))


def test_a_run_made_before_the_partner_parameters_parses_at_their_defaults():
    cfg = load_config()
    env = dict(cfg.env)
    env.pop("partners")
    assert EnvConfig.from_cfg(env) == parse(cfg)[0]


@pytest.mark.slow  # about 60-90 s on 2 idle cores: a smoke training, its evaluation and its figures
def test_a_smoke_training_with_the_even_mix_of_six_trains_evaluates_and_draws_by_partner(tmp_path):
    import pandas as pd

    from analysis import figures
    from analysis.__main__ import main as analysis_main
    from cogmodel import rundir
    from cogmodel.train.loop import train

    from conftest import compose_smoke

    mix = ",".join(f"{k}:{1 / 6:.7f}" for k in PARTNER_POLICIES)
    run = tmp_path / "run"
    summary = train(compose_smoke(f"++env.partner_mix={{{mix}}}", "train.tensorboard=false"), run)
    assert summary["env_steps"] == 4096
    model = torch.load(run / rundir.MODEL, weights_only=False)
    assert model["agent"]["intent.weight"].shape[0] == 6  # the intent head: one output per policy
    analysis_main([str(run), "--out", str(tmp_path / "figures")])
    steps = pd.read_parquet(run / rundir.STEPS)
    for k in PARTNER_POLICIES:
        assert steps[f"ideal_p_{k}"].between(0, 1).all() and steps[f"intent_p_{k}"].between(0, 1).all()
    assert set(steps.partner_policy) == set(PARTNER_POLICIES)
    drawn = {p.name for p in (tmp_path / "figures").iterdir()}
    assert {"figure2_entropy.png", "figure2_ideal.png", "gaze_heatmap.png"} <= drawn, drawn
    fig = figures.figure2_entropy(steps.assign(run=str(run)))
    titles = [ax.get_title() for ax in fig.axes]
    assert [t.split("the ")[1].split(" policy")[0] for t in titles] == figures.policy_order(PARTNER_POLICIES)
