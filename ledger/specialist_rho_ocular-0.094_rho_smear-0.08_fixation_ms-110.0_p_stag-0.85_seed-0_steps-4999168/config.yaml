seed: 0
env:
  width: 5
  height: 5
  n_plants: 2
  max_steps: 30
  cell_px: 32
  deg_per_image: 4.0
  rewards:
    stag_together: 5.0
    stag_alone: -5.0
    plant: 1.0
  move_cost: 0.1
  partner_mix:
    stag: 0.85
    plant: 0.15
    switcher: null
    hesitant: null
    follower: null
    noisy: null
  partners:
    switcher:
      hazard: 0.1
      stag_first: 0.5
    hesitant:
      steps: 3
      stag: 0.5
    noisy:
      epsilon: 0.2
cog:
  rho_ocular: 0.094
  saccade_ms_per_deg: 2.7
  saccade_ms_intercept: 37.0
  fixation_ms: 110.0
  gaze_cost_weight: 0.1
  patch_px: 16
  n_scales: 4
  scale_factor: 2
  rho_smear: 0.08
  acuity: pyramid
  half_res_deg: 2.3
agent:
  channels: 16
  hidden: 128
  memory: 64
  view: glimpse
  gaze: learned
  memory_norm: true
  conditioned: false
  told: false
train:
  total_steps: 5000000
  num_envs: 256
  rollout_steps: 8
  lr: 0.001
  anneal_lr: true
  gamma: 0.99
  gae_lambda: 0.95
  clip: 0.1
  clip_value_loss: true
  ent_coef: 0.03
  gaze_ent_coef: 0.01
  anneal_gaze_ent: false
  vf_coef: 0.5
  intent_coef: 0.5
  max_grad_norm: 0.5
  epochs: 4
  minibatches: 4
  norm_adv: true
  eval_every: 100
  eval_episodes: 1000
  eval_seed: 1000000000
  checkpoint_every: 25
  threads: 1
  device: cpu
  resume: false
  init: null
  progress: true
  tensorboard: true
