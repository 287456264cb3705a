"""The glimpse sensor (the model, section 3): geometry, area averaging, blur, fast path == slow path."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cogmodel.config import load_config, parse
from cogmodel.env.sprites import draw_sprites
from cogmodel.vision.glimpse import GlimpseSensor, blur_matrix, eccentricity_sigma_deg

from conftest import make_game


def sensor_for(env: dict | None = None, cog: dict | None = None) -> GlimpseSensor:
    e, c = parse(load_config({"env": env or {}, "cog": cog or {}}))
    return GlimpseSensor(e, c, draw_sprites(e.cell_px))


def ref_blur(size: int, sigma: float) -> np.ndarray:
    """Normalised Gaussian rows truncated at 3 sigma (written out independently)."""
    m = np.zeros((size, size))
    if sigma == 0:
        return np.eye(size)
    radius = math.ceil(3 * sigma)
    for r in range(size):
        for j in range(size):
            if abs(r - j) <= radius:
                m[r, j] = math.exp(-0.5 * ((r - j) / sigma) ** 2)
        m[r] /= m[r].sum()
    return m


def ref_pyramid(image: np.ndarray, xy, p: int, n_scales: int, factor: int, rho_smear: float) -> np.ndarray:
    """The pyramid of one (3, H, W) image at gaze ``xy`` in plain numpy loops: per scale i, the
    patch_px x patch_px window of k = factor**i px blocks (on the k-px grid) nearest to centring
    on the gaze, each block area-averaged, zeros outside, then blurred with sigma = rho * 2**i."""
    _, h, w = image.shape
    gx, gy = (xy[0] + 1) / 2 * w, (xy[1] + 1) / 2 * h
    out = []
    for i in range(n_scales):
        k = factor**i
        x0 = math.floor(gx / k - p / 2 + 0.5)
        y0 = math.floor(gy / k - p / 2 + 0.5)
        # the patch is centred on the gaze to within half a block
        assert abs((x0 + p / 2) * k - gx) <= k / 2 + 1e-9 and abs((y0 + p / 2) * k - gy) <= k / 2 + 1e-9
        patch = np.zeros((3, p, p))
        for yy in range(p):
            for xx in range(p):
                ys, xs = (y0 + yy) * k, (x0 + xx) * k
                block = np.zeros((3, k, k))
                for dy in range(k):
                    for dx in range(k):
                        if 0 <= ys + dy < h and 0 <= xs + dx < w:
                            block[:, dy, dx] = image[:, ys + dy, xs + dx]
                patch[:, yy, xx] = block.mean(axis=(1, 2))
        m = ref_blur(p, rho_smear * 2**i)
        patch = np.clip(np.einsum("ya,cab,xb->cyx", m, patch, m), 0, 1)
        out.append(patch)
    return np.concatenate(out, axis=0)


def test_block_image_maps_to_known_patch_pixels():
    # An 8 x 8 block of ones at image px rows/cols 80..87, gaze at the centre (80 px, 80 px).
    s = sensor_for(cog={"rho_smear": 0.0})
    img = torch.zeros(1, 3, 160, 160)
    img[:, :, 80:88, 80:88] = 1.0
    g = s.from_image(img, torch.zeros(1, 2))[0].view(4, 3, 16, 16)
    expected = torch.zeros(4, 3, 16, 16)
    expected[0, :, 8:16, 8:16] = 1.0  # 1 px blocks: px 72..87 -> block at 8..15
    expected[1, :, 8:12, 8:12] = 1.0  # 2 px blocks: px 64..95
    expected[2, :, 8:10, 8:10] = 1.0  # 4 px blocks: px 48..111
    expected[3, :, 8, 8] = 1.0  # 8 px blocks: px 16..143
    assert torch.equal(g, expected)


def test_single_pixel_is_area_averaged():
    s = sensor_for(cog={"rho_smear": 0.0})
    img = torch.zeros(1, 3, 160, 160)
    img[0, 1, 81, 83] = 1.0  # green channel only, row 81, col 83
    g = s.from_image(img, torch.zeros(1, 2))[0].view(4, 3, 16, 16)
    for i, (r, c, v) in enumerate([(9, 11, 1.0), (8, 9, 0.25), (8, 8, 1 / 16), (8, 8, 1 / 64)]):
        assert g[i, 1, r, c].item() == pytest.approx(v, abs=1e-7)
        assert g[i].sum().item() == pytest.approx(v, abs=1e-6)  # nothing else lit
        assert g[i, [0, 2]].abs().max().item() == 0.0


def test_widest_patch_covers_128_px():
    # ones inside px 16..143, zeros elsewhere: the widest patch (gaze at centre) is all ones
    # and its ring of blocks just outside would be zero.
    s = sensor_for(cog={"rho_smear": 0.0})
    img = torch.zeros(1, 3, 160, 160)
    img[:, :, 16:144, 16:144] = 1.0
    g = s.from_image(img, torch.zeros(1, 2))[0].view(4, 3, 16, 16)
    assert torch.equal(g[3], torch.ones(3, 16, 16))
    img2 = torch.ones(1, 3, 160, 160)
    img2[:, :, 16:144, 16:144] = 0.0
    g2 = s.from_image(img2, torch.zeros(1, 2))[0].view(4, 3, 16, 16)
    assert g2.abs().max().item() == 0.0


def test_ramp_image_area_average():
    s = sensor_for(cog={"rho_smear": 0.0})
    x = torch.arange(160, dtype=torch.float32)
    img = torch.zeros(1, 3, 160, 160)
    img[0, 0] = (x / 159)[None, :]  # horizontal ramp in red
    img[0, 2] = (x / 159)[:, None]  # vertical ramp in blue
    g = s.from_image(img, torch.zeros(1, 2))[0].view(4, 3, 16, 16)
    for i, (x0, k) in enumerate([(72, 1), (64, 2), (48, 4), (16, 8)]):
        cols = x0 + k * torch.arange(16)
        expected = (cols + (k - 1) / 2) / 159  # the mean of k consecutive columns
        assert torch.allclose(g[i, 0], expected[None, :].expand(16, 16), atol=1e-6)
        assert torch.allclose(g[i, 2], expected[:, None].expand(16, 16), atol=1e-6)
        assert g[i, 1].abs().max().item() == 0.0


@pytest.mark.parametrize("xy", [(-1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (1.0, -1.0)])
def test_zeros_outside_the_image_at_corners(xy):
    s = sensor_for(cog={"rho_smear": 0.0})
    g = s.from_image(torch.ones(1, 3, 160, 160), torch.tensor([xy]))[0].view(4, 3, 16, 16)
    expected = torch.zeros(16, 16)
    rows = slice(8, 16) if xy[1] < 0 else slice(0, 8)
    cols = slice(8, 16) if xy[0] < 0 else slice(0, 8)
    expected[rows, cols] = 1.0
    for i in range(4):
        for c in range(3):
            assert torch.equal(g[i, c], expected), (i, c)


def test_edge_gaze_half_outside():
    # gaze at the middle of the left edge: left half of every patch outside the image
    s = sensor_for(cog={"rho_smear": 0.0})
    g = s.from_image(torch.ones(1, 3, 160, 160), torch.tensor([[-1.0, 0.0]]))[0].view(4, 3, 16, 16)
    for i in range(4):
        assert g[i, :, :, :8].abs().max().item() == 0.0
        assert torch.equal(g[i, :, :, 8:], torch.ones(3, 16, 8))


@pytest.mark.parametrize("rho_smear", [0.0, 0.3])
def test_patches_equal_plain_reference(rho_smear):
    s = sensor_for(cog={"rho_smear": rho_smear})
    gen = torch.Generator().manual_seed(0)
    img = torch.rand(1, 3, 160, 160, generator=gen)
    for xy in [(0.0, 0.0), (-1.0, -1.0), (1.0, 0.3), (0.137, -0.61), (-0.8, 0.8), (0.99, -0.99)]:
        got = s.from_image(img, torch.tensor([xy]))[0].numpy()
        ref = ref_pyramid(img[0].numpy().astype(np.float64), xy, 16, 4, 2, rho_smear)
        np.testing.assert_allclose(got, ref, atol=2e-6)


def test_patches_equal_plain_reference_other_geometry():
    # 7 x 4 cells of 32 px; 3 scales of 8 px, factor 4 (blocks 1, 4, 16 px)
    s = sensor_for(
        env={"width": 7, "height": 4}, cog={"n_scales": 3, "patch_px": 8, "scale_factor": 4, "rho_smear": 0.5}
    )
    gen = torch.Generator().manual_seed(1)
    img = torch.rand(1, 3, 128, 224, generator=gen)
    for xy in [(0.0, 0.0), (-1.0, 1.0), (0.45, -0.2), (1.0, 1.0)]:
        got = s.from_image(img, torch.tensor([xy]))[0].numpy()
        ref = ref_pyramid(img[0].numpy().astype(np.float64), xy, 8, 3, 4, 0.5)
        np.testing.assert_allclose(got, ref, atol=2e-6)


def test_rho_smear_zero_is_unblurred():
    assert torch.equal(blur_matrix(16, 0.0), torch.eye(16))
    # and the sensor's patches are the plain block averages (see test_block_image_... above)
    s = sensor_for(cog={"rho_smear": 0.0})
    gen = torch.Generator().manual_seed(5)
    img = torch.rand(1, 3, 160, 160, generator=gen)
    got = s.from_image(img, torch.zeros(1, 2))[0]
    ref = ref_pyramid(img[0].numpy().astype(np.float64), (0.0, 0.0), 16, 4, 2, 0.0)
    np.testing.assert_allclose(got.numpy(), ref, atol=1e-6)
    assert got[:3].numpy() == pytest.approx(img[0, :, 72:88, 72:88].numpy(), abs=0)


def test_blur_matrix_hand_computed_sigma_0_3():
    m = blur_matrix(16, 0.3)
    e = math.exp(-0.5 / 0.09)  # the weight at distance 1; radius ceil(0.9) = 1
    assert m[5, 4:7].tolist() == pytest.approx([e / (1 + 2 * e), 1 / (1 + 2 * e), e / (1 + 2 * e)], abs=1e-7)
    assert m[5, :4].abs().max().item() == 0.0 and m[5, 7:].abs().max().item() == 0.0
    assert m[0, :2].tolist() == pytest.approx([1 / (1 + e), e / (1 + e)], abs=1e-7)  # renormalised at the border


@pytest.mark.parametrize("sigma", [0.3, 0.6, 1.2, 2.4, 5.0])
def test_blur_matrix_rows_are_normalised_truncated_gaussians(sigma):
    m = blur_matrix(16, sigma)
    np.testing.assert_allclose(m.numpy(), ref_blur(16, sigma), atol=1e-6)
    assert torch.allclose(m.sum(1), torch.ones(16), atol=1e-6)


@pytest.mark.parametrize("rho_smear", [0.3, 0.5])
def test_blur_sigma_per_scale(rho_smear):
    # A delta at one level-i px of scale i comes out as outer(M[:, r], M[:, c]) with M the blur
    # matrix of sigma = rho_smear * 2**i (not scale_factor**i: checked with factor 4 below too).
    for factor, n_scales in [(2, 4), (4, 3)]:
        s = sensor_for(cog={"rho_smear": rho_smear, "scale_factor": factor, "n_scales": n_scales})
        for i in range(n_scales):
            k = factor**i
            ox = math.floor(80 / k - 8 + 0.5)  # the patch origin at level i, gaze at the centre
            img = torch.zeros(1, 3, 160, 160)
            r, c = 6, 9
            y0, x0 = (ox + r) * k, (ox + c) * k
            img[:, :, y0 : y0 + k, x0 : x0 + k] = 1.0
            patch = s.from_image(img, torch.zeros(1, 2))[0].view(n_scales, 3, 16, 16)[i, 0].numpy()
            m = ref_blur(16, rho_smear * 2**i)
            np.testing.assert_allclose(patch, np.outer(m[:, r], m[:, c]), atol=1e-6)


@pytest.mark.parametrize("rho_smear", [0.3, 1.0])
def test_uniform_patch_stays_uniform(rho_smear):
    s = sensor_for(cog={"rho_smear": rho_smear})
    img = torch.full((1, 3, 160, 160), 0.6)
    g = s.from_image(img, torch.zeros(1, 2))
    assert torch.allclose(g, torch.full_like(g, 0.6), atol=1e-6)


def test_delta_spreads_with_the_right_variance():
    # rho_smear 1: sigma 1 px at scale 0, 2 px at scale 1; 32 px patches so that no kernel that
    # reaches the delta meets the border. A delta spreads into the truncated Gaussian: mass 1,
    # mean at the delta, variance per axis sum d^2 w / sum w (about sigma^2).
    p = 32
    s = sensor_for(cog={"rho_smear": 1.0, "patch_px": p})
    for i, sigma in [(0, 1.0), (1, 2.0)]:
        k = 2**i
        img = torch.zeros(1, 3, 160, 160)
        # level px (y, x) = patch origin + (16, 15); the origin at level i is 80 / k - p / 2
        y0, x0 = 80 // k - p // 2 + 16, 80 // k - p // 2 + 15
        img[:, :, y0 * k : (y0 + 1) * k, x0 * k : (x0 + 1) * k] = 1.0
        patch = s.from_image(img, torch.zeros(1, 2))[0].view(4, 3, p, p)[i, 0].double()
        assert patch.sum().item() == pytest.approx(1.0, abs=1e-5)
        pos = torch.arange(p, dtype=torch.float64)
        mx = (patch.sum(0) * pos).sum().item()
        my = (patch.sum(1) * pos).sum().item()
        assert mx == pytest.approx(15.0, abs=1e-5) and my == pytest.approx(16.0, abs=1e-5)
        vx = (patch.sum(0) * (pos - 15) ** 2).sum().item()
        vy = (patch.sum(1) * (pos - 16) ** 2).sum().item()
        radius = math.ceil(3 * sigma)
        d = np.arange(-radius, radius + 1)
        w = np.exp(-0.5 * (d / sigma) ** 2)
        expected = float((d**2 * w).sum() / w.sum())
        assert vx == pytest.approx(expected, rel=1e-4) and vy == pytest.approx(expected, rel=1e-4)
        assert expected == pytest.approx(sigma**2, rel=0.03)  # truncation at 3 sigma: -2.7%


def _random_gaze(n: int, gen: torch.Generator, width: int, height: int) -> torch.Tensor:
    xy = torch.rand(n, 2, generator=gen) * 2 - 1
    special = torch.tensor([-1.0, 1.0, 0.0] + [2 * j / width - 1 for j in range(width + 1)])
    sy = torch.tensor([-1.0, 1.0, 0.0] + [2 * j / height - 1 for j in range(height + 1)])
    m = n // 3
    xy[:m, 0] = special[torch.randint(0, len(special), (m,), generator=gen)]
    xy[:m, 1] = sy[torch.randint(0, len(sy), (m,), generator=gen)]
    xy[m : 2 * m, 0] = special[torch.randint(0, len(special), (m,), generator=gen)]
    return xy


@pytest.mark.parametrize(
    "env,cog",
    [
        ({}, {}),
        ({}, {"rho_smear": 0.0}),
        ({"width": 7, "height": 4}, {"n_scales": 3, "patch_px": 8}),
        (
            {"width": 3, "height": 3, "cell_px": 16},
            {"n_scales": 2, "scale_factor": 4, "patch_px": 12, "rho_smear": 0.7},
        ),
        ({"width": 3, "height": 3}, {"patch_px": 32}),  # the widest patch (256 px) > the image (96 px)
        ({"width": 4, "height": 6}, {"patch_px": 15, "n_scales": 3}),  # odd patch, even grid
        ({}, {"acuity": "eccentricity", "half_res_deg": 0.1}),
        ({"width": 4, "height": 6}, {"acuity": "eccentricity", "half_res_deg": 0.3, "patch_px": 15, "n_scales": 3}),
    ],
)
def test_fast_path_equals_slow_path(env, cog):
    n = 96
    game = make_game(n, env=env, cog=cog)
    gen = torch.Generator().manual_seed(0)
    for seed in (0, 1):
        game.reset(seed)
        for _ in range(3):
            game.step(torch.randint(0, 5, (n,), generator=gen), torch.randint(0, game.env.n_cells, (n,), generator=gen))
            xy = _random_gaze(n, gen, game.env.width, game.env.height)
            fast = game.sensor.from_cells(game.cell_types(), xy)
            slow = game.sensor.from_image(game.images(), xy)
            assert fast.shape == (n, game.cog.n_scales * 3, game.cog.patch_px, game.cog.patch_px)
            assert torch.allclose(fast, slow, atol=1e-5), (fast - slow).abs().max()


def test_reset_observation_cut_at_centre():
    game = make_game(16)
    obs = game.reset(0)
    assert torch.equal(obs["location"], torch.zeros(16, 2))
    slow = game.sensor.from_image(game.images(), torch.zeros(16, 2))
    assert torch.allclose(obs["glimpse"], slow, atol=1e-5)
    assert obs["glimpse"].shape == (16, 12, 16, 16)
    assert obs["glimpse"].dtype == torch.float32


def test_step_observation_cut_from_new_board_at_new_gaze():
    n = 64
    game = make_game(n, cog={"rho_ocular": 0.05})
    game.reset(4)
    gen = torch.Generator().manual_seed(4)
    for _ in range(20):
        move = torch.randint(0, 5, (n,), generator=gen)
        obs, _, done, info = game.step(move, torch.randint(0, 25, (n,), generator=gen))
        # running games: the glimpse of the board after the move, at the landed gaze
        run = (~done).nonzero().squeeze(1)
        assert torch.equal(obs["location"][run], info["gaze_xy"][run])
        slow = game.sensor.from_image(game.images(run), info["gaze_xy"][run])
        assert torch.allclose(obs["glimpse"][run], slow, atol=1e-5)
        assert (obs["glimpse"] >= 0).all() and (obs["glimpse"] <= 1).all()
        if done.any():
            # finished games: the new episode's first observation at the centre; the old
            # episode's last in final_obs, at the landed gaze
            idx = info["final_index"]
            assert torch.equal(idx, done.nonzero().squeeze(1))
            assert torch.equal(obs["location"][idx], torch.zeros(len(idx), 2))
            assert torch.equal(info["final_obs"]["location"], info["gaze_xy"][idx])
            assert (info["final_obs"]["glimpse"] >= 0).all() and (info["final_obs"]["glimpse"] <= 1).all()


def test_final_obs_shows_the_terminal_board():
    # B steps onto a plant: the final observation shows B on the plant cell.
    from cogmodel.env.paths import DOWN
    from cogmodel.env.sprites import cell_type

    from conftest import place1, step1

    game = make_game(1)
    game.reset(0)
    place1(game, a=(0, 0), b=(0, 4), stag=(4, 0), plants=[(1, 4), (4, 4)], policy="stag")
    _, _, done, info = step1(game, DOWN)
    assert done.item()
    types = torch.full((1, 5, 5), 1)
    types[0, 1, 0] = cell_type(torch.tensor(0), torch.tensor(1))  # A moved down to (1, 0)
    types[0, 4, 0] = cell_type(torch.tensor(1), torch.tensor(0))  # stag
    types[0, 4, 4] = cell_type(torch.tensor(2), torch.tensor(0))  # plant
    types[0, 1, 4] = cell_type(torch.tensor(2), torch.tensor(2))  # B on the plant
    from cogmodel.env.sprites import tile_image

    expected = game.sensor.from_image(tile_image(types, game.sprites), torch.zeros(1, 2))
    assert torch.allclose(info["final_obs"]["glimpse"], expected, atol=1e-5)


def test_glimpse_values_in_unit_interval_over_rollout():
    n = 32
    game = make_game(n, cog={"rho_ocular": 0.3})
    obs = game.reset(9)
    gen = torch.Generator().manual_seed(9)
    for _ in range(40):
        g = obs["glimpse"]
        assert (g >= 0).all() and (g <= 1).all()
        assert (obs["location"] >= -1).all() and (obs["location"] <= 1).all()
        obs, _, _, _ = game.step(torch.randint(0, 5, (n,), generator=gen), torch.randint(0, 25, (n,), generator=gen))


def test_image_shape_and_range():
    game = make_game(2)
    game.reset(0)
    img = game.images()
    assert img.shape == (2, 3, 160, 160)
    assert (img >= 0).all() and (img <= 1).all()
    g = make_game(1, env={"width": 7, "height": 4})
    g.reset(0)
    assert g.images().shape == (1, 3, 128, 224)


@pytest.mark.parametrize("cog", [{}, {"n_scales": 1}, {"rho_smear": 0.0}])
@pytest.mark.parametrize("per_game", [False, True])
def test_each_pyramid_is_a_new_tensor_that_later_cuts_leave_alone(cog, per_game):
    """from_cells reuses buffers for its intermediates (GlimpseSensor.scratch), never for what it
    returns: a kept pyramid keeps its values through later cuts of other batch sizes."""
    from cogmodel.env.sprites import tile_image
    from cogmodel.vision.glimpse import scale_blurs

    e, c = parse(load_config({"cog": cog}))
    sprites = draw_sprites(e.cell_px)
    sensor = GlimpseSensor(e, c, sprites)
    types = torch.randint(1, sprites.shape[0], (6, 5, 5))
    gaze = torch.rand(6, 2) * 2 - 1
    blur = scale_blurs(torch.full((6,), 0.4), sensor.cog.n_scales, sensor.cog.patch_px) if per_game else None
    cuts = []
    for n in (6, 2, 1, 1, 6):
        flip = len(cuts) % 2 == 1
        args = (types[:n].flip(1) if flip else types[:n], -gaze[:n] if flip else gaze[:n])
        cuts.append((sensor.from_cells(*args, None if blur is None else blur[:n]), args))
        cuts[-1] += (cuts[-1][0].clone(),)
    buffers = {buf.untyped_storage().data_ptr() for buf in sensor._scratch.values()}
    for pyramid, args, kept in cuts:
        assert pyramid.is_contiguous() and pyramid.untyped_storage().data_ptr() not in buffers
        assert torch.equal(pyramid, kept)
        n = args[0].shape[0]
        expected = sensor.from_image(tile_image(args[0], sprites), args[1], None if blur is None else blur[:n])
        torch.testing.assert_close(pyramid, expected)


def ref_foveated_px(patch: np.ndarray, i: int, qy: int, qx: int, half_res_deg: float, px_per_deg: float) -> np.ndarray:
    """One reduced px (qy, qx) of scale i's unblurred patch (3, p, p) under cog.acuity=eccentricity,
    written out from Geisler & Perry (1998): its eccentricity (deg) from the patch's centre, their
    cutoff f_c = e2 ln 64 / (0.106 (e + e2)) cycles/deg, the Gaussian whose amplitude response is
    1/2 there, then a 2-D kernel over the patch, cut at 3 sigma per axis and normalised."""
    p, k = patch.shape[-1], 2**i
    e = math.hypot((qy + 0.5 - p / 2) * k, (qx + 0.5 - p / 2) * k) / px_per_deg
    f_c = half_res_deg * math.log(64.0) / (0.106 * (e + half_res_deg))
    sigma = math.sqrt(-math.log(0.5) / (2 * math.pi**2 * f_c**2)) * px_per_deg / k  # patch px
    radius = math.ceil(3 * sigma)
    weights = np.zeros((p, p))
    for y in range(p):
        for x in range(p):
            if abs(y - qy) <= radius and abs(x - qx) <= radius:
                weights[y, x] = math.exp(-((y - qy) ** 2 + (x - qx) ** 2) / (2 * sigma**2))
    return np.einsum("cyx,yx->c", patch, weights / weights.sum())


@pytest.mark.parametrize("half_res_deg", [0.05, 0.5, 2.3])
def test_eccentricity_acuity_equals_geisler_and_perry_written_out_on_a_few_px(half_res_deg):
    s = sensor_for(cog={"acuity": "eccentricity", "half_res_deg": half_res_deg})
    img = torch.rand(1, 3, 160, 160, generator=torch.Generator().manual_seed(1))
    xy = (0.137, -0.61)
    got = s.from_image(img, torch.tensor([xy]))[0].numpy().reshape(4, 3, 16, 16)
    sharp = ref_pyramid(img[0].numpy().astype(np.float64), xy, 16, 4, 2, 0.0).reshape(4, 3, 16, 16)
    for i, qy, qx in [(0, 8, 8), (0, 0, 15), (1, 3, 12), (2, 15, 0), (3, 7, 9), (3, 0, 0)]:
        ref = ref_foveated_px(sharp[i], i, qy, qx, half_res_deg, 40.0)
        np.testing.assert_allclose(got[i, :, qy, qx], ref, atol=2e-6)


def test_eccentricity_blur_doubles_its_foveal_sigma_at_the_half_resolution_eccentricity():
    e2 = 0.7
    sigma = eccentricity_sigma_deg(torch.tensor([0.0, e2, 3 * e2], dtype=torch.float64), e2)
    assert sigma[1] / sigma[0] == pytest.approx(2.0) and sigma[2] / sigma[0] == pytest.approx(4.0)
    assert float(sigma[0]) == pytest.approx(0.0048, abs=5e-5)


def test_eccentricity_acuity_blurs_the_periphery_more_than_the_fovea():
    """A checkerboard of 1 px squares under the finest patch keeps its contrast at the gaze and
    loses it towards the patch's corners, more so at a smaller half-resolution eccentricity."""
    img = ((torch.arange(160)[:, None] + torch.arange(160)[None, :]) % 2).float().expand(1, 3, 160, 160) * 0.9
    contrast = {}
    for e2 in (0.02, 0.2):
        s = sensor_for(cog={"acuity": "eccentricity", "half_res_deg": e2})
        fine = s.from_image(img, torch.zeros(1, 2))[0, 0]  # scale 0, red
        contrast[e2] = [float((fine[y, x] - fine[y, x + 1]).abs()) for y, x in ((8, 7), (1, 1))]
    assert contrast[0.2][0] > contrast[0.2][1] > contrast[0.02][1]
    assert contrast[0.02][0] > contrast[0.02][1]
