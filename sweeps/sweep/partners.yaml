# @package _global_
# Results by partner (21 runs): A's mix as each of its six policies alone, then the even mix of
# all six, x seeds. Every mix gives all six a number (0: in play, never drawn; a policy left at
# its default null would be out of play) so that every run's intent head and step tables cover
# the same six policies; 0.1666667 x 6 sums to 1 within the mix's tolerance.
#   python -m cogmodel.train -m +sweep=partners [hydra/launcher=joblib]   or   make sweep SWEEP=partners
hydra:
  sweeper:
    params:
      env.partner_mix: "{stag:1.0,plant:0.0,switcher:0.0,hesitant:0.0,follower:0.0,noisy:0.0},{stag:0.0,plant:1.0,switcher:0.0,hesitant:0.0,follower:0.0,noisy:0.0},{stag:0.0,plant:0.0,switcher:1.0,hesitant:0.0,follower:0.0,noisy:0.0},{stag:0.0,plant:0.0,switcher:0.0,hesitant:1.0,follower:0.0,noisy:0.0},{stag:0.0,plant:0.0,switcher:0.0,hesitant:0.0,follower:1.0,noisy:0.0},{stag:0.0,plant:0.0,switcher:0.0,hesitant:0.0,follower:0.0,noisy:1.0},{stag:0.1666667,plant:0.1666667,switcher:0.1666667,hesitant:0.1666667,follower:0.1666667,noisy:0.1666667}"
      seed: 0,1,2
  sweep:
    dir: multirun/partners/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
