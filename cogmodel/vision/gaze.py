"""Gaze: aiming at cells, saccades with ocular motor noise, their durations and costs (the model, section 2).

Positions are image coordinates x, y in [-1, 1] (x to the right, y down; -1 and 1 are the image
edges). Degrees are visual angle from the image centre along the same axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cogmodel.config import CogConfig, EnvConfig


@dataclass
class Saccade:
    """The result of one gaze action per environment (all (B,) or (B, 2) tensors)."""

    gaze_xy: torch.Tensor  # where the eye lands, image coordinates
    amplitude_deg: torch.Tensor  # 0 when fixation is held
    saccade_ms: torch.Tensor  # 0 when fixation is held
    cost: torch.Tensor  # gaze cost (reward units, paid as a negative reward)


@dataclass
class EyeParams:
    """Per-game values of the saccade law and the gaze cost, each a (B,) float32 tensor in the
    unit of the ``cog`` key of the same name; :meth:`Gaze.saccade` reads them instead of ``cog``'s."""

    rho_ocular: torch.Tensor  # deg/deg
    saccade_ms_per_deg: torch.Tensor  # ms/deg
    saccade_ms_intercept: torch.Tensor  # ms
    fixation_ms: torch.Tensor  # ms
    gaze_cost_weight: torch.Tensor  # reward per second of gaze time


EYE_PARAMS = tuple(EyeParams.__dataclass_fields__)


class Gaze:
    """Gaze geometry and the saccade law for one game and one set of eye parameters."""

    def __init__(self, env: EnvConfig, cog: CogConfig):
        self.cog = cog
        h_px, w_px = env.image_px
        # Degrees per unit of image coordinate along x and along y (half the image per unit).
        self.deg_per_unit = torch.tensor([w_px / 2, h_px / 2]) / env.px_per_deg
        rows, cols = torch.meshgrid(torch.arange(env.height), torch.arange(env.width), indexing="ij")
        # Gaze action g aims at the centre of cell (g // width, g % width).
        self.cell_xy = torch.stack(
            [(2 * cols.flatten() + 1) / env.width - 1, (2 * rows.flatten() + 1) / env.height - 1], dim=1
        )
        # The gaze action of the cell nearest the image centre.
        self.centre_action = (env.height // 2) * env.width + env.width // 2
        # On an odd grid the centre cell's aim is the first fixation, so aiming there holds it.
        self.first_action = self.centre_action if env.height % 2 and env.width % 2 else -1

    def to_deg(self, xy: torch.Tensor) -> torch.Tensor:
        """Image coordinates to degrees from the image centre."""
        return xy * self.deg_per_unit

    def saccade(
        self,
        gaze_xy: torch.Tensor,
        action: torch.Tensor,
        previous: torch.Tensor,
        noise: torch.Tensor,
        eyes: EyeParams | None = None,
        landing: torch.Tensor | None = None,
    ) -> Saccade:
        """Apply gaze ``action`` (B,) from actual position ``gaze_xy`` (B, 2).

        The same action as ``previous`` holds fixation: no movement, noise or saccade time.
        Otherwise the eye lands at aim + N(0, (rho_ocular * amplitude)^2) degrees on each axis,
        clipped to the image; ``noise`` (B, 2) holds the standard normal draws. ``eyes`` gives
        each game its own parameters; without it every game has ``cog``'s (the same arithmetic,
        on Python floats instead of (B,) tensors).

        ``landing`` (B, 2), image coordinates, is where a person's eye is (the play app's
        pointer): the eye is there whatever the action, and a new action's amplitude is the
        distance from ``gaze_xy`` to it (a person's own motor noise is in the pointer already).
        """
        cog = self.cog if eyes is None else eyes
        aim = self.cell_xy[action] if landing is None else landing.clamp(-1.0, 1.0)
        hold = action == previous
        amplitude = torch.linalg.vector_norm(self.to_deg(aim - gaze_xy), dim=1)
        amplitude = torch.where(hold, 0.0, amplitude)
        if landing is not None:
            return self._timed(aim, amplitude, hold, cog)
        landing = aim + noise * (cog.rho_ocular * amplitude)[:, None] / self.deg_per_unit
        landed = torch.where(hold[:, None], gaze_xy, landing.clamp(-1.0, 1.0))
        return self._timed(landed, amplitude, hold, cog)

    @staticmethod
    def _timed(landed: torch.Tensor, amplitude: torch.Tensor, hold: torch.Tensor, cog) -> Saccade:
        """The saccade to ``landed`` with its duration and the step's gaze cost."""
        saccade_ms = torch.where(hold, 0.0, cog.saccade_ms_per_deg * amplitude + cog.saccade_ms_intercept)
        cost = cog.gaze_cost_weight * (saccade_ms + cog.fixation_ms) / 1000.0
        return Saccade(landed, amplitude, saccade_ms, cost)
