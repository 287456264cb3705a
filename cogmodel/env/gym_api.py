"""The Gymnasium faces of the engine: ``cogmodel/StagHunt-v0`` as a vector env and a single env.

Both wrap one :class:`~cogmodel.env.engine.StagHunt`; neither holds any rule of its own.

    >>> import gymnasium as gym, cogmodel
    >>> env = gym.make("cogmodel/StagHunt-v0")
    >>> obs, info = env.reset(seed=0)
    >>> envs = gym.make_vec("cogmodel/StagHunt-v0", num_envs=64, vectorization_mode="vector_entry_point")
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cogmodel import ENV_ID  # noqa: F401  (the id these classes are registered under, by cogmodel/__init__.py)
from cogmodel.config import load_config
from cogmodel.env.engine import StagHunt
from cogmodel.env.paths import N_MOVES
from cogmodel.env.render import render_frames

# Info keys that Gymnasium's and Stable-Baselines3's wrappers write or read with a meaning of
# their own. The env returns none of them but the vector env's final_obs and final_info pairs,
# which it fills as Gymnasium's SyncVectorEnv does (tests/test_clients.py checks every key
# either face returns).
RESERVED_INFO_KEYS = {
    "episode": "a finished episode's statistics {r, l, t}: Gymnasium's RecordEpisodeStatistics "
    "(single and vector), SB3's Monitor and VecMonitor",
    "_episode": "the games that finished, beside a vector env's episode statistics",
    "final_obs": "the finished games' last observations under same-step autoreset",
    "_final_obs": "the games with a final_obs",
    "final_info": "the finished games' last info, from SyncVectorEnv and AsyncVectorEnv under same-step autoreset",
    "_final_info": "the games with a final_info",
    "terminal_observation": "a finished episode's last observation, from SB3's DummyVecEnv and SubprocVecEnv",
    "TimeLimit.truncated": "an episode cut by a time limit, from SB3's vector envs",
    "is_success": "read by SB3 at an episode's end for its success rate",
}


def _spaces(game: StagHunt) -> tuple[spaces.Dict, spaces.MultiDiscrete]:
    p, s = game.cog.patch_px, game.cog.n_scales
    obs = spaces.Dict(
        {
            "glimpse": spaces.Box(0.0, 1.0, (s * 3, p, p), np.float32),
            "location": spaces.Box(-1.0, 1.0, (2,), np.float32),
        }
    )
    return obs, spaces.MultiDiscrete([N_MOVES, game.env.n_cells])


def _numpy(tree: Mapping[str, Any], i: int | None = None) -> dict[str, Any]:
    """Fresh numpy copies (the engine's tensors may be shared between steps); ``i`` picks one game."""
    return {
        k: _numpy(v, i) if isinstance(v, Mapping) else (v if i is None else v[i]).numpy().copy()
        for k, v in tree.items()
    }


def _masked(tree: Mapping[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
    """The batched ``tree`` (arrays with the games on axis 0) as ``VectorEnv._add_info`` builds it
    from the games ``mask`` (num_envs,) marks: each key ``k`` paired with its mask ``_k``, the
    other games' entries zero; no key at all when ``mask`` marks no game."""
    if not mask.any():
        return {}
    out = {}
    for k, v in tree.items():
        if isinstance(v, Mapping):
            out[k] = _masked(v, mask)
        else:
            out[k] = np.zeros_like(v)
            out[k][mask] = v[mask]
        out[f"_{k}"] = mask.copy()
    return out


class StagHuntVectorEnv(VectorEnv):
    """``num_envs`` games of the engine, Gymnasium's vector API (autoreset in the same step).

    Actions (num_envs, 2): (move, gaze) per game. ``info`` is laid out as Gymnasium's
    ``SyncVectorEnv`` lays it out in ``AutoresetMode.SAME_STEP`` over :class:`StagHuntEnv`, key
    for key, dtype for dtype, so a script moves between the two modes unchanged:

    - each key ``k`` of the single env's info is an array with the games on axis 0 and the
      single env's dtype, paired with a bool mask ``info["_k"]`` (num_envs,). It describes the
      step just taken for the games that go on; a game that ended in this step has been reset,
      and its reset info is empty, so its mask is False and its entries are zero;
    - ``info["final_obs"]`` is an object array (num_envs,) with the last observation of each
      game that ended (a dict as the single env returns it; None elsewhere), and
      ``info["final_info"]`` the info of that last step, laid out as the top level (arrays over
      all games, each key ``k`` with its ``_k`` mask marking the games that ended). Both are
      present only in a step where some game ended, with ``_final_obs``/``_final_info`` the
      (num_envs,) bool masks of those games. The returned observation is the next game's first.

    Reset returns an empty info, as the single env does. ``config`` overrides the defaults in
    conf/, e.g. ``{"env": {"width": 7}}``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, config: Mapping | None = None, render_mode: str | None = None):
        self.engine = StagHunt.from_config(load_config(config), num_envs)
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.single_observation_space, self.single_action_space = _spaces(self.engine)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return _numpy(self.engine.reset(seed)), {}

    def step(self, actions):
        actions = torch.as_tensor(np.asarray(actions), dtype=torch.long)
        obs, reward, done, info = self.engine.step(actions[:, 0], actions[:, 1])
        info = dict(info)
        final_index, final_obs = info.pop("final_index", None), info.pop("final_obs", None)
        step_info, ended = _numpy(info), done.numpy().copy()
        out = {}
        if final_obs is not None:
            # One observation per game, as SyncVectorEnv's _add_info special-cases final_obs.
            out["final_obs"] = np.full(self.num_envs, None, dtype=object)
            for j, i in enumerate(final_index.tolist()):
                out["final_obs"][i] = _numpy(final_obs, j)
            out["_final_obs"] = ended.copy()
            out["final_info"], out["_final_info"] = _masked(step_info, ended), ended.copy()
        # An ended game's top-level entry is its (empty) reset info, as in SyncVectorEnv.
        out.update(_masked(step_info, ~ended))
        return _numpy(obs), reward.numpy(), done.numpy(), np.zeros(self.num_envs, bool), out

    def render(self):
        return tuple(render_frames(self.engine))


SPEC_DOC = """One Stag Hunt game seen through agent B's eyes (the engine's batch of one).

    ## Description
    Agent A (scripted) and agent B (you) move on a {width} x {height} grid with a stag and
    {n_plants} plants. A draws a policy per episode from {mix} and walks shortest paths around
    the other objects. B sees the board only through a glimpse pyramid around its gaze.

    ## Action space
    ``MultiDiscrete([5, {n_cells}])``: (move, gaze). Move 0..4 = UP, DOWN, LEFT, RIGHT, STAND
    (off the grid: stay). Gaze = the cell ``row * {width} + col`` to look at; the same cell as
    last step holds fixation.

    ## Observation space
    ``Dict(glimpse=Box(0, 1, ({channels}, {patch_px}, {patch_px}), float32),
    location=Box(-1, 1, (2,), float32))``: {n_scales} RGB patches covering {sides} px of the
    {image_w} x {image_h} px image ({deg_per_image} degrees across), each reduced to
    {patch_px} x {patch_px} px and blurred ({blur}), and the (x, y)
    where they were cut (image coordinates, -1 and 1 the edges).

    ## Rewards
    B and A on the stag: {stag_together:+g}; B on the stag alone: {stag_alone:+g}; B on a plant:
    {plant:+g}. Every step: -{move_cost:g} per move (STAND free) and
    -{gaze_cost_weight:g} * (saccade_ms + {fixation_ms:g}) / 1000, with saccade_ms =
    {saccade_ms_per_deg:g} * amplitude_deg + {saccade_ms_intercept:g} (0 when fixation is held).
    A saccade lands at its aim plus N(0, ({rho_ocular:g} * amplitude_deg)^2) degrees per axis.

    ## Starting state
    A at (0, 0), B at (0, {last_col}), stag and plants on random free cells; gaze at the image
    centre.

    ## Episode end
    Terminated when B reaches the stag or a plant, or after {max_steps} steps (the limit is
    part of the task: ``terminated``, never ``truncated``).

    ## Arguments
    ``config``: overrides of the defaults in conf/ (``{{"env": {{...}}, "cog": {{...}}}}``);
    ``render_mode``: ``"rgb_array"`` draws the board with the gaze point and glimpse squares.
    (The numbers above are the config defaults.)

    ## Example
    >>> import gymnasium as gym, cogmodel
    >>> env = gym.make("cogmodel/StagHunt-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step([4, 12])
    """


def _spec_doc() -> str:
    cfg = load_config()
    env, cog = cfg.env, cfg.cog
    h_px, w_px = env.height * env.cell_px, env.width * env.cell_px
    return SPEC_DOC.format(
        **env,
        **env.rewards,
        **cog,
        mix=dict(env.partner_mix),
        n_cells=env.width * env.height,
        channels=3 * cog.n_scales,
        image_w=w_px,
        image_h=h_px,
        last_col=env.width - 1,
        sides=", ".join(str(cog.patch_px * cog.scale_factor**i) for i in range(cog.n_scales)),
        blur=f"sigma = {cog.rho_smear} * 2**i px"
        if cog.acuity == "pyramid"
        else f"each px by its eccentricity, resolution halving at {cog.half_res_deg} deg",
    )


class _SpecDocumented(type):
    """Gives a class the specification docstring, filled from conf/ when first asked (not at import)."""

    @property
    def __doc__(cls) -> str:
        if "_doc" not in cls.__dict__:
            cls._doc = _spec_doc()
        return cls._doc


class StagHuntEnv(gym.Env, metaclass=_SpecDocumented):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, config: Mapping | None = None, render_mode: str | None = None):
        self.engine = StagHunt.from_config(load_config(config), 1, autoreset=False)
        self.render_mode = render_mode
        self.observation_space, self.action_space = _spaces(self.engine)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return _numpy(self.engine.reset(seed), 0), {}

    def step(self, action):
        move, gaze = (int(a) for a in np.asarray(action).reshape(2))
        obs, reward, done, info = self.engine.step(torch.tensor([move]), torch.tensor([gaze]))
        return _numpy(obs, 0), float(reward[0]), bool(done[0]), False, _numpy(info, 0)

    def render(self):
        return render_frames(self.engine)[0]
