# python -m cogmodel.fit +fit=<name> [overrides]: an Optuna search over a run's config (a discrepancy
# to target behaviour, minimised, or the mean return, maximised: fit.objective).
# Fits are in sweeps/fit/; several workers started with the same fit (and storage) share its study.
defaults:
  - hydra: default     # conf/hydra/default.yaml; the fit directory is set below
  - _self_

fit: null   # chosen with +fit=<name> (sweeps/fit/<name>.yaml)

hydra:
  searchpath:
    - pkg://cogmodel.sweeps   # sweeps/ in the source tree: +fit=<name> (sweeps/fit/)
  run:
    dir: fits/${oc.select:fit.study,unnamed}   # the study's directory: every worker of one study writes here
  output_subdir: null
  job:
    name: fit   # its log, fit.log (else the module's name, __main__)
