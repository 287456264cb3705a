"""Playing whole evaluation episodes in a batched engine with any batched player of agent B.

(Not the training rollout, which is :func:`cogmodel.train.loop.collect`.)
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch

from cogmodel.device import on_device
from cogmodel.env.engine import OUTCOMES, StagHunt

# Agent B's player: (the games, their observation) -> (move, gaze) of every game. A player
# with memory of each game also has ``select(idx)``: play calls it when it drops games from the
# batch, with the rows (of the batch the player saw last) that go on.
Player = Callable[[StagHunt, dict], tuple[torch.Tensor, torch.Tensor]]
# Called after every step with (move, gaze, reward, done, info) of the games being played;
# ``info["game"]`` holds each row's index in the batch given to play.
StepHook = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, dict], None]


def play(
    game: StagHunt, player: Player, episodes: int, seed: int, on_step: StepHook | None = None
) -> dict[str, np.ndarray]:
    """Play exactly ``episodes`` episodes; one row each, ordered by (episode index, game).

    The episodes played are the first ``episodes`` by that order: every game plays
    ``ceil(episodes / num_envs)``, the last games one fewer where that would be too many, so
    short episodes are not over-represented (as they would be by taking the first to finish).
    A game that has played its share leaves the batch (:meth:`StagHunt.select`, and the
    player's ``select``), so no surplus episode is stepped; the others go on exactly as in the
    whole batch.

    Returns per-episode arrays: ``return``, ``length`` (steps), ``outcome`` (name),
    ``partner_policy`` (name), ``game``, ``episode``. ``on_step`` sees every step of these
    episodes (see :data:`StepHook`). The player and the hook run in the game's device block
    (cogmodel/device.py); the arrays are CPU copies.
    """
    with on_device(game.device):
        return _play(game, player, episodes, seed, on_step)


def _play(game: StagHunt, player: Player, episodes: int, seed: int, on_step: StepHook | None) -> dict[str, np.ndarray]:
    n = game.num_envs
    quota = math.ceil(episodes / n)
    share = torch.full((n,), quota)
    share[episodes - (quota - 1) * n :] -= 1  # the first episodes by (episode index, game)
    obs = game.reset(seed)
    index = torch.arange(n)  # each row's game in the batch given
    ret = torch.zeros(n, dtype=torch.float64)
    done_count = torch.zeros(n, dtype=torch.long)
    rows: list[dict[str, torch.Tensor]] = []
    while True:
        going = done_count < share
        if not bool(going.all()):  # drop the games that have played their share
            if not bool(going.any()):
                break
            keep = going.nonzero().squeeze(1)
            game, obs, index = game.select(keep), {k: v[keep] for k, v in obs.items()}, index[keep]
            ret, done_count, share = ret[keep], done_count[keep], share[keep]
            if hasattr(player, "select"):
                player.select(keep)
        move, gaze = player(game, obs)
        obs, reward, done, info = game.step(move, gaze)
        if on_step is not None:
            on_step(move, gaze, reward, done, {**info, "game": index})
        ret += reward.double()
        if done.any():
            idx = done.nonzero().squeeze(1)
            rows.append(
                {
                    "return": ret[idx],
                    "length": info["step"][idx],
                    "outcome": info["outcome"][idx],
                    "partner_policy": info["partner_policy"][idx],
                    "game": index[idx],
                    "episode": done_count[idx],
                }
            )
            done_count[idx] += 1
            ret[idx] = 0.0
    cols = {k: torch.cat([r[k] for r in rows]).cpu().numpy() for k in rows[0]}
    order = np.lexsort((cols["game"], cols["episode"]))
    out = {k: v[order] for k, v in cols.items()}
    out["outcome"] = np.asarray(OUTCOMES, dtype=object)[out["outcome"]]
    out["partner_policy"] = np.asarray(game.partner_names, dtype=object)[out["partner_policy"]]
    return out


def summarise(episodes: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean return with its standard error, mean length and the rate of each outcome."""
    r = episodes["return"]
    out = {
        "episodes": int(len(r)),
        "mean_return": float(r.mean()),
        "se_return": float(r.std(ddof=1) / math.sqrt(len(r))) if len(r) > 1 else float("nan"),
        "mean_length": float(episodes["length"].mean()),
    }
    for name in OUTCOMES[1:]:
        out[f"rate_{name}"] = float((episodes["outcome"] == name).mean())
    return out
