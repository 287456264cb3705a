"""cogmodel: computational-rationality models of human eye movements in multi-agent tasks.

Importing the package registers the ``cogmodel/StagHunt-v0`` Gymnasium environment.

It also sets OpenMP's wait policy to ``PASSIVE`` unless the environment already names one.
Torch's OpenMP runtime (libgomp) reads ``OMP_WAIT_POLICY`` once, when torch is first imported;
by default its threads spin while they wait for each other, and a training whose threads
cannot all run (another busy process, a second training) then falls from thousands to
hundreds of steps/s. Passive threads sleep instead (docs/decisions.md, "Threads"). Every app,
sweep job and fit worker imports this package before torch, so the setting is in place before
torch's thread pool starts; a script that imported torch first gets a warning.
"""

import os
import sys
import warnings

if "OMP_WAIT_POLICY" not in os.environ:
    if "torch" in sys.modules:
        warnings.warn("torch was imported before cogmodel, so OpenMP threads keep spinning while they wait and "
                      "training slows sharply when the cores are busy; import cogmodel first, or set "
                      "OMP_WAIT_POLICY=PASSIVE in the environment", RuntimeWarning, stacklevel=2)
    else:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"

from cogmodel.env.gym_api import register  # noqa: E402  (after the wait policy, which torch reads at import)

register()
