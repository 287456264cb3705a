"""Optuna searches over a run's config: cognitive parameters fitted to target behaviour, or the PPO
recipe tuned for return."""
