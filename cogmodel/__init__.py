"""cogmodel: computational-rationality models of human eye movements in multi-agent tasks.

Importing the package registers the ``cogmodel/StagHunt-v0`` Gymnasium environment by
entry-point strings, as Gymnasium's own environments are registered: nothing of the
environment (torch, the engine) loads until ``gym.make`` builds one. Nor does Gymnasium itself:
if it is not imported yet, the registration waits for its import, so ``import cogmodel.config``
stays light.

It also sets OpenMP's wait policy to ``PASSIVE`` unless the environment already names one.
Torch's OpenMP runtime (libgomp) reads ``OMP_WAIT_POLICY`` once, when torch is first imported;
by default its threads spin while they wait for each other, and a training whose threads
cannot all run (another busy process, a second training) then falls from thousands to
hundreds of steps/s. Passive threads sleep instead (docs/decisions.md, "Throughput"). Every app,
sweep job and fit worker imports this package before torch, so the setting is in place before
torch's thread pool starts; a script that imported torch first gets a warning.
"""

import importlib.abc
import importlib.util
import os
import sys
import warnings

if "OMP_WAIT_POLICY" not in os.environ:
    if "torch" in sys.modules:
        warnings.warn(
            "torch was imported before cogmodel, so OpenMP threads keep spinning while they wait and "
            "training slows sharply when the cores are busy; import cogmodel first, or set "
            "OMP_WAIT_POLICY=PASSIVE in the environment",
            RuntimeWarning,
            stacklevel=2,
        )
    else:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"

ENV_ID = "cogmodel/StagHunt-v0"


def register(gym=None) -> None:
    """Register :data:`ENV_ID` with Gymnasium (``gym``, the imported module), by entry-point strings."""
    gym = gym or sys.modules["gymnasium"]
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="cogmodel.env.gym_api:StagHuntEnv",
            vector_entry_point="cogmodel.env.gym_api:StagHuntVectorEnv",
        )


class _RegisterOnImport(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Registers the environment once ``gymnasium`` has been imported, wherever that happens."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)  # once, and so that the search below finds the real module
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            self.loader, spec.loader = spec.loader, self
        return spec

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module):
        module.__loader__ = module.__spec__.loader = self.loader  # the real loader, for resource readers
        self.loader.exec_module(module)
        register(module)


if "gymnasium" in sys.modules:
    register()
else:
    sys.meta_path.insert(0, _RegisterOnImport())
