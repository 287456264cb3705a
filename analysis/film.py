"""Episode film strips: the board with the gaze point and glimpse squares, and what agent B saw.

An episode is replayed from a run's trained model on evaluation board ``j``: the first episode
of the game seeded ``seed + j`` (``python -m cogmodel.evaluate``'s game ``j`` at the same
seed), without autoreset so the last board is kept. :func:`choose_films` picks the boards: the
first on which A follows a given policy, or one given by its index.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from matplotlib import animation

from cogmodel import rundir
from cogmodel.agent.load import load_agent
from cogmodel.agent.player import AgentPlayer
from cogmodel.config import parse, parse_run
from cogmodel.env.engine import OUTCOMES, StagHunt
from cogmodel.env.paths import MOVE_NAMES
from cogmodel.env.render import render_frames
from cogmodel.evaluate.people import finished

# Boards searched for a policy of A: one of probability p is missed with chance (1 - p) ** FILM_SEARCH
# (below 5e-5 for p >= 1e-4); the search reads boards without playing, about 0.1 ms each.
FILM_SEARCH = 100_000
SEARCH_BATCH = 256  # boards laid out at once: each reset also renders their glimpses


@dataclass(frozen=True)
class Film:
    """An episode to film: evaluation ``board`` j (its game is seeded ``seed + j``), and the
    option that chose it (``--film-policy stag``, ``--film-episode 3``)."""

    choice: str
    board: int


def choose_films(
    run_dir: Path,
    seed: int,
    policies: Sequence[str] | None = None,
    episodes: Sequence[int] = (),
    limit: int = FILM_SEARCH,
) -> list[Film]:
    """The boards to film with the run in ``run_dir`` at evaluation ``seed``: for each of
    ``policies`` the first board (smallest j < ``limit``) on which A follows it, then each
    board index of ``episodes``. ``policies=None`` takes every policy of positive probability
    in the run's ``env.partner_mix``, in its order, unless ``episodes`` are given.

    A's policy on a board is read off an engine reset with the boards' seeds, without playing.
    Raises ValueError, naming the option, the value and what is allowed, for an index < 0, a
    policy not in the mix or of probability 0 in it, and one on none of the first ``limit`` boards.
    """
    env, cog = parse(rundir.read_config(run_dir / rundir.CONFIG))
    mix = dict(env.partner_mix)
    possible = [name for name, p in mix.items() if p > 0]
    where = f"the env.partner_mix of the film run {run_dir} ({', '.join(f'{k}: {v:g}' for k, v in mix.items())})"
    if policies is None:
        policies = [] if episodes else possible
    for j in episodes:
        if isinstance(j, bool) or not isinstance(j, int) or j < 0:
            raise ValueError(
                f"--film-episode = {j!r} is invalid: allowed a board index >= 0 "
                f"(board j is the first episode of the evaluation game seeded {seed} + j)"
            )
    for name in policies:
        if name not in possible:
            why = "A follows it with probability 0 in" if name in mix else "it is not a policy in"
            raise ValueError(f"--film-policy = {name!r} is invalid: {why} {where}; allowed one of {possible}")
    game = StagHunt(env, cog, SEARCH_BATCH, autoreset=False, final_obs=False)
    first: dict[str, int] = {}
    for start in range(0, limit, SEARCH_BATCH):
        if set(policies) <= set(first):
            break
        game.reset(seed + start)
        drawn = [game.partner_names[i] for i in game.partner_policy.tolist()][: limit - start]
        for j, name in enumerate(drawn):
            first.setdefault(name, start + j)
    for name in policies:
        if name not in first:
            found = [n for n in possible if n in first]
            raise ValueError(
                f"--film-policy = {name!r} is invalid: A follows it on none of the first {limit} "
                f"evaluation boards, under {where}; allowed one of {found} (the policies A follows "
                f"on them), or a board by index with --film-episode"
            )
    return [Film(f"--film-policy {name}", first[name]) for name in policies] + [
        Film(f"--film-episode {j}", j) for j in episodes
    ]


def replay(run_dir: Path, seed: int | None = None, greedy: bool = False) -> list[dict]:
    """One episode of the run's agent on the board of the game seeded ``seed`` (default the run's
    first evaluation board, ``train.eval_seed``): per step the board frame (H, W, 3 uint8) before
    the step, the glimpse it saw (n_scales RGB patches), the move, the intent probabilities and
    the reward; then the final board."""
    agent, cfg = load_agent(run_dir)
    run = parse_run(cfg)
    seed = run.train.eval_seed if seed is None else seed
    game = StagHunt(run.env, run.cog, 1, autoreset=False, final_obs=False, observe=agent.observes)
    policy = AgentPlayer(agent, greedy=greedy, generator=torch.Generator().manual_seed(seed))
    obs = game.reset(seed)
    frames, done = [], False
    s = run.cog.n_scales
    while not done:
        board = render_frames(game)[0]
        glimpse = obs["glimpse"][0].reshape(s, 3, run.cog.patch_px, run.cog.patch_px).permute(0, 2, 3, 1).numpy()
        move, gaze = policy(game, obs)
        intent = torch.softmax(policy.last.intent[0], -1)
        obs, reward, terminated, info = game.step(move, gaze)
        done = bool(terminated[0])
        frames.append(
            {
                "board": board,
                "glimpse": glimpse,
                "move": MOVE_NAMES[int(move[0])],
                "reward": float(reward[0]),
                "intent": dict(zip(game.partner_names, intent.tolist())),
                "partner": game.partner_names[int(info["partner_policy"][0])],
                "outcome": OUTCOMES[int(info["outcome"][0])],
            }
        )
    frames.append(
        {
            "board": render_frames(game)[0],
            "glimpse": None,
            "move": None,
            "reward": None,
            "intent": None,
            "partner": frames[-1]["partner"],
            "outcome": frames[-1]["outcome"],
        }
    )
    return frames


def person_films(session: Path, steps: pd.DataFrame) -> list[Film]:
    """The games of a person's session to film: for each policy of A's mix, in its order, the
    first finished game (``steps``: the session's records) on which A follows it."""
    env, _ = parse(rundir.read_config(session / rundir.CONFIG))
    steps, _ = finished(steps)
    first = steps.groupby("partner_policy").game.min()
    return [Film(f"person, A follows {name}", int(first[name])) for name, _ in env.partner_mix if name in first]


def replay_person(session: Path, steps: pd.DataFrame, game: int) -> list[dict]:
    """Game ``game`` of a person's session as :func:`replay`'s frames, rebuilt from its records
    ``steps``: the board of the game seeded ``play.seed + game`` as the person first saw it, then
    after each step the recorded board with the eye where it landed (the glimpse that step
    returned), and the ideal observer's posterior where an agent's frame has its intent head's."""
    cfg = rundir.read_config(session / rundir.CONFIG)
    engine = StagHunt.from_config(cfg, 1, autoreset=False, final_obs=False)
    obs = engine.reset(int(cfg.play.seed) + game)
    rows = steps[steps.game == game].sort_values("step")
    env, s = engine.env, engine.cog.n_scales
    if rows.empty or [int(rows.stag_row.iloc[0]), int(rows.stag_col.iloc[0])] != engine.stag[0].tolist():
        raise ValueError(
            f"{session}: game {game} is not the board seeded play.seed + {game} = {int(cfg.play.seed) + game} "
            f"(its records' stag differs, or it has none): allowed a session recorded as cogmodel/play/ records it"
        )
    names, per_unit = engine.partner_names, engine.gaze.deg_per_unit.tolist()  # deg per image unit, x and y
    frames = []
    for row in rows.itertuples():
        glimpse = obs["glimpse"][0].reshape(s, 3, engine.cog.patch_px, engine.cog.patch_px).permute(0, 2, 3, 1)
        frames.append(
            {
                "board": render_frames(engine)[0],
                "glimpse": glimpse.numpy(),
                "move": MOVE_NAMES[int(row.move)],
                "reward": float(row.reward),
                "intent": None,
                "ideal": {n: float(getattr(row, f"ideal_p_{n}")) for n in names if hasattr(row, f"ideal_p_{n}")},
                "partner": row.partner_policy,
                "outcome": row.outcome,
            }
        )
        plants = [[[getattr(row, f"plant{j}_row"), getattr(row, f"plant{j}_col")] for j in range(env.n_plants)]]
        obs = engine.place(
            a_pos=[[row.a_row, row.a_col]],
            b_pos=[[row.b_row, row.b_col]],
            stag=[[row.stag_row, row.stag_col]],
            plants=plants,
            gaze_xy=[[row.gaze_x_deg / per_unit[0], row.gaze_y_deg / per_unit[1]]],
        )
    last = frames[-1]
    frames.append({**last, "board": render_frames(engine)[0], "glimpse": None, "move": None, "reward": None})
    return frames


def _draw(axes_row, frame: dict, t: int, n_scales: int) -> None:
    board_ax, patch_axes = axes_row[0], axes_row[1:]
    board_ax.imshow(frame["board"])
    title = f"step {t}" if frame["move"] is not None else f"end: {frame['outcome'].replace('_', ' ')}"
    if frame["move"] is not None:
        # an agent's intent head; a person has none, so the ideal observer's posterior instead
        belief, name = (
            (frame["intent"], "P(stag)") if frame.get("intent") else (frame.get("ideal") or {}, "ideal P(stag)")
        )
        stag = belief.get("stag")
        title += f": {frame['move']}, r={frame['reward']:+.2f}" + (f", {name}={stag:.2f}" if stag is not None else "")
    board_ax.set_title(title, fontsize=8)
    for i, ax in enumerate(patch_axes):
        if frame["glimpse"] is None:  # the final board: no glimpse is taken after the last step
            ax.axis("off")
            continue
        ax.imshow(np.clip(frame["glimpse"][i], 0, 1), interpolation="nearest")
        ax.set_title(f"patch {i + 1} ({'finest' if i == 0 else 'widest' if i == n_scales - 1 else 'mid'})", fontsize=7)
    for ax in axes_row:
        ax.set_xticks([])
        ax.set_yticks([])


def _episodes(frames: list[dict] | Sequence[list[dict]]) -> list[list[dict]]:
    """One episode's frames (a list of dicts, from :func:`replay`) as a list of one episode; a
    list of episodes as it is."""
    return [frames] if isinstance(frames[0], dict) else list(frames)


def _titles(episodes: list[list[dict]], titles: Sequence[str] | None) -> list[str]:
    if titles is None:
        return [f"A follows the {e[0]['partner']} policy" for e in episodes]
    if len(titles) != len(episodes):
        raise ValueError(f"{len(titles)} titles for {len(episodes)} episodes: allowed one title per episode")
    return list(titles)


def film_strip(
    frames: list[dict] | Sequence[list[dict]], max_rows: int = 12, titles: Sequence[str] | None = None
) -> plt.Figure:
    """Rows of (board, the glimpse's patches finest first) for the steps of an episode's
    ``frames``: the first ``max_rows - 1`` and the final board. A list of episodes gives one
    strip per episode, side by side, each headed by its title (default: A's policy)."""
    episodes = _episodes(frames)
    titles = _titles(episodes, titles)
    n_scales = len(episodes[0][0]["glimpse"])
    shown = []
    for episode in episodes:
        steps = list(range(len(episode)))
        shown.append(steps[: max_rows - 1] + steps[-1:] if len(steps) > max_rows else steps)
    n_rows = max(map(len, shown))
    fig = plt.figure(figsize=((1.6 * (1 + n_scales) + 1.2) * len(episodes), 1.9 * n_rows + 0.5), layout="constrained")
    for sub, episode, steps, title in zip(fig.subfigures(1, len(episodes), squeeze=False)[0], episodes, shown, titles):
        axes = sub.subplots(n_rows, 1 + n_scales, gridspec_kw={"width_ratios": [2.2] + [1] * n_scales}, squeeze=False)
        for row, t in zip(axes, steps):
            _draw(row, episode[t], t, n_scales)
        for ax in axes[len(steps) :].flat:  # a shorter episode leaves its last rows empty
            ax.axis("off")
        sub.suptitle(title, fontsize=9)
    fig.suptitle("The board with gaze (cross) and glimpse squares; what B saw", fontsize=9)
    return fig


def film_gif(
    frames: list[dict] | Sequence[list[dict]], path: Path, ms_per_frame: int = 700, titles: Sequence[str] | None = None
) -> Path:
    """The episode as an animated GIF (Pillow, matplotlib's own writer) at ``path``; a list of
    episodes plays side by side, each headed by its title (default: A's policy), an episode
    that ended holding its final board."""
    episodes = _episodes(frames)
    titles = _titles(episodes, titles)
    n_scales = len(episodes[0][0]["glimpse"])
    # fixed margins, not a layout engine: one recomputed per frame would shift the axes as titles change
    fig = plt.figure(figsize=(8 * len(episodes), 2.9))
    rows = []
    for sub, title in zip(fig.subfigures(1, len(episodes), squeeze=False)[0], titles):
        rows.append(sub.subplots(1, 1 + n_scales, gridspec_kw={"width_ratios": [2.2] + [1] * n_scales}))
        sub.subplots_adjust(left=0.04, right=0.96, bottom=0.04, top=0.8)
        sub.suptitle(title, fontsize=9)

    def show(t: int):
        for axes, episode in zip(rows, episodes):
            for ax in axes:
                ax.clear()
            _draw(axes, episode[min(t, len(episode) - 1)], min(t, len(episode) - 1), n_scales)
        return [ax for axes in rows for ax in axes]

    anim = animation.FuncAnimation(fig, show, frames=max(map(len, episodes)), interval=ms_per_frame)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(path, writer=animation.PillowWriter(fps=1000 / ms_per_frame))
    plt.close(fig)
    return path
