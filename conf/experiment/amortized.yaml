# @package _global_
# One agent for a whole prior (issue 11): every training game draws its cognitive parameters
# and A's mix at each reset from conf/prior/default.yaml, and the network is told them
# (agent.conditioned). Evaluate it anywhere in the prior without retraining:
#   python -m cogmodel.evaluate run=<this run> cog.rho_ocular=0.05 p_stag=0.7
defaults:
  - override /prior: default
agent:
  conditioned: true
