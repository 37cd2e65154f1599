"""External loads and kinematic helpers on the assembled model (docs/architecture.md §6).

* :func:`static_loads` — weight (M g on the translations) and the input torque
  C_m on the motor node θ_z; the output torque is the brake's reaction (its
  θ_z is held in statics) or, in dynamics, a constant torque that balances C_m
  through the gear ratio.
* :func:`imbalance_force` — m e Ω² rotating forces at the body-centre nodes
  (the paper's §3, e = 0.2 mm); the gear turns about −z.
* :func:`rigid_modes` — the four rigid-body motions (x, y, θ_x, θ_y) of one
  shaft inside its bearings, used for the rigid-body position X_R.
"""

from __future__ import annotations

import math

import numpy as np

from tgear.model.assembly import Model

__all__ = ["static_loads", "output_torque_load", "imbalance_force", "rigid_modes",
           "motor_dof", "brake_dof", "body_center_node", "gravity_load", "Imbalance"]


def motor_dof(model: Model) -> int:
    """Global θ_z DOF of the motor node (pinion shaft)."""
    return model.dof("pinion_shaft", _snap(model, "pinion_shaft", model.config.couplings.motor_position),
                     "theta_z")


def brake_dof(model: Model) -> int:
    """Global θ_z DOF of the brake node (gear shaft)."""
    c = model.config.couplings
    z = c.brake_position if c.brake_position is not None else model.config.gear_shaft.length
    return model.dof("gear_shaft", _snap(model, "gear_shaft", z), "theta_z")


def _snap(model, shaft, z):
    sh = model.shafts[shaft]
    return float(sh.z[int(np.argmin(np.abs(sh.z - z)))])


def body_center_node(model: Model, shaft: str) -> int:
    """Global index of the first DOF (u_x) of the node nearest the body centre."""
    sh = model.shafts[shaft]
    zc = model.config.shaft(shaft).body_center
    return model.offsets[shaft] + 6 * int(np.argmin(np.abs(sh.z - zc)))


def gravity_load(model: Model) -> np.ndarray:
    """M g: the weight as consistent nodal loads (n_dof,)."""
    g = np.zeros(model.n_dof)
    for i, gi in enumerate(model.config.operating.gravity):
        g[i::6] = gi
    return model.M @ g


def static_loads(model: Model) -> np.ndarray:
    """F_ext of statics: weight plus the input torque C_m (about +z) at the motor."""
    F = gravity_load(model)
    F[motor_dof(model)] += model.config.operating.input_torque
    return F


def output_torque_load(model: Model) -> np.ndarray:
    """The brake torque that balances C_m through the mesh: −C_m Z2/Z1 about −z,
    i.e. +C_m Z2/Z1 on the gear's θ_z (the gear is driven about −z)."""
    F = np.zeros(model.n_dof)
    pair = model.gear_pair
    F[brake_dof(model)] = model.config.operating.input_torque * pair.z2 / pair.z1
    return F


class Imbalance:
    """Rotating imbalance forces m e Ω² at the body-centre nodes.

    The pinion turns +Ω1 about +z, its imbalance at angle φ1 + Ω1 t; the gear
    turns Ω2 = Ω1 Z1/Z2 about −z, its imbalance at φ2 − Ω2 t. m is
    :meth:`tgear.model.assembly.Model.imbalance_mass`: the body mass (shaft segments
    across the face plus the lumped body) or the whole rotor's; the force acts
    at the body centre (for a rotor, its resultant; the paper's bodies sit
    midway between the bearings). Built once per speed; :meth:`add_to` adds
    the forces at time t (the hot path).
    """

    def __init__(self, model: Model, omega1: float):
        op, pair = model.config.operating, model.gear_pair
        rows = []
        for shaft, e, phase, w in (("pinion_shaft", op.imbalance_pinion, op.imbalance_phase_pinion,
                                    omega1),
                                   ("gear_shaft", op.imbalance_gear, op.imbalance_phase_gear,
                                    -omega1 * pair.z1 / pair.z2)):
            if e > 0.0:
                node = body_center_node(model, shaft)
                rows.append((node, node + 1, model.imbalance_mass(shaft) * e * w * w,
                             np.radians(phase), w))
        self.rows = rows   # (DOF of F_x, DOF of F_y, m e Ω², phase at t = 0, Ω)

    @property
    def dofs(self) -> list:
        """The DOFs the imbalance loads (F_x, F_y of each body centre)."""
        return [d for ix, iy, *_ in self.rows for d in (ix, iy)]

    def add_to(self, F: np.ndarray, t: float) -> np.ndarray:
        for ix, iy, amp, phase, w in self.rows:
            F[ix] += amp * math.cos(phase + w * t)
            F[iy] += amp * math.sin(phase + w * t)
        return F

    def remapped(self, index) -> "Imbalance":
        """The same forces on other coordinates: ``index`` maps a DOF to its new
        index (a reduced model whose retained coordinates include the body centres)."""
        out = object.__new__(Imbalance)
        out.rows = [(int(index(ix)), int(index(iy)), amp, ph, w) for ix, iy, amp, ph, w in self.rows]
        return out


def imbalance_force(model: Model, omega1: float, t: float) -> np.ndarray:
    """Imbalance forces (n_dof,) at time t (see :class:`Imbalance`)."""
    return Imbalance(model, omega1).add_to(np.zeros(model.n_dof), t)


def rigid_modes(model: Model, shaft: str) -> np.ndarray:
    """(n_dof, 4) rigid motions of one shaft: translations x, y and tilts θ_x, θ_y
    about its axis at z = 0 (u_x = x + θ_y z, u_y = y − θ_x z)."""
    sh = model.shafts[shaft]
    o = model.offsets[shaft]
    R = np.zeros((model.n_dof, 4))
    z = sh.z
    idx = o + 6 * np.arange(sh.n_nodes)
    R[idx + 0, 0] = 1.0
    R[idx + 1, 1] = 1.0
    R[idx + 1, 2] = -z
    R[idx + 3, 2] = 1.0
    R[idx + 0, 3] = z
    R[idx + 4, 3] = 1.0
    return R
