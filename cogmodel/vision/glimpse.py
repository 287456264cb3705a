"""The glimpse sensor: a retina-like pyramid of patches around the gaze (the model, section 3).

Level i of the pyramid is the image averaged over blocks of k = scale_factor**i px; patch i is
the patch_px x patch_px window of level i nearest to centring on the gaze (its origin is
rounded to that level's own pixel grid, as a fixed image pyramid does), so it covers
patch_px * k image px, with zeros outside the image. Each patch is then blurred with a Gaussian
of sigma_i = rho_smear * 2**i px of the reduced patch; the kernel is truncated at 3 sigma and
renormalised at the patch border, so a uniform patch stays uniform.

That is ``cog.acuity=pyramid``. With ``cog.acuity=eccentricity`` the patches are cut the same
way, and each reduced px is instead blurred by its own eccentricity, as in Geisler & Perry
(1998)'s foveated images (:func:`eccentricity_sigma_deg`, :func:`eccentricity_blurs`).

The engine reads the pyramid straight from the cell sprites (:meth:`GlimpseSensor.from_cells`):
because k divides the cell size, every level is a tiling of pre-averaged sprites, and a patch
costs one look-up per output value instead of rendering and averaging the full image.
:meth:`GlimpseSensor.from_image` computes the same patches from any image the slow, obvious way.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from cogmodel.config import CogConfig, EnvConfig


def blur_matrix(size: int, sigma: float) -> torch.Tensor:
    """(size, size) matrix M so that M @ x @ M.T blurs a size x size image x with a Gaussian of
    ``sigma`` px, truncated at 3 sigma and renormalised where it meets the border."""
    return blur_matrices(size, torch.tensor([float(sigma)], dtype=torch.float64))[0]


def blur_matrices(size: int, sigma: torch.Tensor) -> torch.Tensor:
    """(n, size, size) :func:`blur_matrix` for each of ``sigma`` (n,) px at once, the same
    arithmetic in float64 (so each matrix is the one :func:`blur_matrix` makes at that sigma)."""
    sigma = sigma.double()[:, None, None]
    smear = sigma > 0.0
    safe = torch.where(smear, sigma, 1.0)  # sigma 0 is the identity, not a division by 0
    pos = torch.arange(size, dtype=torch.float64)
    d = pos[:, None] - pos[None, :]
    w = torch.exp(-0.5 * (d / safe) ** 2) * (d.abs() <= torch.ceil(3.0 * safe))
    m = w / w.sum(dim=2, keepdim=True)
    return torch.where(smear, m, torch.eye(size, dtype=torch.float64)).float()


def scale_blurs(rho_smear: torch.Tensor, n_scales: int, size: int) -> torch.Tensor:
    """(n, S, size, size) blur matrices of every scale i (sigma_i = rho_smear * 2**i px) for
    each game's ``rho_smear`` (n,)."""
    sigma = rho_smear.double()[:, None] * torch.tensor([2.0**i for i in range(n_scales)], dtype=torch.float64)
    return blur_matrices(size, sigma.flatten()).view(-1, n_scales, size, size)


# Geisler & Perry (1998)'s fit of human contrast thresholds, CT(f, e) = CT0 exp(alpha f (e + e2) / e2):
# the minimum threshold and the decay constant (deg). The highest visible frequency at eccentricity
# e (CT = 1) is f_c(e) = e2 ln(1 / CT0) / (alpha (e + e2)) cycles/deg; e2 is cog.half_res_deg.
GP_CT0, GP_ALPHA = 1.0 / 64.0, 0.106


def eccentricity_sigma_deg(e_deg: torch.Tensor, half_res_deg: float) -> torch.Tensor:
    """Blur sigma (deg) at eccentricities ``e_deg`` (deg): the Gaussian whose amplitude response
    exp(-2 pi^2 sigma^2 f^2) is 1/2 at Geisler & Perry's cutoff f_c(e), so sigma = sqrt(ln 2 / 2)
    / (pi f_c(e)) grows linearly with e and doubles its foveal value (0.0048 deg) at e = e2."""
    f_c = half_res_deg * math.log(1.0 / GP_CT0) / (GP_ALPHA * (e_deg + half_res_deg))
    return math.sqrt(math.log(2.0) / 2.0) / (math.pi * f_c)


def eccentricity_blurs(cog: CogConfig, px_per_deg: float) -> torch.Tensor:
    """(S, p*p, p*p) matrices W_i of ``cog.acuity=eccentricity``: reduced px q of patch i (row
    major) is W_i[q] @ the patch's px. Its kernel is :func:`blur_matrix`'s Gaussian (truncated at
    3 sigma per axis and renormalised at the patch border) at the sigma :func:`eccentricity_sigma_deg`
    gives at q's eccentricity, in the patch's own px (2**i image px each). The eccentricity is
    q's centre's distance from the patch's centre, which lies within half a patch px of the gaze
    (:func:`patch_origins`), so each scale has one matrix for every game."""
    p = cog.patch_px
    offset = torch.arange(p, dtype=torch.float64) + 0.5 - p / 2  # patch px from the patch's centre
    qy, qx = torch.arange(p).repeat_interleave(p), torch.arange(p).repeat(p)  # (p*p,) each px's row, column
    q = torch.arange(p * p)
    out = []
    for i in range(cog.n_scales):
        k = cog.block_px(i)
        e_deg = torch.hypot(offset[qy], offset[qx]) * k / px_per_deg
        rows = blur_matrices(p, eccentricity_sigma_deg(e_deg, cog.half_res_deg) * px_per_deg / k)  # (p*p, p, p)
        out.append((rows[q, qy][:, :, None] * rows[q, qx][:, None, :]).reshape(p * p, p * p))
    return torch.stack(out)


def patch_origins(gaze_xy: torch.Tensor, half_px: torch.Tensor, block: torch.Tensor, patch_px: int) -> torch.Tensor:
    """(B, S, 2) top-left level px (x, y) of each patch at gaze ``gaze_xy`` (B, 2): the gaze in
    level px (``block`` (S,) image px per level px, ``half_px`` half the image's (width, height)),
    minus half a patch, rounded half up."""
    gaze_px = (gaze_xy + 1.0) * half_px.to(gaze_xy.dtype)
    return torch.floor(gaze_px[:, None, :] / block[None, :, None] + (0.5 - patch_px / 2)).long()


class GlimpseSensor:
    """Cuts the glimpse pyramid (B, n_scales * 3, patch_px, patch_px) at gaze positions."""

    def __init__(self, env: EnvConfig, cog: CogConfig, sprites: torch.Tensor):
        self.env, self.cog = env, cog
        p, s, c = cog.patch_px, cog.n_scales, env.cell_px
        self.image_px = env.image_px
        self.block = torch.tensor([cog.block_px(i) for i in range(s)])  # (S,) image px per level px
        self.level_cell = c // self.block  # (S,) level px per cell side
        self.blur = torch.stack([blur_matrix(p, cog.rho_smear * 2**i) for i in range(s)])  # (S, p, p)
        self.blur_t = self.blur.transpose(1, 2).contiguous()
        # The same, once per colour plane: batch index = channel * S + scale.
        self.blur_y, self.blur_x = self.blur.repeat(3, 1, 1), self.blur_t.repeat(3, 1, 1)
        self.smear = cog.rho_smear > 0.0
        # cog.acuity=eccentricity: one (p*p, p*p) matrix per scale in place of the pyramid's blur,
        # transposed to multiply rows of patches.
        self.foveate = None
        if cog.acuity == "eccentricity":
            self.foveate = eccentricity_blurs(cog, env.px_per_deg).transpose(1, 2).contiguous()
        # Per level, every cell type's sprite averaged over k x k blocks, as rows (type, y, x) -> RGB,
        # all levels in one table so one gather reads every scale.
        tables, offsets, start = [], [], 0
        for i in range(s):
            k = cog.block_px(i)
            level = F.avg_pool2d(sprites, k) if k > 1 else sprites  # (K, 3, c/k, c/k)
            tables.append(level.permute(0, 2, 3, 1).reshape(-1, 3))
            offsets.append(start)
            start += tables[-1].shape[0]
        self.table = torch.cat(tables)
        self.planes = self.table.t().contiguous()  # (3, rows): one colour plane per row
        # The blur is a convex combination, so with every value in [0, 1) no rounding can leave
        # the observation space [0, 1] and the patches need no clamp.
        if not (0.0 <= float(self.table.min()) and float(self.table.max()) <= 1.0 - 1e-3):
            raise ValueError("sprite colours must lie in [0, 0.999]")
        # Cells of outside border around the grid, enough for the widest patch anywhere on it.
        self.pad = math.ceil(p * cog.block_px(s - 1) / 2 / c) + 1
        # Constants of the index arithmetic in from_cells, int32 because that is its hot loop.
        self.level_offset = torch.tensor(offsets, dtype=torch.int32)[:, None, None]  # (S, 1, 1)
        self.cell_size = self.level_cell.int()[:, None, None, None]  # (S, 1, 1, 1) level px per cell
        self.arange_p = torch.arange(p, dtype=torch.int32)
        h_px, w_px = self.image_px
        self.half_px = torch.tensor([w_px / 2, h_px / 2])
        self._scratch: dict[str, torch.Tensor] = {}

    def scratch(self, name: str, shape: tuple[int, ...], dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """A contiguous buffer ``name`` of ``shape``, its contents undefined, reused from call to
        call (grown where a call needs more). :meth:`from_cells` writes its intermediates here,
        never its result: a new tensor of megabytes comes from fresh pages of memory, and at 256
        games those page faults cost a third of a step (docs/decisions.md, "The eyes and the glimpse")."""
        size = math.prod(shape)
        buf = self._scratch.get(name)
        if buf is None or buf.numel() < size or buf.dtype != dtype:
            buf = self._scratch[name] = torch.empty(size, dtype=dtype)
        return buf[:size].view(shape)

    def origins(self, gaze_xy: torch.Tensor) -> torch.Tensor:
        """(B, S, 2) top-left level px (x, y) of each patch (see :func:`patch_origins`)."""
        return patch_origins(gaze_xy, self.half_px, self.block, self.cog.patch_px)

    def from_cells(self, types: torch.Tensor, gaze_xy: torch.Tensor, blur: torch.Tensor | None = None) -> torch.Tensor:
        """The pyramid from cell types (B, H, W) (see cogmodel/env/sprites.py) at ``gaze_xy`` (B, 2).

        ``blur`` (B, S, p, p) gives each game its own blur matrices (:func:`scale_blurs`);
        without it every game is blurred at ``cog.rho_smear``. With ``cog.acuity=eccentricity``
        every game is blurred by eccentricity (:func:`eccentricity_blurs`), and there is no ``blur``
        (the prior cannot draw rho_smear there)."""
        return self.cut(self.colour_index(types, gaze_xy), types.shape[0], blur)

    def colour_index(self, types: torch.Tensor, gaze_xy: torch.Tensor) -> torch.Tensor:
        """(S * p * B * p,) int32: for each reduced px of each patch, in the layout (S, y, B, x),
        its row of the sprite table ``planes``, from cell types (B, H, W) at ``gaze_xy`` (B, 2).
        A view of a reused buffer (:meth:`scratch`), valid until the next call."""
        b, h, w = types.shape
        pad, p, s = self.pad, self.cog.patch_px, self.cog.n_scales
        hp, wp = h + 2 * pad, w + 2 * pad
        padded = types.new_zeros(b, hp, wp, dtype=torch.int32)
        padded[:, pad : pad + h, pad : pad + w] = types
        # Per scale and axis, the level px the patch covers, their (padded) cell and the level
        # px within that cell: (S, 2, B, p), small.
        level_px = self.origins(gaze_xy).permute(1, 2, 0).int()[..., None] + self.arange_p
        cell = torch.div(level_px, self.cell_size, rounding_mode="floor")
        inner = level_px - cell * self.cell_size
        (xs, ys), (ox, oy) = (cell + pad).unbind(1), inner.unbind(1)
        # Index layout (S, y, B, x): both blurs are then plain matrix products. The large
        # intermediates go to reused buffers (:meth:`scratch`); integer sums are exact in any order.
        rows = ((ys + torch.arange(0, b * hp, hp, dtype=torch.int32)[:, None]) * wp).permute(0, 2, 1)
        index = self.scratch("index", (s, p, b, p), torch.int32)
        torch.add(rows[..., None], xs[:, None], out=index)
        cell_type = torch.index_select(
            padded.view(-1), 0, index.view(-1), out=self.scratch("cell_type", (s * p * b * p,), torch.int32)
        )
        m = self.cell_size[:, 0]  # (S, 1, 1)
        row_off = (self.level_offset + oy * m).permute(0, 2, 1)  # (S, y, B): table row of (level, y)
        torch.mul(cell_type.view(s, p, b, p), (m * m)[..., None], out=index)
        index.add_(row_off[..., None]).add_(ox[:, None])
        return index.view(-1)

    def cut(self, index: torch.Tensor, b: int, blur: torch.Tensor | None = None) -> torch.Tensor:
        """(B, S * 3, p, p) pyramid of ``b`` games from their :meth:`colour_index`: the colour
        gather, both blurs (``blur`` as in :meth:`from_cells`) and the layout, always into a new
        tensor (never a view of a buffer)."""
        p, s = self.cog.patch_px, self.cog.n_scales
        patches = torch.index_select(self.planes, 1, index, out=self.scratch("patches", (3, s * p * b * p)))
        patches = patches.view(3 * s, p * b, p)  # (RGB, S, y, B, x)
        if self.foveate is not None:  # one product per scale: (RGB B, y x) rows times its matrix
            rows = patches.view(3, s, p, b, p).permute(1, 0, 3, 2, 4).reshape(s, 3 * b, p * p)
            foveated = torch.bmm(rows, self.foveate)  # (S, RGB B, y x)
            out = torch.empty(b, s * 3, p, p)
            out.view(b, s, 3, p, p).copy_(foveated.view(s, 3, b, p, p).permute(2, 0, 1, 3, 4))
            return out
        if blur is not None:  # per game: one small product per (game, scale), x first as below
            # Two float buffers in turn: each product reads one and writes the other.
            per_game = self.scratch("blurred_x", (b * s, p * 3, p))  # (B S, y RGB, x)
            per_game.view(b, s, p, 3, p).copy_(patches.view(3, s, p, b, p).permute(3, 1, 2, 0, 4))
            blurred_x = torch.bmm(
                per_game, blur.transpose(2, 3).reshape(b * s, p, p), out=self.scratch("patches", (b * s, p * 3, p))
            )
            per_game = torch.bmm(
                blur.reshape(b * s, p, p),
                blurred_x.view(b * s, p, 3 * p),
                out=self.scratch("blurred_x", (b * s, p, 3 * p)),
            )  # (B S, y, RGB x)
            out = torch.empty(b, s * 3, p, p)
            out.view(b, s, 3, p, p).copy_(per_game.view(b, s, p, 3, p).permute(0, 1, 3, 2, 4))
            return out
        if self.smear:  # each blur is one matrix product per (channel, scale), in the gather's layout
            blurred_x = torch.bmm(patches, self.blur_x, out=self.scratch("blurred_x", (3 * s, p * b, p)))
            patches = torch.bmm(
                self.blur_y, blurred_x.view(3 * s, p, b * p), out=self.scratch("patches", (3 * s, p, b * p))
            )
        out = torch.empty(b, s * 3, p, p)
        out.view(b, s, 3, p, p).copy_(patches.view(3, s, p, b, p).permute(3, 1, 0, 2, 4))
        return out

    def from_image(self, image: torch.Tensor, gaze_xy: torch.Tensor, blur: torch.Tensor | None = None) -> torch.Tensor:
        """The pyramid from full images (B, 3, H_px, W_px) at ``gaze_xy`` (B, 2), level by level
        (``blur`` as in :meth:`from_cells`)."""
        b = image.shape[0]
        p, s = self.cog.patch_px, self.cog.n_scales
        origins = self.origins(gaze_xy)
        out = []
        for i in range(s):
            k = self.cog.block_px(i)
            level = F.pad(F.avg_pool2d(image, k) if k > 1 else image, (p, p, p, p))
            x0 = origins[:, i, 0] + p
            y0 = origins[:, i, 1] + p
            ys = (y0[:, None] + self.arange_p)[:, :, None]
            xs = (x0[:, None] + self.arange_p)[:, None, :]
            out.append(level[torch.arange(b)[:, None, None], :, ys, xs].permute(0, 3, 1, 2))
        return self._smear(torch.stack(out, dim=1), blur).reshape(b, s * 3, p, p)

    def _smear(self, patches: torch.Tensor, blur: torch.Tensor | None = None) -> torch.Tensor:
        """Blur (B, S, 3, p, p) patches, each scale with its own sigma (each game with its own
        matrices ``blur`` (B, S, p, p) where given)."""
        if self.foveate is not None:
            b, s, c, p, _ = patches.shape
            return (patches.reshape(b, s, c, p * p) @ self.foveate[None]).view(b, s, c, p, p)
        if blur is not None:
            return blur[:, :, None] @ patches @ blur.transpose(2, 3)[:, :, None]
        if not self.smear:
            return patches.contiguous()
        return self.blur[None, :, None] @ patches @ self.blur_t[None, :, None]


def as_seen(
    pyramid: torch.Tensor, origins: torch.Tensor, block: torch.Tensor, image_px: tuple[int, int]
) -> torch.Tensor:
    """(3, H_px, W_px) what a person shown one game's glimpse sees (the play app's display):
    each image px shows the finest patch of ``pyramid`` (S * 3, p, p) that covers it, upsampled
    by its level's ``block`` (S,) px, placed at its ``origins`` (S, 2) level px (x, y); px that
    no patch covers are black."""
    h, w = image_px
    s, p = len(block), pyramid.shape[-1]
    out = torch.zeros(3, h, w, dtype=pyramid.dtype)
    for i in reversed(range(s)):  # coarsest first, each finer patch drawn over it
        k = int(block[i])
        x0, y0 = (int(v) * k for v in origins[i])
        up = pyramid[3 * i : 3 * i + 3].repeat_interleave(k, 1).repeat_interleave(k, 2)  # (3, p k, p k)
        ys, xs = slice(max(0, y0), min(h, y0 + p * k)), slice(max(0, x0), min(w, x0 + p * k))
        out[:, ys, xs] = up[:, ys.start - y0 : ys.stop - y0, xs.start - x0 : xs.stop - x0]
    return out
