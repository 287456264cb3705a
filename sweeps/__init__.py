"""Named sweeps (``sweep/``), fits (``fit/``) and the config groups they choose from
(``ablation/``, ``point/``): Hydra config groups on the search path of the training and fitting
apps. The wheel installs this folder as the package ``cogmodel.sweeps`` (pyproject.toml's
``package-dir``), which conf/train.yaml and conf/fit.yaml name as ``pkg://cogmodel.sweeps``."""
