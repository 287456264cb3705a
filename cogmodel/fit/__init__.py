"""Optuna searches over a run's config: cognitive parameters fitted to target behaviour, or the PPO
recipe tuned for return.

Each module holds one job, each importing only those above it in this list: ``discrepancy``
(behaviour's statistics and their distance), ``bootstrap`` (intervals from resampled targets),
``space`` (the search space and its checks), ``spec`` (the checked fit definition), ``storage``
(the study's storage and its workers' liveness), ``target`` (the target behaviour and a model's
records), ``report`` (what a finished study writes), ``worker`` (the trial loop) and
``recovery`` (an amortized agent's recovery over many truths)."""
