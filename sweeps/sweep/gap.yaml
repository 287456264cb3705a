# @package _global_
# The amortization gap's specialists (12 runs): agents trained at one point each, at the
# default budget, at the default point and three corners of conf/prior/default.yaml
# (sweeps/point/) x 3 seeds. An amortized agent is then compared with them point by point:
#   make sweep SWEEP=gap LAUNCHER=joblib
#   python -m analysis.gap <amortized run> multirun/gap/<date_time>
hydra:
  sweeper:
    params:
      +point: default,sharp_fast,blurred_slow,sharp_slow
      seed: 0,1,2
  sweep:
    dir: multirun/gap/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
