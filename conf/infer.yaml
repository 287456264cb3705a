# python -m cogmodel.infer +infer=<name> step=<step> [overrides]: simulation-based inference of the
# eyes' parameters with an amortized agent as the simulator (docs/inference.md). Inferences are in
# sweeps/infer/; each writes into infer/<infer.name>/.
#   step=simulate     the amortized agent's play at draws from the prior (resumable)
#   step=train        the estimator of infer.features on the simulations
#   step=discrepancy  the ledger's specialists' offsets from the simulator (infer.discrepancy.ledger)
#   step=posterior    target=<eval_steps.parquet, CSV or a directory of them>: samples, intervals, pair plot
#   step=calibrate    simulation-based calibration on held-out truths, and the width curve
#   step=recovery     recovery=<an amortized_recovery fit's directory>: its truths and specialists, side by side
#   step=ledger       leave one point out over the ledger's specialists: coverage, widths, the gate
defaults:
  - hydra: default     # conf/hydra/default.yaml; the inference's directory is set below
  - _self_

infer: null      # chosen with +infer=<name> (sweeps/infer/<name>.yaml)
step: null       # one of simulate, train, discrepancy, posterior, calibrate, recovery, ledger
target: null     # step=posterior: per-step records in the evaluation's schema (docs/evaluation.md#target-schema)
recovery: null   # step=recovery: the directory of a +fit=amortized_recovery fit of the same agent
progress: true   # progress bars on stderr

hydra:
  searchpath:
    - pkg://cogmodel.sweeps   # sweeps/ in the source tree: +infer=<name> (sweeps/infer/)
  run:
    dir: infer/${oc.select:infer.name,unnamed}
  output_subdir: null
  job:
    name: infer   # its log, infer.log (else the module's name, __main__)
