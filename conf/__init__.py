"""The apps' Hydra configs. The wheel installs this folder as the package ``cogmodel.conf``
(pyproject.toml's ``package-dir``), which the apps load through ``pkg://cogmodel.conf``."""
