# python -m cogmodel.baselines [overrides]: the reference policies' returns (the model, section 6).
defaults:
  - hydra: default     # run and sweep directories (conf/hydra/default.yaml)
  - env: stag_hunt
  - cog: human
  - _self_

episodes: 10000   # per reference policy
num_envs: 256     # games stepped together
seed: 0           # game i of the batch is seeded seed + i
threads: 1        # torch CPU threads; the engine's small tensor ops run fastest on one
device: cpu       # torch device of the games: cpu, cuda, or auto (cuda where torch sees one)

hydra:
  job:
    name: baselines   # its log, baselines.log
