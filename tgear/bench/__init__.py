"""``tgear bench``: timings of the kernels, the step and the runs through their public
entry points, as JSON and as the tables of docs/benchmarks.md.
"""
