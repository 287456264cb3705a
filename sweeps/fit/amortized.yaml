# Fit ocular noise, smearing and fixation time to recorded behaviour with an amortized agent
# (python -m cogmodel.train experiment=amortized): each trial evaluates that one agent at the
# trial's point of its prior, so nothing is trained and a fit takes minutes.
#   python -m cogmodel.fit +fit=amortized fit.agent=runs/train/<run> fit.target=path/to/eval_steps.parquet
name: amortized
study: amortized
objective: discrepancy       # to the target, minimised (the only objective with fit.agent)
agent: ???                   # the amortized run's directory (model.pt, config.yaml with its prior)
target: ???                  # Parquet or CSV of per-step or per-episode records (cogmodel.evaluate's format), or a directory of eval_steps.parquet files (play/<participant>: a person's sessions)
truth: {}                    # or true values of the space's keys: the target is then the agent's own play there
space:                       # parameters the agent's prior varies (cog.<name>, p_stag), each within its prior
  cog:
    rho_ocular: {low: 0.0, high: 0.1}
    rho_smear: {low: 0.0, high: 1.0}
    fixation_ms: {low: 100.0, high: 400.0}
overrides: []                # none: the trials play the agent's own game and eyes
n_trials: 60
eval_episodes: 500           # per trial, on the fit's boards (fit.eval_seed: the agent's train.eval_seed)
target_episodes: 500         # of a target made from fit.truth
curve_steps: 5
bootstrap: {resamples: 200, level: 0.95, model: true}   # 95% intervals: 200 resamples of the target's episodes (model: and of each trial's own), the trials they cannot rule out give the range (docs/decisions.md)
storage: null                # null: fits/<study>/journal.log (one machine); or an RDB URL, e.g. postgresql+psycopg://user:password@host/db (any machines)
heartbeat_s: 30              # a running trial's heartbeat (RDB) and a waiting worker's look, every 30 s
grace_s: 120                 # a trial with no heartbeat for 2 min (its worker died) is run again
sampler_seed: 0
pruner: {name: none}         # a trial is one evaluation: nothing to prune
