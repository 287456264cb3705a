"""Agent B's network: the spatiotopic encoder, initial gains, actions, and whole-segment unrolls
that equal the step-by-step recurrence."""

import math

import pytest
import torch

from cogmodel.agent.model import Agent, Heads, Spatiotopic, choose, log_prob_and_entropy
from cogmodel.config import AgentConfig, load_config, parse
from cogmodel.train.segments import pack, segments


def _widths(**widths) -> dict:
    return {
        "channels": 8,
        "hidden": 32,
        "memory": 16,
        "view": "glimpse",
        "gaze": "learned",
        "memory_norm": False,
        "conditioned": False,
        "told": False,
        **widths,
    }


def _agent(**widths) -> Agent:
    env, cog = parse(load_config())
    torch.manual_seed(0)
    return Agent(env, cog, AgentConfig.from_cfg(_widths(**widths)))


@pytest.mark.parametrize(
    "name, gain",
    [
        ("move", 0.01),
        ("gaze", 0.01),
        ("value", 1.0),
        ("intent", 0.01),
        ("conv", math.sqrt(2)),
        ("glimpse", math.sqrt(2)),
    ],
)
def test_layers_are_orthogonal_with_the_papers_gains(name, gain):
    layer = getattr(_agent(), name)
    w = layer.weight.detach().double()
    small = min(w.shape)
    gram = w @ w.T if w.shape[0] == small else w.T @ w
    assert torch.allclose(gram, gain**2 * torch.eye(small, dtype=torch.double), atol=1e-5)
    assert bool((layer.bias == 0).all())


def test_lstm_weights_orthogonal_biases_zero():
    lstm = _agent().lstm
    w = lstm.weight_hh_l0.detach().double()  # (4H, H): orthonormal columns
    assert torch.allclose(w.T @ w, torch.eye(w.shape[1], dtype=torch.double), atol=1e-5)
    assert all(bool((b == 0).all()) for n, b in lstm.named_parameters() if "bias" in n)


def test_heads_have_the_spec_sizes():
    agent = _agent()
    state = agent.initial_state(4)
    heads, (h, c) = agent.step(
        agent.tiles(torch.rand(4, 12, 16, 16), torch.zeros(4, 2)),
        torch.zeros(4, 2),
        state,
        torch.ones(4, dtype=torch.bool),
    )
    assert heads.move.shape == (4, 5) and heads.gaze.shape == (4, 25)
    assert heads.value.shape == (4,) and heads.intent.shape == (4, 2) and h.shape == (4, 16)


def test_action_log_prob_and_entropy_sum_over_move_and_gaze():
    move_logits = torch.log(torch.tensor([[0.1, 0.2, 0.3, 0.2, 0.2]]))
    gaze_logits = torch.zeros(1, 25)
    heads = Heads(move_logits, gaze_logits, torch.zeros(1), torch.zeros(1, 2))
    lp, ent = log_prob_and_entropy(heads, torch.tensor([2]), torch.tensor([7]))
    assert lp.item() == pytest.approx(math.log(0.3) + math.log(1 / 25), rel=1e-5)
    p = torch.tensor([0.1, 0.2, 0.3, 0.2, 0.2])
    assert ent[0, 0].item() == pytest.approx(float(-(p * p.log()).sum()), rel=1e-5)
    assert ent[0, 1].item() == pytest.approx(math.log(25), rel=1e-5)
    greedy = choose(heads, None, greedy=True)
    assert greedy.move.item() == 2 and greedy.gaze.item() == 0


def test_sampling_follows_the_probabilities_and_the_generator():
    heads = Heads(
        torch.log(torch.tensor([[0.7, 0.1, 0.1, 0.05, 0.05]])).expand(20000, 5),
        torch.zeros(20000, 25),
        torch.zeros(20000),
        torch.zeros(20000, 2),
    )
    a = choose(heads, torch.Generator().manual_seed(3))
    b = choose(heads, torch.Generator().manual_seed(3))
    assert torch.equal(a.move, b.move) and torch.equal(a.gaze, b.gaze)
    assert (a.move == 0).float().mean().item() == pytest.approx(0.7, abs=0.015)


def test_segments_split_columns_at_episode_starts():
    first = torch.tensor(
        [[True, False, False], [False, False, True], [False, True, False], [True, False, False]]
    )  # (T=4, B=3)
    seg = segments(first)
    assert seg.game.tolist() == [0, 0, 1, 1, 2, 2]
    assert seg.start.tolist() == [0, 3, 0, 2, 0, 1]
    assert seg.length.tolist() == [3, 1, 2, 2, 1, 3]
    assert seg.fresh.tolist() == [True, True, False, True, False, True]
    mb = pack(seg, torch.tensor([0, 3, 4]), num_envs=3)
    # longest first: segment 0 (game 0, t 0..2), 3 (game 1, t 2..3), 4 (game 2, t 0)
    assert mb.segments.tolist() == [0, 3, 4] and mb.batch_sizes.tolist() == [3, 2, 1]
    assert mb.index.tolist() == [0 * 3 + 0, 2 * 3 + 1, 0 * 3 + 2, 1 * 3 + 0, 3 * 3 + 1, 2 * 3 + 0]


def test_unrolled_segments_equal_the_step_by_step_recurrence():
    torch.manual_seed(1)
    agent = _agent()
    T, B = 9, 5
    x = torch.rand(T, B, 12, 16, 16)
    loc = torch.rand(T, B, 2) * 2 - 1
    first = torch.rand(T, B) < 0.25
    first[0, 0], first[0, 1] = True, False  # one fresh column, one that goes on from its memory
    state = (torch.randn(B, 16), torch.randn(B, 16))  # the memory the rollout started with
    with torch.no_grad():
        s, stepped = state, []
        for t in range(T):
            heads, s = agent.step(agent.tiles(x[t], loc[t]), loc[t], s, first[t])
            stepped.append(heads)
        seg = segments(first)
        mb = pack(seg, torch.randperm(len(seg.game)), B)
        fresh, game = seg.fresh[mb.segments, None], seg.game[mb.segments]
        h0 = torch.where(fresh, 0.0, state[0][game])
        c0 = torch.where(fresh, 0.0, state[1][game])
        flat_tiles = agent.tiles(x.reshape(T * B, 12, 16, 16), loc.reshape(T * B, 2))
        unrolled = agent.unroll(flat_tiles[mb.index], loc.reshape(T * B, 2)[mb.index], mb.batch_sizes, (h0, c0))
    for field in Heads._fields:
        want = torch.stack([getattr(h, field) for h in stepped]).reshape(T * B, -1)[mb.index]
        assert torch.allclose(getattr(unrolled, field).reshape(len(mb.index), -1), want, atol=1e-5), field
    assert len(mb.index) == T * B


def test_board_view_reads_every_cell_one_hot():
    from cogmodel.env.engine import StagHunt
    from cogmodel.env.sprites import N_TYPES

    env, cog = parse(load_config())
    agent = _agent(view="board")
    game = StagHunt(env, cog, 3, observe=agent.observes)
    obs = game.reset(0)
    x = agent.observe(obs)
    assert x.shape == (3, env.n_cells, N_TYPES) and bool((x.sum(-1) == 1).all())
    assert torch.equal(x.argmax(-1), game.cell_types().flatten(1))
    heads, _ = agent.step(x, obs["location"], agent.initial_state(3), torch.ones(3, dtype=torch.bool))
    assert heads.move.shape == (3, 5)


def test_pinned_gaze_always_chooses_the_centre_cell_at_no_log_probability():
    from cogmodel.vision.gaze import Gaze

    env, cog = parse(load_config())
    agent = _agent(gaze="centre")
    loc = torch.rand(64, 2) * 2 - 1
    heads, _ = agent.step(
        agent.tiles(torch.rand(64, 12, 16, 16), loc), loc, agent.initial_state(64), torch.ones(64, dtype=torch.bool)
    )
    actions = choose(heads, torch.Generator().manual_seed(0))
    assert bool((actions.gaze == Gaze(env, cog).centre_action).all())
    free = log_prob_and_entropy(heads._replace(gaze=torch.zeros_like(heads.gaze)), actions.move, actions.gaze)
    pinned = log_prob_and_entropy(heads, actions.move, actions.gaze)
    assert torch.allclose(pinned[1][:, 1], torch.zeros(64), atol=1e-6)  # no gaze entropy
    assert torch.allclose(pinned[0] - free[0], torch.full((64,), math.log(env.n_cells)), atol=1e-5)


def test_memory_norm_gives_the_heads_unit_scale_features():
    """The LSTM's output starts tiny; through the LayerNorm the heads see zero-mean, unit-s.d.
    features, so the move logits are far from flat even at the 0.01 initial gain."""
    plain, normed = _agent(memory_norm=False), _agent(memory_norm=True)
    x, loc, first = (torch.rand(32, 12, 16, 16), torch.zeros(32, 2), torch.ones(32, dtype=torch.bool))
    h_plain = plain.step(plain.tiles(x, loc), loc, plain.initial_state(32), first)[0]
    h_normed = normed.step(normed.tiles(x, loc), loc, normed.initial_state(32), first)[0]
    assert h_normed.move.std() > 3 * h_plain.move.std()
    assert torch.allclose(normed.memory_norm(torch.randn(5, 16) * 0.1).std(1, unbiased=False), torch.ones(5), atol=1e-2)


def test_spatiotopic_shares_by_hand_at_the_centre():
    """Gaze at the image centre, scale 3 (8 image px per patch px): the patch starts at level
    px 2, image px 16, so patch px 0-1 show half of cell 0 (16 of its 32 px), px 2-5 cell 1."""
    env, cog = parse(load_config())
    remap = Spatiotopic(env, cog)
    share = remap.shares(torch.tensor([[0, 0, 0, 2]]), env.width)[0, 3]  # (cells, patch px)
    assert torch.equal(share[0, :2], torch.tensor([0.25, 0.25])) and float(share[0].sum()) == 0.5
    assert torch.equal(share[1, 2:6], torch.full((4,), 0.25)) and float(share[1].sum()) == 1.0
    assert float(share[4].sum()) == 0.5 and float(share.sum()) == 4.0  # 128 of the 160 px


def test_spatiotopic_cells_are_the_mean_colour_of_what_each_patch_shows():
    """Against a slow count of image px: a cell's colour at scale s is the mean over the image
    px of the cell that patch s shows, of the patch px showing them, standardised over the cell
    types' colours (0 out of view); its share is their count over the cell's px."""
    env, cog = parse(load_config())
    remap = Spatiotopic(env, cog)
    torch.manual_seed(0)
    location = torch.rand(4, 2) * 2.2 - 1.1  # gaze anywhere, patches also past the image edge
    glimpse = torch.rand(4, cog.n_scales * 3, cog.patch_px, cog.patch_px)
    ours = remap(glimpse, location).view(4, env.height, env.width, cog.n_scales, 4)
    h_px, w_px = env.image_px
    origin = torch.floor(
        ((location + 1) * torch.tensor([w_px / 2, h_px / 2]))[:, None, :] / remap.block[None, :, None].float()
        + 0.5
        - cog.patch_px / 2
    ).long()
    c, p = env.cell_px, cog.patch_px
    for n in range(4):
        for s in range(cog.n_scales):
            k = cog.block_px(s)
            image = torch.full((3, h_px, w_px), float("nan"))  # the patch drawn back onto the image
            for i in range(p):
                for j in range(p):
                    y0, x0 = k * (int(origin[n, s, 1]) + i), k * (int(origin[n, s, 0]) + j)
                    if y0 + k > 0 and x0 + k > 0:
                        image[:, max(y0, 0) : y0 + k, max(x0, 0) : x0 + k] = glimpse[
                            n, 3 * s : 3 * s + 3, i, j, None, None
                        ]
            for y in range(env.height):
                for x in range(env.width):
                    cell = image[:, y * c : (y + 1) * c, x * c : (x + 1) * c].reshape(3, -1)
                    shown = cell[:, ~cell[0].isnan()]
                    assert abs(float(ours[n, y, x, s, 3]) - shown.shape[1] / c**2) < 1e-6
                    want = (shown.mean(1) - remap.colour_mean) / remap.colour_sd if shown.shape[1] else torch.zeros(3)
                    assert torch.allclose(ours[n, y, x, s, :3], want, atol=1e-4)


def test_spatiotopic_code_of_a_cell_in_view_does_not_depend_on_the_gaze():
    """Sharp eyes (no smear, no motor noise): at every scale finer than a cell, a cell fully in
    view has its sprite's mean colour (standardised), wherever B looks."""
    from cogmodel.env.engine import StagHunt

    env, cog = parse(load_config({"cog": {"rho_smear": 0.0, "rho_ocular": 0.0}}))
    agent = Agent(env, cog, AgentConfig.from_cfg(_widths()))
    game = StagHunt(env, cog, 1)
    game.reset(3)
    for gaze in range(env.n_cells):
        obs = game.step(torch.tensor([4]), torch.tensor([gaze]))[0]
        cells = agent.observe(obs).view(env.height, env.width, cog.n_scales, 4)
        colour = game.images()[0].reshape(3, env.height, env.cell_px, env.width, env.cell_px).mean((2, 4))
        full = cells[..., 3] == 1.0  # (H, W, S)
        checked = 0
        for s in range(cog.n_scales):
            if cog.block_px(s) < env.cell_px:  # scale 0's 16 px patch holds no whole cell
                want = (colour.permute(1, 2, 0)[full[..., s]] - agent.remap.colour_mean) / agent.remap.colour_sd
                assert torch.allclose(cells[..., s, :3][full[..., s]], want, atol=1e-4)
                checked += len(want)
        assert checked >= 4


@pytest.mark.parametrize("widths", [{}, {"view": "board"}])
def test_tile_shape_is_the_shape_observe_gives(widths):
    from cogmodel.env.engine import StagHunt

    env, cog = parse(load_config())
    agent = _agent(**widths)
    game = StagHunt(env, cog, 3, observe=agent.observes)
    assert agent.observe(game.reset(0)).shape == (3, *agent.tile_shape)
