"""Analyses of the assembled model: the static solution, the linearised system, modes,
critical speeds, the Craig–Bampton reduction, ISO 6336-1's dynamic factor and the
signal processing of responses.
"""
