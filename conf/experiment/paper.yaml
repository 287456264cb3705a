# @package _global_
# The paper's budget (the model, section 5): 17M env steps at the model's section 4 PPO settings.
train:
  total_steps: 17000000
