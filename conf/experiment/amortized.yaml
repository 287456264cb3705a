# @package _global_
# One agent for a whole prior: every training game draws its cognitive parameters and A's mix
# at each reset from conf/prior/default.yaml, and the network is told them (agent.conditioned).
# Evaluate it anywhere in the prior without retraining:
#   python -m cogmodel.evaluate run=<this run> cog.rho_ocular=0.05 p_stag=0.7
defaults:
  - override /prior: default
agent:
  conditioned: true
  # The told values also reach the heads, and each game's advantages and gaze entropy are
  # scaled by their size at its told values: with the prior's edges, on three seeds, this cut
  # the sharp corner's discrepancy to its specialists from 4.2-5.2x their seed-to-seed one to
  # 2.6-3.3x, with the returns and the even-mix corners' gaze kept (docs/decisions.md).
  told: true
train:
  # env steps. A prior is a larger task than one point: at seed 0 the specialists' mean return
  # minus the amortized agent's fell with the budget, 0.28 / -0.04 / -0.12 at the default point
  # and 0.55 / 0.19 / 0.07 at the sharp corner for 5M / 10M / 20M steps (docs/decisions.md,
  # "The amortization gap against the budget"). About 75 minutes beside other work.
  total_steps: 20000000
