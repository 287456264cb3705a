"""Optuna searches over a run's config: cognitive parameters fitted to target behaviour, or the PPO
recipe tuned for return.

A fit stands on what every method shares (cogmodel/infer/: the prior's box, the target, the
simulator, behaviour's statistics and their discrepancy). Each module here holds one job, each
importing only those above it in this list (``spec`` reads ``recipe`` only to build its spec):
``bootstrap`` (intervals from resampled targets), ``space`` (the keys a
trained fit may search and the check of its space), ``spec`` (the checked fit definition, a
class per mode), ``recipe`` (recipe tuning: the search for the greatest return, which is no
inference), ``storage`` (the study's storage and its workers' liveness), ``target`` (a fit's
target, generated where it has none, and a model's records), ``report`` (what a finished study
writes), ``worker`` (the trial loop) and ``recovery`` (an amortized agent's recovery over many
truths)."""
