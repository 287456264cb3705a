"""A trained agent's evaluation episodes as tidy tables: one row per step, one per episode.

Positions are the board after the step (what the step's glimpse shows); gaze is where the
eye landed in that step. Distances are in degrees from the gaze point to the centre of the
object's cell. "Looking at" an object means the gaze point lies in its cell.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch

from cogmodel.agent.model import Agent
from cogmodel.agent.player import AgentPlayer
from cogmodel.config import RunConfig
from cogmodel.env.engine import OUTCOMES, StagHunt
from cogmodel.env.partner import mix_probs
from cogmodel.env.paths import cell_index, nearest
from cogmodel.episodes import play
from cogmodel.prior import PRIOR_PARAMS

# What the gaze is measured against, in column names dist_<object>_deg and on_<object>; the
# plant is the one nearest to B (Manhattan, ties row-major).
OBJECTS = ("stag", "plant", "a", "b")


class StepRecorder:
    """An ``on_step`` hook for :func:`cogmodel.episodes.play` that keeps every step's record,
    with the intent head's probabilities from ``policy.last`` (the heads that chose the step);
    without a policy (a person's play, cogmodel/play/) the rows have no intent columns.

    Every row, an agent's or a person's, also holds the ideal observer's posterior over A's
    policy (``ideal_p_<policy>`` for each policy of ``game.partner_names``, and its entropy
    ``ideal_entropy``, nats): the observer knows A's mix (a prior's game: its ``p_stag``, as
    :func:`cogmodel.env.partner.mix_probs` gives it) and sees every board and A's every move of
    the episode, but none of A's own random draws. The row of step t holds the posterior after
    A's move of step t. It is exact: a forward filter over the modes of A's policies
    (cogmodel/env/partner.py's :class:`~cogmodel.env.partner.PartnerMix`), each mode's
    likelihood of A's move being its probability on the board before it (1 or 0 for a
    deterministic mode: then the posterior is the prior times the indicator that each policy
    would have made each of A's moves so far, renormalised), then the policies' mode transitions
    (the switcher's hazard) to the next move. Where no mode of positive belief made A's moves
    (impossible with A's policies as they are: A follows one of them), no posterior exists: the
    row and the rest of its episode hold NaN.
    """

    def __init__(self, game: StagHunt, policy: AgentPlayer | None = None):
        self.game, self.policy = game, policy
        self.chunks: list[dict[str, np.ndarray]] = []
        # Each game's gaze action before its next step: a repeat holds fixation (no saccade).
        # play() resets the games first, so every game starts at the first fixation.
        self.prev = torch.full((game.num_envs,), game.gaze.first_action)
        # Each game's running posterior over A's policy, set to the prior at each episode's
        # first step (after an autoreset the game's next row is one).
        # Over the modes of A's policies (``game.partners``): a hidden target, a switch not yet seen.
        self.belief = torch.zeros(game.num_envs, game.partners.n_modes, dtype=torch.float64)
        self.mix = torch.tensor([p for _, p in game.env.partner_mix], dtype=torch.float64)

    def prior(self, params: torch.Tensor) -> torch.Tensor:
        """(n, K) the prior over A's policy of games played at ``params`` (n, n_params): the
        mix of ``env.partner_mix``, or in an engine with a prior each game's ``p_stag``."""
        if self.game.prior is None:
            return self.mix.expand(len(params), -1)
        return mix_probs(self.game.partner_names, params[:, PRIOR_PARAMS.index("p_stag")])

    def ideal_observer(self, index: torch.Tensor, info: dict) -> torch.Tensor:
        """(n, K) the posterior over A's policy of games ``index`` after this step's move of A."""
        first = info["step"] == 1
        partners = self.game.partners
        self.belief[index[first]] = partners.prior(self.prior(info["params"][first]))
        # Each mode's probability of A's move on the board before it (cogmodel/env/partner.py): for
        # a deterministic mode 1 where it makes that move, else 0.
        probs = info["partner_probs"]  # (n, M, 5)
        likelihood = probs.gather(2, info["partner_move"][:, None, None].expand(-1, probs.shape[1], 1)).squeeze(2)
        posterior, policies = partners.observe(self.belief[index], likelihood)  # NaN stays for the episode
        self.belief[index] = partners.predict(posterior)  # to A's next move: a switcher may switch
        return policies

    def cell_deg(self, pos: torch.Tensor) -> torch.Tensor:
        """(n, 2) degrees (x right, y down from the image centre) of the centres of cells ``pos`` (n, 2)."""
        gaze = self.game.gaze
        return gaze.to_deg(gaze.cell_xy[cell_index(pos, self.game.env.width)])

    def __call__(self, move, gaze, reward, done, info) -> None:
        game = self.game
        env = game.env
        plants = info["plants"]
        index = info["game"]  # play() drops games that have played their share: rows are these games
        near = plants[torch.arange(len(index)), nearest(info["b_pos"], plants, env.width)]
        at = dict(zip(OBJECTS, (info["stag"], near, info["a_pos"], info["b_pos"])))
        gaze_deg = info["gaze_deg"]
        offset = {name: gaze_deg - self.cell_deg(pos) for name, pos in at.items()}  # (B, 2) deg
        half_cell = torch.tensor([env.cell_px, env.cell_px]) / env.px_per_deg / 2
        moved = gaze != self.prev[index]
        # After an autoreset, the new episode's first fixation (what the engine's prev_gaze holds).
        self.prev[index] = torch.where(done, game.gaze.first_action, gaze)
        chunk = {
            "game": index,
            "episode": info["episode_index"],
            "step": info["step"] - 1,
            "partner_policy": info["partner_policy"],
            "a_row": info["a_pos"][:, 0],
            "a_col": info["a_pos"][:, 1],
            "b_row": info["b_pos"][:, 0],
            "b_col": info["b_pos"][:, 1],
            "stag_row": info["stag"][:, 0],
            "stag_col": info["stag"][:, 1],
            **{
                f"plant{j}_{axis}": plants[:, j, k]
                for j in range(env.n_plants)
                for k, axis in enumerate(("row", "col"))
            },
            "gaze_action": gaze,
            "gaze_aim_x_deg": info["gaze_aim_deg"][:, 0],
            "gaze_aim_y_deg": info["gaze_aim_deg"][:, 1],
            "gaze_x_deg": gaze_deg[:, 0],
            "gaze_y_deg": gaze_deg[:, 1],
            "saccade": moved,
            "saccade_amplitude_deg": info["saccade_amplitude_deg"],
            "saccade_ms": info["saccade_ms"],
            **{f"dist_{name}_deg": torch.linalg.vector_norm(d, dim=1) for name, d in offset.items()},
            **{f"on_{name}": (d.abs() <= half_cell).all(1) for name, d in offset.items()},
            "on_any_plant": torch.stack(
                [((gaze_deg - self.cell_deg(plants[:, j])).abs() <= half_cell).all(1) for j in range(env.n_plants)]
            ).any(0),
            "move": move,
            "reward": reward,
            "outcome": info["outcome"],
        }
        ideal = self.ideal_observer(index, info)
        chunk.update({f"ideal_p_{name}": ideal[:, i] for i, name in enumerate(game.partner_names)})
        chunk["ideal_entropy"] = 0.0 - torch.xlogy(ideal, ideal).sum(-1)  # 0 log 0 = 0; no -0.0
        if self.policy is not None:
            intent = torch.softmax(self.policy.last.intent, -1)
            chunk.update({f"intent_p_{name}": intent[:, i] for i, name in enumerate(game.partner_names)})
            chunk["intent_entropy"] = -(intent * torch.log(intent.clamp_min(1e-12))).sum(-1)
        self.chunks.append({k: v.cpu().numpy().copy() for k, v in chunk.items()})

    def frame(self) -> pd.DataFrame:
        steps = pd.DataFrame({k: np.concatenate([c[k] for c in self.chunks]) for k in self.chunks[0]})
        steps["partner_policy"] = np.asarray(self.game.partner_names, dtype=object)[steps.partner_policy]
        steps["outcome"] = np.asarray(OUTCOMES, dtype=object)[steps.outcome]
        return steps


def evaluation_tables(
    agent: Agent, run: RunConfig, episodes: int, seed: int, num_envs: int, greedy: bool = False
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Play ``episodes`` episodes of ``agent`` at ``run``'s game and eyes, ``num_envs`` games at
    a time seeded ``seed + i`` (sampling seeded ``seed`` too, or greedy), and return (steps, episodes).

    The episode table adds to :func:`cogmodel.episodes.play`'s columns the number of saccades
    and, for each object, the fixation time (ms) spent with the gaze on it (``look_ms_stag``,
    ``look_ms_plant`` (any plant), ``look_ms_a``, ``look_ms_b``).
    """
    device = agent.move.weight.device  # the games play where the network is
    game = StagHunt(run.env, run.cog, min(num_envs, episodes), final_obs=False, observe=agent.observes, device=device)
    policy = AgentPlayer(agent, greedy=greedy, generator=torch.Generator(device).manual_seed(seed))
    recorder = StepRecorder(game, policy)
    played = pd.DataFrame(play(game, policy, episodes, seed, on_step=recorder))
    steps = recorder.frame()  # play() plays no episode beyond those it returns
    table = played.merge(looks_per_episode(steps, run.cog.fixation_ms), on=["game", "episode"])
    order = ["game", "episode", "step"]
    return steps.sort_values(order, ignore_index=True), table


def looks_per_episode(steps: pd.DataFrame, fixation_ms: float) -> pd.DataFrame:
    """Per (game, episode) of per-step records: the number of saccades and the fixation time
    (ms, ``fixation_ms`` a step) spent with the gaze on each object (``look_ms_<object>``)."""
    per_episode = steps.groupby(["game", "episode"]).agg(
        saccades=("saccade", "sum"),
        look_ms_stag=("on_stag", "sum"),
        look_ms_plant=("on_any_plant", "sum"),
        look_ms_a=("on_a", "sum"),
        look_ms_b=("on_b", "sum"),
    )
    looks = [c for c in per_episode.columns if c.startswith("look_ms_")]
    per_episode[looks] = per_episode[looks] * fixation_ms
    return per_episode.reset_index()
