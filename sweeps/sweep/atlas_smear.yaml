# @package _global_
# The atlas over the pyramid (72 runs): cog.rho_smear x cog.n_scales, each cell with the learned
# gaze and with the gaze pinned at the centre, x 3 seeds, at the default budget.
#   make atlas   (with atlas_ocular and atlas_acuity)   or   python -m cogmodel.train -m +sweep=atlas_smear
hydra:
  sweeper:
    params:
      cog.rho_smear: 0.0,0.3,1.0,2.0
      cog.n_scales: 2,3,4
      agent.gaze: learned,centre
      seed: 0,1,2
  sweep:
    dir: multirun/atlas_smear/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
