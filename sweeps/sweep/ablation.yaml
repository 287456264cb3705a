# @package _global_
# Where the return comes from (15 runs): each ablation of sweeps/ablation/ x 3 seeds, at the
# default budget. (a) perfect eyes, (b) the default, (c) no intent auxiliary, (d) gaze pinned
# at the centre, (e) the board in full view instead of the glimpse.
#   python -m cogmodel.train -m +sweep=ablation [hydra/launcher=joblib]   or   make sweep SWEEP=ablation
hydra:
  sweeper:
    params:
      +ablation: perfect_eyes,default,no_intent,centre_gaze,board_view
      seed: 0,1,2
  sweep:
    dir: multirun/ablation/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
