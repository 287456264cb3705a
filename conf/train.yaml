# python -m cogmodel.train [overrides]: train agent B with PPO (the model, section 4).
defaults:
  - hydra: default     # run and sweep directories (conf/hydra/default.yaml)
  - _self_
  - env: stag_hunt
  - cog: human
  - prior: null        # per-game draws of the cognitive parameters: prior=default (conf/prior/)
  - agent: lstm
  - train: ppo
  - experiment: null   # overlays in conf/experiment/: paper, smoke

seed: 0   # training game i is seeded seed * train.num_envs + i; also seeds the network and sampling

hydra:
  searchpath:
    - pkg://cogmodel.sweeps   # sweeps/ in the source tree: +sweep=<name> (sweeps/sweep/), +ablation, +point
  job:
    name: train   # its log, train.log, and its Slurm jobs' name (else the module's, __main__)
