"""The one rules engine: ``num_envs`` Stag Hunt games stepped together as tensors.

Everything the game does (the model, sections 1-3) happens here, for a whole batch at once; the
Gymnasium classes in ``gym_api`` and the reference policies only call it. A single game is the
batch of one.
"""

from __future__ import annotations

import copy
import secrets
from collections.abc import Sequence
from typing import Any

import torch

from cogmodel.config import CogConfig, EnvConfig, parse
from cogmodel.device import device_method, on_device
from cogmodel.env import streams
from cogmodel.env.partner import PLAN_DRAWS, Board, PartnerMix, choose_plant, draw_policy
from cogmodel.env.paths import STAND, cell_index, distance_fields, step_pos
from cogmodel.env.sprites import cell_type, draw_sprites, tile_image
from cogmodel.prior import PRIOR_PARAMS, PriorConfig, fixed_values, parse_prior
from cogmodel.vision.gaze import EYE_PARAMS, EyeParams, Gaze
from cogmodel.vision.glimpse import GlimpseSensor, scale_blurs

# Every tensor that a game's future depends on: what a checkpoint must hold.
_STATE = (
    "seeds",
    "episode",
    "key",
    "t",
    "a_pos",
    "b_pos",
    "stag",
    "plants",
    "partner_policy",
    "partner_target",
    "gaze_xy",
    "prev_gaze",
    "fields",
    "hunt_eta",
)

# Observation entries beyond the glimpse and its location, each made only for an engine asked for
# it (``observe``): a player that reads none of them costs the engine nothing for them.
EXTRA_OBS = ("board", "params")

OUTCOMES = ("running", "stag_together", "stag_alone", "plant", "time_limit")
RUNNING, STAG_TOGETHER, STAG_ALONE, PLANT, TIME_LIMIT = range(len(OUTCOMES))


class StagHunt:
    """A batch of Stag Hunt games between scripted agent A and agent B, seen through B's eyes.

    Each step takes B's move (B,) in UP, DOWN, LEFT, RIGHT, STAND (0..4) and gaze action (B,),
    a cell index row * width + col. A moves by its drawn policy at the same time; then B's
    outcome is settled (stag together, stag alone, plant), A harvests a plant it stands on, and
    the time limit ends the episode after ``env.max_steps`` steps. B's reward is the task payoff
    minus the move cost minus the gaze cost. The observation is the glimpse pyramid cut from the
    new board at the new gaze position.

    With ``autoreset`` (the default) a finished game is reset in the same step: the returned
    observation is the new game's first one, ``info`` still describes the step that ended the
    old game, and ``info["final_obs"]`` holds the observations of that step for the games
    ``info["final_index"]`` that ended (``final_obs=False`` skips them: a learner that treats
    every episode end as terminal never looks at them).

    ``info["episode_index"]`` counts each game's episodes since its seed was set; no info key is
    one that Gymnasium's or Stable-Baselines3's wrappers use (``gym_api.RESERVED_INFO_KEYS``),
    so their episode recorders can add ``info["episode"]``. ``info["partner_options"]`` (B, K)
    holds the move each policy of A's mix (``partner_names``) would have made on the board before
    the step (with the game's own draws), of which ``info["partner_move"]`` is the drawn policy's;
    ``info["partner_probs"]`` (B, M, 5) each mode of those policies' probability of each move on
    that board (``partners``, cogmodel/env/partner.py: the likelihoods an observer who does not
    know A's draws weighs A's move with); ``info["params"]`` the rows
    of ``params`` the step was played at (an ideal observer's prior over A's policy among them,
    cogmodel/evaluate/records.py).

    Randomness is per game: game ``i`` draws from a stream keyed by its seed and episode index
    (cogmodel/env/streams.py), so the same seed gives the same games in any batch.

    With a ``prior`` (cogmodel/prior.py's :class:`PriorConfig`, conf/prior/), each game draws
    its own values of :data:`cogmodel.prior.PRIOR_PARAMS` (the eyes' ``rho_ocular``,
    ``rho_smear``, ``fixation_ms``, ``gaze_cost_weight``, the saccade law's ms/deg and ms, and
    A's stag probability ``p_stag``) at every reset, autoreset included, from its own stream:
    ``params`` (B, n_params) float64 holds them, columns in ``param_names`` order, and is part of
    the state. Without a prior (the default) ``params`` holds ``cog``'s values in every row and
    the engine runs the shared-parameter code, unchanged.

    Every observation holds ``glimpse`` (B, n_scales * 3, patch_px, patch_px) and ``location``
    (B, 2), where the gaze landed, image coordinates x, y in [-1, 1]; ``observe`` names entries of
    :data:`EXTRA_OBS` it holds as well: ``board`` (B, H, W) long, each cell's type
    (cogmodel/env/sprites.py), what a player that sees every cell reads; ``params`` (B,
    n_params) float64, the rows of ``params`` the games play the episode at, what an amortized
    player is told.

    Every tensor of the games, the glimpse's and the partners' constants lives on ``device``
    (cogmodel/device.py); actions passed to :meth:`step` are taken there. The random streams are
    integer hashes, so a seed gives the same draws on every device (the landing noise's Box-Muller
    transcendentals may differ in the last bits between devices' maths libraries).
    """

    def __init__(
        self,
        env: EnvConfig,
        cog: CogConfig,
        num_envs: int = 1,
        autoreset: bool = True,
        final_obs: bool = True,
        prior: PriorConfig | None = None,
        observe: Sequence[str] = (),
        device: torch.device | str = "cpu",
    ):
        self.device = torch.device(device)
        with on_device(self.device):
            self._build(env, cog, num_envs, autoreset, final_obs, prior, observe)

    def _build(self, env, cog, num_envs, autoreset, final_obs, prior, observe) -> None:
        """The constructor's work, inside the device's block: every tensor made here is made there."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r} is invalid: allowed an integer >= 1")
        if isinstance(observe, str) or any(name not in EXTRA_OBS for name in observe):
            raise ValueError(f"observe = {observe!r} is invalid: allowed a sequence of names from {list(EXTRA_OBS)}")
        self.extra_obs = tuple(observe)
        self.env, self.cog = env, cog
        self.num_envs = num_envs
        self.autoreset = autoreset
        self.final_obs = final_obs
        self.gaze = Gaze(env, cog)
        self.sprites = draw_sprites(env.cell_px).to(self.device)  # drawn in numpy, on the CPU
        self.sensor = GlimpseSensor(env, cog, self.sprites)
        self.partner_names = tuple(name for name, _ in env.partner_mix)
        self.partners = PartnerMix(self.partner_names, env)
        self.partner_cdf = torch.tensor([p for _, p in env.partner_mix], dtype=torch.float64).cumsum(0)
        # B's task payoff by outcome code (OUTCOMES)
        self.payoff = torch.tensor([0.0, env.reward_stag_together, env.reward_stag_alone, env.reward_plant, 0.0])
        n, p = num_envs, env.n_plants
        self.a_start = torch.tensor([0, 0])
        self.b_start = torch.tensor([0, env.width - 1])
        self.rows = torch.arange(n)
        self.seeds = torch.zeros(n, dtype=torch.long)
        self.episode = torch.zeros(n, dtype=torch.long)
        self.key = torch.zeros(n, dtype=torch.long)  # random stream of each game's episode
        self.t = torch.zeros(n, dtype=torch.long)  # steps taken in the current episode
        self.a_pos = self.a_start.repeat(n, 1)
        self.b_pos = self.b_start.repeat(n, 1)
        self.stag = torch.zeros(n, 2, dtype=torch.long)
        self.plants = torch.zeros(n, p, 2, dtype=torch.long)
        self.partner_policy = torch.zeros(n, dtype=torch.long)  # index into partner_names
        self.partner_target = torch.zeros(n, dtype=torch.long)  # the plant a forager A heads for
        # A's plan (cogmodel/env/partner.py): uniforms drawn from the episode's stream at reset, so
        # derived from ``key`` and not in the state (rebuilt where the keys change hands).
        self.partner_plan = torch.zeros(n, PLAN_DRAWS, dtype=torch.float64)
        self.gaze_xy = torch.zeros(n, 2)
        self.prev_gaze = torch.full((n,), self.gaze.first_action, dtype=torch.long)
        # Distance fields to the stag (0) and to each plant (1..p), each around its obstacles.
        self.fields = torch.zeros(n, 1 + p, env.height + 2, env.width + 2)
        self.hunt_eta = torch.zeros(n, dtype=torch.long)  # step at which a hunting A reaches the stag
        self.prior = prior
        self.param_names = PRIOR_PARAMS
        self.params = torch.tensor(fixed_values(env, cog), dtype=torch.float64).repeat(n, 1)
        self._state = _STATE if prior is None else (*_STATE, "params")
        # A fixed rho_smear keeps the shared blur; only a varying one pays for per-game matrices.
        self.per_game_blur = prior is not None and not prior["rho_smear"].fixed
        if prior is not None:
            self._low = torch.tensor([p.low for p in prior.params], dtype=torch.float64)
            self._high = torch.tensor([p.high for p in prior.params], dtype=torch.float64)
            self._log = torch.tensor([p.dist == "log_uniform" for p in prior.params])
            edges = [p.edges for p in prior.params]  # None without edges: a reset then skips their draw
            self._edges = torch.tensor(edges, dtype=torch.float64) if any(edges) else None
        if self.per_game_blur:  # derived from params, so not in the state: rebuilt where params change
            self.blur = torch.zeros(n, cog.n_scales, cog.patch_px, cog.patch_px)
            self._set_blur(self.rows)
        self._seeded = False

    @classmethod
    def from_config(cls, cfg: Any, num_envs: int = 1, **kwargs) -> StagHunt:
        """An engine from a config with ``env`` and ``cog`` sections, and ``prior`` where it has
        one (checked first)."""
        env, cog = parse(cfg)
        return cls(env, cog, num_envs, prior=parse_prior(cfg, env, cog), **kwargs)

    # ---- reset -------------------------------------------------------------------------------

    @device_method
    def reset(self, seed: int | Sequence[int] | None = None) -> dict[str, torch.Tensor]:
        """Start a new game everywhere. An int seeds game i with ``seed + i`` (Gymnasium's
        convention), a sequence gives one seed per game; without a seed every game goes on to
        its next episode (the first call without any seed draws one from the OS)."""
        if seed is None and not self._seeded:
            seed = secrets.randbits(31)
        if seed is not None:
            if isinstance(seed, int):
                seeds = seed + torch.arange(self.num_envs)
            else:
                seeds = torch.as_tensor(list(seed), dtype=torch.long)
                if seeds.shape != (self.num_envs,):
                    raise ValueError(f"seed has {len(seeds)} values: allowed one per game ({self.num_envs})")
            self.seeds = seeds.long()
            self.episode = torch.zeros(self.num_envs, dtype=torch.long)
            self._seeded = True
        else:
            self.episode = self.episode + 1
        self._start(self.rows)
        self._update_fields(self.rows)
        self._set_hunt_eta(self.rows)
        return self._observe()

    def _start(self, idx: torch.Tensor) -> None:
        """Lay out new boards for games ``idx`` (their distance fields are left to the caller);
        state tensors are replaced, never written in place, so tensors in ``info`` keep their values."""
        env, n = self.env, idx.shape[0]
        key = streams.episode_key(self.seeds[idx], self.episode[idx])
        self.key = self.key.index_put((idx,), key)
        self.partner_plan = self.partner_plan.index_put((idx,), streams.uniform(key, 0, streams.PLAN, PLAN_DRAWS))
        keys = streams.uniform(key, 0, streams.PLACE, env.n_cells)
        starts = torch.stack(
            [self.a_start[0] * env.width + self.a_start[1], self.b_start[0] * env.width + self.b_start[1]]
        )
        keys[:, starts] = 2.0  # above every uniform: the start cells are never drawn
        chosen = keys.topk(1 + env.n_plants, dim=1, largest=False).indices  # distinct random cells
        at = torch.stack([chosen // env.width, chosen % env.width], dim=-1)  # (n, 1 + P, 2)
        u = streams.uniform(key, 0, streams.PARTNER, 1).squeeze(1)
        if self.prior is None:
            policy = torch.searchsorted(self.partner_cdf, u, right=True).clamp_(max=len(self.partner_names) - 1)
        else:
            self.params = self.params.index_put((idx,), self._draw(key))
            self._set_blur(idx)
            policy = draw_policy(self.partner_names, self.params[idx, PRIOR_PARAMS.index("p_stag")], u)
        self.t = self.t.index_put((idx,), torch.zeros(n, dtype=torch.long))
        self.a_pos = self.a_pos.index_put((idx,), self.a_start.expand(n, 2))
        self.b_pos = self.b_pos.index_put((idx,), self.b_start.expand(n, 2))
        self.stag = self.stag.index_put((idx,), at[:, 0])
        self.plants = self.plants.index_put((idx,), at[:, 1:])
        self.partner_policy = self.partner_policy.index_put((idx,), policy)
        self.partner_target = self.partner_target.index_put(
            (idx,), choose_plant(self.a_pos[idx], self.plants[idx], env.width)
        )
        self.gaze_xy = self.gaze_xy.index_put((idx,), torch.zeros(n, 2))
        self.prev_gaze = self.prev_gaze.index_put((idx,), torch.full((n,), self.gaze.first_action))

    def _draw(self, key: torch.Tensor) -> torch.Tensor:
        """(n, n_params) values from the prior for the episodes ``key`` (n,): uniform on [low,
        high], or uniform in log for log_uniform; a fixed parameter gets low (== high) exactly.
        With probability ``edges`` a value is a bound instead, low or high (half each)."""
        u = streams.uniform(key, 0, streams.PRIOR, len(PRIOR_PARAMS))
        linear = self._low + (self._high - self._low) * u
        lo, hi = self._low.clamp(min=1e-300).log(), self._high.clamp(min=1e-300).log()
        values = torch.where(self._log, (lo + (hi - lo) * u).exp(), linear)
        if self._edges is not None:  # its own stream: a prior without edges draws exactly as before
            e = streams.uniform(key, 0, streams.EDGES, len(PRIOR_PARAMS))
            values = torch.where(e < self._edges, torch.where(e < self._edges / 2, self._low, self._high), values)
        # Keep exact bounds: exp(log(x)) may miss x by an ulp, and a fixed value must be exact.
        return torch.minimum(torch.maximum(values, self._low), self._high)

    def _set_blur(self, idx: torch.Tensor) -> None:
        """Per-game blur matrices (B, S, p, p) of games ``idx`` from their ``rho_smear``."""
        if self.per_game_blur:
            rho_smear = self.params[idx, PRIOR_PARAMS.index("rho_smear")]
            self.blur = self.blur.index_put((idx,), scale_blurs(rho_smear, self.cog.n_scales, self.cog.patch_px))

    def _eyes(self) -> EyeParams | None:
        """Each game's eye parameters, or None for the shared ``cog`` (no prior)."""
        if self.prior is None:
            return None
        return EyeParams(**{name: self.params[:, PRIOR_PARAMS.index(name)].float() for name in EYE_PARAMS})

    @device_method
    def place(
        self,
        *,
        a_pos=None,
        b_pos=None,
        stag=None,
        plants=None,
        partner_policy=None,
        gaze_xy=None,
        prev_gaze=None,
        t=None,
        params=None,
    ) -> dict[str, torch.Tensor]:
        """Set the board of every game by hand (for tests and for scenarios built by a researcher);
        each argument is a (B, ...) tensor or list like the attribute it replaces (``params``
        (B, n_params): each game's parameters, for an engine with a prior). Returns the
        observation of the new board. The caller keeps objects on distinct cells."""
        if params is not None and self.prior is None:
            raise ValueError("params are set per game only in an engine with a prior (StagHunt(..., prior=...))")
        given = dict(
            a_pos=a_pos,
            b_pos=b_pos,
            stag=stag,
            plants=plants,
            partner_policy=partner_policy,
            gaze_xy=gaze_xy,
            prev_gaze=prev_gaze,
            t=t,
            params=params,
        )
        for name, value in given.items():
            if value is not None:
                old = getattr(self, name)
                value = torch.as_tensor(value, dtype=old.dtype, device=self.device)
                if value.shape != old.shape:
                    raise ValueError(f"{name} has shape {tuple(value.shape)}: allowed {tuple(old.shape)}")
                setattr(self, name, value.clone())
        self.partner_target = choose_plant(self.a_pos, self.plants, self.env.width)
        self._update_fields(self.rows)
        self._set_hunt_eta(self.rows)
        self._set_blur(self.rows)
        return self._observe()

    def state_dict(self) -> dict[str, Any]:
        """The games' whole state, for a checkpoint (see :meth:`load_state_dict`)."""
        return {**{name: getattr(self, name).clone() for name in self._state}, "seeded": self._seeded}

    @device_method
    def load_state_dict(self, state: dict[str, Any]) -> dict[str, torch.Tensor]:
        """Restore what :meth:`state_dict` saved (the same config and batch size) and return the
        observation of the restored boards, so the games go on exactly as they would have."""
        if ("params" in state) != (self.prior is not None):
            raise ValueError(
                f"saved state was made by an engine {'with' if 'params' in state else 'without'} a "
                f"prior, this engine has {'one' if self.prior is not None else 'none'} (same prior needed)"
            )
        for name in self._state:
            old, new = getattr(self, name), state[name]
            if new.shape != old.shape or new.dtype != old.dtype:
                raise ValueError(
                    f"saved {name} has shape {tuple(new.shape)} {new.dtype}: this engine "
                    f"needs {tuple(old.shape)} {old.dtype} (same config and num_envs)"
                )
            setattr(self, name, new.to(self.device, copy=True))  # a checkpoint's CPU copy, or this device's
        self._seeded = state["seeded"]
        self.partner_plan = streams.uniform(self.key, 0, streams.PLAN, PLAN_DRAWS)
        self._set_blur(self.rows)
        return self._observe()

    @device_method
    def select(self, idx: torch.Tensor) -> StagHunt:
        """Games ``idx`` (n,) of this batch as an engine of n games that goes on exactly as they
        would have here: a game's randomness and rules read only its own state (its seed,
        episode and step among it), never the other games'. Config, sprites and sensor are
        shared, not rebuilt; this engine is left as it is."""
        sub = copy.copy(self)
        sub.num_envs, sub.rows = len(idx), torch.arange(len(idx))
        for name in dict.fromkeys((*self._state, "params")):  # params: a row per game, state or not
            setattr(sub, name, getattr(self, name)[idx])
        if self.per_game_blur:  # derived from params, not in the state
            sub.blur = self.blur[idx]
        sub.partner_plan = self.partner_plan[idx]  # derived from the keys, not in the state
        return sub

    @device_method
    def steps_to_stag(self, pos: torch.Tensor, idx: torch.Tensor | None = None) -> torch.Tensor:
        """(n,) steps from ``pos`` (n, 2) to the stag of games ``idx`` (default all) on the
        hunter's path round the plants; the Manhattan distance where that path is walled off."""
        idx = self.rows if idx is None else idx
        dist = self.fields[idx, 0, pos[:, 0] + 1, pos[:, 1] + 1]
        manhattan = (self.stag[idx] - pos).abs().sum(1)
        return torch.where(torch.isinf(dist), manhattan, dist.long())

    def _set_hunt_eta(self, idx: torch.Tensor) -> None:
        """The step at which A, hunting from where it stands now, would reach the stag."""
        self.hunt_eta = self.hunt_eta.index_put((idx,), self.t[idx] + self.steps_to_stag(self.a_pos[idx], idx))

    def _update_fields(self, idx: torch.Tensor) -> None:
        """Recompute the distance fields of games ``idx`` (after a reset or a respawn)."""
        env, n, p = self.env, idx.shape[0], self.env.n_plants
        stag = torch.nn.functional.one_hot(cell_index(self.stag[idx], env.width), env.n_cells).bool()  # (n, C)
        plant = torch.nn.functional.one_hot(cell_index(self.plants[idx], env.width), env.n_cells).bool()  # (n, P, C)
        any_plant = plant.any(1)
        # The stag hunter walks round plants; a forager round the stag and the other plants.
        blocked = torch.cat([any_plant[:, None], (stag | any_plant)[:, None] & ~plant], dim=1)
        targets = torch.cat([self.stag[idx, None], self.plants[idx]], dim=1)
        fields = distance_fields(targets.reshape(-1, 2), blocked.reshape(-1, env.height, env.width))
        self.fields = self.fields.index_put((idx,), fields.view(n, 1 + p, env.height + 2, env.width + 2))

    # ---- step --------------------------------------------------------------------------------

    @device_method
    def step(self, move: torch.Tensor, gaze: torch.Tensor, landing: torch.Tensor | None = None):
        """Advance every game by one step.

        move, gaze: (B,) long actions. ``landing`` (B, 2), image coordinates, puts the eye there
        instead of drawing where the gaze action lands (a person's gaze, cogmodel/play/; see
        :meth:`cogmodel.vision.gaze.Gaze.saccade`). Returns (obs, reward (B,) float32, terminated (B,) bool,
        info): the episode's end, time limit included, is always ``terminated`` (the model, section 1).
        """
        env = self.env
        move = torch.as_tensor(move, dtype=torch.long)
        gaze = torch.as_tensor(gaze, dtype=torch.long)
        if move.shape != (self.num_envs,) or gaze.shape != (self.num_envs,):
            raise ValueError(
                f"move and gaze must have shape ({self.num_envs},): got {tuple(move.shape)} and {tuple(gaze.shape)}"
            )
        if bool(((move < 0) | (move > STAND) | (gaze < 0) | (gaze >= env.n_cells)).any()):
            raise ValueError(f"actions out of range: move in 0..{STAND}, gaze in 0..{env.n_cells - 1}")
        t = self.t
        if landing is not None:
            landing = torch.as_tensor(landing, dtype=torch.float32)
            if landing.shape != (self.num_envs, 2) or not bool(torch.isfinite(landing).all()):
                raise ValueError(f"landing must be finite with shape ({self.num_envs}, 2): got {tuple(landing.shape)}")
        aim_xy = self.gaze.cell_xy[gaze] if landing is None else landing.clamp(-1.0, 1.0)
        noise = streams.normal(self.key, t, streams.NOISE, 2).float()  # (x, y) landing noise
        sacc = self.gaze.saccade(self.gaze_xy, gaze, self.prev_gaze, noise, self._eyes(), landing)

        # A decides before either agent moves; every policy's move is computed anyway (stacked
        # before the gather), so handing it on in info costs nothing.
        a_move, a_options, a_probs = self.partners.moves(self.board(), self.partner_policy)
        a_pos = step_pos(self.a_pos, a_move, env.height, env.width)
        b_pos = step_pos(self.b_pos, move, env.height, env.width)
        b_stag = (b_pos == self.stag).all(1)
        a_stag = (a_pos == self.stag).all(1)
        b_plant = (b_pos[:, None] == self.plants).all(2).any(1)
        outcome = torch.where(
            b_stag & a_stag, STAG_TOGETHER, torch.where(b_stag, STAG_ALONE, torch.where(b_plant, PLANT, RUNNING))
        )
        task = self.payoff[outcome]
        # A copy of the gaze action: a caller may refill its action buffer in place.
        self.a_pos, self.b_pos, self.gaze_xy, self.prev_gaze = a_pos, b_pos, sacc.gaze_xy, gaze.clone()
        harvest = (a_pos[:, None] == self.plants).all(2) & (outcome == RUNNING)[:, None]  # (B, P)
        harvested = harvest.any(1)
        if harvested.any():
            self._respawn(harvested.nonzero().squeeze(1), harvest)
        self.t = t + 1
        outcome = torch.where((outcome == RUNNING) & (self.t >= env.max_steps), TIME_LIMIT, outcome)
        done = outcome != RUNNING
        move_cost = torch.where(move == STAND, 0.0, env.move_cost)
        reward = (task - move_cost - sacc.cost).float()
        info = {
            "episode_index": self.episode,
            "step": self.t,
            "outcome": outcome,
            "partner_policy": self.partner_policy,
            "partner_move": a_move,
            "partner_options": a_options,
            "partner_probs": a_probs,
            "params": self.params,
            "a_pos": a_pos,
            "b_pos": b_pos,
            "stag": self.stag,
            "plants": self.plants,
            "gaze_aim_xy": aim_xy,
            "gaze_xy": sacc.gaze_xy,
            "gaze_aim_deg": self.gaze.to_deg(aim_xy),
            "gaze_deg": self.gaze.to_deg(sacc.gaze_xy),
            "saccade_amplitude_deg": sacc.amplitude_deg,
            "saccade_ms": sacc.saccade_ms,
            "task_reward": task,
            "move_cost": move_cost,
            "gaze_cost": sacc.cost,
        }
        stale = harvested  # games whose distance fields no longer fit the board
        reset = self.autoreset and bool(done.any())
        if reset:
            idx = done.nonzero().squeeze(1)
            if self.final_obs:
                info["final_index"], info["final_obs"] = idx, self._observe(idx)
            self.episode = self.episode.index_put((idx,), self.episode[idx] + 1)
            self._start(idx)
            stale = stale | done
        if stale.any():  # one update for respawns and resets together
            self._update_fields(stale.nonzero().squeeze(1))
        if reset:
            self._set_hunt_eta(idx)
        return self._observe(), reward, done, info

    def _respawn(self, idx: torch.Tensor, harvest: torch.Tensor) -> None:
        """Move each harvested plant of games ``idx`` to a random cell free of agents, stag and
        plants (the caller updates the distance fields)."""
        env = self.env
        keys = streams.uniform(self.key[idx], self.t[idx], streams.RESPAWN, env.n_cells)
        on_board = torch.cat([self.a_pos[idx, None], self.b_pos[idx, None], self.stag[idx, None], self.plants[idx]], 1)
        occupied = cell_index(on_board, env.width)  # (n, 3 + P)
        keys.scatter_(1, occupied, 2.0)
        cell = keys.argmin(1)
        new = torch.stack([cell // env.width, cell % env.width], dim=1)
        plants = self.plants.clone()
        sub = plants[idx]
        sub[harvest[idx]] = new
        plants[idx] = sub
        self.plants = plants
        self.partner_target = self.partner_target.index_put(
            (idx,), choose_plant(self.a_pos[idx], self.plants[idx], env.width)
        )

    @device_method
    def board(self) -> Board:
        """What A's policies read of every game (cogmodel/env/partner.py)."""
        return Board(
            self.a_pos,
            self.b_pos,
            self.stag,
            self.plants,
            self.fields,
            self.partner_target,
            self.t,
            self.key,
            self.partner_plan,
        )

    # ---- what B sees -------------------------------------------------------------------------

    @device_method
    def cell_types(self, idx: torch.Tensor | None = None) -> torch.Tensor:
        """(B, H, W) cell types (cogmodel/env/sprites.py) of games ``idx`` (default all)."""
        env = self.env
        idx = self.rows if idx is None else idx
        n = idx.shape[0]
        obj = torch.zeros(n, env.n_cells, dtype=torch.long)
        obj.scatter_(1, cell_index(self.plants[idx], env.width), 2)
        obj.scatter_(1, cell_index(self.stag[idx], env.width)[:, None], 1)
        agents = torch.zeros(n, env.n_cells, dtype=torch.long)
        agents.scatter_add_(1, cell_index(self.a_pos[idx], env.width)[:, None], torch.ones(n, 1, dtype=torch.long))
        agents.scatter_add_(1, cell_index(self.b_pos[idx], env.width)[:, None], torch.full((n, 1), 2))
        return cell_type(obj, agents).view(n, env.height, env.width)

    def _observe(self, idx: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """The observation of games ``idx`` (default all): see the class's docstring."""
        gaze_xy = self.gaze_xy if idx is None else self.gaze_xy[idx]
        blur = None if not self.per_game_blur else self.blur if idx is None else self.blur[idx]
        types = self.cell_types(idx)
        obs = {"glimpse": self.sensor.from_cells(types, gaze_xy, blur), "location": gaze_xy.clone()}
        if "board" in self.extra_obs:
            obs["board"] = types
        if "params" in self.extra_obs:
            obs["params"] = self.params.clone() if idx is None else self.params[idx]
        return obs

    @device_method
    def images(self, idx: torch.Tensor | None = None) -> torch.Tensor:
        """Full state images (B, 3, H_px, W_px) float in [0, 1]."""
        return tile_image(self.cell_types(idx), self.sprites)
