# @package _global_
# A corner of conf/prior/default.yaml: sharp eyes, fast fixations, A always hunts the stag.
cog:
  rho_ocular: 0.0
  rho_smear: 0.0
  fixation_ms: 100.0
env:
  partner_mix: {stag: 1.0, plant: 0.0}
