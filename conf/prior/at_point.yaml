# Every game at the config's point (its cog values and A's mix), told to a conditioned agent over
# conf/prior/default.yaml's ranges: the prior of a fine-tuned agent (experiment=finetune), which
# starts from an amortized agent trained over default.yaml and so must read its told values on
# the same scale (train.init refuses another). Each entry is {dist: fixed, low, high}: fixed at
# the cog value, told over [low, high] (docs/training.md, "Fine-tuning").
rho_ocular:            # deg/deg
  dist: fixed
  low: 0.0
  high: 0.1
rho_smear:             # px of the reduced patch
  dist: fixed
  low: 0.0
  high: 1.0
fixation_ms:           # ms
  dist: fixed
  low: 100.0
  high: 400.0
p_stag:                # probability that A hunts the stag
  dist: fixed
  low: 0.5
  high: 1.0
