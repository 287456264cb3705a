"""Payoffs, termination, costs, harvest/respawn and reset layout (the model, sections 1 and 2)."""

from __future__ import annotations

import math

import pytest
import torch

from cogmodel.env.engine import PLANT, RUNNING, STAG_ALONE, STAG_TOGETHER, TIME_LIMIT
from cogmodel.env.paths import DOWN, LEFT, RIGHT, STAND, UP

from conftest import long, make_game, place1, step1

HOLD_COST = 0.1 * 200 / 1000  # a held fixation: fixation time only
TOL = dict(abs=1e-6)


def test_stag_together_pays_5_and_terminates(game):
    # A (hunter) and B both step onto the stag in the same step.
    place1(game, a=(1, 2), b=(1, 4), stag=(1, 3), plants=[(4, 0), (4, 4)], policy="stag")
    _, r, done, info = step1(game, LEFT)
    assert info["partner_move"].item() == RIGHT
    assert info["outcome"].item() == STAG_TOGETHER
    assert done.item()
    assert info["task_reward"].item() == pytest.approx(5.0, **TOL)
    assert r.item() == pytest.approx(5.0 - 0.1 - HOLD_COST, **TOL)  # 4.88


def test_stag_together_when_a_already_stands_on_it(game):
    place1(game, a=(2, 2), b=(2, 3), stag=(2, 2), plants=[(4, 0), (4, 4)], policy="stag")
    _, r, done, info = step1(game, LEFT)
    assert info["partner_move"].item() == STAND
    assert info["outcome"].item() == STAG_TOGETHER and done.item()
    assert r.item() == pytest.approx(4.88, **TOL)


def test_stag_alone_pays_minus_5_and_terminates(game):
    # B steps onto the stag; A (a forager) is elsewhere.
    place1(game, a=(0, 0), b=(1, 4), stag=(1, 3), plants=[(4, 0), (4, 4)], policy="plant")
    _, r, done, info = step1(game, LEFT)
    assert info["outcome"].item() == STAG_ALONE and done.item()
    assert info["task_reward"].item() == pytest.approx(-5.0, **TOL)
    assert r.item() == pytest.approx(-5.0 - 0.1 - HOLD_COST, **TOL)  # -5.12


def test_stag_alone_when_a_hunter_is_one_step_short(game):
    # A hunts but is two steps away: B arriving now hunts alone.
    place1(game, a=(1, 1), b=(1, 4), stag=(1, 3), plants=[(4, 0), (4, 4)], policy="stag")
    _, r, done, info = step1(game, LEFT)
    assert info["a_pos"][0].tolist() == [1, 2]
    assert info["outcome"].item() == STAG_ALONE and done.item()
    assert r.item() == pytest.approx(-5.12, **TOL)


def test_a_alone_on_stag_goes_on(game):
    place1(game, a=(1, 2), b=(0, 4), stag=(1, 3), plants=[(4, 0), (4, 4)], policy="stag")
    _, r, done, info = step1(game, STAND)
    assert info["a_pos"][0].tolist() == [1, 3]
    assert info["outcome"].item() == RUNNING and not done.item()
    assert r.item() == pytest.approx(-HOLD_COST, **TOL)


def test_plant_pays_1_and_terminates(game):
    place1(game, a=(0, 0), b=(0, 4), stag=(4, 0), plants=[(1, 4), (4, 4)], policy="stag")
    _, r, done, info = step1(game, DOWN)
    assert info["outcome"].item() == PLANT and done.item()
    assert info["task_reward"].item() == pytest.approx(1.0, **TOL)
    assert r.item() == pytest.approx(1.0 - 0.1 - HOLD_COST, **TOL)  # 0.88


def test_same_step_plant_tie_goes_to_b():
    # A (forager) and B step onto the same plant in one step: B's +1, the episode ends and the
    # plant is not harvested (so not respawned) for A.
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(2, 1), b=(2, 3), stag=(0, 2), plants=[(2, 2), (4, 4)], policy="plant")
    _, r, done, info = step1(game, LEFT)
    assert info["partner_move"].item() == RIGHT
    assert info["a_pos"][0].tolist() == [2, 2] and info["b_pos"][0].tolist() == [2, 2]
    assert info["outcome"].item() == PLANT and done.item()
    assert r.item() == pytest.approx(0.88, **TOL)
    assert game.plants[0].tolist() == [[2, 2], [4, 4]]
    assert info["plants"][0].tolist() == [[2, 2], [4, 4]]


def test_same_step_plant_tie_with_autoreset_info_keeps_plants():
    game = make_game(1)
    game.reset(0)
    place1(game, a=(2, 1), b=(2, 3), stag=(0, 2), plants=[(2, 2), (4, 4)], policy="plant")
    _, r, done, info = step1(game, LEFT)
    assert info["outcome"].item() == PLANT and done.item()
    assert info["plants"][0].tolist() == [[2, 2], [4, 4]]
    assert game.t.item() == 0  # already reset


def test_b_on_stag_beats_a_harvest(game):
    # B steps onto the stag alone while A steps onto a plant: -5, the plant is not harvested.
    place1(game, a=(3, 1), b=(1, 4), stag=(1, 3), plants=[(3, 2), (0, 0)], policy="plant")
    _, r, done, info = step1(game, LEFT)
    assert info["a_pos"][0].tolist() == [3, 2]
    assert info["outcome"].item() == STAG_ALONE and done.item()
    assert r.item() == pytest.approx(-5.12, **TOL)
    assert game.plants[0].tolist() == [[3, 2], [0, 0]]


def test_b_on_plant_beats_a_harvest(game):
    place1(game, a=(3, 1), b=(0, 4), stag=(4, 4), plants=[(3, 2), (1, 4)], policy="plant")
    _, r, done, info = step1(game, DOWN)
    assert info["a_pos"][0].tolist() == [3, 2]
    assert info["outcome"].item() == PLANT and done.item()
    assert game.plants[0].tolist() == [[3, 2], [1, 4]]


@pytest.mark.parametrize("outcome", [STAG_TOGETHER, STAG_ALONE, PLANT])
def test_payoff_on_the_last_step_beats_time_limit(outcome):
    game = make_game(1, env={"max_steps": 5}, autoreset=False)
    game.reset(0)
    policy = "stag" if outcome == STAG_TOGETHER else "plant"
    plants = [(4, 0), (4, 4)] if outcome != PLANT else [(1, 3), (4, 4)]
    stag = (1, 3) if outcome != PLANT else (3, 0)
    place1(game, a=(1, 2), b=(1, 4), stag=stag, plants=plants, policy=policy, t=[4])
    _, r, done, info = step1(game, LEFT)
    assert info["step"].item() == 5
    assert info["outcome"].item() == outcome and done.item()
    task = {STAG_TOGETHER: 5.0, STAG_ALONE: -5.0, PLANT: 1.0}[outcome]
    assert r.item() == pytest.approx(task - 0.1 - HOLD_COST, **TOL)


@pytest.mark.parametrize("T", [1, 3, 7])
def test_time_limit_ends_at_step_T(T):
    game = make_game(1, env={"max_steps": T}, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(4, 4), plants=[(4, 0), (3, 3)], policy="stag")
    for step in range(1, T + 1):
        _, r, done, info = step1(game, STAND)
        assert info["step"].item() == step
        if step < T:
            assert not done.item() and info["outcome"].item() == RUNNING
        else:
            assert done.item() and info["outcome"].item() == TIME_LIMIT
        assert info["task_reward"].item() == 0.0
        assert r.item() == pytest.approx(-HOLD_COST, **TOL)


def test_time_limit_with_autoreset_starts_a_new_episode():
    T = 4
    game = make_game(2, env={"max_steps": T})
    game.reset(3)
    game.place(
        a_pos=[[0, 0], [0, 0]],
        b_pos=[[0, 4], [0, 4]],
        stag=[[4, 4], [4, 4]],
        plants=[[[4, 0], [3, 3]], [[4, 0], [3, 3]]],
        partner_policy=[0, 0],
    )
    for _ in range(T):
        _, _, done, info = game.step(long(STAND, STAND), long(12, 12))
    assert done.tolist() == [True, True]
    assert info["outcome"].tolist() == [TIME_LIMIT, TIME_LIMIT]
    assert info["step"].tolist() == [T, T]
    assert info["episode_index"].tolist() == [0, 0]
    assert game.t.tolist() == [0, 0] and game.episode.tolist() == [1, 1]
    assert info["final_index"].tolist() == [0, 1]


@pytest.mark.parametrize("pos,move", [((0, 4), UP), ((0, 4), RIGHT), ((4, 0), DOWN), ((4, 0), LEFT)])
def test_move_off_grid_stays_and_costs(game, pos, move):
    place1(game, a=(2, 2), b=pos, stag=(2, 2), plants=[(1, 1), (3, 3)], policy="stag")
    _, r, done, info = step1(game, move)
    assert info["b_pos"][0].tolist() == list(pos)
    assert not done.item()
    assert info["move_cost"].item() == pytest.approx(0.1, **TOL)
    assert r.item() == pytest.approx(-0.1 - HOLD_COST, **TOL)  # -0.12


def test_a_move_off_grid_stays():
    from cogmodel.env.paths import step_pos

    pos = torch.tensor([[0, 0], [0, 0], [4, 4], [4, 4], [2, 2]])
    moves = torch.tensor([UP, LEFT, DOWN, RIGHT, STAND])
    assert step_pos(pos, moves, 5, 5).tolist() == [[0, 0], [0, 0], [4, 4], [4, 4], [2, 2]]


@pytest.mark.parametrize("move,cost", [(UP, 0.1), (DOWN, 0.1), (LEFT, 0.1), (RIGHT, 0.1), (STAND, 0.0)])
def test_move_cost(game, move, cost):
    place1(game, a=(0, 0), b=(2, 2), stag=(4, 4), plants=[(4, 0), (0, 4)], policy="stag")
    _, r, done, info = step1(game, move)
    assert not done.item()
    assert info["move_cost"].item() == pytest.approx(cost, **TOL)
    assert r.item() == pytest.approx(-cost - HOLD_COST, **TOL)


def test_move_cost_is_a_config_value():
    game = make_game(1, env={"move_cost": 0.25}, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(2, 2), stag=(4, 4), plants=[(4, 0), (0, 4)], policy="stag")
    _, r, _, _ = step1(game, UP)
    assert r.item() == pytest.approx(-0.25 - HOLD_COST, **TOL)


def test_held_fixation_costs_fixation_only(game):
    place1(game, a=(0, 0), b=(2, 2), stag=(4, 4), plants=[(4, 0), (0, 4)], policy="stag")
    _, r, _, info = step1(game, STAND, 12)  # the centre cell holds the first fixation on 5 x 5
    assert info["saccade_ms"].item() == 0.0
    assert info["gaze_cost"].item() == pytest.approx(0.02, abs=1e-9)
    assert r.item() == pytest.approx(-0.02, **TOL)


@pytest.mark.parametrize(
    "action,amp",
    [
        (13, 0.8),  # cell (2, 3): aim (0.4, 0) -> 0.8 deg to the right
        (2, 1.6),  # cell (0, 2): aim (0, -0.8) -> 1.6 deg up
        (0, 1.6 * math.sqrt(2)),  # cell (0, 0): aim (-0.8, -0.8)
        (24, 1.6 * math.sqrt(2)),  # cell (4, 4)
    ],
)
def test_saccade_cost_to_the_cent(action, amp):
    game = make_game(1, cog={"rho_ocular": 0.0}, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(2, 2), stag=(4, 4), plants=[(4, 0), (0, 4)], policy="stag")
    _, r, _, info = step1(game, STAND, action)
    expected = 0.1 * (2.7 * amp + 37 + 200) / 1000
    assert info["saccade_amplitude_deg"].item() == pytest.approx(amp, abs=1e-5)
    assert info["saccade_ms"].item() == pytest.approx(2.7 * amp + 37, abs=1e-4)
    assert info["gaze_cost"].item() == pytest.approx(expected, abs=1e-8)
    assert r.item() == pytest.approx(-expected, **TOL)


def test_saccade_and_move_costs_add():
    game = make_game(1, cog={"rho_ocular": 0.0}, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(2, 2), stag=(4, 4), plants=[(4, 0), (0, 4)], policy="stag")
    _, r, _, _ = step1(game, DOWN, 13)
    assert r.item() == pytest.approx(-0.1 - 0.1 * (2.7 * 0.8 + 237) / 1000, **TOL)  # -0.123916


def test_a_harvests_and_plant_respawns_on_a_free_cell(game):
    place1(game, a=(2, 1), b=(0, 4), stag=(0, 2), plants=[(2, 2), (4, 4)], policy="plant")
    _, r, done, info = step1(game, STAND)
    assert info["a_pos"][0].tolist() == [2, 2]
    assert info["outcome"].item() == RUNNING and not done.item()
    assert info["task_reward"].item() == 0.0  # no reward to B for A's harvest
    assert r.item() == pytest.approx(-HOLD_COST, **TOL)
    new, other = game.plants[0].tolist()
    assert other == [4, 4]
    assert new not in ([2, 2], [0, 4], [0, 2], [4, 4])


def test_respawned_plants_never_land_on_occupied_cells():
    # Forager A, B moving at random: check every running step over many games and seeds.
    n = 64
    game = make_game(n, env={"partner_mix": {"plant": 1.0}, "max_steps": 40})
    gen = torch.Generator().manual_seed(0)
    harvests = 0
    for seed in (0, 1000):
        game.reset(seed)
        prev_plants = game.plants.clone()
        for _ in range(60):
            # Mostly STAND so that episodes last and A harvests often.
            move = torch.where(torch.rand(n, generator=gen) < 0.8, STAND, torch.randint(0, 4, (n,), generator=gen))
            _, _, done, info = game.step(move, torch.full((n,), 12))
            running = ~done
            a, b, stag, plants = info["a_pos"], info["b_pos"], info["stag"], info["plants"]
            # harvested this step: A stands where a plant was
            harvested = (a[:, None] == prev_plants).all(-1).any(-1) & running
            harvests += int(harvested.sum())
            for i in running.nonzero().squeeze(1).tolist():
                cells = [tuple(p) for p in plants[i].tolist()]
                assert len(set(cells)) == len(cells)
                assert tuple(stag[i].tolist()) not in cells
                assert tuple(a[i].tolist()) not in cells
                assert tuple(b[i].tolist()) not in cells
            prev_plants = game.plants.clone()
    assert harvests > 100


def _check_layout(game):
    env = game.env
    assert (game.a_pos == torch.tensor([0, 0])).all()
    assert (game.b_pos == torch.tensor([0, env.width - 1])).all()
    for i in range(game.num_envs):
        cells = [tuple(game.stag[i].tolist())] + [tuple(p) for p in game.plants[i].tolist()]
        assert len(set(cells)) == 1 + env.n_plants
        for r, c in cells:
            assert 0 <= r < env.height and 0 <= c < env.width
        assert (0, 0) not in cells and (0, env.width - 1) not in cells


@pytest.mark.parametrize(
    "env",
    [{}, {"width": 3, "height": 3}, {"width": 7, "height": 4, "n_plants": 3}, {"width": 3, "height": 2, "n_plants": 3}],
)
def test_reset_layout(env):
    game = make_game(500, env=env)
    game.reset(11)
    _check_layout(game)
    assert (game.t == 0).all()
    assert (game.gaze_xy == 0).all()
    # and after autoresets too
    for _ in range(5):
        game.step(torch.randint(0, 5, (500,)), torch.zeros(500, dtype=torch.long))
    game.reset()
    _check_layout(game)


def test_reset_layout_varies():
    game = make_game(500)
    game.reset(0)
    cells = set(map(tuple, game.stag.tolist()))
    assert len(cells) == 23  # every cell but the two start cells


def test_partner_mix_frequencies():
    n = 4000
    game = make_game(n)
    game.reset(7)
    assert game.partner_names == ("stag", "plant")
    frac = (game.partner_policy == 0).double().mean().item()
    sd = math.sqrt(0.8 * 0.2 / n)
    assert abs(frac - 0.8) < 4 * sd
    # the policy is kept all episode
    policy = game.partner_policy.clone()
    _, _, done, _ = game.step(torch.full((n,), STAND), torch.full((n,), 12))
    assert (game.partner_policy[~done] == policy[~done]).all()


def test_partner_mix_other_frequencies():
    n = 4000
    game = make_game(n, env={"partner_mix": {"stag": 0.3, "plant": 0.7}})
    game.reset(1)
    frac = (game.partner_policy == game.partner_names.index("stag")).double().mean().item()
    assert abs(frac - 0.3) < 4 * math.sqrt(0.3 * 0.7 / n)


def test_partner_mix_all_stag():
    game = make_game(2000, env={"partner_mix": {"stag": 1.0, "plant": 0.0}})
    for seed in (0, 5):
        game.reset(seed)
        names = [game.partner_names[i] for i in game.partner_policy.tolist()]
        assert set(names) == {"stag"}


def test_partner_mix_all_plant():
    game = make_game(2000, env={"partner_mix": {"stag": 0.0, "plant": 1.0}})
    game.reset(0)
    names = [game.partner_names[i] for i in game.partner_policy.tolist()]
    assert set(names) == {"plant"}


def test_agents_may_share_a_cell(game):
    # A (hunter) moves down from (1, 2) to (2, 2) while B moves left from (2, 3) onto (2, 2).
    place1(game, a=(1, 2), b=(2, 3), stag=(4, 2), plants=[(4, 0), (3, 3)], policy="stag")
    _, r, done, info = step1(game, LEFT)
    assert info["a_pos"][0].tolist() == [2, 2] and info["b_pos"][0].tolist() == [2, 2]
    assert not done.item() and info["outcome"].item() == RUNNING
    assert r.item() == pytest.approx(-0.12, **TOL)


def test_stag_never_moves_and_policy_kept():
    n = 32
    game = make_game(n, env={"max_steps": 30})
    game.reset(8)
    stag, policy = game.stag.clone(), game.partner_policy.clone()
    gen = torch.Generator().manual_seed(8)
    alive = torch.ones(n, dtype=torch.bool)
    for _ in range(30):
        _, _, done, info = game.step(torch.randint(0, 5, (n,), generator=gen), torch.full((n,), 12))
        assert torch.equal(info["stag"][alive], stag[alive])
        assert torch.equal(info["partner_policy"][alive], policy[alive])
        alive &= ~done


def test_simultaneous_moves_a_decides_on_the_old_board(game):
    # A hunter at (1, 1), stag at (1, 3): A moves RIGHT regardless of B moving next to it.
    place1(game, a=(1, 1), b=(1, 4), stag=(1, 3), plants=[(4, 0), (4, 4)], policy="stag")
    _, _, _, info = step1(game, DOWN)
    assert info["partner_move"].item() == RIGHT and info["a_pos"][0].tolist() == [1, 2]
    assert info["b_pos"][0].tolist() == [2, 4]


def test_respawn_on_the_tightest_board_takes_the_one_free_cell():
    # 3 x 2 cells with 3 plants: after A's harvest exactly one cell is free.
    game = make_game(1, env={"width": 3, "height": 2, "n_plants": 3}, autoreset=False)
    game.reset(0)
    place1(game, a=(1, 0), b=(0, 2), stag=(0, 1), plants=[(1, 1), (1, 2), (0, 0)], policy="plant")
    _, _, done, info = step1(game, STAND, 1 * 3 + 1)
    assert info["partner_move"].item() == UP  # (0, 0) and (1, 1) both at 1: row-major first
    assert not done.item()
    assert game.plants[0].tolist() == [[1, 1], [1, 2], [1, 0]]


def test_reset_places_objects_uniformly():
    n = 4600
    game = make_game(n)
    game.reset(99)
    free = [(r, c) for r in range(5) for c in range(5) if (r, c) not in ((0, 0), (0, 4))]
    stag = torch.zeros(5, 5)
    plant = torch.zeros(5, 5)
    for r, c in game.stag.tolist():
        stag[r, c] += 1
    for pl in game.plants.tolist():
        for r, c in pl:
            plant[r, c] += 1
    for name, counts, per in [("stag", stag, n / 23), ("plant", plant, 2 * n / 23)]:
        for r, c in free:
            p = per / (n if name == "stag" else 2 * n)
            sd = math.sqrt((n if name == "stag" else 2 * n) * p * (1 - p))
            assert abs(counts[r, c].item() - per) < 5 * sd, (name, r, c)
        assert counts[0, 0] == 0 and counts[0, 4] == 0
