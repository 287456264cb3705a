"""play() drops the games that have played their share from the batch: the episodes it returns,
and the steps its hook sees, are bit for bit those of the plain loop that steps every game until
the slowest is done (play() before it dropped games)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch

from cogmodel.agent.model import Agent
from cogmodel.agent.player import AgentPlayer
from cogmodel.config import AgentConfig
from cogmodel.env.engine import OUTCOMES
from cogmodel.episodes import play
from cogmodel.prior import PriorConfig
from cogmodel.references import reference_player

from conftest import make_game
from test_prior import DEFAULT_PRIOR, engine

COLUMNS = ("return", "length", "outcome", "partner_policy", "game", "episode")
STEP = ("game", "episode", "step", "move", "gaze", "reward")


def plain_play(game, player, episodes: int, seed: int) -> tuple[dict[str, np.ndarray], pd.DataFrame]:
    """The reference: every game is stepped until the slowest has played ceil(episodes / n)
    episodes, and the first ``episodes`` by (episode index, game) are kept. Returns them and
    every step of every game."""
    n = game.num_envs
    quota = math.ceil(episodes / n)
    obs = game.reset(seed)
    ret = torch.zeros(n, dtype=torch.float64)
    count = torch.zeros(n, dtype=torch.long)
    rows, steps = [], []
    while bool((count < quota).any()):
        move, gaze = player(game, obs)
        obs, reward, done, info = game.step(move, gaze)
        steps.append(
            pd.DataFrame(dict(zip(STEP, (game.rows, info["episode_index"], info["step"], move, gaze, reward))))
        )
        ret += reward.double()
        for j in done.nonzero().squeeze(1).tolist():
            rows.append(
                (
                    ret[j].item(),
                    info["step"][j].item(),
                    OUTCOMES[info["outcome"][j]],
                    game.partner_names[info["partner_policy"][j]],
                    j,
                    count[j].item(),
                )
            )
            count[j] += 1
            ret[j] = 0.0
    rows.sort(key=lambda r: (r[5], r[4]))
    kept = rows[:episodes]
    return {k: np.array([r[i] for r in kept]) for i, k in enumerate(COLUMNS)}, pd.concat(steps, ignore_index=True)


def recorded_play(game, player, episodes: int, seed: int) -> tuple[dict[str, np.ndarray], pd.DataFrame]:
    """play() with an on_step hook that keeps the same step columns as :func:`plain_play`."""
    steps = []

    def on_step(move, gaze, reward, done, info):
        steps.append(
            pd.DataFrame(dict(zip(STEP, (info["game"], info["episode_index"], info["step"], move, gaze, reward))))
        )

    return play(game, player, episodes, seed, on_step=on_step), pd.concat(steps, ignore_index=True)


def assert_same(new, reference):
    """The episodes of play() and of the plain loop, and the steps of the episodes kept."""
    (out, steps), (ref, ref_steps) = new, reference
    for key in COLUMNS:
        assert np.array_equal(out[key], ref[key]), key
    kept = pd.DataFrame({"game": ref["game"], "episode": ref["episode"]})
    order = ["game", "episode", "step"]
    ref_steps = ref_steps.merge(kept, on=["game", "episode"]).sort_values(order, ignore_index=True)
    pd.testing.assert_frame_equal(steps.sort_values(order, ignore_index=True), ref_steps)


def _agent(game, conditioned: bool = False) -> Agent:
    torch.manual_seed(3)
    widths = {
        "channels": 8,
        "hidden": 32,
        "memory": 16,
        "view": "glimpse",
        "gaze": "learned",
        "memory_norm": True,
        "conditioned": conditioned,
        "told": False,
    }
    prior = PriorConfig.from_cfg(DEFAULT_PRIOR, game.env, game.cog) if conditioned else None
    return Agent(game.env, game.cog, AgentConfig.from_cfg(widths), prior)


@pytest.mark.parametrize("greedy, conditioned", [(True, False), (False, False), (False, True)])
def test_agent_episodes_and_steps_are_the_plain_loops(greedy, conditioned):
    # 29 episodes of 8 games: 5 games play 4, 3 play 3; games leave the batch one by one. An
    # amortized agent reads each game's parameters, which must follow the games kept.
    agent = _agent(make_game(8), conditioned)
    game = make_game(8, observe=agent.observes)  # the entries the network reads: the parameters, when told

    def player():
        return AgentPlayer(agent, greedy=greedy, generator=torch.Generator().manual_seed(7))

    new = recorded_play(make_game(8, observe=agent.observes), player(), 29, seed=11)
    assert_same(new, plain_play(game, player(), 29, seed=11))
    assert len(new[0]["return"]) == 29 and sorted(np.bincount(new[0]["game"])) == [3, 3, 3, 4, 4, 4, 4, 4]


@pytest.mark.parametrize("name", ["observer", "blind_stag"])
def test_reference_episodes_and_steps_are_the_plain_loops(name):
    # The observer remembers A's moves per game: its memory must follow the games dropped.
    assert_same(
        recorded_play(make_game(16), reference_player(name), 70, seed=2),
        plain_play(make_game(16), reference_player(name), 70, seed=2),
    )


def test_fewer_episodes_than_games_plays_the_first_games_once():
    new = recorded_play(make_game(8), reference_player("observer"), 5, seed=4)
    assert_same(new, plain_play(make_game(8), reference_player("observer"), 5, seed=4))
    assert list(new[0]["game"]) == [0, 1, 2, 3, 4]


def test_selected_games_go_on_as_in_the_whole_batch_with_per_game_blur():
    # With a prior drawing rho_smear each game has its own blur matrices, carried by select.
    whole = engine(6, DEFAULT_PRIOR)
    whole.reset(5)
    gen = torch.Generator().manual_seed(0)
    keep = torch.tensor([1, 4, 5])
    part = None
    for t in range(40):
        move, gaze = torch.randint(0, 5, (6,), generator=gen), torch.randint(0, whole.env.n_cells, (6,), generator=gen)
        if t == 10:
            part = whole.select(keep)
        if part is not None:
            sub = part.step(move[keep], gaze[keep])
        full = whole.step(move, gaze)
        if part is not None:
            (obs, reward, done, info), (s_obs, s_reward, s_done, s_info) = full, sub
            for key in obs:
                assert torch.equal(s_obs[key], obs[key][keep]), key
            assert torch.equal(s_reward, reward[keep]) and torch.equal(s_done, done[keep])
            for key in ("outcome", "step", "gaze_xy", "gaze_cost", "episode_index"):
                assert torch.equal(s_info[key], info[key][keep]), key
    assert part.state_dict()["params"].equal(whole.state_dict()["params"][keep])
    assert whole.num_envs == 6 and part.num_envs == 3
