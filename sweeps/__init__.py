"""Named sweeps (``sweep/``) and fits (``fit/``): Hydra config groups on the search path of the
training and fitting apps (``hydra.searchpath: [pkg://sweeps]``)."""
