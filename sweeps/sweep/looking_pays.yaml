# @package _global_
# Where the eyes matter (6 runs): one pyramid level fewer (cog.n_scales=3, the widest patch two
# cells across), with the learned gaze and with the gaze pinned at the centre, x 3 seeds, at the
# default budget. The value of looking is each learned run's return minus the pinned run's at its
# seed; the sweep's analysis writes it, with the atlas's other measures, into figures/atlas.csv.
#   python -m cogmodel.train -m +sweep=looking_pays [hydra/launcher=joblib]   or   make sweep SWEEP=looking_pays
hydra:
  sweeper:
    params:
      +ablation: default,centre_gaze
      seed: 0,1,2
  sweep:
    dir: multirun/looking_pays/${now:%Y-%m-%d_%H-%M-%S}
cog:
  n_scales: 3
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
