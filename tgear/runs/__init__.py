"""Runs: one speed (:func:`simulate`), sweeps over speeds and parameters, their executors
(processes, Dask) and the on-disk store of a sweep's finished speeds.
"""
