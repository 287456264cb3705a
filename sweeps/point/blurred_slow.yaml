# @package _global_
# A corner of conf/prior/default.yaml: the noisiest, most blurred eyes, slow fixations, an even mix.
cog:
  rho_ocular: 0.1
  rho_smear: 1.0
  fixation_ms: 400.0
env:
  partner_mix: {stag: 0.5, plant: 0.5}
