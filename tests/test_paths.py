"""Agent A's paths (the model, section 1): shortest paths around objects, tie rules, fallback."""

from __future__ import annotations

import random

import pytest
import torch

from cogmodel.env.engine import RUNNING
from cogmodel.env.paths import DOWN, LEFT, RIGHT, STAND, UP, distance_fields, move_along, nearest

from conftest import INF, bfs, make_game, nearest_plant, place1, reference_move, step1


def a_walk(game, steps):
    """A's positions after each of ``steps`` steps, B standing still."""
    out = []
    for _ in range(steps):
        _, _, done, info = step1(game, STAND)
        assert not done.item()
        out.append(tuple(info["a_pos"][0].tolist()))
    return out


def test_stag_hunter_walks_round_plants():
    # The plants wall off column 0 and 1 of row 2: the path goes through (2, 2).
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(4, 0), plants=[(2, 0), (2, 1)], policy="stag")
    assert a_walk(game, 10) == [(1, 0), (1, 1), (1, 2), (2, 2), (3, 2), (4, 2), (4, 1), (4, 0), (4, 0), (4, 0)]


def test_stag_hunter_round_a_single_plant():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(2, 0), plants=[(1, 0), (4, 4)], policy="stag")
    assert a_walk(game, 5) == [(0, 1), (1, 1), (2, 1), (2, 0), (2, 0)]


def test_stag_hunter_unobstructed_closes_rows_first():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(2, 3), plants=[(4, 0), (4, 4)], policy="stag")
    assert a_walk(game, 6) == [(1, 0), (2, 0), (2, 1), (2, 2), (2, 3), (2, 3)]


def test_stag_hunter_ignores_agents():
    # B stands on A's straight path; agents are never obstacles.
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 1), b=(1, 1), stag=(3, 1), plants=[(4, 0), (4, 4)], policy="stag")
    assert a_walk(game, 2) == [(1, 1), (2, 1)]


def test_forager_walks_round_the_stag():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(0, 1), plants=[(0, 2), (4, 4)], policy="plant")
    walk = a_walk(game, 4)
    assert walk == [(1, 0), (1, 1), (1, 2), (0, 2)]
    assert [0, 2] not in game.plants[0].tolist()  # harvested


def test_forager_walks_round_the_stag_and_the_other_plant():
    # A at (2, 2); nearest plant (4, 2) (distance 2; the other plant (4, 1) is at 3). Straight
    # down is the stag (3, 2); the left detour ends at the other plant (4, 1), so A goes round
    # to the right. Without that plant the left detour would be as short and LEFT would win.
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(2, 2), b=(0, 4), stag=(3, 2), plants=[(4, 2), (4, 1)], policy="plant")
    assert a_walk(game, 4) == [(2, 3), (3, 3), (4, 3), (4, 2)]
    assert [4, 2] not in game.plants[0].tolist() and [4, 1] in game.plants[0].tolist()


def test_forager_left_detour_when_free():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(2, 2), b=(0, 4), stag=(3, 2), plants=[(4, 2), (1, 4)], policy="plant")
    assert a_walk(game, 4) == [(2, 1), (3, 1), (4, 1), (4, 2)]


def test_forager_nearest_tie_goes_to_row_major_first():
    # Plants (1, 1) and (2, 0) are both 2 from A at (0, 0): (1, 1) comes first in row-major order.
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(4, 4), plants=[(2, 0), (1, 1)], policy="plant")
    walk = a_walk(game, 2)
    assert walk == [(1, 0), (1, 1)]
    assert [1, 1] not in game.plants[0].tolist() and [2, 0] in game.plants[0].tolist()


def test_forager_goes_for_nearest_not_first_listed():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(4, 4), plants=[(4, 0), (0, 2)], policy="plant")
    assert a_walk(game, 2) == [(0, 1), (0, 2)]


def test_forager_after_harvest_heads_for_nearest_again():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(1, 1), b=(0, 4), stag=(4, 4), plants=[(1, 2), (4, 0)], policy="plant")
    _, _, _, info = step1(game, STAND)
    assert tuple(info["a_pos"][0].tolist()) == (1, 2)
    plants = [tuple(p) for p in game.plants[0].tolist()]
    assert (1, 2) not in plants
    # From here on A walks to the Manhattan-nearest plant of the new board (compared while that
    # plant is still the nearest, see test_a_moves_match_reference_on_random_boards).
    pos, chosen, checked = (1, 2), None, 0
    for _ in range(12):
        plants = [tuple(p) for p in game.plants[0].tolist()]
        target = nearest_plant(pos, plants, 5)
        chosen = target if chosen is None else chosen
        blocked = {(4, 4)} | (set(plants) - {target})
        expected = reference_move(5, 5, pos, target, blocked)
        _, _, done, info = step1(game, STAND)
        if target == chosen:
            assert info["partner_move"].item() == expected
            checked += 1
        pos = tuple(info["a_pos"][0].tolist())
        if pos == chosen:  # harvested: a new target
            chosen = None
    assert checked >= 6


def test_tie_rule_up_down_left_right():
    # move_along on a field where all four neighbours are equally near takes UP, then DOWN, ...
    field = torch.full((1, 5, 5), INF)
    pos = torch.tensor([[1, 1]])  # (grid) -> padded (2, 2)
    for blocked_first in range(4):
        f = field.clone()
        f[0, 2, 2] = 2.0
        nbrs = [(1, 2), (3, 2), (2, 1), (2, 3)]  # UP, DOWN, LEFT, RIGHT in padded coords
        for j, (r, c) in enumerate(nbrs):
            f[0, r, c] = 1.0 if j >= blocked_first else INF
        move = move_along(pos, f, torch.tensor([[2, 2]]))
        assert move.item() == [UP, DOWN, LEFT, RIGHT][blocked_first]


def test_nearest_tie_rule():
    cells = torch.tensor([[[2, 0], [1, 1], [0, 2]], [[3, 3], [0, 1], [1, 0]], [[4, 4], [0, 3], [0, 4]]])
    pos = torch.tensor([[0, 0], [0, 0], [0, 0]])
    # row 0: all at distance 2 -> (0, 2) first in row-major order; row 1: (0, 1) and (1, 0) at 1
    # -> (0, 1); row 2: (0, 3) at 3
    assert nearest(pos, cells, 5).tolist() == [2, 1, 1]


def test_walled_in_stag_hunter_falls_back_to_manhattan_rows_first():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(4, 4), plants=[(3, 4), (4, 3)], policy="stag")
    moves = []
    for _ in range(6):
        _, _, done, info = step1(game, STAND)
        moves.append(info["partner_move"].item())
    assert moves == [DOWN, DOWN, DOWN, DOWN, RIGHT, RIGHT]
    assert tuple(info["a_pos"][0].tolist()) == (4, 2)


def test_walled_in_forager_falls_back_to_manhattan():
    # Nearest plant (4, 4) walled in by the stag (3, 4) and the other plant (4, 3).
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(2, 4), b=(0, 0), stag=(3, 4), plants=[(4, 4), (4, 3)], policy="plant")
    _, _, _, info = step1(game, STAND)
    assert info["partner_move"].item() == DOWN
    assert tuple(info["a_pos"][0].tolist()) == (3, 4)


def test_move_along_walled_in_manhattan():
    field = torch.full((4, 7, 7), INF)
    pos = torch.tensor([[2, 2], [2, 2], [2, 2], [2, 2]])
    target = torch.tensor([[0, 4], [4, 0], [2, 0], [2, 4]])
    for i in range(4):
        field[i, target[i, 0] + 1, target[i, 1] + 1] = 0.0
    assert move_along(pos, field, target).tolist() == [UP, DOWN, LEFT, RIGHT]
    assert move_along(target, field, target).tolist() == [STAND] * 4


@pytest.mark.parametrize("h,w", [(3, 3), (5, 5), (4, 7), (6, 6)])
def test_distance_fields_equal_bfs(h, w):
    rng = random.Random(h * 100 + w)
    n = 40
    targets, blocked = [], []
    for _ in range(n):
        t = (rng.randrange(h), rng.randrange(w))
        b = {(r, c) for r in range(h) for c in range(w) if rng.random() < 0.35}
        targets.append(t)
        blocked.append(b)
    mask = torch.zeros(n, h, w, dtype=torch.bool)
    for i, b in enumerate(blocked):
        for r, c in b:
            mask[i, r, c] = True
    fields = distance_fields(torch.tensor(targets), mask.clone())
    assert fields.shape == (n, h + 2, w + 2)
    assert torch.isinf(fields[:, 0]).all() and torch.isinf(fields[:, -1]).all()
    assert torch.isinf(fields[:, :, 0]).all() and torch.isinf(fields[:, :, -1]).all()
    for i in range(n):
        ref = bfs(h, w, targets[i], blocked[i])
        for (r, c), d in ref.items():
            assert fields[i, r + 1, c + 1].item() == d, (i, r, c)


def test_distance_fields_hand_maze():
    # 3 x 4 maze:
    #   T . # .
    #   # . # .
    #   . . . .
    blocked = torch.tensor([[[0, 0, 1, 0], [1, 0, 1, 0], [0, 0, 0, 0]]], dtype=torch.bool)
    f = distance_fields(torch.tensor([[0, 0]]), blocked)[0, 1:-1, 1:-1]
    assert f.tolist() == [[0, 1, INF, 7], [INF, 2, INF, 6], [4, 3, 4, 5]]


def _reference_a_move(game, i):
    """A's move by the reference rules; for a forager also the target it heads for."""
    env = game.env
    pos = tuple(game.a_pos[i].tolist())
    stag = tuple(game.stag[i].tolist())
    plants = [tuple(p) for p in game.plants[i].tolist()]
    if game.partner_names[game.partner_policy[i]] == "stag":
        return reference_move(env.height, env.width, pos, stag, set(plants)), stag
    target = nearest_plant(pos, plants, env.width)
    return reference_move(env.height, env.width, pos, target, {stag} | (set(plants) - {target})), target


@pytest.mark.parametrize("env", [{}, {"width": 7, "height": 4, "n_plants": 4}])
def test_a_moves_match_reference_on_random_boards(env):
    # Every A move over many random games equals the plain-Python reference. A forager's target
    # is fixed when it is chosen (at reset and after each harvest); moves are compared only while
    # the Manhattan-nearest plant is still that target, so either reading of the rule agrees.
    n = 48
    game = make_game(n, env=dict(env, max_steps=25), autoreset=False)
    game.reset(2024)
    gen = torch.Generator().manual_seed(1)
    fresh = [True] * n
    chosen = [None] * n
    alive = torch.ones(n, dtype=torch.bool)
    checked = 0
    for _ in range(25):
        expected, now_target = [], []
        for i in range(n):
            m, t = _reference_a_move(game, i)
            expected.append(m)
            now_target.append(t)
            if fresh[i]:
                chosen[i] = t
                fresh[i] = False
        plants_before = game.plants.clone()
        move = torch.where(torch.rand(n, generator=gen) < 0.85, STAND, torch.randint(0, 4, (n,), generator=gen))
        _, _, done, info = game.step(move, torch.zeros(n, dtype=torch.long))
        for i in range(n):
            if not alive[i]:
                continue
            if now_target[i] == chosen[i]:
                assert info["partner_move"][i].item() == expected[i], i
                checked += 1
            if not torch.equal(plants_before[i], game.plants[i]):
                fresh[i] = True
        alive &= info["outcome"] == RUNNING
    assert checked > 400
