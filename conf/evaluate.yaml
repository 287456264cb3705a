# python -m cogmodel.evaluate run=<run dir or a directory of runs> [overrides]: tidy evaluation data.
defaults:
  - hydra: default     # conf/hydra/default.yaml; the run directory is set below
  - _self_

run: ???            # a training run directory, or any directory above runs (a Hydra multirun)
episodes: 1000      # per run
policy: sampled     # sampled (the policy as trained) or greedy (most probable move and gaze)
seed: 1000000000    # evaluation game j is seeded seed + j: train.eval_seed's boards, as references.json
num_envs: 250       # games stepped together (which episodes are played depends on it: the first by (episode, game))
threads: 1          # torch CPU threads
device: cpu         # torch device of the games and the network: cpu, cuda, or auto (cuda where torch sees one)
replace: false      # true: re-evaluate runs evaluated before with other settings (never silently)
# Another point of the prior a run was trained over (experiment=amortized), written to
# <run>/points/<name-value_...>/ (points/index.json: name -> values); null: the run's own value.
cog:
  rho_ocular: null            # deg/deg
  rho_smear: null             # px of the reduced patch
  fixation_ms: null           # ms
  gaze_cost_weight: null      # reward per second of gaze time
  saccade_ms_per_deg: null    # ms/deg
  saccade_ms_intercept: null  # ms
p_stag: null                  # A hunts the stag with p_stag, forages otherwise

hydra:
  run:
    dir: ${run}     # the app writes into the run directories themselves
  output_subdir: null
  job:
    name: evaluate  # its log, evaluate.log, beside the training's own
