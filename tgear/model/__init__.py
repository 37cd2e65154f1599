"""The assembled model: the shafts' finite-element mesh, DOF map, mass, stiffness and
damping matrices, couplings and external loads (:func:`build_model`).
"""
