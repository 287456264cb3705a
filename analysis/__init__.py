"""Aggregation of training and evaluation runs across seeds, and the paper's figures."""

import cogmodel  # noqa: F401  (first: it sets OpenMP's wait policy before anything loads torch)
