"""Figures of runs and sweeps (matplotlib), and the files of a run's report.
"""
