# @package _global_
# The gaze its costs make worth it (6 runs): the gaze entropy bonus constant (the default) or
# falling linearly to 0 at the last update, x 3 seeds, at the default budget. The value of
# looking is each run's return minus the pinned-gaze run's at its seed (the ablation sweep's
# centre_gaze, which has no gaze head and so no gaze bonus to anneal).
#   python -m cogmodel.train -m +sweep=gaze_bonus [hydra/launcher=joblib]   or   make sweep SWEEP=gaze_bonus
hydra:
  sweeper:
    params:
      train.anneal_gaze_ent: false,true
      seed: 0,1,2
  sweep:
    dir: multirun/gaze_bonus/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
