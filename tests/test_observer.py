"""The observer reference policy (the model, section 6): it reads A's policy from A's moves."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cogmodel.env.engine import PLANT, STAG_TOGETHER
from cogmodel.env.paths import DOWN, STAND
from cogmodel.episodes import play, summarise
from cogmodel.references import Observer, reference_player

from conftest import make_game, place1
from test_policies import STAG_ONLY

EVEN = {"partner_mix": {"stag": 0.5, "plant": 0.5}}

# A at (0, 0) steps DOWN to (1, 0) as a hunter (stag at (2, 0)) and as a forager (its plant,
# the one nearest to A, is (2, 2): DOWN and RIGHT tie and DOWN comes first), so that move fits
# both. From (1, 0) the hunter steps DOWN onto the stag, the forager RIGHT round it: A's second
# move tells them apart. B's nearest plant is (1, 4), one step down.
BOARD = dict(a=(0, 0), b=(0, 4), stag=(2, 0), plants=[(2, 2), (1, 4)])


def play_board(name: str, policy: str, env: dict | None = None):
    """B's moves, the final step's info, the step count and B's return on ``BOARD``."""
    game = make_game(1, env=env, autoreset=False)
    game.reset(0)
    place1(game, policy=policy, **BOARD)
    act = reference_player(name)
    moves, total = [], 0.0
    for step in range(1, game.env.max_steps + 1):  # noqa: B007 (the last step is returned)
        move, gaze = act(game, None)
        _, r, done, info = game.step(move, gaze)
        moves.append(move.item())
        total += r.item()
        if done.item():
            break
    return moves, info, step, total


def test_observer_waits_while_a_fits_both_then_catches_the_stag_with_a():
    moves, info, steps, total = play_board("observer", "stag")
    # Two STANDs while A's moves fit both policies; from A's second move (onto the stag) only
    # the hunter fits, and B walks its 6-step way round the plants to the stag A stands on.
    assert moves[:2] == [STAND, STAND] and STAND not in moves[2:]
    assert info["outcome"].item() == STAG_TOGETHER and steps == 8
    assert total == pytest.approx(5.0 - 0.1 * 6 - 0.02 * 8, abs=1e-5)
    # The oracle walks the same 6 moves at once: reading A cost exactly two steps of fixation.
    _, info, steps, oracle_total = play_board("oracle", "stag")
    assert info["outcome"].item() == STAG_TOGETHER and steps == 6
    assert oracle_total - total == pytest.approx(2 * 0.02, abs=1e-5)


def test_observer_waits_then_takes_a_plant_from_a_forager():
    moves, info, steps, total = play_board("observer", "plant")
    assert moves == [STAND, STAND, DOWN]
    assert info["outcome"].item() == PLANT and info["a_pos"].tolist() == [[2, 1]]  # A went round the stag
    assert total == pytest.approx(1.0 - 0.1 - 0.02 * 3, abs=1e-5)


def test_observer_is_told_no_mix_so_a_hunter_only_mix_still_waits():
    # With stag 1.0 the plant policy is still named in the mix: the observer reads A as before.
    moves, info, steps, _ = play_board("observer", "stag", env=STAG_ONLY)
    assert moves[:2] == [STAND, STAND] and info["outcome"].item() == STAG_TOGETHER and steps == 8


def test_every_episode_starts_fresh_after_autoreset():
    # At t == 0 both policies are possible, so the first move of every episode is STAND; stale
    # memory from the last episode would let it move at once. One game, many episodes.
    for num_envs in (1, 3):
        game = make_game(num_envs, env=EVEN)
        first = []

        def on_step(move, gaze, reward, done, info):
            first.append(move[info["step"] == 1])  # noqa: B023 (play calls it before first is rebound)

        out = play(game, reference_player("observer"), 60, seed=2, on_step=on_step)
        first = torch.cat(first)
        assert len(first) >= 60 and (first == STAND).all()
        assert set(out["partner_policy"]) == {"stag", "plant"}
        assert (out["outcome"] != "stag_alone").all() and (out["outcome"] != "time_limit").all()


# the default mix here; the even mix of six and A always hunting with the slow checks (about 3 s each)
@pytest.mark.parametrize(
    "env", [None, pytest.param(EVEN, marks=pytest.mark.slow), pytest.param(STAG_ONLY, marks=pytest.mark.slow)]
)
def test_observer_lies_between_the_blind_policies_and_the_oracle(env):
    # Same seed, so row i of every policy is the same first board (game, episode).
    res = {
        name: play(make_game(50, env=env), reference_player(name), 400, seed=0)
        for name in ("oracle", "observer", "blind_stag", "blind_plant")
    }
    mean = {name: float(r["return"].mean()) for name, r in res.items()}
    assert mean["observer"] <= mean["oracle"]
    assert mean["observer"] > mean["blind_plant"]
    if env is not STAG_ONLY:  # with hunters only blind_stag is the oracle, which the observer cannot beat
        assert mean["observer"] > mean["blind_stag"]
    assert summarise(res["observer"])["rate_stag_alone"] == 0.0
    # Against a hunter it walks the oracle's path after waiting, so it never does better on a
    # board. Against a forager it can: A may harvest and respawn a plant nearer to B meanwhile.
    hunter = res["oracle"]["partner_policy"] == "stag"
    assert np.array_equal(res["observer"]["partner_policy"], res["oracle"]["partner_policy"])
    assert (res["observer"]["return"][hunter] <= res["oracle"]["return"][hunter] + 1e-9).all()


def test_observer_batch_equals_singles():
    batch = play(make_game(6, env=EVEN), reference_player("observer"), 36, seed=4)
    for i in range(6):
        single = play(make_game(1, env=EVEN), reference_player("observer"), 6, seed=4 + i)
        mine = batch["game"] == i
        for key in ("return", "length", "outcome", "partner_policy"):
            assert np.array_equal(batch[key][mine], single[key]), (i, key)


def test_a_move_that_fits_no_policy_sends_it_to_a_plant():
    # After one step A is moved by hand to a cell neither policy predicted (t unchanged, so the
    # observer takes it for A's move): no policy is left and it takes the plant, never hunting.
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, policy="stag", **BOARD)
    observer = Observer()
    assert observer(game).item() == STAND
    game.step(torch.tensor([STAND]), torch.tensor([game.gaze.centre_action]))
    game.place(a_pos=[[3, 3]])
    move = observer(game)
    assert not observer.belief.any()  # no mode of A's mix fits: no belief left
    assert move.item() == DOWN  # to B's nearest plant, (1, 4)


def test_reference_policy_gives_each_run_its_own_observer_memory():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, policy="stag", **BOARD)
    first = reference_player("observer")
    first(game, None)
    game.step(torch.tensor([STAND]), torch.tensor([game.gaze.centre_action]))
    game.place(a_pos=[[3, 3]])
    assert first(game, None)[0].item() == DOWN  # ruled out both policies
    assert reference_player("observer")(game, None)[0].item() == STAND  # starts with both possible
