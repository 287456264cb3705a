"""Counter-based random numbers: one independent stream per game.

Every draw is a hash of (game seed, episode index, step, purpose, counter), so a game's events
depend only on its own seed, never on how many games share its batch or on the order of draws.
That is what makes a batch of N games seeded s..s+N-1 play the same games as N single games
seeded s..s+N-1. The hash is PCG's output permutation (Jarzynski & Olano 2020, "Hash functions
for GPU rendering") on 32-bit values held in int64 tensors.
"""

from __future__ import annotations

import math

import torch

M32 = 0xFFFFFFFF

# What a draw is for; each purpose is its own stream.
PLACE, PARTNER, NOISE, RESPAWN, PRIOR = 1, 2, 3, 4, 5  # PRIOR: the per-game parameters drawn at reset
EDGES = 6  # whether a drawn parameter is put at a bound of its prior (a prior's ``edges``)
PLAN = 7  # A's plan, drawn at reset: the switcher's first target and switch step, the hesitant one's target
PARTNER_NOISE = 8  # the noisy A's random moves, per step


def pcg(v: torch.Tensor) -> torch.Tensor:
    """A 32-bit to 32-bit hash (int64 tensors holding values in [0, 2**32))."""
    state = (v * 747796405 + 2891336453) & M32
    word = (((state >> ((state >> 28) + 4)) ^ state) * 277803737) & M32
    return (word >> 22) ^ word


def episode_key(seed: torch.Tensor, episode: torch.Tensor) -> torch.Tensor:
    """(B,) key of each game's episode, from its int64 seed and episode index."""
    h = pcg(pcg(seed & M32) ^ ((seed >> 32) & M32))
    return pcg(h ^ (episode & M32))


def bits(key: torch.Tensor, step: torch.Tensor | int, purpose: int, n: int) -> torch.Tensor:
    """(B, n) random 32-bit values for ``purpose`` at ``step`` of each game's episode ``key`` (B,)."""
    base = pcg(pcg(key ^ (torch.as_tensor(step) & M32)) ^ purpose)
    return pcg(base[:, None] ^ torch.arange(n))


def uniform(key: torch.Tensor, step: torch.Tensor | int, purpose: int, n: int) -> torch.Tensor:
    """(B, n) uniform floats in (0, 1); float64, so that all 24 random bits survive."""
    return ((bits(key, step, purpose, n) >> 8).double() + 0.5) * 2.0**-24


def normal(key: torch.Tensor, step: torch.Tensor | int, purpose: int, n: int) -> torch.Tensor:
    """(B, n) standard normal floats, by Box-Muller over 2n uniforms of the same stream."""
    u = uniform(key, step, purpose, 2 * n)
    return torch.sqrt(-2.0 * torch.log(u[:, :n])) * torch.cos(2.0 * math.pi * u[:, n:])
