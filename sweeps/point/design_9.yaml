# @package _global_
# Point 9 of the ledger's design: 10 points of a scrambled Sobol sequence over conf/prior/default.yaml's
# box (torch.quasirandom.SobolEngine(4, scramble=True, seed=0), rounded; sweeps/sweep/ledger.yaml).
cog:
  rho_ocular: 0.094
  rho_smear: 0.08
  fixation_ms: 110.0
env:
  partner_mix: {stag: 0.85, plant: 0.15}
