"""Agent B's network (the model, section 4): glimpse encoder, LSTM memory and four heads.

The network reads only its observation (``StagHunt``'s, with the entries :attr:`Agent.observes`
names). The encoder reads one "tile" per board cell, cut once per observation and reused by
every PPO epoch: the glimpse's patches laid onto the board (:class:`Spatiotopic`), or in the
board-view ablation each cell's one-hot type. The first layer is one ``Linear`` applied to
every tile (a matrix product's backward pass is several times faster than a strided
convolution's on this CPU).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn

from cogmodel.config import AgentConfig, CogConfig, EnvConfig
from cogmodel.env.paths import N_MOVES
from cogmodel.env.sprites import N_TYPES, draw_sprites
from cogmodel.prior import PRIOR_PARAMS, PriorConfig
from cogmodel.vision.gaze import Gaze
from cogmodel.vision.glimpse import patch_origins

State = tuple[torch.Tensor, torch.Tensor]  # LSTM (h, c), each (B, memory)


class Heads(NamedTuple):
    move: torch.Tensor  # (N, 5) logits
    gaze: torch.Tensor  # (N, W*H) logits
    value: torch.Tensor  # (N,)
    intent: torch.Tensor  # (N, len(env.partner_mix)) logits


def _init(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


class Spatiotopic(nn.Module):
    """The glimpse placed on the board: for each cell and scale, the mean colour of the part of
    the cell that scale's patch shows, and the share of the cell it shows (0: out of view).

    B knows where its eye landed (the landing point is its location input), so the glimpse can
    be remapped from retinal to board coordinates by geometry alone; a learned encoder found
    that binding the hardest part of seeing (docs/decisions.md, "The agent and its training"). It has no
    weights: a fixed function of the patches and the gaze (the model, section 3,
    cogmodel/vision/glimpse.py). Patch px i of scale s covers image px
    [k (o + i), k (o + i + 1)) with k = scale_factor**s and o the patch's origin.
    """

    def __init__(self, env: EnvConfig, cog: CogConfig):
        super().__init__()
        self.height, self.width, self.cell_px = env.height, env.width, env.cell_px
        self.scales, self.patch_px = cog.n_scales, cog.patch_px
        h_px, w_px = env.image_px
        self.register_buffer("half_px", torch.tensor([w_px / 2, h_px / 2]), persistent=False)
        self.register_buffer("block", torch.tensor([cog.block_px(i) for i in range(cog.n_scales)]), persistent=False)
        self.register_buffer("px", torch.arange(cog.patch_px, dtype=torch.float32), persistent=False)
        # The cell types' mean colours differ by about 0.06 around 0.8 (cogmodel/env/sprites.py):
        # standardised over the types, a type's code differs by about 1, as a one-hot's does.
        colours = draw_sprites(env.cell_px)[1:].mean((2, 3))  # (types, RGB), the outside left out
        self.register_buffer("colour_mean", colours.mean(0), persistent=False)
        self.register_buffer("colour_sd", colours.std(0), persistent=False)

    def shares(self, origin: torch.Tensor, cells: int) -> torch.Tensor:
        """(N, S, cells, patch_px): along one axis, the share of each cell's side (image px) that
        each patch px covers, from the patches' origins (N, S) in level px."""
        block = self.block.float()[None, :, None]
        start = (origin.float()[..., None] + self.px) * block  # (N, S, p) image px
        edge = torch.arange(cells + 1, device=origin.device, dtype=torch.float32) * self.cell_px
        lo = torch.maximum(start[:, :, None, :], edge[:-1, None])
        hi = torch.minimum((start + block)[:, :, None, :], edge[1:, None])
        return (hi - lo).clamp(min=0.0) / self.cell_px

    def forward(self, glimpse: torch.Tensor, location: torch.Tensor) -> torch.Tensor:
        """(N, S * 3, p, p) glimpse at gaze ``location`` (N, 2) -> (N, H * W, S * 4): per cell,
        row-major, each scale's (R, G, B, share seen)."""
        n, s = glimpse.shape[0], self.scales
        origin = patch_origins(location, self.half_px, self.block, self.patch_px)  # (N, S, 2) x, y
        wx = self.shares(origin[..., 0], self.width)  # (N, S, W, p)
        wy = self.shares(origin[..., 1], self.height)  # (N, S, H, p)
        seen = wy.sum(-1)[..., :, None] * wx.sum(-1)[..., None, :]  # (N, S, H, W)
        # Where a cell is only partly in view, its colour is the mean over the part seen.
        p = self.patch_px
        # Two batched matrix products, one per axis: (N S, 3 p, p) (p, W), then (H, p) (p, W).
        across = torch.bmm(glimpse.reshape(n * s, 3 * p, p), wx.reshape(n * s, -1, p).transpose(1, 2))
        total = torch.matmul(wy.reshape(n * s, 1, -1, p), across.view(n * s, 3, p, -1)).view(n, s, 3, -1)
        colour = (total / seen.view(n, s, 1, -1).clamp(min=1e-6) - self.colour_mean[:, None]) / self.colour_sd[:, None]
        colour = colour * (seen.view(n, s, 1, -1) > 0)  # out of view: 0, the types' mean colour
        cells = torch.cat([colour, seen.view(n, s, 1, -1)], dim=2)  # (N, S, 4, H W)
        return cells.permute(0, 3, 1, 2).reshape(n, self.height * self.width, s * 4)


def tile_shape(env: EnvConfig, cog: CogConfig, agent: AgentConfig) -> tuple[int, int]:
    """(tiles, values per tile) of one observation's encoder input: the board's cells, each its
    one-hot type (view board) or its colour and visibility per scale (view glimpse)."""
    if agent.view == "board":
        return env.n_cells, N_TYPES
    return env.n_cells, cog.n_scales * 4


class Agent(nn.Module):
    """Observation (glimpse pyramid, location) -> LSTM -> move, gaze, value and intent heads.

    Orthogonal initialisation (paper, appendix A): gain sqrt(2) in the encoder (ReLU layers), 1
    in the LSTM, 0.01 on the move and gaze heads, 1 on the value head, biases 0. The intent
    head gets 0.01 as well, so it starts near the uniform prediction.

    An amortized agent (``agent.conditioned``) is also told the parameters its game drew this
    episode (the observation's ``params``): each parameter its ``prior`` tells (those it varies,
    and fixed ones given a scale: a fine-tuned agent's, conf/prior/at_point.yaml), mapped
    linearly (log-uniform ones in log) from the prior's [low, high] to [-1, 1], enters the
    combined code through its own linear layer beside the glimpse's and the location's
    (:meth:`conditions`). With ``agent.told`` they also reach the heads, through a linear layer
    (orthogonal, gain 1) added to the memory's normalised output.

    Two ablations (``agent.view``, ``agent.gaze``): with ``view="board"`` the encoder's tiles
    are the board's cells, each its one-hot cell type (the observation's ``board``), in place
    of the glimpse's (nothing is hidden from B); with ``gaze="centre"`` the gaze head is
    replaced by a choice that is always the cell nearest the image centre (B never moves its
    eyes, and the gaze adds nothing to the action's log-probability or entropy).
    """

    def __init__(self, env: EnvConfig, cog: CogConfig, agent: AgentConfig, prior: PriorConfig | None = None):
        super().__init__()
        relu = math.sqrt(2.0)
        self.remap = Spatiotopic(env, cog) if agent.view == "glimpse" else None
        n_tiles, tile_values = tile_shape(env, cog, agent)
        self.tile_shape = (n_tiles, tile_values)  # of one observation's encoder input, :meth:`observe`
        self.conv = _init(nn.Linear(tile_values, agent.channels), relu)
        self.glimpse = _init(nn.Linear(n_tiles * agent.channels, agent.hidden), relu)
        self.location = _init(nn.Linear(2, agent.hidden), relu)
        self.condition = None
        if agent.conditioned:  # parse_run has checked that the prior tells something
            scale = prior.told_scale()
            told = [PRIOR_PARAMS.index(n) for n in scale]
            low = torch.tensor([lo for _, lo, _ in scale.values()], dtype=torch.float64)
            high = torch.tensor([hi for _, _, hi in scale.values()], dtype=torch.float64)
            log = torch.tensor([dist == "log_uniform" for dist, _, _ in scale.values()])
            self.register_buffer("told", torch.tensor(told), persistent=False)
            self.register_buffer("told_log", log, persistent=False)
            self.register_buffer("told_low", torch.where(log, low.log(), low), persistent=False)
            self.register_buffer("told_span", torch.where(log, high.log(), high) - self.told_low, persistent=False)
            self.condition = _init(nn.Linear(len(told), agent.hidden), relu)
        # agent.told: the told values also reach the heads directly, added to the memory's
        # normalised output, so a policy can switch with them without the LSTM carrying them.
        self.condition_heads = _init(nn.Linear(len(told), agent.memory), 1.0) if agent.told else None
        # The observation entries beyond glimpse and location that this network reads
        # (cogmodel/env/engine.py's EXTRA_OBS): its engine is built to produce them.
        self.observes = (("board",) if agent.view == "board" else ()) + (("params",) if agent.conditioned else ())
        self.lstm = nn.LSTM(agent.hidden, agent.memory)
        for name, param in self.lstm.named_parameters():
            if "weight" in name:
                nn.init.orthogonal_(param, 1.0)
            else:
                nn.init.zeros_(param)
        self.move = _init(nn.Linear(agent.memory, N_MOVES), 0.01)
        self.gaze = _init(nn.Linear(agent.memory, env.n_cells), 0.01)
        self.value = _init(nn.Linear(agent.memory, 1), 1.0)
        self.intent = _init(nn.Linear(agent.memory, len(env.partner_mix)), 0.01)
        self.memory = agent.memory
        # The LSTM's output is small at the start (about 0.04 s.d.), and the heads' weights are
        # too (gain 0.01), so each one's gradient is the other's size and learning sits on that
        # plateau; normalised, the heads read unit-scale features (docs/decisions.md).
        self.memory_norm = nn.LayerNorm(agent.memory) if agent.memory_norm else nn.Identity()
        # With the gaze pinned, its logits put all mass on the centre cell (log-probability 0).
        pinned = None
        if agent.gaze == "centre":
            pinned = torch.full((env.n_cells,), -1e9)
            pinned[Gaze(env, cog).centre_action] = 0.0
        self.register_buffer("pinned_gaze", pinned, persistent=False)

    def _entry(self, obs: dict[str, torch.Tensor], name: str) -> torch.Tensor:
        if name not in obs:
            raise KeyError(
                f"this network reads the observation entry {name!r}, which its engine does not make: "
                f"build the engine with StagHunt(..., observe=agent.observes) = {self.observes}"
            )
        return obs[name]

    def tiles(self, glimpse: torch.Tensor, location: torch.Tensor) -> torch.Tensor:
        """The encoder's input tiles (N, cells, n_scales * 4) of a (N, C, p, p) glimpse at gaze
        ``location`` (N, 2): its patches laid onto the board's cells (:class:`Spatiotopic`)."""
        if self.remap is None:
            raise ValueError("a board-view network (agent.view=board) reads no glimpse: see Agent.observe")
        return self.remap(glimpse, location)

    def observe(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """The encoder's input tiles (B, cells, values) of an observation ``obs``: the glimpse's
        (:meth:`tiles`), or with ``agent.view="board"`` the one-hot types of its ``board``."""
        if self.remap is None:
            return nn.functional.one_hot(self._entry(obs, "board").flatten(1), N_TYPES).float()
        return self.tiles(obs["glimpse"], obs["location"])

    def conditions(self, obs: dict[str, torch.Tensor]) -> torch.Tensor | None:
        """(B, told) float32: the parameters of the observed games' current episodes (``obs``'s
        ``params``), each in [-1, 1] over the prior's range; None for an agent that is not told them."""
        if self.condition is None:
            return None
        value = self._entry(obs, "params")[:, self.told]  # float64, each parameter in its own unit
        value = torch.where(self.told_log, value.clamp(min=1e-300).log(), value)
        return (2.0 * (value - self.told_low) / self.told_span - 1.0).float()

    def encode(
        self, tiles: torch.Tensor, location: torch.Tensor, condition: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(N, tiles, values), (N, 2) gaze location in image coordinates and, for an amortized
        agent, (N, told) :meth:`conditions` -> (N, hidden)."""
        x = torch.relu(self.conv(tiles)).flatten(1)
        code = self.glimpse(x) + self.location(location)
        return torch.relu(code if self.condition is None else code + self.condition(condition))

    def heads(self, h: torch.Tensor, condition: torch.Tensor | None = None) -> Heads:
        """The heads from LSTM outputs ``h`` (N, memory), and with ``agent.told`` the told
        values ``condition`` (N, told) of :meth:`conditions`."""
        h = self.memory_norm(h)
        if self.condition_heads is not None:
            h = h + self.condition_heads(condition)
        gaze = self.gaze(h) if self.pinned_gaze is None else self.pinned_gaze.expand(h.shape[0], -1)
        return Heads(self.move(h), gaze, self.value(h).squeeze(-1), self.intent(h))

    def initial_state(self, n: int) -> State:
        """The memory (n, memory) x 2 an episode starts from: zeros, on the network's device."""
        device = self.move.weight.device
        return torch.zeros(n, self.memory, device=device), torch.zeros(n, self.memory, device=device)

    def step(
        self,
        tiles: torch.Tensor,
        location: torch.Tensor,
        state: State,
        first: torch.Tensor,
        condition: torch.Tensor | None = None,
    ) -> tuple[Heads, State]:
        """One time step for B games. ``first`` (B,) bool marks observations that start an
        episode: their memory is reset to :meth:`initial_state` before the step. ``condition``:
        see :meth:`encode`."""
        keep = (~first).to(state[0].dtype)[:, None]
        h0, c0 = state[0] * keep, state[1] * keep
        out, (h, c) = self.lstm(self.encode(tiles, location, condition)[None], (h0[None], c0[None]))
        return self.heads(out[0], condition), (h[0], c[0])

    def unroll(
        self,
        tiles: torch.Tensor,
        location: torch.Tensor,
        batch_sizes: torch.Tensor,
        state: State,
        condition: torch.Tensor | None = None,
    ) -> Heads:
        """Whole sequences in one LSTM call: the inputs are the steps of K sequences packed
        time-major (see cogmodel/train/segments.py), ``batch_sizes`` (L,) how many sequences are
        still running at each time step, ``state`` the (K, memory) memory each starts from.
        Returns the heads of every step in the same packed order (``condition``: :meth:`encode`)."""
        # Laid out padded (L, K, hidden), time-major: a sequence's padding comes after its last
        # step, so it never reaches an output read back. On this CPU the padded LSTM's forward
        # and backward take about 0.8 of the packed one's (docs/decisions.md, "Throughput").
        L, K = len(batch_sizes), len(state[0])
        # Row-major over (L, K) the running steps are in packed order (each row a prefix).
        at = (torch.arange(K, device=batch_sizes.device)[None] < batch_sizes[:, None]).view(-1).nonzero().squeeze(1)
        x = self.encode(tiles, location, condition)
        padded = x.new_zeros(L * K, x.shape[1]).index_copy(0, at, x)  # index ops: cheap backward
        out, _ = self.lstm(padded.view(L, K, -1), (state[0][None], state[1][None]))
        return self.heads(out.reshape(L * K, -1).index_select(0, at), condition)


class Actions(NamedTuple):
    move: torch.Tensor  # (N,) long
    gaze: torch.Tensor  # (N,) long
    log_prob: torch.Tensor  # (N,) summed over the two


def _log_prob_entropy(logits: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    logp = torch.log_softmax(logits, -1)
    return logp.gather(1, action[:, None]).squeeze(1), -(logp.exp() * logp).sum(-1)


def _log_prob(logits: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    return torch.log_softmax(logits, -1).gather(1, action[:, None]).squeeze(1)


def log_prob_and_entropy(heads: Heads, move: torch.Tensor, gaze: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Log-probability (N,) of (move, gaze) under the two independent categoricals, summed over
    the pair, and the entropy (N, 2) of each: move, then gaze (the loss weighs them apart)."""
    lp_m, ent_m = _log_prob_entropy(heads.move, move)
    lp_g, ent_g = _log_prob_entropy(heads.gaze, gaze)
    return lp_m + lp_g, torch.stack([ent_m, ent_g], dim=1)


def choose(heads: Heads, generator: torch.Generator | None, greedy: bool = False) -> Actions:
    """Sample (move, gaze) from the heads with ``generator`` (or take each head's mode)."""
    if greedy:
        move, gaze = heads.move.argmax(-1), heads.gaze.argmax(-1)
    else:
        move = torch.multinomial(torch.softmax(heads.move, -1), 1, generator=generator).squeeze(1)
        gaze = torch.multinomial(torch.softmax(heads.gaze, -1), 1, generator=generator).squeeze(1)
    # No entropy here: the rollout never reads it, and PPO's update computes its own.
    return Actions(move, gaze, _log_prob(heads.move, move) + _log_prob(heads.gaze, gaze))
