# Tune PPO: the training recipe that reaches the greatest mean return within the budget.
#   make fit FIT=recipe
#   make fit FIT=recipe ARGS="fit.study=recipe-wide fit.space.train.lr.low=1e-4 fit.space.train.lr.high=1e-2"
# Re-tuning for another grid or range: copy this file, give it its own name and study, and
# change its overrides (e.g. env.width=7) or its space.
name: recipe
study: recipe
objective: return            # the sampled policy's mean return on the fit's boards, maximised; no target
space:                       # keys of conf/train/ppo.yaml and conf/agent/lstm.yaml: {low, high, log} or {choices: [...]}
  train:
    lr: {low: 3.0e-4, high: 3.0e-3, log: true}
    clip: {low: 0.1, high: 0.3}
    ent_coef: {low: 1.0e-3, high: 1.0e-1, log: true}   # the move head's; the default 0.03 inside
    gae_lambda: {low: 0.9, high: 0.99}
    rollout_steps: {choices: [8, 16, 32]}
    epochs: {low: 2, high: 8}          # an integer key: drawn as integers
    vf_coef: {low: 0.25, high: 1.0}
    gaze_ent_coef: {low: 1.0e-4, high: 3.0e-2, log: true}   # the gaze head's entropy weight, apart from the move head's
  agent:
    memory_norm: {choices: [true, false]}                  # the heads read the LSTM through a LayerNorm
overrides:                   # of conf/train.yaml, for every trial
  - train.total_steps=1048576   # 2^20: whole updates of 256 games x 8, 16 or 32 steps
  - train.eval_every=32      # updates: a report every 262,144 steps at 32 steps per game, 131,072 at 16, 65,536 at 8
  - train.eval_episodes=100
  - train.threads=1          # workers run side by side
  - train.progress=false
n_trials: 16                 # finished (complete or pruned) trials, all workers together
eval_episodes: 500           # per return report
storage: null                # null: fits/<study>/journal.log (one machine); or an RDB URL, e.g. postgresql+psycopg://user:password@host/db (any machines)
heartbeat_s: 30              # a running trial's heartbeat (RDB) and a waiting worker's look, every 30 s
grace_s: 120                 # a trial with no heartbeat for 2 min (its worker died) is run again
sampler_seed: 0
# Reports are at env steps; trials of different rollout lengths share those at multiples of
# 262,144 steps, and none is pruned before the first of them.
pruner: {name: median, startup_trials: 4, warmup_steps: 262144}
