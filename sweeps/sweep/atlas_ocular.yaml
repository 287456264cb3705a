# @package _global_
# The atlas over ocular motor noise (24 runs): cog.rho_ocular, each value with the learned gaze
# and with the gaze pinned at the centre, x 3 seeds, at the default budget.
#   make atlas   (with atlas_smear and atlas_acuity)   or   python -m cogmodel.train -m +sweep=atlas_ocular
hydra:
  sweeper:
    params:
      cog.rho_ocular: 0.0,0.01,0.05,0.1
      agent.gaze: learned,centre
      seed: 0,1,2
  sweep:
    dir: multirun/atlas_ocular/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
