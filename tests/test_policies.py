"""Reference policies (the model, section 6) through cogmodel.episodes.play and summarise."""

from __future__ import annotations

import numpy as np
import pytest

from cogmodel.env.engine import OUTCOMES, PLANT, STAG_ALONE, STAG_TOGETHER
from cogmodel.episodes import play, summarise
from cogmodel.references import reference_player

from conftest import INF, bfs, make_game, place1

STAG_ONLY = {"partner_mix": {"stag": 1.0, "plant": 0.0}}
PLANT_ONLY = {"partner_mix": {"stag": 0.0, "plant": 1.0}}


def episodes_with_boards(game, name: str, per_game: int, seed: int):
    """(first board, outcome) of ``per_game`` episodes of every game, played step by step."""
    policy = reference_player(name)
    obs = game.reset(seed)
    n = game.num_envs
    board = [(tuple(game.stag[i].tolist()), [tuple(p) for p in game.plants[i].tolist()]) for i in range(n)]
    count = [0] * n
    out = []
    while min(count) < per_game:
        move, gaze = policy(game, obs)
        obs, _, done, info = game.step(move, gaze)
        for i in done.nonzero().squeeze(1).tolist():
            if count[i] < per_game:
                out.append((board[i], int(info["outcome"][i])))
            count[i] += 1
            board[i] = (tuple(game.stag[i].tolist()), [tuple(p) for p in game.plants[i].tolist()])
    return out


def b_reaches(game, target, blocked) -> bool:
    env = game.env
    return bfs(env.height, env.width, target, set(blocked))[(0, env.width - 1)] != INF


@pytest.mark.parametrize("episodes,num_envs", [(1, 1), (7, 3), (50, 8), (64, 64), (10, 16)])
def test_play_returns_exactly_episodes_rows(episodes, num_envs):
    game = make_game(num_envs)
    out = play(game, reference_player("oracle"), episodes, seed=0)
    assert set(out) == {"return", "length", "outcome", "partner_policy", "game", "episode"}
    for v in out.values():
        assert len(v) == episodes
    # ordered by (episode index, game)
    keys = list(zip(out["episode"].tolist(), out["game"].tolist()))
    assert keys == sorted(keys) and len(set(keys)) == episodes
    assert set(out["outcome"]) <= set(OUTCOMES[1:])
    assert set(out["partner_policy"]) <= {"stag", "plant"}
    s = summarise(out)
    assert s["episodes"] == episodes
    assert s["mean_return"] == pytest.approx(float(out["return"].mean()))
    rates = sum(s[f"rate_{o}"] for o in OUTCOMES[1:])
    assert rates == pytest.approx(1.0)


def test_play_is_deterministic_and_seeded():
    game = make_game(8)
    a = play(game, reference_player("blind_stag"), 40, seed=3)
    b = play(game, reference_player("blind_stag"), 40, seed=3)
    for k in a:
        assert np.array_equal(a[k], b[k])


@pytest.mark.parametrize("name", ["oracle", "blind_stag", "blind_plant", "observer"])
def test_reference_returns_are_task_minus_moves_minus_held_fixation(name):
    # They hold fixation all episode: on 5 x 5 each step costs exactly 0.02 of gaze; what is
    # left is a payoff (5, -5, 1 or 0) minus 0.1 per move.
    out = play(make_game(32), reference_player(name), 200, seed=1)
    payoff = {"stag_together": 5.0, "stag_alone": -5.0, "plant": 1.0, "time_limit": 0.0}
    for ret, length, outcome in zip(out["return"], out["length"], out["outcome"]):
        moves = (payoff[outcome] - 0.02 * length - ret) / 0.1
        assert moves == pytest.approx(round(moves), abs=1e-3)
        assert 0 <= round(moves) <= length


def test_oracle_never_hunts_alone_at_default():
    out = play(make_game(50), reference_player("oracle"), 500, seed=0)
    assert (out["outcome"] != "stag_alone").all()
    s = summarise(out)
    assert s["rate_stag_alone"] == 0.0


@pytest.mark.parametrize("name", ["oracle", "observer"])
def test_seeing_policies_always_catch_the_stag_together_with_a_hunter(name):
    """The oracle knows A hunts; the observer, told no mix, reads it from A's moves first."""
    game = make_game(50, env=STAG_ONLY)
    results = episodes_with_boards(game, name, 10, seed=0)
    assert len(results) == 500
    reachable = 0
    for (stag, plants), outcome in results:
        assert outcome != STAG_ALONE
        if b_reaches(game, stag, plants):  # B not walled off the stag by plants
            assert outcome == STAG_TOGETHER, (stag, plants, OUTCOMES[outcome])
            reachable += 1
    assert reachable >= 480


def test_oracle_with_hunter_waits_for_a():
    # B is one step from the stag at once but A needs 6 steps: B waits and steps on with A.
    game = make_game(1, env=STAG_ONLY, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(1, 4), stag=(2, 4), plants=[(4, 0), (3, 0)], policy="stag")
    act = reference_player("oracle")
    total, steps = 0.0, 0
    for _ in range(30):
        move, gaze = act(game, None)
        _, r, done, info = game.step(move, gaze)
        total += r.item()
        steps += 1
        if done.item():
            break
    assert info["outcome"].item() == STAG_TOGETHER
    assert steps == 6
    assert total == pytest.approx(5.0 - 0.1 - 0.02 * 6, abs=1e-5)  # one move, held fixation


def test_blind_plant_always_gets_a_plant():
    game = make_game(50, env=STAG_ONLY)  # A hunts, so the plants never move
    results = episodes_with_boards(game, "blind_plant", 10, seed=0)
    walled = 0
    for (stag, plants), outcome in results:
        free = all(b_reaches(game, p, {stag} | (set(plants) - {p})) for p in plants)
        if free:
            assert outcome == PLANT, (stag, plants, OUTCOMES[outcome])
        else:
            walled += 1
    assert walled <= 20


def test_blind_plant_at_default_gets_plants():
    out = play(make_game(50), reference_player("blind_plant"), 500, seed=0)
    s = summarise(out)
    assert s["rate_plant"] == 1.0
    # it moves every step and holds fixation: return = 1 - (0.1 + 0.02) * length
    np.testing.assert_allclose(out["return"], 1.0 - 0.12 * out["length"], atol=1e-5)


def test_blind_stag_with_forager_hunts_alone():
    # Hand-built: B next to the stag, A foraging; B waits until A's hunting path would arrive
    # (6 steps from (0, 0) to (2, 4)) and steps on alone: -5 - 0.1 (one move) - 6 * 0.02.
    game = make_game(1, env=PLANT_ONLY, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(1, 4), stag=(2, 4), plants=[(3, 0), (4, 1)], policy="plant")
    act = reference_player("blind_stag")
    total = 0.0
    for step in range(1, 31):  # noqa: B007 (the last step is read after the loop)
        move, gaze = act(game, None)
        _, r, done, info = game.step(move, gaze)
        total += r.item()
        if done.item():
            break
    assert step == 6
    assert info["outcome"].item() == STAG_ALONE
    assert total == pytest.approx(-5.0 - 0.1 - 0.02 * 6, abs=1e-5)


def test_blind_stag_with_forager_hunts_alone_statistically():
    out = play(make_game(50, env=PLANT_ONLY), reference_player("blind_stag"), 500, seed=0)
    s = summarise(out)
    assert s["rate_stag_alone"] >= 0.98
    alone = out["outcome"] == "stag_alone"
    assert (out["return"][alone] < -5.0).all()


def test_oracle_return_bounds_blind_policies():
    n, episodes = 50, 500
    results = {
        name: summarise(play(make_game(n), reference_player(name), episodes, seed=0))
        for name in ("oracle", "blind_stag", "blind_plant", "observer")
    }
    oracle = results["oracle"]["mean_return"]
    assert oracle >= results["blind_stag"]["mean_return"]
    assert oracle >= results["blind_plant"]["mean_return"]
    assert oracle >= results["observer"]["mean_return"]


def test_unknown_reference_policy():
    with pytest.raises(ValueError, match="oracle"):
        reference_player("psychic")


@pytest.mark.parametrize("name", ["oracle", "blind_plant", "observer"])
def test_reference_forager_never_steps_onto_the_stag_alone(name):
    # B's nearest plant (4, 4) is walled in by the stag (3, 4) and the other plant (4, 3); the
    # plant (4, 3) is reachable round the stag. A forages far away.
    game = make_game(1, env=PLANT_ONLY, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(3, 4), plants=[(4, 4), (4, 3)], policy="plant")
    act = reference_player(name)
    for _ in range(30):
        move, gaze = act(game, None)
        _, _, done, info = game.step(move, gaze)
        if done.item():
            break
    assert info["outcome"].item() != STAG_ALONE
    assert info["outcome"].item() == PLANT
