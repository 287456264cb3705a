"""Simulation-based inference of the eyes' parameters, with an amortized agent as the simulator.

Each module holds one job, each importing only those above it in this list: ``features`` (an
episode's documented summaries), ``spec`` (the checked inference definition), ``simulate`` (the
agent's play at draws from the prior), ``estimator`` (the likelihood learned from the
simulations), ``posterior`` (a target's posterior on a grid), ``calibrate`` (simulation-based
calibration and the width curve) and ``recovery`` (a fit's truths and specialists, side by side
with the fit)."""
