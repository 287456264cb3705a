"""Seeding: same seed same games, different seeds differ, a batch equals its single games."""

from __future__ import annotations

import pytest
import torch

from cogmodel.env.engine import StagHunt

from conftest import make_game

N, STEPS = 6, 45  # > max_steps, so every game crosses at least one autoreset


def actions(n: int, steps: int, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    # mostly STAND so episodes run long enough to see time limits and harvests too
    moves = torch.where(torch.rand(steps, n, generator=gen) < 0.5, 4, torch.randint(0, 4, (steps, n), generator=gen))
    gazes = torch.randint(0, 25, (steps, n), generator=gen)
    return moves, gazes


def rollout(game, seed, moves, gazes):
    out = [game.reset(seed)]
    for m, g in zip(moves, gazes):
        out.append(game.step(m, g))
    return out


def assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same(a[k], b[k])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert_same(x, y)
    else:
        assert torch.equal(a, b)


def differs(a, b) -> bool:
    try:
        assert_same(a, b)
    except AssertionError:
        return True
    return False


def test_same_seed_same_rollout():
    moves, gazes = actions(N, STEPS)
    a = rollout(make_game(N, cog={"rho_ocular": 0.05}), 123, moves, gazes)
    b = rollout(make_game(N, cog={"rho_ocular": 0.05}), 123, moves, gazes)
    assert_same(a, b)


def test_same_seed_same_rollout_on_one_engine():
    game = make_game(N, cog={"rho_ocular": 0.05})
    moves, gazes = actions(N, STEPS)
    a = rollout(game, 7, moves, gazes)
    b = rollout(game, 7, moves, gazes)
    assert_same(a, b)


def test_different_seeds_differ():
    moves, gazes = actions(N, STEPS)
    a = rollout(make_game(N, cog={"rho_ocular": 0.05}), 1, moves, gazes)
    b = rollout(make_game(N, cog={"rho_ocular": 0.05}), 2, moves, gazes)
    assert differs(a[0], b[0])  # the first boards already differ
    # and the layouts of the first games differ per game index for seeds far apart
    g1, g2 = make_game(200), make_game(200)
    g1.reset(0)
    g2.reset(10_000)
    assert not torch.equal(g1.stag, g2.stag)
    assert not torch.equal(g1.plants, g2.plants)


def test_game_i_of_seed_s_is_game_0_of_seed_s_plus_i():
    g = make_game(5)
    g.reset(40)
    h = make_game(1)
    for i in range(5):
        h.reset(40 + i)
        assert torch.equal(h.stag[0], g.stag[i]) and torch.equal(h.plants[0], g.plants[i])
        assert torch.equal(h.partner_policy[0], g.partner_policy[i])


def test_reset_without_seed_goes_on_to_new_episodes():
    game = make_game(50)
    game.reset(3)
    first = (game.stag.clone(), game.plants.clone())
    game.reset()
    assert (game.episode == 1).all()
    assert not torch.equal(first[0], game.stag) or not torch.equal(first[1], game.plants)
    game.reset(3)
    assert torch.equal(first[0], game.stag) and torch.equal(first[1], game.plants)


def test_batched_equals_single_games_across_autoresets():
    seed = 500
    moves, gazes = actions(N, STEPS, seed=1)
    cog = {"rho_ocular": 0.05}
    env = {"max_steps": 12}
    batch = make_game(N, env=env, cog=cog)
    singles = [make_game(1, env=env, cog=cog) for _ in range(N)]
    obs = batch.reset(seed)
    for i, s in enumerate(singles):
        o = s.reset(seed + i)
        assert_same({k: v[i : i + 1] for k, v in obs.items()}, o)
    resets = 0
    for t in range(STEPS):
        obs, rew, done, info = batch.step(moves[t], gazes[t])
        resets += int(done.sum())
        for i, s in enumerate(singles):
            o, r, d, inf = s.step(moves[t, i : i + 1], gazes[t, i : i + 1])
            assert_same({k: v[i : i + 1] for k, v in obs.items()}, o)
            assert torch.equal(rew[i : i + 1], r) and torch.equal(done[i : i + 1], d)
            for k, v in inf.items():
                if k == "final_index":
                    assert bool(done[i])
                    continue
                if k == "final_obs":
                    j = (info["final_index"] == i).nonzero().squeeze(1)
                    assert_same({kk: vv[j] for kk, vv in info["final_obs"].items()}, v)
                    continue
                assert torch.equal(info[k][i : i + 1], v), k
            if not bool(done[i]):
                assert "final_obs" not in inf
    assert resets >= N  # every game crossed an autoreset


def test_seed_sequence():
    game = make_game(3)
    game.reset([10, 20, 30])
    single = make_game(1)
    for i, s in enumerate([10, 20, 30]):
        single.reset(s)
        assert torch.equal(single.stag[0], game.stag[i])


def test_final_obs_off_changes_nothing_but_the_final_obs():
    moves, gazes = actions(N, STEPS, seed=3)
    env = {"max_steps": 10}
    with_final = make_game(N, env=env)
    e, c = with_final.env, with_final.cog
    without = StagHunt(e, c, N, final_obs=False)
    assert_same(with_final.reset(9), without.reset(9))
    ended = 0
    for m, g in zip(moves, gazes):
        a, b = with_final.step(m, g), without.step(m, g)
        assert "final_obs" not in b[3] and "final_index" not in b[3]
        ended += int(a[2].sum())
        info = {k: v for k, v in a[3].items() if k not in ("final_obs", "final_index")}
        assert_same((a[0], a[1], a[2], info), b)
    assert ended > 0


def test_state_dict_round_trip_goes_on_identically():
    """A checkpointed engine restored into a fresh one steps exactly as the original goes on."""
    moves, gazes = actions(N, STEPS, seed=3)
    cog = {"rho_ocular": 0.05}
    game = make_game(N, cog=cog)
    game.reset(11)
    for t in range(17):  # mid-episode
        game.step(moves[t], gazes[t])
    state = game.state_dict()
    saved_t = state["t"].clone()
    restored = make_game(N, cog=cog)
    assert_same(restored.load_state_dict(state), game._observe())
    a = [game.step(m, g) for m, g in zip(moves[17:], gazes[17:])]
    b = [restored.step(m, g) for m, g in zip(moves[17:], gazes[17:])]
    assert_same(a, b)
    assert torch.equal(state["t"], saved_t)  # the checkpoint holds copies, not the live tensors


def test_state_dict_of_another_batch_size_is_refused():
    game = make_game(4)
    game.reset(0)
    other = make_game(5)
    other.reset(0)
    with pytest.raises(ValueError, match="saved seeds .*same config and num_envs"):
        other.load_state_dict(game.state_dict())
