"""Eigen-solutions of the linear(ised) transmission: pure functions over dense
matrices (M may be sparse where it says so), used by the linearised system, the
modal analysis and the time integration's damping (docs/architecture.md §6).

* :func:`undamped_modes` — K φ = ω² M φ (mass-normalised shapes);
* :func:`modal_damping_matrix` — C = M Φ diag(2 ζ ω) Φᵀ M on the flexible modes
  (the paper's ζ = 0.03), rigid modes left undamped;
* :func:`complex_modes` — eigenvalues of the first-order form of
  M ẍ + C ẋ + K x = 0 (K and C may be non-symmetric: bearings, gyroscopics);
* :func:`mesh_energy_share` — the share of modal strain energy in the mesh,
  φᵀ K_M φ / φᵀ K φ;
* :func:`tooth_critical_speeds` — pinion speeds Ω1 = ω_k / (n Z1) of the modes
  with a large mesh energy share (n = 1, 2, 3: mesh harmonics).

The dense ones run BLAS on one thread (:mod:`tgear.blas`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from tgear.blas import one_blas_thread

__all__ = ["undamped_modes", "check_damping_ratio", "modal_damping_matrix", "complex_modes",
           "mesh_energy_share", "tooth_critical_speeds"]


@one_blas_thread()
def undamped_modes(M, K, rigid_tol_hz: float = 1e-2):
    """Frequencies (Hz, ascending) and mass-normalised shapes (n, n) of K φ = ω² M φ.

    K is symmetrised (its skew part, from bearings, is not conservative);
    frequencies below ``rigid_tol_hz`` are reported as 0 (rigid-body modes).
    """
    M, K = _dense(M), _dense(K)
    w2, phi = sla.eigh(0.5 * (K + K.T), M)
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    f[f < rigid_tol_hz] = 0.0
    return f, phi


def check_damping_ratio(zeta) -> float:
    """ζ as a float; a ValueError unless it is finite and ≥ 0."""
    if not (np.isfinite(zeta) and zeta >= 0):
        raise ValueError(f"zeta = {zeta!r}: the modal damping ratio must be a finite number ≥ 0")
    return float(zeta)


@one_blas_thread()
def modal_damping_matrix(M, K, zeta: float, rigid_tol_hz: float = 1e-2):
    """C = M Φ diag(2 ζ ω_k) Φᵀ M over the flexible modes (Φᵀ M Φ = I); M dense
    or sparse, ζ ≥ 0.

    Re-projected, Φᵀ C Φ = diag(2 ζ ω_k): each flexible mode gets the ratio ζ,
    rigid modes (ω < 2π·rigid_tol_hz) none.

    Computed as C = W Wᵀ with W = M Φ diag(2 ζ ω_k)^½: M Φ as a sparse product
    and W Wᵀ by SciPy's BLAS ``dsyrk``, the library that ran the eigen-solution
    (NumPy bundles another OpenBLAS, whose threads wait on the first's still
    spinning ones: a 420 × 420 product right after ``eigh`` is then several times
    slower on a machine of few cores).
    """
    import scipy.sparse as sp
    from scipy.linalg.blas import dsyrk
    check_damping_ratio(zeta)
    f, phi = undamped_modes(M, K, rigid_tol_hz)
    d = np.where(f > 0, 4 * np.pi * zeta * f, 0.0)   # 2 ζ ω_k
    W = np.asarray(sp.csr_matrix(M) @ phi) * np.sqrt(d)
    C = dsyrk(1.0, W.T, trans=1)                      # the upper triangle of W Wᵀ
    return np.triu(C) + np.triu(C, 1).T


@one_blas_thread()
def complex_modes(M, C, K):
    """Eigenvalues λ (sorted by frequency, one per conjugate pair with Im λ ≥ 0)
    and the right eigenvectors (displacement part) of M ẍ + C ẋ + K x = 0.

    Returns (frequencies_hz = |Im λ|/2π, damping_ratios = −Re λ / |λ|, λ, shapes).
    """
    M, C, K = _dense(M), _dense(C), _dense(K)
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    lam, vec = np.linalg.eig(A)
    keep = lam.imag >= -1e-9 * np.maximum(np.abs(lam), 1.0)
    lam, vec = lam[keep], vec[:n, keep]
    order = np.argsort(np.abs(lam.imag) + 1e-12 * np.abs(lam.real))
    lam, vec = lam[order], vec[:, order]
    absl = np.abs(lam)
    zeta = np.where(absl > 0, -lam.real / np.where(absl > 0, absl, 1.0), 0.0)
    return np.abs(lam.imag) / (2 * np.pi), zeta, lam, vec


@one_blas_thread()
def mesh_energy_share(shapes, K_mesh, K_total) -> np.ndarray:
    """φᴴ K_M φ / φᴴ K φ for each column φ (real parts; complex shapes allowed;
    0 for modes with no strain energy)."""
    Km, Kt = _dense(K_mesh), _dense(K_total)
    num = np.einsum("ik,ij,jk->k", shapes.conj(), Km, shapes).real
    den = np.einsum("ik,ij,jk->k", shapes.conj(), 0.5 * (Kt + Kt.T), shapes).real
    return np.where(np.abs(den) > 1e-300, num / np.where(np.abs(den) > 1e-300, den, 1.0), 0.0)


def tooth_critical_speeds(frequencies_hz, shares, z1: int, threshold: float = 0.1,
                          harmonics=(1, 2, 3)):
    """Pinion speeds (rpm) where n·f_m meets a mode with mesh share ≥ threshold.

    f_m = Z1 Ω1 / 2π, so n f_m = f_k gives Ω1 = 2π f_k / (n Z1), i.e.
    60 f_k / (n Z1) rpm. Returns a structured list sorted by share (largest
    first): (rpm, mode index, harmonic n, frequency Hz, share).
    """
    rows = []
    for k, (f, s) in enumerate(zip(frequencies_hz, shares)):
        if f > 0 and s >= threshold:
            for n in harmonics:
                rows.append((60.0 * f / (n * z1), k, n, f, s))
    rows.sort(key=lambda r: (-r[4], r[2]))
    return rows


def _dense(A):
    return A.toarray() if hasattr(A, "toarray") else np.asarray(A, dtype=float)
