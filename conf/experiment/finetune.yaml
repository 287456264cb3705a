# @package _global_
# An amortized agent fine-tuned at one point: the network of train.init (a finished
# experiment=amortized run) trained on at the config's point, told it on the amortized agent's
# scale (conf/prior/at_point.yaml). Give the point and the agent:
#   python -m cogmodel.train experiment=finetune +point=design_3 train.init=<amortized run>
defaults:
  - override /prior: at_point
agent:
  conditioned: true
  told: true
train:
  # init: the amortized run's directory, given on the command line (refused where missing)
  total_steps: 1000000 # env steps of fine-tuning (a fifth of a specialist's budget)
