"""Cutting a rollout into episode segments, so the update runs the LSTM over whole sequences.

A rollout holds ``T`` steps of ``B`` games. Every episode starts from a zero memory, so each
game's column splits into segments at episode starts: the first segment of a column goes on
from the memory the rollout started with, every other one starts from zeros. Segments are
independent sequences; :func:`pack` lays any set of them out as one ``PackedSequence`` (sorted
longest first, time-major), which ``nn.LSTM`` runs in one call instead of a Python loop over
time steps with masks.
"""

from __future__ import annotations

from typing import NamedTuple

import torch


class Segments(NamedTuple):
    game: torch.Tensor  # (K,) the column each segment lies in
    start: torch.Tensor  # (K,) its first time step
    length: torch.Tensor  # (K,) steps
    fresh: torch.Tensor  # (K,) bool: it starts an episode (zero memory)


class Packed(NamedTuple):
    index: torch.Tensor  # (n,) flat rollout index t * B + b of each packed step, time-major
    batch_sizes: torch.Tensor  # (L,) segments still running at each time step (int64, the rollout's device)
    segments: torch.Tensor  # (K',) the packed segments, longest first


def segments(first: torch.Tensor) -> Segments:
    """The episode segments of a rollout whose (T, B) ``first`` marks observations that start
    an episode."""
    T, B = first.shape
    starts = first.T.clone()  # (B, T): walk each game's column in time order
    starts[:, 0] = True
    flat = starts.reshape(-1).nonzero().squeeze(1)
    ends = torch.cat([flat[1:], flat.new_tensor([B * T])])
    length = ends - flat
    # A segment cannot run past its column: the next column always starts a new one.
    return Segments(game=flat // T, start=flat % T, length=length, fresh=first.T.reshape(-1)[flat])


def pack(seg: Segments, chosen: torch.Tensor, num_envs: int) -> Packed:
    """The steps of segments ``chosen`` as a packed batch over a (T, B) rollout with B = ``num_envs``."""
    length = seg.length[chosen]
    order = length.argsort(descending=True, stable=True)
    chosen, length = chosen[order], length[order]
    steps = torch.arange(int(length[0]), device=length.device)[:, None]  # (L, 1)
    running = steps < length[None]  # (L, K'): a prefix of each row, as lengths are sorted
    index = (seg.start[chosen][None] + steps) * num_envs + seg.game[chosen][None]
    return Packed(index=index[running], batch_sizes=running.sum(1), segments=chosen)
