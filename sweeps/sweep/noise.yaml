# @package _global_
# Ocular motor noise x peripheral smearing x seeds (36 runs):
#   python -m cogmodel.train -m +sweep=noise [hydra/launcher=joblib]   or   make sweep SWEEP=noise
hydra:
  sweeper:
    params:
      cog.rho_ocular: 0.0,0.01,0.05,0.1
      cog.rho_smear: 0.0,0.3,1.0
      seed: 0,1,2
  sweep:
    dir: multirun/noise/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
