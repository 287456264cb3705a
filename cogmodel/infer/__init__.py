"""Inference of the eyes' parameters from behaviour: what every method shares, and the posterior
estimators.

What every method shares, each written once (the fit, cogmodel/fit/, stands on it too): ``box``
(the prior's box, its keys in an amortized agent's prior, truths drawn from it), ``target``
(target behaviour read, and checked to be of the simulator's game), ``simulator`` (a trained
run played at a point: an amortized agent anywhere in its prior, a specialist at its own),
``summaries`` (the statistics of a set of records and their discrepancy: what a fit minimises
and the amortization gap measures), ``features`` (an episode's documented summaries: what the
estimators read) and ``answer`` (best.json's point and intervals, and the recovery table, of
every method).

The posterior estimators on top, each importing only those above it in this list: ``spec`` (the
checked inference definition), ``simulate`` (the agent's play at draws from the prior),
``estimator`` (the likelihood learned from the simulations), ``posterior`` (a target's posterior
on a grid), ``calibrate`` (simulation-based calibration and the width curve) and ``recovery``
(a fit's truths and specialists, side by side with the fit)."""
