"""Pictures of the board for people: the state image with the gaze and the glimpse squares over it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from cogmodel.env.engine import StagHunt

GAZE_COLOUR = (255, 214, 0)
SQUARE_COLOURS = ((255, 255, 255), (255, 214, 0), (255, 140, 0), (200, 0, 200))


def render_frames(game: StagHunt, idx: torch.Tensor | None = None) -> np.ndarray:
    """(B, H_px, W_px, 3) uint8 frames of games ``idx``: the board, each glimpse patch's square
    (finest first) and the actual gaze point as a cross."""
    idx = game.rows if idx is None else idx
    frames = (game.images(idx).permute(0, 2, 3, 1).numpy() * 255).round().astype(np.uint8)
    h_px, w_px = game.env.image_px
    origins = game.sensor.origins(game.gaze_xy[idx]).numpy()  # (B, S, 2) level px
    p = game.cog.patch_px
    for f, frame in enumerate(frames):
        for i in range(game.cog.n_scales):
            k = game.cog.block_px(i)
            x0, y0 = origins[f, i] * k
            colour = SQUARE_COLOURS[i % len(SQUARE_COLOURS)]
            _rect(frame, x0, y0, x0 + p * k - 1, y0 + p * k - 1, colour)
        gx, gy = ((game.gaze_xy[idx[f]].numpy() + 1) / 2 * (w_px, h_px)).astype(int)
        for d in range(-4, 5):
            _dot(frame, gx + d, gy, GAZE_COLOUR)
            _dot(frame, gx, gy + d, GAZE_COLOUR)
    return frames


def _dot(frame: np.ndarray, x: int, y: int, colour) -> None:
    if 0 <= y < frame.shape[0] and 0 <= x < frame.shape[1]:
        frame[y, x] = colour


def _rect(frame: np.ndarray, x0: int, y0: int, x1: int, y1: int, colour) -> None:
    h, w = frame.shape[:2]
    xs, ys = slice(max(x0, 0), min(x1, w - 1) + 1), slice(max(y0, 0), min(y1, h - 1) + 1)
    for y in (y0, y1):
        if 0 <= y < h:
            frame[y, xs] = colour
    for x in (x0, x1):
        if 0 <= x < w:
            frame[ys, x] = colour
