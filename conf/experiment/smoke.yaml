# @package _global_
# A few thousand steps, for tests and for checking an installation.
train:
  total_steps: 4096
  num_envs: 32
  rollout_steps: 32
  eval_every: 2
  eval_episodes: 32
  checkpoint_every: 1
  threads: 1
  progress: false
