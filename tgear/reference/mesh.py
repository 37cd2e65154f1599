"""NumPy twin of :func:`tgear.kernels.mesh.mesh_contact`: the gear-mesh contact evaluation.

Same signature and result as the Taichi kernel, written for reading: every
grid point is evaluated with whole-array operations, the structure vectors are
the dense per-slice A_j, B_j obtained by direct shape-function interpolation
(the kernel uses cubic polynomials per element group instead), and K_M is
assembled by BLAS from per-slice weights:

    Δ_kj = a_j + ξ_kj b_j − δe_kj,  a_j = A_j·q,  b_j = B_j·q        (paper eq. P1)
    f_kj = k_kj max(Δ_kj, 0)
    Σ f V = Σ_j (F0_j A_j + F1_j B_j),   F0_j = Σ_k f_kj, F1_j = Σ_k f_kj ξ_kj
    K_M = Σ_j [S0_j A_jA_jᵀ + S1_j (A_jB_jᵀ + B_jA_jᵀ) + S2_j B_jB_jᵀ]
    S0, S1, S2 = Σ_k k, Σ_k k ξ, Σ_k k ξ² over the active points (Δ > 0, in the zone).

Shapes: q (B, n_m), theta1 (B,); per-point outputs (B, n_k, n_s); see
:class:`tgear.elements.mesh.MeshState`. Outside the active zone Δ = f = k = 0.
"""

from __future__ import annotations

import numpy as np

from tgear.elements.mesh_state import MeshState
from tgear.elements.modifications import tip_relief

__all__ = ["mesh_contact", "MeshWorkspace"]


def mesh_contact(mesh, q, theta1, need_K: bool = True, workspace=None) -> MeshState:
    """Evaluate the mesh of ``mesh`` (a :class:`tgear.elements.mesh.GearMesh`) at q (B, n_m), θ1 (B,).

    ``workspace`` is accepted for the kernel's signature and ignored (fresh arrays
    each call)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    theta = np.atleast_1d(np.asarray(theta1, dtype=float))
    xi, n0 = _positions(mesh, theta)
    zone = (xi >= mesh.xi_A) & (xi <= mesh.xi_E)
    k = np.where(zone, _k_len(mesh, xi) * mesh.weight, 0.0)
    a = q @ mesh.A.T                                   # (B, n_s)
    b = q @ mesh.B.T
    sep = _separation(mesh, xi, n0, theta)
    delta = np.where(zone, a[:, None, :] + xi * b[:, None, :] - sep, 0.0)
    active = zone & (delta > 0.0)
    force = np.where(active, k * delta, 0.0)
    F0, F1 = force.sum(axis=1), (force * xi).sum(axis=1)     # (B, n_s)
    gen = F0 @ mesh.A + F1 @ mesh.B
    K = None
    if need_K:
        ka = np.where(active, k, 0.0)
        S0, S1, S2 = ka.sum(axis=1), (ka * xi).sum(axis=1), (ka * xi ** 2).sum(axis=1)
        K = np.stack([_assemble(mesh.A, mesh.B, s0, s1, s2) for s0, s1, s2 in zip(S0, S1, S2)])
    return MeshState(delta, force, k, force.sum(axis=(1, 2)), gen, K)


class MeshWorkspace:
    """Twin of :class:`tgear.kernels.mesh.MeshWorkspace`: one state per call,
    ``evaluate(q (n_m,), θ1) -> MeshState`` without batch dimension (here fresh
    arrays each call; the kernel's are reused)."""

    def __init__(self, mesh, need_K: bool = True):
        self.mesh, self.need_K = mesh, bool(need_K)

    def evaluate(self, q, theta1) -> MeshState:
        return mesh_contact(self.mesh, np.asarray(q, dtype=float)[None, :],
                            np.array([float(theta1)]), self.need_K).squeeze()


def _positions(mesh, theta):
    """ξ (B, n_k, n_s) and floor(R_b1 θ1 / p_bt) (B,)."""
    s = mesh.base_radius1 * theta / mesh.base_pitch
    n0 = np.floor(s)
    frac = s - n0
    xi = (mesh.xi_A + mesh.base_pitch * (frac[:, None, None] + mesh.lines[None, :, None])
          - mesh.shift[None, None, :])
    return xi, n0.astype(np.int64)


def _k_len(mesh, xi):
    """k_len(ξ) as the kernel evaluates it: the bands of a banded law, else the
    table interpolated as t_i (1 − τ) + t_{i+1} τ, i = ⌊u⌋, τ = u − i, u = (ξ − ξ_A)/Δx."""
    if mesh.k_bands:
        return mesh.k_len(xi)
    t = mesh.k_table
    dx = (mesh.xi_E - mesh.xi_A) / (len(t) - 1)
    u = (xi - mesh.xi_A) / dx
    i = np.clip(np.floor(u), 0, len(t) - 2).astype(np.int64)
    tau = u - i
    return t[i] * (1.0 - tau) + t[i + 1] * tau


def _separation(mesh, xi, n0, theta):
    """δe = tip relief(ξ) + lead(η) + e1[T mod Z1] + e2[T mod Z2] + run-out(θ1),
    T = floor(s) − k; the run-out term a1c cos θ1 + a1s sin θ1 + a2c cos θ2 +
    a2s sin θ2 (θ2 = θ1 Z1/Z2) is the same on every point."""
    c1, l1, c2, l2, ex = mesh.relief
    tooth = n0[:, None] - mesh.lines[None, :]
    pitch = mesh.e1[np.mod(tooth, mesh.z1)] + mesh.e2[np.mod(tooth, mesh.z2)]
    run = mesh.runout_separation(theta)
    return (tip_relief(xi, mesh.xi_A, mesh.xi_E, c1, l1, c2, l2, ex)
            + mesh.lead[None, None, :] + (pitch + run[:, None])[:, :, None])


def _assemble(A, B, s0, s1, s2):
    """Aᵀ diag(S0) A + Aᵀ diag(S1) B + Bᵀ diag(S1) A + Bᵀ diag(S2) B."""
    ab = A.T @ (s1[:, None] * B)
    return A.T @ (s0[:, None] * A) + ab + ab.T + B.T @ (s2[:, None] * B)
