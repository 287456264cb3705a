# @package _global_
# The default point of conf/prior/default.yaml's range: the cog values and A's mix unchanged
# (rho_ocular 0.01, rho_smear 0.3, fixation 200 ms, p_stag 0.8).
