"""Craig–Bampton reduction of the linear structure (Craig & Bampton 1968).

The dynamic model is M ü + C u̇ + K u + P f_S(Pᵀu, Pᵀu̇, t) = F(t) with the
nonlinear forces f_S (mesh, bearings) acting on a few *retained* (boundary)
DOFs b; the other DOFs are *interior*, i. The reduction u = T q keeps u_b as
physical coordinates, so that Pᵀ u = q_b and Tᵀ P = P_r (unit rows): the
nonlinear forces act on the reduced model unchanged.

Partitioned (b, i), with the retained DOFs in the order given and the interior
ones ascending::

        ⎡ u_b ⎤   ⎡ I  0  0 ⎤ ⎡ q_b ⎤
    u = ⎢     ⎥ = ⎢         ⎥ ⎢ q_l ⎥ = T q,
        ⎣ u_i ⎦   ⎣ Ψ  X  Φ ⎦ ⎣ q_m ⎦

* Ψ = −K_ii⁻¹ K_ib: the constraint modes (static shapes of a unit displacement
  of one retained DOF, the others held), Craig & Bampton (1968) eq. (10);
* Φ: the fixed-interface normal modes, K_ii Φ = M_ii Φ Ω², mass-normalised
  (Φᵀ M_ii Φ = I), the lowest kept by ``cutoff_hz`` or ``n_modes``
  (Craig & Bampton 1968, eqs. (6)–(8));
* X: static-correction (load) vectors, the fixed-boundary static responses
  K_ii⁻¹ F_i to given load patterns F, M_ii-orthonormalised against Φ and among
  themselves (the load-dependent Ritz vector / residual-flexibility idea:
  Wilson, Yuan & Dickens, Earthquake Eng. Struct. Dyn. 10 (1982) 813–821;
  Craig & Kurdila, *Fundamentals of Structural Dynamics*, 2nd ed., Wiley 2006,
  the component-mode synthesis chapter).

Reduced matrices are Tᵀ(·)T (M_r, C_r, K_r; C may be dense and non-symmetric,
e.g. modal damping plus gyroscopic terms) and reduced loads Tᵀ F. Tᵀ K T is
block diagonal: diag(K_bb + K_bi Ψ, Xᵀ K_ii X, Ω²), where K_bb + K_bi Ψ is the
Guyan (statically condensed) boundary stiffness.

Static exactness. Any u whose interior rows are in static equilibrium,
K_ii u_i + K_ib u_b = F_i, has u_i = Ψ u_b + K_ii⁻¹ F_i, so it lies in span T
when K_ii⁻¹ F_i lies in span [X Φ]: always for loads on retained DOFs only, and
for interior loads whose patterns were given as ``load_vectors``. This holds
whatever forces act on the retained DOFs, so a static state of the nonlinear
model (f_S on retained DOFs) is reproduced exactly.

Shapes: n physical DOFs, n_b retained, n_l load vectors, n_m modes,
n_r = n_b + n_l + n_m; ``basis`` is (n, n_r). Dense NumPy/SciPy throughout (n of
a few hundred).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from numbers import Integral, Real

import numpy as np
import scipy.linalg as sla
from scipy.linalg.lapack import dpocon

from tgear.blas import one_blas_thread

__all__ = ["Reduction", "craig_bampton", "RCOND_MIN", "LOAD_RTOL"]

# K_ii with a reciprocal condition number (1-norm) below this is taken as singular:
# a mechanism is left once the retained DOFs are fixed (rounding gives ~1e-16).
RCOND_MIN = 1e-12
# A load vector whose M-norm drops below this fraction of its own once projected
# off Φ and the load vectors before it is linearly dependent and is dropped.
LOAD_RTOL = 1e-8
# relative asymmetry allowed in M and K
SYMMETRY_RTOL = 1e-10


@dataclass(frozen=True)
class Reduction:
    """A Craig–Bampton basis u = T q (see the module docstring).

    ``basis`` T (n, n_r): columns [constraint modes (one per retained DOF, in the
    order of ``retained``) | ``n_load_vectors`` load vectors | fixed-interface
    modes (ascending ``frequencies_hz``)]; T[retained] == [I | 0 | 0] exactly, so
    q[:n_b] are the retained DOFs' physical displacements. The basis is read-only.
    """

    basis: np.ndarray
    retained: np.ndarray
    frequencies_hz: np.ndarray
    n_load_vectors: int

    @property
    def n_reduced(self) -> int:
        """n_r = n_b + n_l + n_m, the number of reduced coordinates."""
        return self.basis.shape[1]

    @property
    def n_retained(self) -> int:
        return len(self.retained)

    def matrix(self, A) -> np.ndarray:
        """Tᵀ A T (n_r, n_r) of a dense or scipy.sparse (n, n) matrix A."""
        n = self.basis.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A has shape {A.shape}: allowed ({n}, {n})")
        AT = A @ self.basis
        return self.basis.T @ np.asarray(AT)

    def matrix_on_retained(self, A) -> np.ndarray:
        """Tᵀ A T of a dense (n, n) A that is zero outside the retained rows and
        columns (films, a mean mesh stiffness): A[b, b] in the top-left block, by
        T[retained] = [I 0 0] — exact, without the two products. A ValueError
        when A has a nonzero entry elsewhere."""
        A = np.asarray(A, dtype=float)
        n, b, nb = self.basis.shape[0], self.retained, self.n_retained
        if A.shape != (n, n):
            raise ValueError(f"A has shape {A.shape}: allowed ({n}, {n})")
        outside = A.copy()
        outside[np.ix_(b, b)] = 0.0
        if np.any(outside):
            i, j = np.argwhere(outside)[0]
            raise ValueError(f"A[{i}, {j}] = {A[i, j]:.3e}: nonzero outside the retained "
                             "rows and columns (use matrix)")
        out = np.zeros((self.n_reduced, self.n_reduced))
        out[:nb, :nb] = A[np.ix_(b, b)]
        return out

    def vector(self, F) -> np.ndarray:
        """Tᵀ F: (n_r,) for F (n,), (n_r, k) for F (n, k) (loads as columns)."""
        F = np.asarray(F, dtype=float)
        if F.ndim not in (1, 2) or F.shape[0] != self.basis.shape[0]:
            raise ValueError(f"F has shape {F.shape}: allowed ({self.basis.shape[0]},) "
                             f"or ({self.basis.shape[0]}, k)")
        return self.basis.T @ F

    def expand(self, q) -> np.ndarray:
        """u = T q: (n,) for q (n_r,), (n, k) for q (n_r, k) (states as columns).

        A history stored as rows, Q (B, n_r), expands as ``expand(Q.T).T``
        (i.e. Q Tᵀ, (B, n))."""
        q = np.asarray(q, dtype=float)
        if q.ndim not in (1, 2) or q.shape[0] != self.n_reduced:
            raise ValueError(f"q has shape {q.shape}: allowed ({self.n_reduced},) or "
                             f"({self.n_reduced}, k); expand rows Q (B, {self.n_reduced}) "
                             f"as expand(Q.T).T")
        return self.basis @ q

    def coordinates(self, U) -> np.ndarray:
        """q with T q ≈ U, for U (n,) or (n, k) (columns).

        The retained DOFs are taken exactly, q_b = U_b (T[retained] = [I 0 0]); the
        rest, q_{l,m}, is the plain (Euclidean) least-squares fit of the interior
        remainder, min ‖[X Φ] q_{l,m} − (U_i − Ψ U_b)‖₂. Exact (to rounding) when
        U ∈ span T; otherwise U's retained values are still kept exactly."""
        U = np.asarray(U, dtype=float)
        n = self.basis.shape[0]
        if U.ndim not in (1, 2) or U.shape[0] != n:
            raise ValueError(f"U has shape {U.shape}: allowed ({n},) or ({n}, k)")
        nb = self.n_retained
        qb = U[self.retained]
        rest = U[self._interior] - self.basis[self._interior, :nb] @ qb
        Q, R = self._interior_qr
        q_rest = sla.solve_triangular(R, Q.T @ rest) if R.shape[0] else rest[:0]
        return np.concatenate([qb, q_rest])

    def index(self, dofs) -> np.ndarray:
        """Reduced-coordinate indices of retained physical DOFs (same shape as ``dofs``).

        Raises ValueError naming the DOFs that are not retained."""
        d = np.asarray(dofs)
        pos = {int(r): k for k, r in enumerate(self.retained)}
        missing = [int(x) for x in d.ravel() if int(x) not in pos]
        if missing:
            raise ValueError(f"DOF(s) {missing} are not retained: allowed the retained "
                             f"DOFs {self.retained.tolist()}")
        return np.array([pos[int(x)] for x in d.ravel()], dtype=int).reshape(d.shape)

    @cached_property
    def _interior(self) -> np.ndarray:
        return np.setdiff1d(np.arange(self.basis.shape[0]), self.retained)

    @cached_property
    def _interior_qr(self):
        """Economic QR of T[interior, n_b:] = [X Φ] (full column rank)."""
        return sla.qr(self.basis[self._interior, self.n_retained:], mode="economic")


@one_blas_thread()
def craig_bampton(M, K, retained, *, cutoff_hz=None, n_modes=None, load_vectors=()) -> Reduction:
    """Craig–Bampton basis of (M, K) keeping ``retained`` as physical DOFs.

    T = [[I, 0, 0], [Ψ, X, Φ]] (module docstring): Ψ = −K_ii⁻¹ K_ib (Craig &
    Bampton 1968, eq. 10), Φ the fixed-interface modes K_ii φ = ω² M_ii φ with
    φᵀ M_ii φ = 1, X the load vectors.

    Parameters
    ----------
    M, K : (n, n) symmetric, dense or scipy.sparse; M positive definite, K may be
        singular (free bodies) as long as K_ii, with the retained DOFs fixed, is not.
    retained : (n_b,) unique DOF indices in [0, n), non-empty; their order is the
        order of the constraint modes and of q_b.
    cutoff_hz : keep the fixed-interface modes with f ≤ cutoff_hz (> 0; ``inf``
        keeps all), or
    n_modes : keep the n_modes lowest (0 ≤ n_modes ≤ n − n_b). Give exactly one.
    load_vectors : (n,) or (n, k) load patterns F. Their interior parts give the
        fixed-boundary static responses x = [0; K_ii⁻¹ F_i], which are
        M-orthogonalised (twice, Gram–Schmidt) against the kept Φ and the load
        vectors before them and M-normalised; one whose M-norm falls below
        ``LOAD_RTOL`` of its own is linearly dependent (or F_i = 0) and is dropped.
        Static responses to these patterns are then exact.

    Raises ValueError for bad arguments and when K_ii is singular (a mechanism
    remains with the retained DOFs fixed: reciprocal condition < ``RCOND_MIN``)
    or not positive definite.
    """
    M, K = _square(M, "M"), _square(K, "K")
    if M.shape != K.shape:
        raise ValueError(f"M has shape {M.shape} and K {K.shape}: allowed the same (n, n)")
    n = M.shape[0]
    for name, A in (("M", M), ("K", K)):
        _check_symmetric(A, name)
    b = _retained(retained, n)
    i = np.setdiff1d(np.arange(n), b)
    mode_select = _mode_selection(cutoff_hz, n_modes, len(i))
    F = _load_patterns(load_vectors, n)

    Kii, Mii = K[np.ix_(i, i)], M[np.ix_(i, i)]
    chol = _factor_interior(Kii)
    psi = -sla.cho_solve(chol, K[np.ix_(i, b)]) if len(i) else np.zeros((0, len(b)))
    w2, phi = _fixed_interface_modes(Kii, Mii, mode_select)
    X = _load_vectors(sla.cho_solve(chol, F[i]) if len(i) else np.zeros((0, F.shape[1])), phi, Mii)

    T = np.zeros((n, len(b) + X.shape[1] + phi.shape[1]))
    T[b, :len(b)] = np.eye(len(b))
    T[i] = np.hstack([psi, X, phi])
    T.setflags(write=False)
    return Reduction(T, b, np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi), X.shape[1])


def _square(A, name):
    A = A.toarray() if hasattr(A, "toarray") else np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} has shape {A.shape}: allowed a square (n, n) matrix")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} has non-finite entries: allowed finite values only")
    return A


def _check_symmetric(A, name):
    scale = np.abs(A).max()
    asym = np.abs(A - A.T).max()
    if asym > SYMMETRY_RTOL * scale:
        raise ValueError(f"{name} is not symmetric (max |{name} − {name}ᵀ| = {asym:.3e}, "
                         f"{asym / scale:.1e} of max |{name}|): allowed ≤ {SYMMETRY_RTOL:g}; "
                         f"reduce a non-symmetric matrix with Reduction.matrix instead")


def _retained(retained, n):
    b = np.asarray(retained)
    if b.ndim != 1 or b.size == 0:
        raise ValueError(f"retained has shape {b.shape}: allowed a non-empty 1-D array of DOFs")
    if not np.issubdtype(b.dtype, np.integer):
        raise ValueError(f"retained has dtype {b.dtype}: allowed integer DOF indices")
    bad = b[(b < 0) | (b >= n)]
    if bad.size:
        raise ValueError(f"retained DOF(s) {bad.tolist()} out of range: allowed 0 ≤ DOF < {n}")
    uniq, counts = np.unique(b, return_counts=True)
    if np.any(counts > 1):
        raise ValueError(f"retained DOF(s) {uniq[counts > 1].tolist()} given more than once: "
                         f"allowed unique DOFs")
    return b.astype(np.int64)


def _mode_selection(cutoff_hz, n_modes, n_interior):
    """('index', n) or ('value', ω_c²) for the fixed-interface eigenproblem."""
    if (cutoff_hz is None) == (n_modes is None):
        raise ValueError(f"cutoff_hz = {cutoff_hz!r}, n_modes = {n_modes!r}: allowed exactly "
                         f"one of them (the other None)")
    if n_modes is not None:
        if isinstance(n_modes, bool) or not isinstance(n_modes, Integral) \
                or not 0 <= n_modes <= n_interior:
            raise ValueError(f"n_modes = {n_modes!r}: allowed an integer 0 ≤ n_modes ≤ "
                             f"{n_interior} (the interior size)")
        return "index", int(n_modes)
    if isinstance(cutoff_hz, bool) or not isinstance(cutoff_hz, Real) or not cutoff_hz > 0:
        raise ValueError(f"cutoff_hz = {cutoff_hz!r}: allowed a frequency > 0 Hz (inf keeps "
                         f"all modes)")
    return "value", (2 * np.pi * float(cutoff_hz)) ** 2


def _load_patterns(load_vectors, n):
    F = np.asarray(load_vectors, dtype=float)
    if F.size == 0:
        return np.zeros((n, 0))
    if F.ndim not in (1, 2) or F.shape[0] != n:
        raise ValueError(f"load_vectors has shape {F.shape}: allowed ({n},) or ({n}, k)")
    F = F.reshape(n, -1)
    if not np.all(np.isfinite(F)):
        raise ValueError("load_vectors has non-finite entries: allowed finite values only")
    return F


def _factor_interior(Kii):
    """Cholesky factor of K_ii, refused when K_ii is singular or indefinite."""
    if Kii.shape[0] == 0:
        return np.zeros((0, 0)), False
    hint = ("a mechanism remains once the retained DOFs are fixed: retain a DOF that "
            "holds each free body")
    try:
        c, lower = sla.cho_factor(Kii, lower=False)
    except np.linalg.LinAlgError:
        raise ValueError("K_ii (the stiffness with the retained DOFs fixed) is not positive "
                         f"definite: singular or indefinite; {hint}") from None
    rcond, info = dpocon(c, np.abs(Kii).sum(axis=0).max(), uplo="U")
    if info != 0 or rcond < RCOND_MIN:
        raise ValueError(f"K_ii (the stiffness with the retained DOFs fixed) is singular: "
                         f"reciprocal condition number {rcond:.1e} < {RCOND_MIN:g}; {hint}")
    return c, lower


def _fixed_interface_modes(Kii, Mii, select):
    """(ω², Φ) of K_ii φ = ω² M_ii φ, Φᵀ M_ii Φ = I, ascending, as selected."""
    kind, value = select
    m = Kii.shape[0]
    if m == 0 or (kind == "index" and value == 0):
        return np.zeros(0), np.zeros((m, 0))
    try:
        if kind == "index":
            return sla.eigh(Kii, Mii, subset_by_index=[0, value - 1])
        if np.isinf(value):
            return sla.eigh(Kii, Mii)
        return sla.eigh(Kii, Mii, subset_by_value=[-np.inf, value])
    except np.linalg.LinAlgError:
        raise ValueError("M_ii (the mass with the retained DOFs fixed) is not positive "
                         "definite: allowed a positive definite M") from None


def _load_vectors(Xi, phi, Mii):
    """Gram–Schmidt in the M_ii inner product: the columns of Xi off span Φ and
    off each other, M-normalised; (near-)dependent ones dropped (``LOAD_RTOL``)."""
    kept = []
    for x in Xi.T:
        norm0 = np.sqrt(x @ Mii @ x)
        if not norm0 > 0:
            continue
        for _ in range(2):            # twice is enough (Kahan–Parlett)
            for B in (phi, *[k[:, None] for k in kept]):
                x = x - B @ (B.T @ (Mii @ x))
        norm = np.sqrt(x @ Mii @ x)
        if norm > LOAD_RTOL * norm0:
            kept.append(x / norm)
    return np.column_stack(kept) if kept else np.zeros((Xi.shape[0], 0))
