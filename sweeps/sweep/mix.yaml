# @package _global_
# A's policy mix, p_stag from 0.5 to 1.0, x seeds (18 runs): Figure 2's across-configuration
# reading of uncertainty about A.
#   python -m cogmodel.train -m +sweep=mix [hydra/launcher=joblib]   or   make sweep SWEEP=mix
hydra:
  sweeper:
    params:
      env.partner_mix: "{stag:0.5,plant:0.5},{stag:0.6,plant:0.4},{stag:0.7,plant:0.3},{stag:0.8,plant:0.2},{stag:0.9,plant:0.1},{stag:1.0,plant:0.0}"
      seed: 0,1,2
  sweep:
    dir: multirun/mix/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
