# Fit ocular noise, smearing and fixation time to recorded behaviour:
#   python -m cogmodel.fit +fit=noise fit.target=path/to/eval_steps.parquet   (or fit.target=play/<participant>)
name: noise
study: noise
objective: discrepancy       # to the target, minimised (return: the mean return, maximised)
target: ???                  # Parquet or CSV of per-step or per-episode records (cogmodel.evaluate's format), or a directory of eval_steps.parquet files (play/<participant>: a person's sessions)
truth: {}
space:
  cog:
    rho_ocular: {low: 0.0, high: 0.1}
    rho_smear: {low: 0.05, high: 1.5, log: true}
    fixation_ms: {low: 100.0, high: 400.0}
overrides:
  - train.total_steps=2000000
  - train.eval_every=200
  - train.eval_episodes=100
  - train.threads=1
  - train.progress=false
n_trials: 40
eval_episodes: 300
target_episodes: 1000
curve_steps: 5
bootstrap: {resamples: 200, level: 0.95, model: true}   # 95% intervals: 200 resamples of the target's episodes (model: and of each trial's own), the trials they cannot rule out give the range (docs/decisions.md)
storage: null                # null: fits/<study>/journal.log (one machine); or an RDB URL, e.g. postgresql+psycopg://user:password@host/db (any machines)
heartbeat_s: 30              # a running trial's heartbeat (RDB) and a waiting worker's look, every 30 s
grace_s: 120                 # a trial with no heartbeat for 2 min (its worker died) is run again
sampler_seed: 0
pruner: {name: median, startup_trials: 5, warmup_steps: 1}
