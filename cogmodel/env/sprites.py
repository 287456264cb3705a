"""What each cell looks like, drawn by the project itself (the model, section 2).

A cell shows one object (nothing, the stag or a plant) and any agents on top of it (none, A,
B, or both side by side). Each combination is one *cell type* with its own RGB sprite, so the
state image is a tiling of sprites and the glimpse sensor can read its pyramid from them
(cogmodel/vision/glimpse.py). Type 0 is the black outside of the image.
"""

from __future__ import annotations

import numpy as np
import torch

OBJECTS = ("empty", "stag", "plant")
AGENTS = ("none", "A", "B", "AB")
N_TYPES = 1 + len(OBJECTS) * len(AGENTS)

BACKGROUND = (0.92, 0.91, 0.86)
GRID_LINE = (0.72, 0.72, 0.70)
STAG = (0.52, 0.33, 0.14)
ANTLER = (0.33, 0.20, 0.08)
PLANT = (0.18, 0.58, 0.22)
STEM = (0.30, 0.42, 0.16)
AGENT_A = (0.86, 0.18, 0.16)
AGENT_B = (0.16, 0.36, 0.90)

SUPERSAMPLE = 4  # sub-pixels per px side, for anti-aliased edges


def cell_type(obj: torch.Tensor, agents: torch.Tensor) -> torch.Tensor:
    """Cell type from object code (index into OBJECTS) and agent code (index into AGENTS)."""
    return 1 + obj * len(AGENTS) + agents


def _ellipse(u, v, cu, cv, ru, rv):
    return ((u - cu) / ru) ** 2 + ((v - cv) / rv) ** 2 <= 1.0


def _segment(u, v, a, b, width):
    """Points within ``width`` of the segment a-b (cell units)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    t = np.clip(((u - a[0]) * d[0] + (v - a[1]) * d[1]) / (d @ d), 0.0, 1.0)
    return (u - a[0] - t * d[0]) ** 2 + (v - a[1] - t * d[1]) ** 2 <= width**2


def _stag(u, v):
    body = _ellipse(u, v, 0.5, 0.62, 0.30, 0.17)
    head = _ellipse(u, v, 0.5, 0.38, 0.11, 0.12)
    legs = _segment(u, v, (0.32, 0.7), (0.30, 0.92), 0.035) | _segment(u, v, (0.68, 0.7), (0.70, 0.92), 0.035)
    antlers = np.zeros_like(body)
    for side in (-1, 1):
        antlers |= _segment(u, v, (0.5 + 0.06 * side, 0.30), (0.5 + 0.22 * side, 0.08), 0.03)
        antlers |= _segment(u, v, (0.5 + 0.15 * side, 0.17), (0.5 + 0.30 * side, 0.16), 0.03)
    return [(body | head | legs, STAG), (antlers, ANTLER)]


def _plant(u, v):
    stem = _segment(u, v, (0.5, 0.9), (0.5, 0.45), 0.04)
    leaves = (
        _ellipse(u, v, 0.5, 0.32, 0.13, 0.20)
        | _ellipse(u, v, 0.32, 0.55, 0.16, 0.10)
        | _ellipse(u, v, 0.68, 0.55, 0.16, 0.10)
    )
    return [(stem, STEM), (leaves, PLANT)]


def _agent(u, v, cu, scale):
    """A pawn: head and body, the same shape for both agents."""
    head = _ellipse(u, v, cu, 0.5 - 0.16 * scale, 0.10 * scale, 0.10 * scale)
    body = _ellipse(u, v, cu, 0.5 + 0.14 * scale, 0.17 * scale, 0.22 * scale) & (v <= 0.5 + 0.30 * scale)
    return head | body


def _layers(obj: str, agents: str, u, v):
    layers = [(np.ones_like(u, bool), BACKGROUND), ((u < 1 / 32) | (v < 1 / 32), GRID_LINE)]
    if obj == "stag":
        layers += _stag(u, v)
    elif obj == "plant":
        layers += _plant(u, v)
    if agents == "A":
        layers.append((_agent(u, v, 0.5, 1.0), AGENT_A))
    elif agents == "B":
        layers.append((_agent(u, v, 0.5, 1.0), AGENT_B))
    elif agents == "AB":
        layers.append((_agent(u, v, 0.3, 0.75), AGENT_A))
        layers.append((_agent(u, v, 0.7, 0.75), AGENT_B))
    return layers


def draw_sprites(cell_px: int) -> torch.Tensor:
    """All cell types' sprites: (N_TYPES, 3, cell_px, cell_px) float32 RGB in [0, 1]."""
    n = cell_px * SUPERSAMPLE
    v, u = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n, indexing="ij")
    sprites = np.zeros((N_TYPES, 3, cell_px, cell_px), np.float32)
    for o, obj in enumerate(OBJECTS):
        for a, agents in enumerate(AGENTS):
            img = np.zeros((n, n, 3))
            for mask, colour in _layers(obj, agents, u, v):
                img[mask] = colour
            small = img.reshape(cell_px, SUPERSAMPLE, cell_px, SUPERSAMPLE, 3).mean(axis=(1, 3))
            sprites[1 + o * len(AGENTS) + a] = small.transpose(2, 0, 1)
    return torch.from_numpy(sprites)


def tile_image(types: torch.Tensor, sprites: torch.Tensor) -> torch.Tensor:
    """Full state images (B, 3, H * cell_px, W * cell_px) from cell types (B, H, W)."""
    b, h, w = types.shape
    c = sprites.shape[-1]
    return sprites[types].permute(0, 3, 1, 4, 2, 5).reshape(b, 3, h * c, w * c)
