"""The transmission linearised at its static solution (the paper's eq. P6, docs/architecture.md §6).

M ẍ + (C + C_b + Ω1 G) ẋ + (K_S + K_C + K̄_M + K_b) x = …, with

* K̄_M the mean mesh stiffness matrix: the mesh tangent averaged over one mesh
  period at the static load (pinion positions of the static solution);
* K_b, C_b the bearing coefficients at the static journal positions (P3);
* C the modal damping of the conservative system (M, K_S + K_C + K̄_M + K_b,sym),
  ζ on every flexible mode (the paper's 0.03). The formulation leaves open whether the
  conservative system includes the bearings: without them the shafts hang on
  the couplings only and the lowest "modes" are rigid-body rocking on the
  coupling springs; the symmetric part of K_b gives the physical modes, so it
  is included (its skew part and C_b stay in the non-conservative terms);
* G the gyroscopic matrix per unit pinion speed (gear spin included).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tgear.analysis.eigen import check_damping_ratio, modal_damping_matrix

__all__ = ["LinearSystem", "linear_system", "mean_mesh_stiffness", "bearing_matrices"]


@dataclass(frozen=True)
class LinearSystem:
    """Dense matrices of the linearised model at one speed (n_dof × n_dof).

    ``C_modal`` is computed when first read (its eigen-solution is the largest
    part of a linearisation at the paper models' size); a reduced time integration
    does not read it (:func:`tgear.dynamics.setup.setup_dynamics` damps the reduced
    model's own modes)."""

    speed_rpm: float
    M: np.ndarray
    K_structure: np.ndarray   # K_S + K_C
    K_mesh: np.ndarray        # mean K_M
    K_bearing: np.ndarray
    C_bearing: np.ndarray
    zeta: float               # the modal damping ratio of C_modal
    G: np.ndarray             # Ω1 G
    static: object

    @cached_property
    def C_modal(self) -> np.ndarray:
        """The modal damping C = M Φ diag(2 ζ ω_k) Φᵀ M of (M, K_conservative)
        (:func:`tgear.analysis.modal.modal_damping_matrix`)."""
        return modal_damping_matrix(self.M, self.K_conservative, self.zeta)

    @property
    def K_conservative(self) -> np.ndarray:
        """K_S + K_C + K̄_M + sym(K_b): the stiffness of the undamped modes."""
        return self.K_structure + self.K_mesh + 0.5 * (self.K_bearing + self.K_bearing.T)

    @property
    def K_total(self) -> np.ndarray:
        return self.K_structure + self.K_mesh + self.K_bearing

    @property
    def C_total(self) -> np.ndarray:
        return self.C_modal + self.C_bearing + self.G


def mean_mesh_stiffness(model, static, backend="numpy") -> np.ndarray:
    """K̄_M (n_dof, n_dof): the mesh tangent at the static displacement, averaged
    exactly over one mesh period (:meth:`tgear.elements.mesh.GearMesh.mean_tangent`: the
    contact lines sweep the path uniformly, so the mean is an integral along
    the path). ``backend`` is accepted for the callers' symmetry; the mean is
    computed in NumPy."""
    mesh = model.mesh
    Km = mesh.mean_tangent(static.displacement[mesh.dofs])
    K = np.zeros((model.n_dof, model.n_dof))
    K[np.ix_(mesh.dofs, mesh.dofs)] = Km
    return K


def bearing_matrices(model, static):
    """Global K_b and C_b (n_dof, n_dof) from the static bearing states (P3)."""
    Kb = np.zeros((model.n_dof, model.n_dof))
    Cb = np.zeros_like(Kb)
    for site, st in zip(model.bearings, static.bearings):
        d = site.dofs[:2]
        Kb[np.ix_(d, d)] += st.K
        Cb[np.ix_(d, d)] += st.C
    return Kb, Cb


def linear_system(model, speed_rpm, *, static=None, zeta=None, mesh_scale: float = 1.0):
    """Linearise ``model`` at its static solution for ``speed_rpm``.

    ``mesh_scale`` multiplies the mean mesh stiffness (0 uncouples the shafts,
    used for validation). ``zeta`` defaults to the config's damping ratio.
    """
    from tgear.analysis.static import solve_static

    if static is None or abs(static.speed_rpm - speed_rpm) > 1e-9:
        static = solve_static(model, speed_rpm)
    zeta = model.config.solver.damping_ratio if zeta is None else zeta
    M = model.M.toarray()
    Ks = model.K_dense
    Km = mesh_scale * mean_mesh_stiffness(model, static)
    Kb, Cb = bearing_matrices(model, static)
    zeta = check_damping_ratio(zeta)
    G = (speed_rpm * 2 * np.pi / 60) * model.G.toarray()
    return LinearSystem(float(speed_rpm), M, Ks, Km, Kb, Cb, zeta, G, static)
