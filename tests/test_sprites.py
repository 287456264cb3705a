"""The display (the model, section 2): cell sprites, the state image, agents drawn on top."""

from __future__ import annotations

import torch

from cogmodel.env.sprites import AGENTS, N_TYPES, OBJECTS, cell_type, draw_sprites, tile_image

from conftest import make_game, place1

AGENT_COLOUR = {"A": (0.86, 0.18, 0.16), "B": (0.16, 0.36, 0.90)}


def t(obj: str, agents: str) -> int:
    return int(cell_type(torch.tensor(OBJECTS.index(obj)), torch.tensor(AGENTS.index(agents))))


def test_sprite_table_shape_and_range():
    s = draw_sprites(32)
    assert s.shape == (N_TYPES, 3, 32, 32) and s.dtype == torch.float32
    assert (s >= 0).all() and (s <= 1).all()
    assert s[0].abs().max().item() == 0.0  # type 0: black outside


def test_all_cell_types_are_distinct():
    s = draw_sprites(32)
    for i in range(1, N_TYPES):
        for j in range(i + 1, N_TYPES):
            assert not torch.allclose(s[i], s[j]), (i, j)


def _mask(sprite: torch.Tensor) -> torch.Tensor:
    """Pixels that differ from the empty cell."""
    empty = draw_sprites(32)[t("empty", "none")]
    return (sprite - empty).abs().sum(0) > 1e-6


def test_agents_same_shape_different_colours():
    s = draw_sprites(32)
    a, b = s[t("empty", "A")], s[t("empty", "B")]
    assert torch.equal(_mask(a), _mask(b))
    assert _mask(a).sum() > 50
    inside = _mask(a) & _mask(b)
    assert not torch.allclose(a[:, inside], b[:, inside])


def test_agents_drawn_on_top_of_objects():
    s = draw_sprites(32)
    for obj in ("stag", "plant"):
        for agents in ("A", "B"):
            combined = s[t(obj, agents)]
            alone = s[t("empty", agents)]
            # on every px fully covered by the agent (its pure colour), the agent's colour shows
            colour = torch.tensor(AGENT_COLOUR[agents])[:, None, None]
            core = ((alone - colour).abs() < 1e-6).all(0)
            assert core.sum() > 50
            assert torch.allclose(combined[:, core], alone[:, core], atol=1e-6), (obj, agents)
            # and the object shows somewhere else in the cell
            assert not torch.allclose(combined[:, ~core], alone[:, ~core])


def test_stag_and_plant_distinct_sprites():
    s = draw_sprites(32)
    assert _mask(s[t("stag", "none")]).sum() > 50 and _mask(s[t("plant", "none")]).sum() > 50
    assert not torch.equal(_mask(s[t("stag", "none")]), _mask(s[t("plant", "none")]))


def test_state_image_tiles_the_board():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(2, 2), b=(2, 2), stag=(4, 0), plants=[(1, 3), (0, 2)], policy="stag")
    types = game.cell_types()
    assert types[0, 2, 2].item() == t("empty", "AB")  # agents may share a cell
    assert types[0, 4, 0].item() == t("stag", "none")
    assert types[0, 1, 3].item() == t("plant", "none") and types[0, 0, 2].item() == t("plant", "none")
    assert types[0, 0, 0].item() == t("empty", "none")
    img = game.images()
    assert img.shape == (1, 3, 160, 160)
    s = game.sprites
    for r in range(5):
        for c in range(5):
            block = img[0, :, 32 * r : 32 * (r + 1), 32 * c : 32 * (c + 1)]
            assert torch.equal(block, s[types[0, r, c]])
    # manual tiling
    assert torch.equal(tile_image(types, s), img)


def test_agent_on_stag_and_on_plant_types():
    game = make_game(1, autoreset=False)
    game.reset(0)
    place1(game, a=(4, 0), b=(1, 3), stag=(4, 0), plants=[(1, 3), (0, 2)], policy="stag")
    types = game.cell_types()
    assert types[0, 4, 0].item() == t("stag", "A")
    assert types[0, 1, 3].item() == t("plant", "B")
