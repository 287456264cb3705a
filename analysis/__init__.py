"""Aggregation of training and evaluation runs across seeds, and the paper's figures."""
