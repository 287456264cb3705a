"""Training agent B with PPO: ``loop.train`` is the whole run; ``python -m cogmodel.train`` its app."""
