# @package _global_
# Fixation time x seeds (12 runs):
#   python -m cogmodel.train -m +sweep=fixation [hydra/launcher=joblib]   or   make sweep SWEEP=fixation
hydra:
  sweeper:
    params:
      cog.fixation_ms: 100,200,300,400
      seed: 0,1,2
  sweep:
    dir: multirun/fixation/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
