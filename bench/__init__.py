"""Benchmarks: ``make bench`` writes their figures as JSON files beside this one."""
