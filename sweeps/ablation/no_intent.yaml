# @package _global_
# (c) No intent auxiliary: the intent head is trained with weight 0 (it is still read by the figures).
train:
  intent_coef: 0.0
