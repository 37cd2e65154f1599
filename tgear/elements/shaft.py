"""Timoshenko shaft elements and shaft assembly (the paper's §2.1, docs/architecture.md §3).

Degrees of freedom: 6 per node, in the order ``u_x, u_y, u_z, θ_x, θ_y, θ_z``
(ROSS order); a two-node element has 12. Bending in the x–z plane couples
``(u_x, θ_y)`` with ``θ_y = +∂u_x/∂z``; in the y–z plane ``(u_y, θ_x)`` with
``θ_x = −∂u_y/∂z`` (right-hand rotations). The element uses the interdependent
interpolation of the Timoshenko beam, so that one set of shape functions gives
the exact static stiffness, the consistent mass with rotary inertia, the
gyroscopic matrix and the section interpolation ``P(ζ)`` that the gear mesh
needs (eq. P1).

References
----------
* Friswell, Penny, Garvey, Lees, *Dynamics of Rotating Machines*, CUP 2010,
  §5.4 (Timoshenko element, eqs. 5.50-5.60) and §5.3 (gyroscopic terms).
* Reddy, "On locking-free shear deformable beam finite elements", CMAME 149
  (1997): interdependent interpolation (IIE) shape functions.
* Cowper, "The shear coefficient in Timoshenko's beam theory", J. Appl. Mech.
  33 (1966) 335-340, Table 1 (hollow circular section).

Units: SI (m, kg, N, rad). Matrices are dense 12x12 per element, assembled into
SciPy sparse CSR per shaft.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

__all__ = ["Material", "Section", "TimoshenkoElement", "Shaft", "Disk", "Spring",
           "cowper_shear_coefficient", "DOF_NAMES", "mesh_nodes"]

DOF_NAMES = ("u_x", "u_y", "u_z", "theta_x", "theta_y", "theta_z")

# planar bending (w, ψ) of the x-z and y-z planes inside the 12 element DOFs
_XZ = (np.array([0, 4, 6, 10]), np.array([1.0, 1.0, 1.0, 1.0]))
_YZ = (np.array([1, 3, 7, 9]), np.array([1.0, -1.0, 1.0, -1.0]))

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(6)
_GAUSS_X = 0.5 * (_GAUSS_X + 1.0)
_GAUSS_W = 0.5 * _GAUSS_W


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material: Young's modulus E (Pa), Poisson ratio ν, density ρ."""

    youngs_modulus: float
    poisson_ratio: float
    density: float

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + ν))."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


def cowper_shear_coefficient(poisson_ratio: float, inner_diameter: float,
                             outer_diameter: float) -> float:
    """Shear coefficient κ of a hollow circular section (Cowper 1966, Table 1).

    κ = 6 (1 + ν)(1 + m²)² / [(7 + 6ν)(1 + m²)² + (20 + 12ν) m²], m = d_i / d_o;
    m = 0 gives the solid section's 6 (1 + ν) / (7 + 6ν).
    """
    nu = poisson_ratio
    m2 = (inner_diameter / outer_diameter) ** 2
    return 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


@dataclass(frozen=True)
class Section:
    """Hollow circular section from outer and inner diameters (m)."""

    outer_diameter: float
    inner_diameter: float = 0.0

    @property
    def area(self) -> float:
        return np.pi / 4 * (self.outer_diameter ** 2 - self.inner_diameter ** 2)

    @property
    def second_moment(self) -> float:
        """Diametral second moment of area I = π (d_o⁴ − d_i⁴) / 64."""
        return np.pi / 64 * (self.outer_diameter ** 4 - self.inner_diameter ** 4)

    @property
    def polar_moment(self) -> float:
        """Polar second moment J = 2 I (torsion constant of a circular tube)."""
        return 2.0 * self.second_moment


def _bending_shape(zeta, length, phi):
    """IIE Timoshenko shape functions for (w1, ψ1, w2, ψ2), ψ = ∂w/∂z − γ.

    Returns Nw, Nψ, dNw/dz, dNψ/dz, each (..., 4) (Friswell et al. eq. 5.54).
    """
    z = np.asarray(zeta, dtype=float)[..., None] * np.ones(4)
    L, f = length, 1.0 / (1.0 + phi)
    s = z[..., 0]
    nw = f * np.stack([1 - 3 * s**2 + 2 * s**3 + phi * (1 - s),
                       L * (s - 2 * s**2 + s**3 + phi / 2 * (s - s**2)),
                       3 * s**2 - 2 * s**3 + phi * s,
                       L * (-s**2 + s**3 + phi / 2 * (-s + s**2))], axis=-1)
    dnw = f / L * np.stack([-6 * s + 6 * s**2 - phi,
                            L * (1 - 4 * s + 3 * s**2 + phi / 2 * (1 - 2 * s)),
                            6 * s - 6 * s**2 + phi,
                            L * (-2 * s + 3 * s**2 + phi / 2 * (-1 + 2 * s))], axis=-1)
    npsi = f * np.stack([6 * (-s + s**2) / L,
                         1 - 4 * s + 3 * s**2 + phi * (1 - s),
                         6 * (s - s**2) / L,
                         -2 * s + 3 * s**2 + phi * s], axis=-1)
    dnpsi = f / L * np.stack([6 * (-1 + 2 * s) / L,
                              -4 + 6 * s - phi,
                              6 * (1 - 2 * s) / L,
                              -2 + 6 * s + phi], axis=-1)
    return nw, npsi, dnw, dnpsi


@dataclass(frozen=True)
class TimoshenkoElement:
    """Two-node Timoshenko shaft element (12 DOF), exposing M(), K(), G(), P().

    ``section`` gives the stiffness; ``mass_section`` (default: the same) the
    distributed mass and rotary inertia. ``shear=False`` gives Euler-Bernoulli.
    """

    length: float
    section: Section
    material: Material
    mass_section: Section | None = None
    shear: bool = True

    @property
    def phi(self) -> float:
        """Shear parameter Φ = 12 E I / (κ G A L²)."""
        if not self.shear:
            return 0.0
        s, m = self.section, self.material
        kappa = cowper_shear_coefficient(m.poisson_ratio, s.inner_diameter, s.outer_diameter)
        return 12 * m.youngs_modulus * s.second_moment / (
            kappa * m.shear_modulus * s.area * self.length ** 2)

    def P(self, zeta) -> np.ndarray:
        """Section interpolation: the 6 section DOFs at ζ = s/L from the 12 element DOFs.

        Returns (..., 6, 12): rows u_x, u_y, u_z, θ_x, θ_y, θ_z (eq. P1's P_m).
        """
        return self._interp(zeta)[0]

    def _interp(self, zeta):
        zeta = np.asarray(zeta, dtype=float)
        nw, npsi, dnw, dnpsi = _bending_shape(zeta, self.length, self.phi)
        P = np.zeros(zeta.shape + (6, 12))
        dP = np.zeros_like(P)
        for (idx, sgn), row_w, row_psi, psi_sign in ((_XZ, 0, 4, 1.0), (_YZ, 1, 3, -1.0)):
            P[..., row_w, idx] = nw * sgn
            dP[..., row_w, idx] = dnw * sgn
            P[..., row_psi, idx] = psi_sign * npsi * sgn
            dP[..., row_psi, idx] = psi_sign * dnpsi * sgn
        lin = np.stack([1 - zeta, zeta], axis=-1)
        dlin = np.stack([-np.ones_like(zeta), np.ones_like(zeta)], axis=-1) / self.length
        for row, idx in ((2, [2, 8]), (5, [5, 11])):
            P[..., row, idx] = lin
            dP[..., row, idx] = dlin
        return P, dP

    @cached_property
    def _quad(self):
        return self._interp(_GAUSS_X)

    def K(self) -> np.ndarray:
        """Stiffness: ∫ EA u_z'² + GJ θ_z'² + EI(θ_x'² + θ_y'²) + κGA(γ_xz² + γ_yz²) dz."""
        s, m = self.section, self.material
        P, dP = self._quad
        E, G = m.youngs_modulus, m.shear_modulus
        D = np.diag([0, 0, E * s.area, E * s.second_moment, E * s.second_moment,
                     G * s.polar_moment])
        Ke = np.einsum("q,qai,ab,qbj->ij", _GAUSS_W, dP, D, dP)
        if self.shear:
            kappa = cowper_shear_coefficient(m.poisson_ratio, s.inner_diameter, s.outer_diameter)
            # shear strains γ_xz = u_x' − θ_y, γ_yz = u_y' + θ_x (constant with IIE)
            gxz = dP[:, 0, :] - P[:, 4, :]
            gyz = dP[:, 1, :] + P[:, 3, :]
            kga = kappa * G * s.area
            Ke += kga * (np.einsum("q,qi,qj->ij", _GAUSS_W, gxz, gxz)
                         + np.einsum("q,qi,qj->ij", _GAUSS_W, gyz, gyz))
        return Ke * self.length

    def M(self) -> np.ndarray:
        """Consistent mass with rotary inertia: ∫ ρA(u·u) + ρI(θ_x² + θ_y²) + ρJ θ_z² dz."""
        s = self.mass_section or self.section
        rho = self.material.density
        P, _ = self._quad
        D = rho * np.diag([s.area, s.area, s.area, s.second_moment, s.second_moment,
                           s.polar_moment])
        return np.einsum("q,qai,ab,qbj->ij", _GAUSS_W, P, D, P) * self.length

    def G(self) -> np.ndarray:
        """Gyroscopic matrix per unit spin (rad/s) about +z: skew, ∫ ρJ (N_θxᵀN_θy − N_θyᵀN_θx) dz.

        Enters as ``M q̈ + Ω G q̇ + K q = f`` (Friswell et al. §5.3, disk form
        I_p Ω [[0, 1], [−1, 0]] on (θ_x, θ_y)).
        """
        s = self.mass_section or self.section
        P, _ = self._quad
        rj = self.material.density * s.polar_moment
        a = np.einsum("q,qi,qj->ij", _GAUSS_W, P[:, 3, :], P[:, 4, :])
        return rj * (a - a.T) * self.length


@dataclass(frozen=True)
class Disk:
    """Lumped rigid disk at a node: mass (kg), polar and diametral inertia (kg m²)."""

    node: int
    mass: float
    polar_inertia: float
    diametral_inertia: float

    def M(self) -> np.ndarray:
        return np.diag([self.mass, self.mass, self.mass, self.diametral_inertia,
                        self.diametral_inertia, self.polar_inertia])

    def G(self) -> np.ndarray:
        g = np.zeros((6, 6))
        g[3, 4], g[4, 3] = self.polar_inertia, -self.polar_inertia
        return g


@dataclass(frozen=True)
class Spring:
    """Spring to ground on one node DOF (index 0..5 in DOF_NAMES), stiffness N/m or N·m/rad."""

    node: int
    dof: int
    stiffness: float
    name: str = ""


def mesh_nodes(length: float, forced, target: float, tol: float = 1e-9) -> np.ndarray:
    """Node coordinates on [0, length]: the forced points plus an even subdivision
    of every interval to elements no longer than ``target``."""
    pts = np.unique(np.clip(np.concatenate([[0.0, length], np.asarray(forced, float)]),
                            0.0, length))
    keep = np.concatenate([[True], np.diff(pts) > tol])
    pts = pts[keep]
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil((b - a) / target - 1e-9)))
        out.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(out)


@dataclass(frozen=True)
class Shaft:
    """A shaft: nodes along z, elements between consecutive nodes, disks, springs.

    ``spin`` is the shaft's nominal spin per unit pinion speed (+1 for the
    pinion shaft, −Z1/Z2 for the gear shaft) so the gyroscopic matrix of the
    model is Ω1 · G.
    """

    name: str
    z: np.ndarray
    elements: tuple[TimoshenkoElement, ...]
    disks: tuple[Disk, ...] = ()
    springs: tuple[Spring, ...] = ()
    spin: float = 1.0
    axis: tuple[float, float] = (0.0, 0.0)
    body_nodes: tuple[int, ...] = field(default=())

    @property
    def n_nodes(self) -> int:
        return len(self.z)

    @property
    def n_dof(self) -> int:
        return 6 * len(self.z)

    def node_at(self, z: float, tol: float = 1e-9) -> int:
        """Index of the node at axial position z (m)."""
        i = int(np.argmin(np.abs(self.z - z)))
        if abs(self.z[i] - z) > tol:
            raise ValueError(f"{self.name}: no node at z = {z * 1e3:g} mm "
                             f"(nearest {self.z[i] * 1e3:g} mm)")
        return i

    def locate(self, z) -> tuple[np.ndarray, np.ndarray]:
        """Element index and local coordinate ζ ∈ [0, 1] of axial positions z."""
        z = np.atleast_1d(np.asarray(z, float))
        if np.any(z < self.z[0] - 1e-12) or np.any(z > self.z[-1] + 1e-12):
            raise ValueError(f"{self.name}: positions outside the shaft")
        e = np.clip(np.searchsorted(self.z, z, side="right") - 1, 0, len(self.elements) - 1)
        zeta = (z - self.z[e]) / (self.z[e + 1] - self.z[e])
        return e, np.clip(zeta, 0.0, 1.0)

    def interpolation(self, z) -> tuple[np.ndarray, np.ndarray]:
        """Shape-function interpolation of the section DOFs at axial positions z.

        Returns ``dofs`` (n, 12) shaft-local DOF indices and ``P`` (n, 6, 12),
        so that the section displacements are ``P[i] @ q[dofs[i]]``.
        """
        e, zeta = self.locate(z)
        P = np.stack([self.elements[k].P(s) for k, s in zip(e, zeta)])
        dofs = 6 * e[:, None] + np.arange(12)
        return dofs, P

    def _assemble(self, elem, disk, spring=False) -> sp.csr_matrix:
        n = self.n_dof
        rows, cols, vals = [], [], []
        for i, el in enumerate(self.elements):
            m = elem(el)
            idx = 6 * i + np.arange(12)
            rows.append(np.repeat(idx, 12))
            cols.append(np.tile(idx, 12))
            vals.append(m.ravel())
        for d in self.disks:
            m = disk(d)
            if m is None:
                continue
            idx = 6 * d.node + np.arange(6)
            rows.append(np.repeat(idx, 6))
            cols.append(np.tile(idx, 6))
            vals.append(m.ravel())
        if spring:
            for s in self.springs:
                rows.append([6 * s.node + s.dof])
                cols.append([6 * s.node + s.dof])
                vals.append([s.stiffness])
        if not rows:
            return sp.csr_matrix((n, n))
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                     np.concatenate(cols))), shape=(n, n))

    def M(self) -> sp.csr_matrix:
        """Mass matrix (elements + disks)."""
        return self._assemble(lambda e: e.M(), lambda d: d.M())

    def K(self, springs: bool = True) -> sp.csr_matrix:
        """Stiffness matrix (elements, plus the springs to ground when ``springs``)."""
        return self._assemble(lambda e: e.K(), lambda d: None, spring=springs)

    def G(self) -> sp.csr_matrix:
        """Gyroscopic matrix per unit of this shaft's own spin (rad/s about +z)."""
        return self._assemble(lambda e: e.G(), lambda d: d.G())

    @property
    def mass(self) -> float:
        """Total mass (kg): the translational mass in u_x."""
        M = self.M()
        return float(M[0::6, 0::6].sum())
