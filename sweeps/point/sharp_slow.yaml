# @package _global_
# A corner of conf/prior/default.yaml: sharp eyes, slow fixations, an even mix.
cog:
  rho_ocular: 0.0
  rho_smear: 0.0
  fixation_ms: 400.0
env:
  partner_mix: {stag: 0.5, plant: 0.5}
