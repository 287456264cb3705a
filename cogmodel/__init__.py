"""cogmodel: computational-rationality models of human eye movements in multi-agent tasks.

Importing the package registers the ``cogmodel/StagHunt-v0`` Gymnasium environment.
"""

from cogmodel.env.gym_api import register

register()
