# Parameter recovery with an amortized agent: `truths` points drawn from the agent's prior (over
# the space's keys, within the space), the target of each the agent's own play there (boards
# no trial plays), each fitted as +fit=amortized does; optionally also `specialists`, runs
# trained at one point each (their target is behaviour the agent did not make itself).
#   make fit FIT=amortized_recovery ARGS="fit.agent=runs/train/<run>"
# Writes truths/<i>/ and specialists/<i>/ (each a fit directory) and, over all of them,
# recovery.csv, recovery.png and recovery.json (per parameter: median relative error, coverage).
name: amortized_recovery
study: amortized_recovery
objective: discrepancy
agent: ???                   # the amortized run's directory
target: null                 # each truth's is generated
truths: 20                   # drawn from fit.agent's prior, seeded fit.sampler_seed
specialists: []              # optional run directories trained at one point each, of the agent's game and eyes
space:
  cog:
    rho_ocular: {low: 0.0, high: 0.1}
    rho_smear: {low: 0.0, high: 1.0}
    fixation_ms: {low: 100.0, high: 400.0}
overrides: []
n_trials: 40                 # per truth
eval_episodes: 1000          # per trial (300 left every trial within noise of the best: docs/decisions.md)
target_episodes: 500         # per truth's target
curve_steps: 5
bootstrap: {resamples: 200, level: 0.95, model: true}   # 95% intervals (see amortized.yaml)
storage: null                # null: a journal file in each truth's directory; or an RDB URL holding every truth's study
heartbeat_s: 30
grace_s: 120
sampler_seed: 0
pruner: {name: none}
