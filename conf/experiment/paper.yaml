# @package _global_
# The paper's budget (SPEC section 5): 17M env steps at SPEC section 4's PPO settings.
train:
  total_steps: 17000000
