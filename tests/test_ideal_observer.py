"""The ideal observer's posterior over A's policy in the step records (ideal_p_<policy>,
ideal_entropy), against a plain-Python computation of what each policy would have done."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cogmodel.config import load_config, parse
from cogmodel.env.engine import StagHunt
from cogmodel.env.paths import DOWN, RIGHT, STAND
from cogmodel.evaluate.records import StepRecorder
from cogmodel.prior import PRIOR_PARAMS, PriorConfig

from conftest import DELTA, make_game, nearest_plant, place1, reference_move

# A at (0, 0) steps DOWN as a hunter (stag at (2, 0)) and as a forager (its plant (2, 2): DOWN
# and RIGHT tie, DOWN first); from (1, 0) the hunter steps DOWN onto the stag, the forager RIGHT.
BOARD = dict(a=(0, 0), b=(0, 4), stag=(2, 0), plants=[(2, 2), (1, 4)])
MIX = {"partner_mix": {"stag": 0.7, "plant": 0.3}}


def _entropy(p) -> float:
    return -sum(x * math.log(x) for x in p if x > 0)


def _record(game: StagHunt, moves) -> tuple:
    """Rows of a StepRecorder of a one-game engine stepped with B's ``moves`` (gaze held)."""
    recorder = StepRecorder(game)
    centre = torch.tensor([game.env.n_cells // 2])
    for move in moves:
        _, reward, done, info = game.step(torch.tensor([move]), centre)
        recorder(torch.tensor([move]), centre, reward, done, {**info, "game": torch.arange(1)})
    return recorder.frame()


@pytest.mark.parametrize("policy", ["stag", "plant"])
def test_the_posterior_stays_at_the_prior_while_the_policies_agree_then_names_a_s(policy):
    game = make_game(1, env=MIX, autoreset=False)
    game.reset(0)
    place1(game, policy=policy, **BOARD)
    steps = _record(game, [STAND] * 3)
    assert not any(c.startswith("intent_") for c in steps.columns)  # no policy: no intent head
    first, second = steps.iloc[0], steps.iloc[1]
    assert (first.a_row, first.a_col) == (1, 0)  # DOWN: both policies' move
    assert (first.ideal_p_stag, first.ideal_p_plant) == pytest.approx((0.7, 0.3))
    assert first.ideal_entropy == pytest.approx(_entropy([0.7, 0.3]))
    # the second move tells them apart: the row of step 1 holds the posterior after it
    assert (second.a_row, second.a_col) == ((2, 0) if policy == "stag" else (1, 1))
    assert (second.ideal_p_stag, second.ideal_p_plant) == ((1.0, 0.0) if policy == "stag" else (0.0, 1.0))
    assert second.ideal_entropy == 0.0 and not math.copysign(1.0, second.ideal_entropy) < 0
    assert steps.iloc[2].ideal_entropy == 0.0  # and stays so


def _plain_moves(height: int, width: int, a, stag, plants, target):
    """Each policy's move on the board before a step, in plain Python (conftest's BFS)."""
    hunt = reference_move(height, width, a, stag, set(plants))
    forage = reference_move(height, width, a, target, {stag, *(p for p in plants if p != target)})
    return {"stag": hunt, "plant": forage}


def _observed(before, after) -> int:
    delta = (after[0] - before[0], after[1] - before[1])
    return next(m for m, d in DELTA.items() if d == delta)


def _check_against_plain_python(game: StagHunt, episodes: int, seed: int, prior_of) -> int:
    """Step ``game`` (autoreset) with random moves of B until every game has played ``episodes``
    episodes; each row's posterior must equal the plain computation's. Returns the rows checked."""
    env, n, names = game.env, game.num_envs, game.partner_names
    recorder = StepRecorder(game)
    rng = np.random.default_rng(seed)
    game.reset(seed)
    belief = [None] * n
    target = [None] * n
    done_count, checked = [0] * n, 0
    while min(done_count) < episodes:
        a = [tuple(x) for x in game.a_pos.tolist()]
        stag = [tuple(x) for x in game.stag.tolist()]
        plants = [[tuple(p) for p in ps] for ps in game.plants.tolist()]
        for i in range(n):
            if int(game.t[i]) == 0:  # an episode's first step: the prior, A's first target
                belief[i] = dict(zip(names, prior_of(game, i)))
                target[i] = nearest_plant(a[i], plants[i], env.width)
        move = torch.as_tensor(rng.integers(0, 5, n))
        gaze = torch.as_tensor(rng.integers(0, env.n_cells, n))
        _, reward, done, info = game.step(move, gaze)
        recorder(move, gaze, reward, done, {**info, "game": torch.arange(n)})
        row = recorder.chunks[-1]
        after = [tuple(x) for x in info["a_pos"].tolist()]
        for i in range(n):
            options = _plain_moves(env.height, env.width, a[i], stag[i], plants[i], target[i])
            seen = _observed(a[i], after[i])
            joint = {k: p * (options[k] == seen) for k, p in belief[i].items()}
            total = sum(joint.values())
            belief[i] = {k: v / total for k, v in joint.items()}
            for k in names:
                assert row[f"ideal_p_{k}"][i] == pytest.approx(belief[i][k], abs=1e-12), (i, k)
            assert row["ideal_entropy"][i] == pytest.approx(_entropy(belief[i].values()), abs=1e-12)
            new_plants = [tuple(p) for p in info["plants"][i].tolist()]
            if new_plants != plants[i]:  # A harvested: a forager's next plant is the nearest now
                target[i] = nearest_plant(after[i], new_plants, env.width)
            checked += 1
        for i in done.nonzero().squeeze(1).tolist():
            done_count[i] += 1
    return checked


def test_the_posterior_matches_a_plain_computation_on_random_boards():
    mix = dict(MIX["partner_mix"])
    game = make_game(6, env={"partner_mix": mix, "max_steps": 12})
    rows = _check_against_plain_python(game, 3, 11, lambda g, i: [mix[k] for k in g.partner_names])
    assert rows >= 6 * 3


def test_a_prior_s_game_starts_each_episode_at_its_own_p_stag():
    env, cog = parse(load_config({"env": {"max_steps": 10}}))
    prior = PriorConfig.from_cfg({"p_stag": {"dist": "uniform", "low": 0.2, "high": 0.9}}, env, cog)
    game = StagHunt(env, cog, 4, prior=prior)

    def prior_of(g, i):
        p = float(g.params[i, PRIOR_PARAMS.index("p_stag")])
        return [p if k == "stag" else 1.0 - p for k in g.partner_names]

    assert _check_against_plain_python(game, 3, 5, prior_of) >= 4 * 3


def test_no_consistent_policy_leaves_nan_for_the_rest_of_the_episode():
    game = make_game(1, env=MIX, autoreset=False)
    game.reset(0)
    place1(game, policy="stag", **BOARD)
    recorder = StepRecorder(game)
    centre = torch.tensor([game.env.n_cells // 2])
    for k in range(2):
        _, reward, done, info = game.step(torch.tensor([STAND]), centre)
        if k == 0:  # a move no policy of the mix would have made (DOWN is both policies' first)
            assert int(info["partner_options"][0, 0]) == DOWN
            info = {**info, "partner_move": torch.tensor([RIGHT])}
        recorder(torch.tensor([STAND]), centre, reward, done, {**info, "game": torch.arange(1)})
    steps = recorder.frame()
    assert steps[["ideal_p_stag", "ideal_p_plant", "ideal_entropy"]].isna().all().all()
