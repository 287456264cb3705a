# @package _global_
# (a) Perfect eyes: no ocular motor noise, no peripheral smearing.
cog:
  rho_ocular: 0.0
  rho_smear: 0.0
