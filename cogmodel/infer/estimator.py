"""The likelihood of a target's episodes given the parameters, learned from the simulations:
trained, saved, read back, and evaluated at many parameter points at once.

Episodes are independent given the parameters, and the estimator (``estimator.method:
gaussian``) uses it: an ensemble of ``estimator.members`` networks, each trained on a bootstrap
resample of the simulations, maps the parameters to the mean and covariance of one episode's
features (by maximum Gaussian likelihood: the moments, whatever the features' shape). A target
of n episodes is read through its mean features, which the central limit theorem makes Gaussian
with the episodes' covariance over n; the spread of the members' means adds to that covariance,
so the estimator's own error widens the posterior instead of biasing it (a synthetic
likelihood, Wood 2010, with the members' spread as its error). A ratio estimator of single
episodes, whose log ratios add over the target's episodes, adds each of its errors n times
and gives confident, wrong posteriors (docs/decisions.md).

An estimator's directory, ``infer/<name>/estimators/<method>-<groups>/``, holds ``config.yaml`` (the
inference's, resolved), ``estimator.pt`` (the weights, the feature names and what rebuilds the
network) and ``training.json`` (epochs, losses, wall time).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig
from torch import nn

from cogmodel import rundir
from cogmodel.agent.load import run_config
from cogmodel.infer.features import feature_names
from cogmodel.infer.simulate import read_simulations, theta_columns
from cogmodel.infer.spec import EstimatorSpec, InferSpec
from cogmodel.schema import ConfigError

ESTIMATOR, TRAINING = "estimator.pt", "training.json"
ADJUST_SWEEPS = 50  # coordinate-descent sweeps over the features per adjusted likelihood, at most
ADJUST_TOLERANCE = 1e-9  # standard deviations: the largest change of an adjustment in a sweep where it stops
RIDGE = 1e-6  # added to the target mean's covariance (standardised features), so it is never singular


def estimator_dir(spec: InferSpec, root: Path) -> Path:
    return root / "estimators" / f"{spec.estimator.method}-{'+'.join(spec.features)}"


def answers_dir(spec: InferSpec, root: Path, step: str) -> Path:
    """Where a step's answers go in the estimator's directory: ``<step>/``, or
    ``<step>-<likelihood>/`` with a discrepancy or adjustments in (``DiscrepancySpec.likelihood``),
    so answers under one likelihood never overwrite another's."""
    name = spec.discrepancy.likelihood
    return estimator_dir(spec, root) / (step if name == "none" else f"{step}-{name}")


def partners_of(spec: InferSpec) -> tuple[str, ...]:
    return tuple(n for n, _ in run_config(spec.agent)[1].env.partner_mix)


def columns(spec: InferSpec) -> tuple[str, ...]:
    return feature_names(spec.features, partners_of(spec))


def _bounds(spec: InferSpec) -> tuple[torch.Tensor, torch.Tensor]:
    low = torch.tensor([d.low for d in spec.space.values()], dtype=torch.float32)
    high = torch.tensor([d.high for d in spec.space.values()], dtype=torch.float32)
    return low, high


class GaussianEnsemble(nn.Module):
    """Members mapping parameters (scaled to [0, 1] on the prior's box) to the mean and the
    Cholesky factor of the covariance of one episode's standardised features."""

    def __init__(self, e: EstimatorSpec, d: int, f: int, low, high, x_mean, x_std):
        super().__init__()
        self.f = f
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))
        self.register_buffer("x_mean", torch.as_tensor(x_mean, dtype=torch.float32))
        self.register_buffer("x_std", torch.as_tensor(x_std, dtype=torch.float32))
        self.register_buffer("tril", torch.tril_indices(f, f))
        self.members = nn.ModuleList([self._mlp(d, e.hidden, e.layers, f + f * (f + 1) // 2) for _ in range(e.members)])
        # (F, F) the between-policy covariance of the mean standardised features that the law adds
        # (cogmodel/infer/discrepancy.py), or None: set after loading, never saved with the weights.
        self.discrepancy: torch.Tensor | None = None
        # the Laplace scale of each feature's per-target mean adjustment (adjusted_log_prob), or 0
        self.adjust = 0.0

    @staticmethod
    def _mlp(d: int, hidden: int, layers: int, out: int) -> nn.Sequential:
        mods: list[nn.Module] = []
        for i in range(layers):
            mods += [nn.Linear(d if i == 0 else hidden, hidden), nn.SiLU()]
        return nn.Sequential(*mods, nn.Linear(hidden, out))

    def member_moments(self, m: int, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean (G, F), Cholesky factor (G, F, F)) of member ``m`` at ``theta`` (G, d), in units."""
        out = self.members[m]((theta - self.low) / (self.high - self.low))
        mean, raw = out[:, : self.f], out[:, self.f :]
        chol = torch.zeros(len(theta), self.f, self.f, dtype=out.dtype)
        chol[:, self.tril[0], self.tril[1]] = raw
        diag = torch.nn.functional.softplus(torch.diagonal(chol, dim1=1, dim2=2)) + 1e-3
        return mean, torch.tril(chol, -1) + torch.diag_embed(diag)

    def standardise(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.x_mean) / self.x_std

    def mean_law(self, theta: torch.Tensor, n: int, discrepancy: bool = True) -> torch.distributions.MultivariateNormal:
        """The Gaussian law at each of ``theta`` (G, d) of the mean standardised features of n
        episodes: the members' mean, their mean covariance over n plus the covariance of their
        means, plus the between-policy covariance where one is set (and ``discrepancy``)."""
        moments = [self.member_moments(m, theta) for m in range(len(self.members))]
        means = torch.stack([mu for mu, _ in moments]).double()  # (M, G, F)
        cov = torch.stack([c @ c.transpose(1, 2) for _, c in moments]).double().mean(0)  # (G, F, F)
        k = len(moments)
        spread = means - means.mean(0)
        member_cov = torch.einsum("mgi,mgj->gij", spread, spread) / max(1, k - 1) * (1 + 1 / k) if k > 1 else 0.0
        total = cov / n + member_cov + RIDGE * torch.eye(self.f, dtype=torch.float64)
        if discrepancy and self.discrepancy is not None:
            total = total + self.discrepancy.double()
        return torch.distributions.MultivariateNormal(means.mean(0), total)

    @torch.no_grad()
    def log_likelihood(self, theta: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """(G,) the log likelihood (up to a constant) of episodes ``x`` (n, F) at each of ``theta``
        (G, d): the density of their mean features under :meth:`mean_law`, with each feature's
        adjustment profiled out where :attr:`adjust` is set (:func:`adjusted_log_prob`)."""
        law, mean = self.mean_law(theta, len(x)), self.standardise(x).mean(0).double()
        return adjusted_log_prob(law, mean, self.adjust)[0] if self.adjust else law.log_prob(mean)

    @torch.no_grad()
    def distance(self, theta: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """(G,) the squared Mahalanobis distance of episodes ``x``'s mean features from what the
        simulator makes at each of ``theta``: about the number of features where it made them."""
        return self.residuals(theta, x)[0]

    @torch.no_grad()
    def residuals(self, theta: torch.Tensor, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """((G,) the squared distance of :meth:`distance`, (G, F) each feature's squared residual
        over its own variance under the law: which features drive the distance)."""
        law = self.mean_law(theta, len(x))
        diff = self.standardise(x).mean(0).double() - law.loc
        solved = torch.linalg.solve_triangular(law.scale_tril, diff[..., None], upper=False).squeeze(-1)
        return (solved**2).sum(-1), diff**2 / torch.diagonal(law.covariance_matrix, dim1=-2, dim2=-1)


def adjusted_log_prob(
    law: torch.distributions.MultivariateNormal, mean: torch.Tensor, scale: float, sweeps: int = ADJUST_SWEEPS
) -> tuple[torch.Tensor, torch.Tensor]:
    """((G,) log likelihood, (G, F) adjustments) of mean features ``mean`` (F,) under ``law`` (G
    points) when each feature's mean may be shifted by gamma_j of its own standard deviation s_j,
    gamma_j ~ Laplace(0, ``scale``): the robust synthetic likelihood's mean adjustment (Frazier &
    Drovandi 2021; Kelly et al. 2023), fitted per target, so a feature the model cannot reproduce
    is absorbed instead of pulling the parameters. The adjustments are profiled, not integrated:
    at each point gamma maximises log N(mean - s gamma; law) - sum|gamma| / scale, a lasso solved
    by coordinate descent (for one feature, a Huber loss on its standardised residual)."""
    cov = law.covariance_matrix
    s = torch.sqrt(torch.diagonal(cov, dim1=-2, dim2=-1))  # (G, F)
    precision = torch.cholesky_inverse(law.scale_tril)
    q = s[:, :, None] * precision * s[:, None, :]  # (G, F, F): the quadratic form in gamma
    c = s * (precision @ (mean - law.loc)[..., None]).squeeze(-1)  # (G, F): its linear term
    rows, diag = q.transpose(0, 1).contiguous(), torch.diagonal(q, dim1=-2, dim2=-1).T.contiguous()  # (F, G, F), (F, G)
    gamma = torch.zeros(c.shape[1], c.shape[0], dtype=c.dtype)  # (F, G): one feature's adjustments contiguous
    for _ in range(sweeps):
        before = gamma.clone()
        for j in range(len(gamma)):
            rho = c[:, j] - torch.einsum("gf,fg->g", rows[j], gamma) + diag[j] * gamma[j]
            gamma[j] = torch.sign(rho) * torch.clamp(rho.abs() - 1.0 / scale, min=0.0) / diag[j]
        if (gamma - before).abs().max() < ADJUST_TOLERANCE:
            break
    gamma = gamma.T
    return law.log_prob(mean - s * gamma) - gamma.abs().sum(-1) / scale, gamma


def _train_gaussian(
    spec: InferSpec, theta: torch.Tensor, x: torch.Tensor, progress: bool
) -> tuple[GaussianEnsemble, dict]:
    e = spec.estimator
    low, high = _bounds(spec)
    x_std = x.std(0)
    model = GaussianEnsemble(e, theta.shape[1], x.shape[1], low, high, x.mean(0), torch.where(x_std > 0, x_std, 1.0))
    z = model.standardise(x)
    n_val = max(1, int(len(x) * e.validation))
    perm = torch.randperm(len(x))
    val, train = perm[:n_val], perm[n_val:]
    history = []
    for m in range(e.members):
        net = model.members[m]
        opt = torch.optim.Adam(net.parameters(), lr=e.lr)
        boot = train[torch.randint(len(train), (len(train),))]  # each member's own resample

        def nll(idx: torch.Tensor, m: int = m) -> torch.Tensor:
            mean, chol = model.member_moments(m, theta[idx])
            return -torch.distributions.MultivariateNormal(mean, scale_tril=chol).log_prob(z[idx]).mean()

        best, best_state, since, losses = float("inf"), None, 0, []
        for epoch in range(e.max_epochs):
            net.train()
            for s in range(0, len(boot), e.batch):
                idx = boot[s : s + e.batch]
                opt.zero_grad()
                nll(idx).backward()
                opt.step()
            boot = boot[torch.randperm(len(boot))]
            with torch.no_grad():
                v = float(nll(val))
            losses.append(v)
            if progress:
                print(f"member {m} epoch {epoch}: validation NLL {v:.4f}", flush=True)
            if v < best - 1e-4:
                best, best_state, since = v, {k: t.clone() for k, t in net.state_dict().items()}, 0
            else:
                since += 1
                if since >= e.patience:
                    break
        net.load_state_dict(best_state)
        history.append({"epochs": len(losses), "best_validation_nll": best, "validation_nll": losses})
    return model.eval(), {"members": history}


def check_untrained(spec: InferSpec, root: Path) -> None:
    """Refuse to train where the estimator's directory already holds one (never overwritten)."""
    out = estimator_dir(spec, root)
    if (out / ESTIMATOR).is_file():
        raise ConfigError(
            f"config key 'step' = 'train' cannot go on: {out / ESTIMATOR} exists (an estimator of "
            f"features {list(spec.features)}); remove that directory to train it again, or give another infer.name"
        )


def train_estimator(spec: InferSpec, cfg: DictConfig, root: Path, progress: bool = True) -> Path:
    """Train the estimator of ``spec.features`` on the simulations; refused where its directory
    already holds one (remove the directory to train it again, or give another ``infer.name``)."""
    out = estimator_dir(spec, root)
    check_untrained(spec, root)
    sims = read_simulations(spec, root)
    names = columns(spec)
    theta = torch.tensor(sims[theta_columns(spec)].to_numpy(np.float32))
    x = torch.tensor(sims[list(names)].to_numpy(np.float32))
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_config(cfg, out / rundir.CONFIG)
    torch.manual_seed(spec.seed)  # the split, the batches and the networks' first weights
    e = spec.estimator
    start = time.perf_counter()
    model, history = _train_gaussian(spec, theta, x, progress)
    saved = {"method": e.method, "state": model.state_dict(), "features": list(names)}
    wall = time.perf_counter() - start
    rundir.save(saved, out / ESTIMATOR)
    rundir.write_json(
        {"method": e.method, "simulations": len(sims), "features": list(names), "wall_s": wall, **history},
        out / TRAINING,
    )
    print(f"trained in {wall:.0f} s into {out}", flush=True)
    return out


def load_estimator(spec: InferSpec, root: Path):
    """The trained estimator of ``spec.features``, with ``log_likelihood(theta (G, d), x (n, F))``;
    refused where none was trained or it was trained on other features or by another method."""
    path = estimator_dir(spec, root) / ESTIMATOR
    if not path.is_file():
        raise ConfigError(
            f"config key 'infer.features' = {list(spec.features)} is invalid: no estimator of those "
            f"features in {path.parent}; run step=train first"
        )
    try:
        saved = torch.load(path, weights_only=True, map_location="cpu")
        method, features = saved["method"], saved["features"]
    except Exception as error:  # truncated, empty or foreign: torch's errors differ
        raise ConfigError(
            f"config key 'infer.features' = {list(spec.features)} is invalid: {path} cannot be loaded as an "
            f"estimator ({rundir.one_line(error)}); remove its directory and run step=train again"
        ) from None
    if tuple(features) != columns(spec) or method != spec.estimator.method:
        raise ConfigError(
            f"config key 'infer.estimator.method' = {spec.estimator.method!r} is invalid: {path} is a "
            f"{method!r} estimator of features {features}; allowed the settings it was trained with"
        )
    try:
        f = len(features)
        low, high = _bounds(spec)
        model = GaussianEnsemble(spec.estimator, len(spec.space), f, low, high, torch.zeros(f), torch.ones(f))
        model.load_state_dict(saved["state"])
    except Exception as error:  # another network's shape: infer.estimator's members, hidden or layers changed
        raise ConfigError(
            f"config key 'infer.estimator' = {_shape(spec)} is invalid: {path} is an estimator of another "
            f"network ({rundir.one_line(error)}); allowed the settings it was trained with"
        ) from None
    return model.eval()


def _shape(spec: InferSpec) -> dict:
    """The keys of ``infer.estimator`` that shape its network."""
    e = spec.estimator
    return {"members": e.members, "hidden": e.hidden, "layers": e.layers}


def features_matrix(features: pd.DataFrame, names: tuple[str, ...]) -> torch.Tensor:
    """(n, F) the columns ``names`` (:func:`columns`, read once per target set) of episodes' features."""
    return torch.tensor(features[list(names)].to_numpy(np.float32))
