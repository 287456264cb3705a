"""Aggregation of training and evaluation runs across seeds, and the paper's figures."""

import cogmodel  # noqa: F401  (first: it sets OpenMP's wait policy before anything loads torch)

NO_RUNS = (
    "no training runs or play sessions under {roots}. Train one with `make run` (trains, evaluates, draws) or "
    "`python -m cogmodel.train`, then run `make figures RUNS=<dir>`."
)
