"""Results files: the Dataset schema of runs and sweeps, NetCDF and CSV.
"""
