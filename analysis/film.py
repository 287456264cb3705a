"""An episode film strip: the board with the gaze point and glimpse squares, and what agent B saw.

The episode is replayed from a run's trained model, on evaluation game ``seed`` (the first
episode of ``python -m cogmodel.evaluate``'s game 0 at the same seed), without autoreset so
the last board is kept.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib import animation  # noqa: E402

from cogmodel.agent.policy import AgentPolicy  # noqa: E402
from cogmodel.config import parse_run  # noqa: E402
from cogmodel.env.engine import OUTCOMES, StagHunt  # noqa: E402
from cogmodel.env.paths import STAND  # noqa: E402
from cogmodel.env.render import render_frames  # noqa: E402
from cogmodel.train import rundir  # noqa: E402

MOVES = ("up", "down", "left", "right", "stand")
assert MOVES.index("stand") == STAND


def replay(run_dir: Path, seed: int = 1_000_000_000, greedy: bool = False) -> list[dict]:
    """One episode of the run's agent: per step the board frame (H, W, 3 uint8) before the step,
    the glimpse it saw (n_scales RGB patches), the move, the intent probabilities and the reward;
    then the final board."""
    agent, cfg = rundir.load_agent(run_dir)
    run = parse_run(cfg)
    game = StagHunt(run.env, run.cog, 1, autoreset=False, final_obs=False)
    policy = AgentPolicy(agent, greedy=greedy, generator=torch.Generator().manual_seed(seed))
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
        frames.append({"board": board, "glimpse": glimpse, "move": MOVES[int(move[0])], "reward": float(reward[0]),
                       "intent": dict(zip(game.partner_names, intent.tolist())),
                       "partner": game.partner_names[int(info["partner_policy"][0])],
                       "outcome": OUTCOMES[int(info["outcome"][0])]})
    frames.append({"board": render_frames(game)[0], "glimpse": None, "move": None, "reward": None, "intent": None,
                   "partner": frames[-1]["partner"], "outcome": frames[-1]["outcome"]})
    return frames


def _draw(axes_row, frame: dict, t: int, n_scales: int) -> None:
    board_ax, patch_axes = axes_row[0], axes_row[1:]
    board_ax.imshow(frame["board"])
    title = f"step {t}" if frame["move"] is not None else f"end: {frame['outcome'].replace('_', ' ')}"
    if frame["move"] is not None:
        stag = frame["intent"].get("stag")
        title += f": {frame['move']}, r={frame['reward']:+.2f}" + (f", P(stag)={stag:.2f}" if stag is not None else "")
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


def film_strip(frames: list[dict], max_rows: int = 12) -> plt.Figure:
    """Rows of (board, the glimpse's patches finest first) for the steps of ``frames``: the first
    ``max_rows - 1`` and the final board."""
    n_scales = len(frames[0]["glimpse"])
    steps = list(range(len(frames)))
    if len(steps) > max_rows:
        steps = steps[:max_rows - 1] + steps[-1:]
    fig, axes = plt.subplots(len(steps), 1 + n_scales, figsize=(1.6 * (1 + n_scales) + 1.2, 1.9 * len(steps)),
                             gridspec_kw={"width_ratios": [2.2] + [1] * n_scales}, squeeze=False)
    for row, t in zip(axes, steps):
        _draw(row, frames[t], t, n_scales)
    fig.suptitle(f"One episode (A follows the {frames[0]['partner']} policy): the board with gaze (cross) and "
                 f"glimpse squares; what B saw", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.25 / fig.get_figheight()))  # room for the title above the first row
    return fig


def film_gif(frames: list[dict], path: Path, ms_per_frame: int = 700) -> Path:
    """The episode as an animated GIF (Pillow, matplotlib's own writer) at ``path``."""
    n_scales = len(frames[0]["glimpse"])
    fig, axes = plt.subplots(1, 1 + n_scales, figsize=(8, 2.6), gridspec_kw={"width_ratios": [2.2] + [1] * n_scales})

    def show(t: int):
        for ax in axes:
            ax.clear()
        _draw(axes, frames[t], t, n_scales)
        return list(axes)

    anim = animation.FuncAnimation(fig, show, frames=len(frames), interval=ms_per_frame)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(path, writer=animation.PillowWriter(fps=1000 / ms_per_frame))
    plt.close(fig)
    return path
