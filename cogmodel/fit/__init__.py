"""Fitting cognitive parameters to target behaviour with Optuna."""
