"""Playing whole evaluation episodes in a batched engine with any batched player of agent B.

(Not the training rollout, which is :func:`cogmodel.train.loop.collect`.)
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch

from cogmodel.env.engine import OUTCOMES, StagHunt

# Agent B's player: (the games, their observation) -> (move, gaze) of every game.
Player = Callable[[StagHunt, dict], tuple[torch.Tensor, torch.Tensor]]
# Called after every step with (move, gaze, reward, done, info) of all games, for per-step records.
StepHook = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, dict], None]


def play(game: StagHunt, player: Player, episodes: int, seed: int,
         on_step: StepHook | None = None) -> dict[str, np.ndarray]:
    """Play exactly ``episodes`` episodes; one row each, ordered by (episode index, game).

    Every game plays the same number of episodes and the first ``episodes`` by that order are
    kept, so short episodes are not over-represented (as they would be by taking the first to
    finish). Returns per-episode arrays: ``return``, ``length`` (steps), ``outcome`` (name),
    ``partner_policy`` (name), ``game``, ``episode``. ``on_step`` sees every step of every
    game, the steps of episodes beyond the quota included; the caller keeps the episodes
    returned here by (game, episode).
    """
    n = game.num_envs
    quota = math.ceil(episodes / n)
    obs = game.reset(seed)
    ret = torch.zeros(n, dtype=torch.float64)
    done_count = torch.zeros(n, dtype=torch.long)
    rows: list[dict[str, torch.Tensor]] = []
    while bool((done_count < quota).any()):
        move, gaze = player(game, obs)
        obs, reward, done, info = game.step(move, gaze)
        if on_step is not None:
            on_step(move, gaze, reward, done, info)
        ret += reward.double()
        if done.any():
            idx = done.nonzero().squeeze(1)
            keep = idx[done_count[idx] < quota]
            rows.append({"return": ret[keep], "length": info["step"][keep], "outcome": info["outcome"][keep],
                         "partner_policy": info["partner_policy"][keep], "game": keep, "episode": done_count[keep]})
            done_count[idx] += 1
            ret[idx] = 0.0
    cols = {k: torch.cat([r[k] for r in rows]).numpy() for k in rows[0]}
    order = np.lexsort((cols["game"], cols["episode"]))[:episodes]
    out = {k: v[order] for k, v in cols.items()}
    out["outcome"] = np.asarray(OUTCOMES, dtype=object)[out["outcome"]]
    out["partner_policy"] = np.asarray(game.partner_names, dtype=object)[out["partner_policy"]]
    return out


def summarise(episodes: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean return with its standard error, mean length and the rate of each outcome."""
    r = episodes["return"]
    out = {"episodes": int(len(r)), "mean_return": float(r.mean()),
           "se_return": float(r.std(ddof=1) / math.sqrt(len(r))) if len(r) > 1 else float("nan"),
           "mean_length": float(episodes["length"].mean())}
    for name in OUTCOMES[1:]:
        out[f"rate_{name}"] = float((episodes["outcome"] == name).mean())
    return out
