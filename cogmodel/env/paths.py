"""Shortest paths on the grid, batched: distance fields and the move that follows them.

Tie rule (the model, section 1, asks for a fixed one): among equally short next steps the first of
UP, DOWN, LEFT, RIGHT is taken, so an unobstructed path first closes the row gap, then the
column gap; among equally near cells (Manhattan) the first in row-major order is taken.
"""

from __future__ import annotations

import torch

UP, DOWN, LEFT, RIGHT, STAND = range(5)
MOVE_NAMES = ("up", "down", "left", "right", "stand")  # by action, as films and logs print them
N_MOVES = len(MOVE_NAMES)
# (row, col) displacement of each move, indexed by action.
DELTAS = torch.tensor([[-1, 0], [1, 0], [0, -1], [0, 1], [0, 0]])
INF = float("inf")


def distance_fields(targets: torch.Tensor, blocked: torch.Tensor) -> torch.Tensor:
    """Steps from every cell to ``targets`` without entering a ``blocked`` cell.

    targets: (B, 2) long (row, col); blocked: (B, H, W) bool (the target itself never counts).
    Returns (B, H + 2, W + 2) float with a border of inf around the grid (so neighbour look-ups
    need no bounds checks); unreachable cells, blocked ones included, are inf.
    """
    b, h, w = blocked.shape
    rows = torch.arange(b)
    walls = blocked.clone()
    walls[rows, targets[:, 0], targets[:, 1]] = False
    dist = torch.full((b, h + 2, w + 2), INF)
    dist[rows, targets[:, 0] + 1, targets[:, 1] + 1] = 0.0
    inner = dist[:, 1:-1, 1:-1]  # a view: relaxed in place
    for _ in range(h * w):  # Bellman-Ford relaxation; a path has at most h*w - 1 steps
        step = (
            torch.minimum(
                torch.minimum(dist[:, :-2, 1:-1], dist[:, 2:, 1:-1]),
                torch.minimum(dist[:, 1:-1, :-2], dist[:, 1:-1, 2:]),
            )
            + 1.0
        )
        step = torch.minimum(step, inner).masked_fill_(walls, INF)
        if torch.equal(step, inner):
            break
        inner.copy_(step)
    return dist


def move_along(pos: torch.Tensor, field: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The move that follows ``field`` (from :func:`distance_fields`) from ``pos`` to ``target``.

    STAND on the target; the plain Manhattan path (rows first) when no free path exists.
    pos, target: (B, 2) long; field: (B, H + 2, W + 2). Returns (B,) long actions.
    """
    b = pos.shape[0]
    rows = torch.arange(b)
    neigh = pos[:, None, :] + DELTAS.to(pos.device)[None, :4, :] + 1  # (B, 4, 2) in padded coordinates
    values = field[rows[:, None], neigh[..., 0], neigh[..., 1]]  # (B, 4)
    best, move = values.min(dim=1)  # min returns the first minimum: the documented tie rule
    dr, dc = (target - pos).unbind(1)
    manhattan = torch.where(dr < 0, UP, torch.where(dr > 0, DOWN, torch.where(dc < 0, LEFT, RIGHT)))
    move = torch.where(torch.isinf(best), manhattan, move)
    return torch.where((dr == 0) & (dc == 0), STAND, move)


def nearest(pos: torch.Tensor, cells: torch.Tensor, width: int) -> torch.Tensor:
    """Index of the cell in ``cells`` (B, K, 2) nearest to ``pos`` (B, 2) by Manhattan distance;
    ties go to the cell first in row-major order. Returns (B,) long."""
    dist = (cells - pos[:, None, :]).abs().sum(-1)
    order = cells[..., 0] * width + cells[..., 1]
    return (dist * (1 << 24) + order).argmin(dim=1)  # distance first, then cell order


def step_pos(pos: torch.Tensor, move: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Positions after ``move``; a move off the grid leaves the agent in place."""
    new = pos + DELTAS.to(pos.device)[move]  # .to: a no-op on the CPU
    new[:, 0].clamp_(0, height - 1)
    new[:, 1].clamp_(0, width - 1)
    return new


def cell_index(pos: torch.Tensor, width: int) -> torch.Tensor:
    """Row-major cell index of (..., 2) (row, col) positions."""
    return pos[..., 0] * width + pos[..., 1]
