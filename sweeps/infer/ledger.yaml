# The inference with the model's discrepancy in: the amortized inference (amortized.yaml) over A's
# mix too (the ledger's specialists play at its points of the whole prior, p_stag included), its
# likelihood widened by the between-policy covariance that the ledger's specialists measure
# (cogmodel/infer/discrepancy.py; docs/inference.md, "Players the simulator is not").
#   python -m cogmodel.infer +infer=ledger infer.agent=<amortized run> step=simulate   (then train)
#   ... step=discrepancy; ... step=ledger (leave one point out); ... step=posterior target=<records>
defaults:
  - amortized
  - _self_

name: ledger
space:
  p_stag: {low: 0.5, high: 1.0}
posterior:
  grid: 12                   # points per parameter of each grid: 4 parameters, 20,736 points a stage
  stages: 4
discrepancy:
  form: group                # each feature group's mean excess variance (measured best on the ledger; docs/inference.md)
