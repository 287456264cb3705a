# @package _global_
# The atlas under acuity by eccentricity (72 runs): cog.half_res_deg x cog.n_scales at
# cog.acuity=eccentricity, each cell with the learned gaze and with the gaze pinned at the
# centre, x 3 seeds, at the default budget. 2.3 deg is Geisler & Perry's human e2.
#   make atlas   (with atlas_smear and atlas_ocular)   or   python -m cogmodel.train -m +sweep=atlas_acuity
hydra:
  sweeper:
    params:
      cog.half_res_deg: 0.03,0.1,0.3,2.3
      cog.n_scales: 2,3,4
      agent.gaze: learned,centre
      seed: 0,1,2
  sweep:
    dir: multirun/atlas_acuity/${now:%Y-%m-%d_%H-%M-%S}
cog:
  acuity: eccentricity
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
