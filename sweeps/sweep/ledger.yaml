# @package _global_
# The ledger's specialists (30 runs): agents trained at one point each, at the default recipe, at
# the 10 points of a scrambled Sobol design over conf/prior/default.yaml's box (sweeps/point/design_*.yaml)
# x 3 seeds. `python -m cogmodel.ledger add` keeps what inference needs of each in ledger/.
#   make sweep SWEEP=ledger LAUNCHER=joblib
hydra:
  sweeper:
    params:
      +point: design_0,design_1,design_2,design_3,design_4,design_5,design_6,design_7,design_8,design_9
      seed: 0,1,2
  sweep:
    dir: multirun/ledger/${now:%Y-%m-%d_%H-%M-%S}
train:
  threads: 1   # one core per job, so joblib's two parallel jobs do not oversubscribe 2 cores
