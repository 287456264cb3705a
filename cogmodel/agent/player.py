"""A trained network as a batched player of agent B for :func:`cogmodel.episodes.play`."""

from __future__ import annotations

import torch

from cogmodel.agent.model import Agent, Heads, choose
from cogmodel.env.engine import StagHunt


class AgentPlayer:
    """Plays ``agent`` in a game: keeps each game's memory, zeroes it when an episode starts
    (the engine's step counter is 0) and samples from the heads with ``generator``, or takes
    their modes when ``greedy``. ``last`` holds the heads of the latest step."""

    def __init__(self, agent: Agent, greedy: bool, generator: torch.Generator | None = None):
        self.agent, self.greedy, self.generator = agent, greedy, generator
        self.state: tuple[torch.Tensor, torch.Tensor] | None = None
        self.last: Heads | None = None

    @torch.no_grad()
    def __call__(self, game: StagHunt, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        if self.state is None:
            self.state = self.agent.initial_state(game.num_envs)
        tiles = self.agent.observe(game, obs)
        self.last, self.state = self.agent.step(tiles, obs["location"], self.state, game.t == 0,
                                                self.agent.conditions(game))
        actions = choose(self.last, self.generator, self.greedy)
        return actions.move, actions.gaze
