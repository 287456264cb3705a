# @package _global_
# Point 7 of the ledger's design: 10 points of a scrambled Sobol sequence over conf/prior/default.yaml's
# box (torch.quasirandom.SobolEngine(4, scramble=True, seed=0), rounded; sweeps/sweep/ledger.yaml).
cog:
  rho_ocular: 0.037
  rho_smear: 0.35
  fixation_ms: 140.0
env:
  partner_mix: {stag: 0.75, plant: 0.25}
