# Simulation-based inference of the eyes' parameters with an amortized agent
# (python -m cogmodel.train experiment=amortized) as the simulator: an ensemble of networks gives
# the mean and covariance of one episode's features (cogmodel/infer/features.py) at the
# parameters, and a target is read through its episodes' mean features (they are independent
# given the parameters).
#   python -m cogmodel.infer +infer=amortized infer.agent=runs/train/<run> step=simulate
#   ... step=train; ... step=posterior target=path/to/eval_steps.parquet; ... step=calibrate
#   ... step=discrepancy; ... step=ledger (sweeps/infer/ledger.yaml: the discrepancy in)
name: amortized              # the directory: infer/<name>/
agent: ???                   # the amortized run's directory (model.pt, config.yaml with its prior)
space:                       # the inference's prior: uniform over each range, within the agent's prior
  cog:
    rho_ocular: {low: 0.0, high: 0.1}
    rho_smear: {low: 0.0, high: 1.0}
    fixation_ms: {low: 100.0, high: 400.0}
features: [outcome, saccades, landing, gaze]   # feature groups (A's policy is always read)
simulations: 200000          # episodes, each at its own draw from the prior
chunk: 8192                  # episodes per simulation file: simulate resumes at the first missing one
seed: 2000000000             # first game seed of the simulations (evaluations and fits play from 1e9)
estimator:
  method: gaussian           # the mean features' likelihood from an ensemble
  members: 4                 # networks in the ensemble, each on a bootstrap resample
  hidden: 128                # units per hidden layer
  layers: 2                  # hidden layers
  batch: 2048
  lr: 0.003
  max_epochs: 40
  patience: 5                # epochs without a better validation loss before training stops
  validation: 0.1
posterior:
  samples: 2000              # per target
  grid: 20                   # points per parameter of each grid
  stages: 3                  # each grid spans the box holding the last one's mass
  level: 0.95                # of the reported central intervals
  gate: 0.05                 # p-value of the target's distance below which it is beyond the gate
discrepancy:                 # the model's own spread: agents trained at one point play unlike the simulator
  form: none                 # none (the simulator is the model), diagonal, group, full or shrunk (cogmodel/infer/discrepancy.py)
  ledger: ledger             # whose specialists measure it (step=discrepancy), relative to the working directory
  adjust: 0.0                # Laplace scale of each feature's per-target mean adjustment (robust synthetic likelihood), in its sd; 0: none
calibrate:
  draws: 200                 # held-out truths drawn from the prior (simulation-based calibration)
  episodes: 500              # target episodes per truth
  widths: [50, 200, 500, 2000]   # target sizes of the width curve
  width_draws: 40            # the first 40 truths are also played at 2,000 episodes
  samples: 1000              # posterior samples per truth, for its ranks
  seed: 2500000000           # first game seed of the held-out truths' play
