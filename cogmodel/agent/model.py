"""Agent B's network (SPEC section 4): glimpse encoder, LSTM memory and four heads.

The encoder reads "tiles", cut once per observation and reused by every PPO epoch: by default
(``agent.frame="spatiotopic"``) one per board cell, the glimpse's patches laid onto the board
(:class:`Spatiotopic`); with ``agent.frame="retinotopic"`` the glimpse's own k x k tiles, so
that a convolution with kernel = stride = ``agent.kernel_px`` is one ``Linear`` on each (a
matrix product's backward pass is several times faster than a strided convolution's on this
CPU). Either way the first layer is one ``Linear`` applied to every tile.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn

from cogmodel import rundir
from cogmodel.config import PRIOR_PARAMS, AgentConfig, CogConfig, ConfigError, EnvConfig, PriorConfig, RunConfig, parse_run
from cogmodel.env.engine import StagHunt
from cogmodel.env.paths import N_MOVES
from cogmodel.env.sprites import N_TYPES, draw_sprites
from cogmodel.vision.gaze import Gaze
from cogmodel.vision.glimpse import patch_origins

State = tuple[torch.Tensor, torch.Tensor]  # LSTM (h, c), each (B, memory)


class Heads(NamedTuple):
    move: torch.Tensor  # (N, 5) logits
    gaze: torch.Tensor  # (N, W*H) logits
    value: torch.Tensor  # (N,)
    intent: torch.Tensor  # (N, len(env.partner_mix)) logits


def tiles(glimpse: torch.Tensor, k: int) -> torch.Tensor:
    """(N, C, p, p) glimpse -> (N, (p/k)**2, C*k*k): its k x k tiles, row-major, each flattened
    in the (channel, row, col) order of a convolution kernel."""
    n, c, h, w = glimpse.shape
    x = glimpse.reshape(n, c, h // k, k, w // k, k).permute(0, 2, 4, 1, 3, 5)
    return x.reshape(n, (h // k) * (w // k), c * k * k)


def _init(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


class Spatiotopic(nn.Module):
    """The glimpse placed on the board: for each cell and scale, the mean colour of the part of
    the cell that scale's patch shows, and the share of the cell it shows (0: out of view).

    B knows where its eye landed (the landing point is its location input), so the glimpse can
    be remapped from retinal to board coordinates by geometry alone; a learned encoder found
    that binding the hardest part of seeing (docs/decisions.md, "Learning"). It has no
    weights: a fixed function of the patches and the gaze (SPEC section 3,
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
    one-hot type (view board) or its colour and visibility per scale (spatiotopic frame), or
    the patch's kernel_px x kernel_px tiles (retinotopic frame)."""
    if agent.view == "board":
        return env.n_cells, N_TYPES
    if agent.frame == "spatiotopic":
        return env.n_cells, cog.n_scales * 4
    return (cog.patch_px // agent.kernel_px) ** 2, cog.n_scales * 3 * agent.kernel_px**2


class Agent(nn.Module):
    """Observation (glimpse pyramid, location) -> LSTM -> move, gaze, value and intent heads.

    Orthogonal initialisation (paper, appendix A): gain sqrt(2) in the encoder (ReLU layers), 1
    in the LSTM, 0.01 on the move and gaze heads, 1 on the value head, biases 0. The intent
    head gets 0.01 as well, so it starts near the uniform prediction.

    An amortized agent (``agent.conditioned``, issue 11) is also told the parameters its game
    drew this episode: each parameter its ``prior`` varies, mapped linearly (log-uniform ones in
    log) from the prior's [low, high] to [-1, 1], enters the combined code through its own
    linear layer beside the glimpse's and the location's (:meth:`conditions`). With
    ``agent.told_heads`` they also reach the heads, through a linear layer (orthogonal, gain 1)
    added to the memory's normalised output. With ``agent.told_memory`` an episode's memory
    starts from them (:meth:`start_state`) instead of zeros.

    Two ablations (``agent.view``, ``agent.gaze``): with ``view="board"`` the encoder's tiles
    are the board's cells, each its one-hot cell type, in place of the glimpse's
    (nothing is hidden from B); with ``gaze="centre"`` the gaze head is replaced by a choice
    that is always the cell nearest the image centre (B never moves its eyes, and the gaze
    adds nothing to the action's log-probability or entropy).
    """

    def __init__(self, env: EnvConfig, cog: CogConfig, agent: AgentConfig, prior: PriorConfig | None = None):
        super().__init__()
        self.kernel_px = agent.kernel_px
        self.view = agent.view
        relu = math.sqrt(2.0)
        self.remap = Spatiotopic(env, cog) if agent.view == "glimpse" and agent.frame == "spatiotopic" else None
        n_tiles, tile_values = tile_shape(env, cog, agent)
        self.tile_shape = (n_tiles, tile_values)  # of one observation's encoder input, :meth:`observe`
        self.conv = _init(nn.Linear(tile_values, agent.channels), relu)
        self.glimpse = _init(nn.Linear(n_tiles * agent.channels, agent.hidden), relu)
        self.location = _init(nn.Linear(2, agent.hidden), relu)
        self.condition = None
        if agent.conditioned:  # parse_run has checked that the prior varies something
            told = [PRIOR_PARAMS.index(n) for n in prior.varying]
            low = torch.tensor([prior.params[i].low for i in told], dtype=torch.float64)
            high = torch.tensor([prior.params[i].high for i in told], dtype=torch.float64)
            log = torch.tensor([prior.params[i].dist == "log_uniform" for i in told])
            self.register_buffer("told", torch.tensor(told), persistent=False)
            self.register_buffer("told_log", log, persistent=False)
            self.register_buffer("told_low", torch.where(log, low.log(), low), persistent=False)
            self.register_buffer("told_span", torch.where(log, high.log(), high) - self.told_low, persistent=False)
            self.condition = _init(nn.Linear(len(told), agent.hidden), relu)
        # agent.told_heads: the told values also reach the heads directly, added to the memory's
        # normalised output, so a policy can switch with them without the LSTM carrying them.
        self.condition_heads = _init(nn.Linear(len(told), agent.memory), 1.0) if agent.told_heads else None
        # agent.told_memory: an episode's first memory (h, c) is made from the told values, so the
        # LSTM carries them from before its first step rather than learning to keep them.
        self.condition_memory = _init(nn.Linear(len(told), 2 * agent.memory), 1.0) if agent.told_memory else None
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

    def tiles(self, glimpse: torch.Tensor, location: torch.Tensor) -> torch.Tensor:
        """The encoder's input tiles of a (N, C, p, p) glimpse at gaze ``location`` (N, 2): the
        board's cells (:class:`Spatiotopic`), or with ``agent.frame="retinotopic"`` the patch's
        k x k tiles (see :func:`tiles`)."""
        if self.remap is not None:
            return self.remap(glimpse, location)
        return tiles(glimpse, self.kernel_px)

    def observe(self, game: StagHunt, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """The encoder's input tiles for the observation ``obs`` that ``game`` just returned:
        the glimpse's tiles, or with ``agent.view="board"`` its (B, cells, cell types) one-hot board."""
        if self.view == "board":
            return nn.functional.one_hot(game.cell_types().flatten(1), N_TYPES).float()
        return self.tiles(obs["glimpse"], obs["location"])

    def conditions(self, game: StagHunt) -> torch.Tensor | None:
        """(B, told) float32: the parameters ``game``'s games drew for their current episodes,
        each in [-1, 1] over the prior's range; None for an agent that is not told them."""
        if self.condition is None:
            return None
        value = game.params[:, self.told]  # float64, each parameter in its own unit
        value = torch.where(self.told_log, value.clamp(min=1e-300).log(), value)
        return (2.0 * (value - self.told_low) / self.told_span - 1.0).float()

    def encode(self, tiles: torch.Tensor, location: torch.Tensor, condition: torch.Tensor | None = None) -> torch.Tensor:
        """(N, tiles, values), (N, 2) gaze location in image coordinates and, for an amortized
        agent, (N, told) :meth:`conditions` -> (N, hidden)."""
        x = torch.relu(self.conv(tiles)).flatten(1)
        code = self.glimpse(x) + self.location(location)
        return torch.relu(code if self.condition is None else code + self.condition(condition))

    def heads(self, h: torch.Tensor, condition: torch.Tensor | None = None) -> Heads:
        """The heads from LSTM outputs ``h`` (N, memory), and with ``agent.told_heads`` the told
        values ``condition`` (N, told) of :meth:`conditions`."""
        h = self.memory_norm(h)
        if self.condition_heads is not None:
            h = h + self.condition_heads(condition)
        gaze = self.gaze(h) if self.pinned_gaze is None else self.pinned_gaze.expand(h.shape[0], -1)
        return Heads(self.move(h), gaze, self.value(h).squeeze(-1), self.intent(h))

    def initial_state(self, n: int) -> State:
        return torch.zeros(n, self.memory), torch.zeros(n, self.memory)

    def start_state(self, condition: torch.Tensor | None, n: int) -> State:
        """The memory (n, memory) x 2 an episode starts from: zeros, or with ``agent.told_memory``
        (tanh of, and) a linear map of its told values ``condition`` (n, told)."""
        if self.condition_memory is None:
            return self.initial_state(n)
        h, c = self.condition_memory(condition).chunk(2, dim=-1)
        return torch.tanh(h), c

    def step(self, tiles: torch.Tensor, location: torch.Tensor, state: State,
             first: torch.Tensor, condition: torch.Tensor | None = None) -> tuple[Heads, State]:
        """One time step for B games. ``first`` (B,) bool marks observations that start an
        episode: their memory is reset to :meth:`start_state` before the step. ``condition``:
        see :meth:`encode`."""
        if self.condition_memory is None:
            keep = (~first).to(state[0].dtype)[:, None]
            h0, c0 = state[0] * keep, state[1] * keep
        else:
            start = self.start_state(condition, len(first))
            h0, c0 = (torch.where(first[:, None], s, x) for s, x in zip(start, state))
        out, (h, c) = self.lstm(self.encode(tiles, location, condition)[None], (h0[None], c0[None]))
        return self.heads(out[0], condition), (h[0], c[0])

    def unroll(self, tiles: torch.Tensor, location: torch.Tensor, batch_sizes: torch.Tensor,
               state: State, condition: torch.Tensor | None = None) -> Heads:
        """Whole sequences in one LSTM call: the inputs are the steps of K sequences packed
        time-major (see cogmodel/train/segments.py), ``batch_sizes`` (L,) how many sequences are
        still running at each time step, ``state`` the (K, memory) memory each starts from.
        Returns the heads of every step in the same packed order (``condition``: :meth:`encode`)."""
        # Laid out padded (L, K, hidden), time-major: a sequence's padding comes after its last
        # step, so it never reaches an output read back. On this CPU the padded LSTM's forward
        # and backward take about 0.8 of the packed one's (docs/decisions.md, "Throughput").
        L, K = len(batch_sizes), len(state[0])
        # Row-major over (L, K) the running steps are in packed order (each row a prefix).
        at = (torch.arange(K)[None] < batch_sizes[:, None]).view(-1).nonzero().squeeze(1)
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


def load_agent(run_dir: Path) -> tuple[Agent, DictConfig]:
    """The final network of a finished run in ``run_dir``, with the run's composed config."""
    cfg, run = run_config(run_dir)
    agent = Agent(run.env, run.cog, run.agent, run.prior)
    path = run_dir / rundir.MODEL
    try:
        agent.load_state_dict(torch.load(path, weights_only=True)["agent"])
    except Exception as error:  # truncated, foreign or of another network: name the file, whatever torch says
        raise ConfigError(f"{path} cannot be loaded as this run's network ({type(error).__name__}: "
                          f"{str(error)[:200]}): it is truncated or not this run's; train the run again") from None
    return agent, cfg


# What a run trained before a key existed had: agent.frame (retinotopic), agent.conditioned
# (amortized agents), agent.told_heads, agent.told_memory, train.told_advantages and train.told_gaze_entropy.
_BEFORE_KEYS = {"agent": {"frame": "retinotopic", "conditioned": False, "told_heads": False, "told_memory": False},
                "train": {"told_advantages": False, "told_gaze_entropy": False}}


def run_config(run_dir: Path) -> tuple[DictConfig, RunConfig]:
    """A run directory's saved config, composed and checked; a file that is not a run's config
    is refused, naming it."""
    path = run_dir / rundir.CONFIG
    try:
        cfg = OmegaConf.load(path)
    except Exception as error:
        raise ConfigError(f"{path} is not a YAML config ({type(error).__name__}: {str(error)[:200]})") from None
    if not isinstance(cfg, DictConfig):
        raise ConfigError(f"{path} holds {type(cfg).__name__}, not a training run's config (a mapping)")
    for section, before in _BEFORE_KEYS.items():
        if isinstance(cfg.get(section), DictConfig):
            for key, value in before.items():
                if key not in cfg[section]:
                    cfg[section][key] = value
    try:
        return cfg, parse_run(cfg)
    except (ConfigError, KeyError, TypeError) as error:
        raise ConfigError(f"{path} is not a training run's config: {error}") from None
