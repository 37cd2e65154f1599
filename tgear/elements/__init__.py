"""Physical elements, one module each: gear geometry, tooth stiffness and modifications,
the Timoshenko shaft element, the gear mesh and its evaluated state, the short and the
finite-length journal bearings. Their Taichi kernels are in :mod:`tgear.kernels`, the
kernels' NumPy twins in :mod:`tgear.reference`.
"""
