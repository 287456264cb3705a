"""Evaluating trained agents into tidy per-step and per-episode tables."""
