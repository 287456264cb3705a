"""PPO's arithmetic (the model, section 4): advantages and the loss, as plain functions of tensors."""

from __future__ import annotations

from typing import NamedTuple

import torch


def compute_gae(
    rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, next_value: torch.Tensor, gamma: float, lam: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimates and returns of a (T, B) rollout.

    ``dones[t]`` marks steps whose action ended the episode (the time limit included: the
    model treats it as the task's end), so nothing is bootstrapped across an episode boundary;
    ``next_value`` (B,) is the value of the observation after the last step, used only where
    that step did not end its episode.
    """
    T = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(T)):
        following = next_value if t == T - 1 else values[t + 1]
        going_on = 1.0 - dones[t].to(rewards.dtype)
        delta = rewards[t] + gamma * following * going_on - values[t]
        last = delta + gamma * lam * going_on * last
        advantages[t] = last
    return advantages, advantages + values


def told_size(advantages: torch.Tensor, told: torch.Tensor, max_gain: float = 10.0) -> torch.Tensor:
    """(N,) the typical size of each step's advantage at its told values ``told`` (N, k), as a
    fraction of the rollout's (amortized agents): 1 everywhere when no told value matters.
    With ``agent.told`` the advantages are divided by it, and each step's gaze entropy bonus is
    weighted by it, as a specialist's normalisation would.

    The size is exp(fit / 2), where the fit is the least-squares fit of log A^2 on 1, the told values
    and their pairwise products, over the rollout; the fraction is taken so that the advantages
    divided by it keep the rollout's RMS. No step's size is below 1 / ``max_gain`` times the
    largest, so a near-constant region cannot blow up noise.
    """
    x = told.double()
    i, j = torch.triu_indices(x.shape[1], x.shape[1])
    features = torch.cat([torch.ones_like(x[:, :1]), x, x[:, i] * x[:, j]], dim=1)
    square = advantages.double() ** 2
    floor = 1e-12 * float(square.mean()) + 1e-30  # log of an exact zero
    fit = torch.linalg.lstsq(features, (square + floor).log()[:, None]).solution
    gain = (-0.5 * (features @ fit)).squeeze(1).exp()
    gain = gain.clamp(max=float(gain.min()) * max_gain)
    back = square.mean().sqrt() / ((advantages.double() * gain).pow(2).mean().sqrt() + 1e-30)
    return 1.0 / (gain * back)


def scale_by_told(advantages: torch.Tensor, told: torch.Tensor, max_gain: float = 10.0) -> torch.Tensor:
    """(N,) ``advantages`` divided by their :func:`told_size` (``agent.told``), so every
    part of the prior gets advantages of the rollout's RMS.

    A single normalisation over a prior lets the games with the largest stakes set the advantages'
    scale. Games whose outcome hardly varies (A always hunts) then get small advantages, against an
    entropy bonus of the same weight everywhere. This is PopArt's point (Hessel et al. 2019), made
    continuous over the told values.
    """
    return (advantages.double() / told_size(advantages, told, max_gain)).to(advantages.dtype)


class Loss(NamedTuple):
    """The PPO loss and its parts; every field but ``total`` is a column of metrics.parquet, by this name."""

    total: torch.Tensor
    policy_loss: torch.Tensor
    value_loss: torch.Tensor
    entropy: torch.Tensor
    intent_loss: torch.Tensor
    approx_kl: torch.Tensor  # not differentiated
    clip_fraction: torch.Tensor


def ppo_loss(
    log_prob: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantages: torch.Tensor,
    value: torch.Tensor,
    old_value: torch.Tensor,
    returns: torch.Tensor,
    entropy: torch.Tensor,
    intent_logits: torch.Tensor,
    intent_label: torch.Tensor,
    *,
    clip: float,
    clip_value_loss: bool,
    ent_coef: tuple[float, ...],
    vf_coef: float,
    intent_coef: float,
    norm_adv: bool,
    ent_weight: torch.Tensor | None = None,
) -> Loss:
    """Clipped surrogate + vf_coef * value loss - sum_h ent_coef[h] * entropy[:, h] + intent_coef
    * intent cross-entropy, each a mean over the minibatch's steps (CleanRL's definitions: the
    value loss is half the squared error, clipped as the ratio is when ``clip_value_loss``).
    ``entropy`` is (N, heads), one column per action head; the logged entropy is their sum.
    ``ent_weight`` (N, heads), if given, multiplies each step's entropy in the bonus
    (``agent.told``: :func:`told_size`); the logged entropy stays unweighted."""
    log_ratio = log_prob - old_log_prob
    ratio = log_ratio.exp()
    if norm_adv:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    policy = torch.max(-advantages * ratio, -advantages * ratio.clamp(1 - clip, 1 + clip)).mean()
    if clip_value_loss:
        clipped = old_value + (value - old_value).clamp(-clip, clip)
        value_loss = 0.5 * torch.max((value - returns) ** 2, (clipped - returns) ** 2).mean()
    else:
        value_loss = 0.5 * ((value - returns) ** 2).mean()
    per_head = entropy.mean(0)
    weighted = per_head if ent_weight is None else (entropy * ent_weight).mean(0)
    bonus = (weighted * per_head.new_tensor(ent_coef)).sum()
    intent = torch.nn.functional.cross_entropy(intent_logits, intent_label)
    total = policy + vf_coef * value_loss - bonus + intent_coef * intent
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean()
        clip_fraction = ((ratio - 1.0).abs() > clip).float().mean()
    return Loss(total, policy, value_loss, per_head.sum(), intent, approx_kl, clip_fraction)


def explained_variance(predicted: torch.Tensor, target: torch.Tensor) -> float:
    """1 - Var(target - predicted) / Var(target); NaN when the target does not vary."""
    var = target.var()
    return float("nan") if var == 0 else float(1 - (target - predicted).var() / var)
