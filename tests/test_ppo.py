"""PPO's arithmetic on hand-computed cases: GAE at episode ends and the clipped loss."""

import math

import pytest
import torch

from cogmodel.train.ppo import compute_gae, explained_variance, ppo_loss, scale_by_told, told_size


def test_gae_one_game_without_an_end_bootstraps_from_the_next_value():
    rewards = torch.tensor([[1.0], [2.0]])
    values = torch.tensor([[0.5], [1.0]])
    dones = torch.tensor([[False], [False]])
    adv, ret = compute_gae(rewards, values, dones, torch.tensor([3.0]), gamma=0.9, lam=0.5)
    d1 = 2.0 + 0.9 * 3.0 - 1.0  # 3.7
    d0 = 1.0 + 0.9 * 1.0 - 0.5  # 1.4
    assert adv[1, 0].item() == pytest.approx(d1)
    assert adv[0, 0].item() == pytest.approx(d0 + 0.9 * 0.5 * d1)
    assert torch.allclose(ret, adv + values)


def test_gae_never_bootstraps_across_an_episode_end():
    # Game 0's episode ends at step 0 (a new one starts at step 1); game 1 ends at the last step,
    # as the time limit does: its next value must not count.
    rewards = torch.tensor([[5.0, 0.0], [1.0, -1.0]])
    values = torch.tensor([[2.0, 0.3], [0.4, 0.6]])
    dones = torch.tensor([[True, False], [False, True]])
    adv, _ = compute_gae(rewards, values, dones, torch.tensor([10.0, 100.0]), gamma=0.99, lam=0.95)
    assert adv[0, 0].item() == pytest.approx(5.0 - 2.0)  # nothing from step 1's value
    assert adv[1, 0].item() == pytest.approx(1.0 + 0.99 * 10.0 - 0.4)
    assert adv[1, 1].item() == pytest.approx(-1.0 - 0.6)  # nothing from the next value 100
    d0 = 0.0 + 0.99 * 0.6 - 0.3
    assert adv[0, 1].item() == pytest.approx(d0 + 0.99 * 0.95 * (-1.6))


def _loss(log_prob, old, adv, value=(0.0,), old_value=(0.0,), returns=(0.0,), entropy=(0.0,), **kw):
    t = lambda v: torch.tensor(v, dtype=torch.float32)  # noqa: E731
    n = len(log_prob)
    logits = kw.pop("intent_logits", torch.zeros(n, 2))
    label = kw.pop("intent_label", torch.zeros(n, dtype=torch.long))
    opts = dict(clip=0.2, clip_value_loss=False, ent_coef=(0.0,), vf_coef=0.0, intent_coef=0.0, norm_adv=False)
    opts.update(kw)
    pad = lambda v: t(list(v) * n if len(v) == 1 else v)  # noqa: E731
    return ppo_loss(
        t(log_prob),
        t(old),
        t(adv),
        pad(value),
        pad(old_value),
        pad(returns),
        pad(entropy)[:, None],
        logits,
        label,
        **opts,
    )


def test_surrogate_is_clipped_on_the_side_that_would_gain():
    # ratio e^0.5 = 1.65 with a positive advantage: clipped at 1.2; ratio e^-0.5 = 0.61 with a
    # positive advantage: not clipped (the pessimistic min keeps the unclipped loss).
    up = _loss([0.5], [0.0], [2.0])
    assert up.policy_loss.item() == pytest.approx(-1.2 * 2.0)
    down = _loss([-0.5], [0.0], [2.0])
    assert down.policy_loss.item() == pytest.approx(-math.exp(-0.5) * 2.0, rel=1e-6)
    # negative advantage, ratio below 1 - clip: clipped at 0.8
    neg = _loss([-0.5], [0.0], [-1.0])
    assert neg.policy_loss.item() == pytest.approx(0.8)
    assert up.clip_fraction.item() == 1.0 and _loss([0.1], [0.0], [1.0]).clip_fraction.item() == 0.0


def test_approx_kl_is_the_low_variance_estimator():
    out = _loss([0.3, -0.2], [0.0, 0.0], [1.0, 1.0])
    expected = ((math.exp(0.3) - 1 - 0.3) + (math.exp(-0.2) - 1 + 0.2)) / 2
    assert out.approx_kl.item() == pytest.approx(expected, rel=1e-5)


def test_value_loss_is_half_squared_error_and_clips_like_cleanrl():
    plain = _loss([0.0], [0.0], [0.0], value=[3.0], old_value=[1.0], returns=[2.0], vf_coef=1.0)
    assert plain.value_loss.item() == pytest.approx(0.5)
    clipped = _loss([0.0], [0.0], [0.0], value=[3.0], old_value=[1.0], returns=[4.0], vf_coef=1.0, clip_value_loss=True)
    # the clipped value 1.2 is further from 4 than 3 is: the max takes (1.2 - 4)^2
    assert clipped.value_loss.item() == pytest.approx(0.5 * 2.8**2)
    assert clipped.total.item() == pytest.approx(clipped.value_loss.item())


def test_entropy_and_intent_terms_enter_with_their_coefficients():
    logits = torch.tensor([[0.0, math.log(3.0)]])  # p = (0.25, 0.75)
    out = _loss(
        [0.0],
        [0.0],
        [0.0],
        entropy=[1.5],
        ent_coef=(0.1,),
        intent_coef=2.0,
        intent_logits=logits,
        intent_label=torch.tensor([0]),
    )
    assert out.intent_loss.item() == pytest.approx(-math.log(0.25))
    assert out.total.item() == pytest.approx(-0.1 * 1.5 + 2.0 * -math.log(0.25))


def test_each_head_entropy_has_its_own_weight():
    t = torch.zeros(2)
    entropy = torch.tensor([[1.0, 3.0], [2.0, 5.0]])  # head means 1.5 and 4.0
    out = ppo_loss(
        t,
        t,
        t,
        t,
        t,
        t,
        entropy,
        torch.zeros(2, 2),
        torch.zeros(2, dtype=torch.long),
        clip=0.2,
        clip_value_loss=False,
        ent_coef=(0.1, 0.01),
        vf_coef=0.0,
        intent_coef=0.0,
        norm_adv=False,
    )
    assert out.total.item() == pytest.approx(-(0.1 * 1.5 + 0.01 * 4.0))
    assert out.entropy.item() == pytest.approx(5.5)


def test_entropy_weights_scale_each_step_and_head_and_leave_the_logged_entropy():
    t = torch.zeros(2)
    entropy = torch.tensor([[1.0, 3.0], [2.0, 5.0]])
    weight = torch.tensor([[1.0, 0.5], [1.0, 2.0]])  # the gaze head's steps weighted 0.5 and 2
    out = ppo_loss(
        t,
        t,
        t,
        t,
        t,
        t,
        entropy,
        torch.zeros(2, 2),
        torch.zeros(2, dtype=torch.long),
        clip=0.2,
        clip_value_loss=False,
        ent_coef=(0.1, 0.01),
        vf_coef=0.0,
        intent_coef=0.0,
        norm_adv=False,
        ent_weight=weight,
    )
    assert out.total.item() == pytest.approx(-(0.1 * 1.5 + 0.01 * (0.5 * 3.0 + 2.0 * 5.0) / 2))
    assert out.entropy.item() == pytest.approx(5.5)


def test_advantages_are_normalised_within_the_minibatch():
    out = _loss([0.0, 0.0], [0.0, 0.0], [1.0, 3.0], norm_adv=True)
    # normalised to (-1/sqrt2, 1/sqrt2) with the sample s.d.; at ratio 1 the mean is 0
    assert out.policy_loss.item() == pytest.approx(0.0, abs=1e-6)
    skew = _loss([0.1, 0.0], [0.0, 0.0], [1.0, 3.0], norm_adv=True)
    a = torch.tensor([1.0, 3.0])
    a = (a - a.mean()) / a.std()
    assert skew.policy_loss.item() == pytest.approx(-(math.exp(0.1) * a[0].item() + a[1].item()) / 2, rel=1e-5)


def test_explained_variance():
    y = torch.tensor([1.0, 2.0, 3.0])
    assert explained_variance(y, y) == pytest.approx(1.0)
    assert explained_variance(torch.full((3,), 2.0), y) == pytest.approx(0.0)
    assert math.isnan(explained_variance(y, torch.ones(3)))


def _rms(x):
    return float(x.pow(2).mean().sqrt())


def test_told_scaling_evens_the_advantages_size_across_the_prior():
    g = torch.Generator().manual_seed(0)
    told = torch.rand(8000, 2, generator=g) * 2 - 1
    size = told[:, 0].exp()  # the stakes grow along the first told value, e^2 = 7.4x end to end
    adv = size * torch.randn(8000, generator=g)
    scaled = scale_by_told(adv, told)
    low, high = told[:, 0] < -0.5, told[:, 0] > 0.5
    assert _rms(adv[high]) / _rms(adv[low]) > 4
    assert 0.85 < _rms(scaled[high]) / _rms(scaled[low]) < 1.15
    assert _rms(scaled) == pytest.approx(_rms(adv), rel=1e-5)  # the scale stays the rollout's
    assert torch.equal(scaled.sign(), adv.sign())  # a gain per step, never a sign change


def test_told_scaling_leaves_an_even_rollout_as_it_was_and_caps_the_gain():
    g = torch.Generator().manual_seed(1)
    told = torch.rand(8000, 3, generator=g) * 2 - 1
    adv = 2.0 * torch.randn(8000, generator=g)
    gain = scale_by_told(adv, told) / adv
    assert gain.max() / gain.min() < 1.3  # no told value matters: the fit is nearly flat
    steep = (6.0 * told[:, 0]).exp() * adv
    gain = scale_by_told(steep, told, max_gain=10.0) / steep
    assert gain.max() / gain.min() == pytest.approx(10.0, rel=1e-4)


def test_told_size_is_each_steps_advantage_size_over_the_rollouts():
    g = torch.Generator().manual_seed(2)
    told = torch.rand(8000, 2, generator=g) * 2 - 1
    adv = told[:, 0].exp() * torch.randn(8000, generator=g)  # stakes e^2 = 7.4x larger at one end
    size = told_size(adv, told)
    low, high = told[:, 0] < -0.5, told[:, 0] > 0.5
    true = told[:, 0].exp()
    ratio = size / true  # proportional to the true size, one constant over the rollout
    assert float(ratio.max() / ratio.min()) < 1.25
    assert 4 < float(size[high].mean() / size[low].mean()) < 9
    assert _rms(adv / size) == pytest.approx(_rms(adv), rel=1e-5)  # the rollout's RMS kept
    assert torch.allclose(scale_by_told(adv, told), (adv.double() / size).float())
