"""Gaze: fixation holding, saccade law, amplitudes, motor noise, clipping (the model, section 2)."""

from __future__ import annotations

import math

import pytest
import torch

from cogmodel.env.paths import STAND

from conftest import long, make_game, place1, step1


def quiet(game):
    """A board on which B standing still never ends the episode."""
    h, w = game.env.height, game.env.width
    plants = [(h - 1, 0), (h - 1, w - 1)] + [(h - 1, 1 + j) for j in range(game.env.n_plants - 2)]
    place1(game, a=(0, 0), b=(0, w - 1), stag=(h - 2, 1), plants=plants, policy="stag")


def aim_xy(game, action):
    r, c = divmod(action, game.env.width)
    return ((2 * c + 1) / game.env.width - 1, (2 * r + 1) / game.env.height - 1)


def test_cell_aims_are_cell_centres():
    game = make_game(1)
    for action in range(25):
        assert game.gaze.cell_xy[action].tolist() == pytest.approx(aim_xy(game, action), abs=1e-7)
    assert game.gaze.cell_xy[0].tolist() == pytest.approx([-0.8, -0.8])
    assert game.gaze.cell_xy[4].tolist() == pytest.approx([0.8, -0.8])  # x right, y down


def test_first_fixation_at_image_centre():
    game = make_game(3)
    obs = game.reset(0)
    assert obs["location"].tolist() == [[0.0, 0.0]] * 3
    assert game.gaze_xy.tolist() == [[0.0, 0.0]] * 3


def test_first_centre_action_holds_on_odd_grid():
    game = make_game(1, cog={"rho_ocular": 0.5}, autoreset=False)
    game.reset(0)
    quiet(game)
    _, r, _, info = step1(game, STAND, 12)
    assert info["saccade_amplitude_deg"].item() == 0.0
    assert info["saccade_ms"].item() == 0.0
    assert info["gaze_xy"][0].tolist() == [0.0, 0.0]  # no noise even with a large rho_ocular
    assert info["gaze_cost"].item() == pytest.approx(0.02, abs=1e-9)
    assert r.item() == pytest.approx(-0.02, abs=1e-7)


def test_first_centre_action_holds_on_odd_non_square_grid():
    game = make_game(1, env={"width": 7, "height": 3}, autoreset=False)
    game.reset(0)
    quiet(game)
    _, _, _, info = step1(game, STAND, 1 * 7 + 3)
    assert info["saccade_ms"].item() == 0.0
    assert info["gaze_cost"].item() == pytest.approx(0.02, abs=1e-9)


@pytest.mark.parametrize("env", [{"width": 4, "height": 4}, {"width": 5, "height": 4}, {"width": 4, "height": 5}])
def test_no_held_first_action_on_even_grid(env):
    game = make_game(1, env=env, cog={"rho_ocular": 0.0}, autoreset=False)
    n_cells = game.env.n_cells
    for action in range(n_cells):
        game.reset(0)
        quiet(game)
        _, _, _, info = step1(game, STAND, action)
        assert info["saccade_ms"].item() >= 37.0
        assert info["gaze_cost"].item() > 0.02


def test_even_grid_first_saccade_amplitude():
    # 4 x 4: 128 px over 4 deg, half the image = 2 deg. Cell (1, 1) aims at (-0.25, -0.25).
    game = make_game(1, env={"width": 4, "height": 4}, cog={"rho_ocular": 0.0}, autoreset=False)
    game.reset(0)
    quiet(game)
    _, _, _, info = step1(game, STAND, 5)
    amp = 0.5 * math.sqrt(2)
    assert info["saccade_amplitude_deg"].item() == pytest.approx(amp, abs=1e-6)
    assert info["gaze_cost"].item() == pytest.approx(0.1 * (2.7 * amp + 237) / 1000, abs=1e-8)
    assert info["gaze_xy"][0].tolist() == pytest.approx([-0.25, -0.25], abs=1e-7)


def test_holding_fixation_after_a_saccade():
    game = make_game(1, cog={"rho_ocular": 0.05}, autoreset=False)
    game.reset(3)
    quiet(game)
    _, _, _, info = step1(game, STAND, 0)
    landed = info["gaze_xy"][0].clone()
    assert info["saccade_ms"].item() > 0
    for _ in range(3):
        _, r, _, info = step1(game, STAND, 0)
        assert info["gaze_xy"][0].tolist() == landed.tolist()  # no movement, no noise
        assert info["saccade_amplitude_deg"].item() == 0.0
        assert info["saccade_ms"].item() == 0.0
        assert info["gaze_cost"].item() == pytest.approx(0.02, abs=1e-9)
        assert r.item() == pytest.approx(-0.02, abs=1e-7)


def test_returning_to_an_earlier_cell_is_a_saccade():
    game = make_game(1, cog={"rho_ocular": 0.0}, autoreset=False)
    game.reset(0)
    quiet(game)
    step1(game, STAND, 13)
    _, _, _, info = step1(game, STAND, 12)  # back to the centre: a saccade of 0.8 deg
    assert info["saccade_amplitude_deg"].item() == pytest.approx(0.8, abs=1e-6)
    assert info["saccade_ms"].item() == pytest.approx(2.7 * 0.8 + 37, abs=1e-4)


@pytest.mark.parametrize(
    "a,b,amp",
    [
        (12, 13, 0.8),  # adjacent cells: 32 px = 0.8 deg apart
        (12, 7, 0.8),
        (0, 4, 3.2),  # across the top row
        (0, 24, 3.2 * math.sqrt(2)),
        (6, 18, 1.6 * math.sqrt(2)),
    ],
)
def test_amplitude_and_duration_between_cells(a, b, amp):
    game = make_game(1, cog={"rho_ocular": 0.0}, autoreset=False)
    game.reset(0)
    quiet(game)
    step1(game, STAND, a)
    _, _, _, info = step1(game, STAND, b)
    assert info["saccade_amplitude_deg"].item() == pytest.approx(amp, abs=1e-5)
    assert info["saccade_ms"].item() == pytest.approx(2.7 * amp + 37, abs=1e-4)
    assert info["gaze_cost"].item() == pytest.approx(0.1 * (2.7 * amp + 37 + 200) / 1000, abs=1e-8)
    assert info["gaze_xy"][0].tolist() == pytest.approx(aim_xy(game, b), abs=1e-7)


def test_saccade_law_is_config():
    game = make_game(
        1,
        cog={
            "rho_ocular": 0.0,
            "saccade_ms_per_deg": 3.0,
            "saccade_ms_intercept": 20.0,
            "fixation_ms": 250.0,
            "gaze_cost_weight": 0.5,
        },
        autoreset=False,
    )
    game.reset(0)
    quiet(game)
    _, _, _, info = step1(game, STAND, 13)
    assert info["saccade_ms"].item() == pytest.approx(3.0 * 0.8 + 20.0, abs=1e-4)
    assert info["gaze_cost"].item() == pytest.approx(0.5 * (2.4 + 20 + 250) / 1000, abs=1e-7)
    _, _, _, info = step1(game, STAND, 13)
    assert info["gaze_cost"].item() == pytest.approx(0.5 * 250 / 1000, abs=1e-8)


def test_amplitude_from_actual_not_aimed_position():
    game = make_game(1, cog={"rho_ocular": 0.1}, autoreset=False)
    game.reset(5)
    quiet(game)
    _, _, _, info = step1(game, STAND, 0)
    landed_deg = info["gaze_deg"][0].double()
    assert not torch.allclose(info["gaze_xy"][0], torch.tensor([-0.8, -0.8]))  # it missed
    _, _, _, info = step1(game, STAND, 18)
    aim_deg = torch.tensor(aim_xy(game, 18), dtype=torch.float64) * 2.0
    expected = torch.linalg.vector_norm(aim_deg - landed_deg).item()
    assert info["saccade_amplitude_deg"].item() == pytest.approx(expected, abs=1e-5)
    assert abs(expected - 2.4 * math.sqrt(2)) > 1e-3  # not the cell-to-cell distance


def test_rho_zero_lands_exactly_on_aim():
    n = 50
    game = make_game(n, cog={"rho_ocular": 0.0})
    game.reset(0)
    gen = torch.Generator().manual_seed(0)
    for _ in range(10):
        gaze = torch.randint(0, 25, (n,), generator=gen)
        _, _, _, info = game.step(torch.full((n,), STAND), gaze)
        assert torch.equal(info["gaze_xy"], game.gaze.cell_xy[gaze])


@pytest.mark.parametrize("action,amp", [(13, 0.8), (0, 1.6 * math.sqrt(2))])
def test_motor_noise_sd_proportional_to_amplitude(action, amp):
    n, rho = 4000, 0.05
    game = make_game(n, cog={"rho_ocular": rho}, autoreset=False)
    game.reset(0)
    _, _, _, info = game.step(torch.full((n,), STAND), torch.full((n,), action))
    assert torch.allclose(info["saccade_amplitude_deg"], torch.full((n,), amp), atol=1e-5)
    err = (info["gaze_deg"] - info["gaze_aim_deg"]).double()  # (n, 2) degrees
    sd = rho * amp
    for axis in range(2):
        e = err[:, axis]
        assert e.std().item() == pytest.approx(sd, rel=0.05)
        assert abs(e.mean().item()) < 4 * sd / math.sqrt(n)
    # the two axes are independent
    corr = torch.corrcoef(err.T)[0, 1].item()
    assert abs(corr) < 4 / math.sqrt(n)


def test_motor_noise_differs_between_games_and_steps():
    n = 200
    game = make_game(n, cog={"rho_ocular": 0.05}, autoreset=False)
    game.reset(0)
    _, _, _, first = game.step(torch.full((n,), STAND), torch.full((n,), 0))
    _, _, _, second = game.step(torch.full((n,), STAND), torch.full((n,), 24))
    e1 = first["gaze_xy"] - first["gaze_aim_xy"]
    e2 = second["gaze_xy"] - second["gaze_aim_xy"]
    assert len(set(e1[:, 0].tolist())) == n
    assert not torch.allclose(e1 / e1.norm(dim=1, keepdim=True), e2 / e2.norm(dim=1, keepdim=True))


def test_landing_clipped_to_image():
    n = 500
    game = make_game(n, cog={"rho_ocular": 2.0})
    game.reset(0)
    hits = 0
    for action in (0, 4, 20, 24, 12):
        _, _, _, info = game.step(torch.full((n,), STAND), torch.full((n,), action))
        xy = info["gaze_xy"]
        assert (xy >= -1.0).all() and (xy <= 1.0).all()
        hits += int((xy.abs() == 1.0).sum())
    assert hits > 100  # the clip was exercised


def test_gaze_deg_is_twice_gaze_xy_at_default():
    n = 100
    game = make_game(n, cog={"rho_ocular": 0.05})
    game.reset(0)
    gen = torch.Generator().manual_seed(3)
    for _ in range(5):
        _, _, _, info = game.step(torch.full((n,), STAND), torch.randint(0, 25, (n,), generator=gen))
        assert torch.allclose(info["gaze_deg"], info["gaze_xy"] * 2.0, atol=1e-6)
        assert torch.allclose(info["gaze_aim_deg"], info["gaze_aim_xy"] * 2.0, atol=1e-6)


def test_degrees_on_a_non_square_image():
    # 7 x 4 cells: 224 x 128 px; 4 deg over the longer side -> 56 px/deg;
    # half the width = 2 deg, half the height = 64 / 56 deg.
    game = make_game(1, env={"width": 7, "height": 4})
    deg = game.gaze.to_deg(torch.tensor([[1.0, 1.0]]))
    assert deg[0].tolist() == pytest.approx([2.0, 64 / 56], abs=1e-6)
    # adjacent cells are 32 px = 32/56 deg apart on both axes
    xy = game.gaze.cell_xy
    assert torch.linalg.vector_norm(game.gaze.to_deg(xy[1] - xy[0])).item() == pytest.approx(32 / 56, abs=1e-6)
    assert torch.linalg.vector_norm(game.gaze.to_deg(xy[7] - xy[0])).item() == pytest.approx(32 / 56, abs=1e-6)


def test_deg_per_image_is_config():
    game = make_game(1, env={"deg_per_image": 8.0})
    assert game.gaze.to_deg(torch.tensor([[0.5, -1.0]]))[0].tolist() == pytest.approx([2.0, -4.0])


def test_first_fixation_resets_at_autoreset():
    # A saccade away, then the time limit: the next episode starts at the centre again, so the
    # centre action holds (0.02) and cell (2, 3) is a 0.8 deg saccade from the centre.
    for action, cost in [(12, 0.02), (13, 0.1 * (2.7 * 0.8 + 237) / 1000)]:
        game = make_game(1, env={"max_steps": 2}, cog={"rho_ocular": 0.0})
        game.reset(0)
        quiet(game)
        step1(game, STAND, 0)
        _, _, done, info = step1(game, STAND, 24)
        assert done.item()
        assert info["gaze_xy"][0].tolist() == pytest.approx([0.8, 0.8])
        assert game.gaze_xy[0].tolist() == [0.0, 0.0]
        _, _, _, info = step1(game, STAND, action)
        assert info["gaze_cost"].item() == pytest.approx(cost, abs=1e-8)


def test_reused_gaze_buffer_is_still_a_saccade():
    # The model, section 2: a gaze action other than the previous one is a saccade, however it is passed.
    game = make_game(1, cog={"rho_ocular": 0.0}, autoreset=False)
    game.reset(0)
    quiet(game)
    move, gaze = long(STAND), long(12)
    game.step(move, gaze)
    gaze[0] = 13  # the caller writes the next action into the same buffer
    _, _, _, info = game.step(move, gaze)
    assert info["saccade_ms"].item() == pytest.approx(2.7 * 0.8 + 37, abs=1e-4)
    assert info["gaze_xy"][0].tolist() == pytest.approx([0.4, 0.0])


def test_a_given_landing_is_where_the_eye_is():
    """A person's gaze (the play app): the eye is at the landing, noise or not; a new cell's
    amplitude is the distance from the last landing, and the cost follows the saccade law."""
    game = make_game(1, cog={"rho_ocular": 0.5}, autoreset=False)
    game.reset(0)
    quiet(game)
    first = torch.tensor([[0.05, -0.1]])  # inside the centre cell: the first fixation's action holds
    _, _, _, info = game.step(long(STAND), long(12), landing=first)
    assert info["gaze_xy"][0].tolist() == pytest.approx(first[0].tolist(), abs=1e-7)
    assert info["saccade_amplitude_deg"].item() == 0.0
    assert info["gaze_cost"].item() == pytest.approx(0.02, abs=1e-9)
    second = torch.tensor([[0.45, -0.1]])  # one cell right: 0.4 x 2 deg away
    _, _, _, info = game.step(long(STAND), long(13), landing=second)
    assert info["gaze_deg"][0].tolist() == pytest.approx([0.9, -0.2], abs=1e-6)
    assert info["saccade_amplitude_deg"].item() == pytest.approx(0.8, abs=1e-6)
    assert info["gaze_cost"].item() == pytest.approx(0.1 * (2.7 * 0.8 + 37 + 200) / 1000, abs=1e-8)
    _, _, _, info = game.step(long(STAND), long(13), landing=torch.tensor([[5.0, -3.0]]))
    assert info["gaze_xy"].tolist() == [[1.0, -1.0]]  # clipped to the image, like a drawn landing
    with pytest.raises(ValueError, match="landing must be finite"):
        game.step(long(STAND), long(13), landing=torch.tensor([[float("nan"), 0.0]]))
