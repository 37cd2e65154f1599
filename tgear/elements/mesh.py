"""Wide-faced gear mesh: contact grid, structure vectors, contact forces, K_M (paper §2.1, eq. P1).

Geometry and signs (docs/architecture.md §2, §4)
-------------------------------------
* Base plane coordinates of a potential contact point M = T1 + ξ d + η ẑ: ξ
  along the line of action d = (sin α, cos α, 0) from the pinion tangent point
  T1 (m), η across the face from the mesh centre plane (m), which lies at each
  shaft's ``body_center``. Active zone ξ_A ≤ ξ ≤ ξ_E.
* Grid: potential contact lines k (integers ``lines``, may be negative) ×
  slices j at the slice centres η_j (Δη = b / n_slices). Contact line k
  crosses η = 0 at ξ_k = ξ_A + p_bt (frac(s) + k), s = R_b1 θ1 / p_bt, and
  reaches ξ_kj = ξ_k − h_j η_j tan β_b at slice j (h = +1 right hand, −1 left;
  a double-helical half has its own hand, the lines of both halves meet on the
  centre plane η = 0: no stagger).
* Tooth pair on line k: tooth number T = floor(s) − k; pinion tooth T mod Z1,
  gear tooth T mod Z2 (a tooth keeps its number as it moves from line k to
  k + 1 when θ1 advances by one base pitch).
* Tooth normal n = cos β_b d + h sin β_b ẑ; structure vectors V1 = [n; r1 × n],
  V2 = −[n; r2 × n], r_m = M − (axis point of body m at z_M); the section
  displacements of body m at z_M are q_m = P_m(z_M) q_e (shaft interpolation).
  Normal approach Δ = V1ᵀq1 + V2ᵀq2 − δe; Δ > 0 is compression; contact
  force f = k max(Δ, 0); the pinion pushes the gear along +n.
* Because r × n is linear in ξ and P depends only on the slice, the expanded
  structure vector of point (k, j) over the mesh DOFs is A_j + ξ_kj B_j
  (``mesh.A``, ``mesh.B``, shape (n_slices, n_mesh_dofs)); B = 0 for spur gears.

Array shapes and units
----------------------
n_k = len(lines), n_s = n_slices (all halves), n_m = len(dofs) (mesh DOFs);
per-point arrays are (n_k, n_s), batched (B, n_k, n_s). SI units: m, N, N/m,
rad. ``stiffness`` per point is k_kj = k_len(ξ_kj) Δη / cos β_b (N/m).

Mesh stiffness (the definition used everywhere here): k_mesh = Σ k_kj over the
points in contact = dF/dδ, F = Σ f the total normal mesh force and δ = R_b1
cos β_b δθ1 the normal approach given by a rigid pinion rotation δθ1. With the
``iso`` law its mean over a mesh period is c_γα b (ISO 6336-1). The
transmission error is given along the transverse line of action, TE = R_b1 θ1
(elastic + separations), so that δ = TE cos β_b.

Generalised mesh force: the internal force ∂U/∂q = Σ f V on the mesh DOFs
(U = ½ Σ k max(Δ, 0)²); the load the mesh applies to the structure is its
negative. The tangent is K_M = Σ_active k V Vᵀ, and F_M = Σ_active k δe V =
K_M q − Σ f V (paper eq. P4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tgear.blas import one_blas_thread
from tgear.elements.geometry import GearPair
from tgear.elements.mesh_state import CHUNK_POINTS, MeshState  # noqa: F401 (part of this module's API)
from tgear.elements.modifications import SHAPE_EXPONENT, lead_modification, pitch_error_arrays, tip_relief
from tgear.elements.tooth_stiffness import iso_bands, iso_line_load, k_len_table

__all__ = ["GearMesh", "MeshState", "HalfMesh", "ContactSolution", "QuasiStaticTE",
           "build_mesh", "runout_coefficients", "solve_contact", "quasi_static_te", "BACKENDS", "half_meshes",
           "mesh_workspaces"]

BACKENDS = ("numpy", "taichi")
N_TABLE = 1025
"""Points of the k_len(ξ) table the kernels interpolate linearly."""


#: largest table of per-slice outer products kept for the tangent (values: 16 MB)
SLICE_PRODUCTS_MAX = 2_000_000
#: singular values of [A; B] below this fraction of the largest leave the tangent basis
TANGENT_RTOL = 1e-12

# --------------------------------------------------------------------------- data
@dataclass(frozen=True)
class HalfMesh:
    """One helical (or spur) mesh across the face: centre η_c, width b, hand h."""

    center: float
    width: float
    hand: float


@dataclass(frozen=True, eq=False)
class GearMesh:
    """The contact grid of a gear pair and its structure vectors (see module doc).

    Scalars: xi_A, xi_E, base_pitch p_bt, base_radius1/2, base_helix_angle β_b,
    z1, z2. Per slice (n_s,): eta, hand, half, width Δη, weight Δη/cos β_b,
    shift h η tan β_b, lead (lead separation, m). lines (n_k,) ints. A, B
    (n_s, n_m). dofs (n_m,) global DOF indices (sorted). k_table (N_TABLE,)
    k_len on equidistant ξ from ξ_A to ξ_E. Tip relief: relief = (C1, L1, C2,
    L2, exponent). Pitch errors e1 (Z1,), e2 (Z2,). Kernel representation of
    A, B: ``groups`` (slices sharing the pinion and gear elements and the
    half) with cubic polynomial coefficients in the local coordinate t_j.
    pinion_rotation (n_m,): the mesh-DOF vector of a unit rigid pinion rotation
    about its axis (θ_z = 1 at the pinion body nodes). runout: the coefficients
    (a1c, a1s, a2c, a2s) of the run-out separation (:func:`runout_coefficients`).
    k_bands: () or (ξ_1, ξ_2, k_double, k_single) of a banded law (the ``iso``
    square wave, :func:`tgear.elements.tooth_stiffness.iso_bands`): k_len = k_double for
    ξ ≤ ξ_1 or ξ ≥ ξ_2, k_single between; the table is then its smoothed image.
    """

    pair: GearPair
    halves: tuple
    eta: np.ndarray
    hand: np.ndarray
    half: np.ndarray
    width: np.ndarray
    weight: np.ndarray
    shift: np.ndarray
    lead: np.ndarray
    lines: np.ndarray
    A: np.ndarray
    B: np.ndarray
    dofs: np.ndarray
    k_table: np.ndarray
    relief: tuple
    e1: np.ndarray
    e2: np.ndarray
    groups: dict = field(repr=False)
    stiffness_model: str = "iso"
    pinion_rotation: np.ndarray = field(default=None, repr=False)
    runout: tuple = (0.0, 0.0, 0.0, 0.0)
    k_bands: tuple = ()

    def __post_init__(self):
        """The derived data, computed once here from the fields (the mesh is
        immutable; ``dataclasses.replace`` makes a new mesh and computes it again):
        the spur flag, the tangent basis (:meth:`tangent_basis`), where it fits the
        table of per-slice outer products (:meth:`_slice_products`), and the mean
        stiffness (:meth:`mean_stiffness`). Their arrays are read-only. The work
        is an SVD of the 2 n_s × n_m matrix [A; B], n_s r² products and one integral
        over the path, BLAS on one thread (:mod:`tgear.blas`: on several threads the
        SVD of a matrix this small is dominated by the threads' overhead)."""
        with one_blas_thread():
            spur = not np.any(self.B)
            basis = _tangent_basis(self.A, self.B)
            _, At, Bt = basis
            fits = (1 if spur else 3) * len(At) * At.shape[1] ** 2 <= SLICE_PRODUCTS_MAX
            products = _frozen(_slice_products(At, Bt, spur)) if fits else None
            mean = float(self.mean_slice_sums()[0].sum())
        for name, value in (("_spur", spur), ("_basis", basis), ("_products", products),
                            ("_mean_stiffness", mean)):
            object.__setattr__(self, name, value)

    # ----- sizes and scalars
    @property
    def n_slices(self) -> int:
        return len(self.eta)

    @property
    def n_lines(self) -> int:
        return len(self.lines)

    @property
    def n_points(self) -> int:
        """Potential contact points n_k × n_s."""
        return self.n_lines * self.n_slices

    @property
    def n_dofs(self) -> int:
        return len(self.dofs)

    @property
    def xi_A(self) -> float:
        return self.pair.xi_A

    @property
    def xi_E(self) -> float:
        return self.pair.xi_E

    @property
    def base_pitch(self) -> float:
        return self.pair.base_pitch

    @property
    def base_radius1(self) -> float:
        return self.pair.base_radius1

    @property
    def base_helix_angle(self) -> float:
        return self.pair.base_helix_angle

    @property
    def z1(self) -> int:
        return self.pair.z1

    @property
    def z2(self) -> int:
        return self.pair.z2

    @property
    def mesh_angle(self) -> float:
        """Pinion rotation of one mesh period, 2π / Z1 (rad)."""
        return 2.0 * math.pi / self.pair.z1

    # ----- kinematics of the grid (NumPy, unloaded)
    def phase(self, theta1):
        """(floor(s), frac(s)) of s = R_b1 θ1 / p_bt."""
        s = self.base_radius1 * np.asarray(theta1, dtype=float) / self.base_pitch
        n0 = np.floor(s)
        return n0, s - n0

    def xi(self, theta1) -> np.ndarray:
        """ξ_kj (…, n_k, n_s) of every grid point at pinion angles θ1 (m)."""
        _, frac = self.phase(theta1)
        frac = np.asarray(frac)[..., None, None]
        return (self.xi_A + self.base_pitch * (frac + self.lines[:, None])
                - self.shift[None, :])

    def in_zone(self, theta1) -> np.ndarray:
        """Points in the active zone ξ_A ≤ ξ ≤ ξ_E (…, n_k, n_s)."""
        xi = self.xi(theta1)
        return (xi >= self.xi_A) & (xi <= self.xi_E)

    @property
    def spur(self) -> bool:
        """True when Δ does not depend on ξ (B = 0: spur, no lead term)."""
        return self._spur

    def tangent_basis(self, rtol: float = TANGENT_RTOL):
        """(Q, A Q, B Q): an orthonormal basis Q (n_m, r) of the row space of [A; B].

        Δ_kj = a_j·q + ξ_kj b_j·q − e_kj, so the mesh tangent
        K_M = Σ_active k (a_j + ξ b_j)(a_j + ξ b_j)ᵀ has its range in span Q:
        K_M = Q D Qᵀ with the r × r matrix D of :meth:`reduced_tangent`
        (r = 19 of n_m = 60 for the paper's spur mesh). Computed at construction
        for the default ``rtol`` (read-only arrays), at each call for another."""
        if rtol == TANGENT_RTOL:
            return self._basis
        return _tangent_basis(self.A, self.B, rtol)

    def reduced_tangent(self, stiffness, active, xi=None) -> np.ndarray:
        """D (…, r, r) with K_M = Q D Qᵀ (:meth:`tangent_basis`) from the point
        stiffnesses and contact states (…, n_k, n_s) of an evaluation:
        :meth:`tangent_from_sums` of :meth:`slice_sums`. ``xi`` (…, n_k, n_s) is
        needed when B ≠ 0 (helical)."""
        return self.tangent_from_sums(self.slice_sums(stiffness, active, xi))

    def slice_sums(self, stiffness, active, xi=None) -> np.ndarray:
        """S (…, 3, n_s): S_p,j = Σ_k k_kj ξ_kj^p over the active points of slice j
        (p = 0, 1, 2; S1 = S2 = 0 when ``xi`` is None, the spur case)."""
        ka = np.where(active, stiffness, 0.0)
        S = np.zeros(ka.shape[:-2] + (3, ka.shape[-1]))
        S[..., 0, :] = ka.sum(axis=-2)
        if xi is not None:
            S[..., 1, :], S[..., 2, :] = (ka * xi).sum(axis=-2), (ka * xi * xi).sum(axis=-2)
        return S

    def tangent_from_sums(self, S) -> np.ndarray:
        """D (…, r, r) from the slice sums S (…, 3, n_s) (:meth:`slice_sums`, or the
        kernels' outputs):

            D = Ãᵀ diag(S0) Ã + Ãᵀ diag(S1) B̃ + B̃ᵀ diag(S1) Ã + B̃ᵀ diag(S2) B̃,

        Ã = A Q, B̃ = B Q (the tangent of f = k max(Δ, 0) with Δ affine in q,
        paper eq. P1); the S1, S2 terms vanish for a spur mesh (B = 0). D is
        linear in S: one product with the per-slice outer products
        (:meth:`_slice_products`), or, for grids whose table would exceed
        ``SLICE_PRODUCTS_MAX`` values, the products above."""
        S = np.asarray(S)
        _, At, Bt = self.tangent_basis()
        r = At.shape[1]
        if not self.slice_table_fits:
            D = (At.T * S[..., 0, None, :]) @ At       # fine grids: no n_s r² table
            if not self.spur:
                cross = (At.T * S[..., 1, None, :]) @ Bt
                D = D + cross + np.swapaxes(cross, -1, -2) + (Bt.T * S[..., 2, None, :]) @ Bt
            return D
        if self.spur:
            flat = S[..., 0, :] @ self._slice_products()
        else:
            flat = S.reshape(S.shape[:-2] + (-1,)) @ self._slice_products()
        return flat.reshape(S.shape[:-2] + (r, r))

    @property
    def slice_table_fits(self) -> bool:
        """The per-slice outer-product table (:meth:`_slice_products`) has at most
        ``SLICE_PRODUCTS_MAX`` values (n_s r² spur, 3 n_s r² helical)."""
        return self._products is not None

    def _slice_products(self) -> np.ndarray:
        """(n_s, r²) rows ã_j ã_jᵀ (spur), or (3 n_s, r²) rows ã_j ã_jᵀ,
        ã_j b̃_jᵀ + b̃_j ã_jᵀ, b̃_j b̃_jᵀ (helical), flattened (read-only, computed
        at construction where :attr:`slice_table_fits`; else computed here)."""
        if self._products is not None:
            return self._products
        _, At, Bt = self._basis
        return _slice_products(At, Bt, self._spur)

    def k_len(self, xi) -> np.ndarray:
        """Stiffness per unit contact length k_len(ξ) (N/m²): the bands of a banded
        law (``k_bands``), else linear in the table."""
        if self.k_bands:
            b1, b2, kd, ks = self.k_bands
            xi = np.asarray(xi, dtype=float)
            return np.where((xi <= b1) | (xi >= b2), kd, ks)
        grid = np.linspace(self.xi_A, self.xi_E, len(self.k_table))
        return np.interp(xi, grid, self.k_table)

    def point_stiffness(self, theta1) -> np.ndarray:
        """k_kj = k_len(ξ_kj) Δη / cos β_b in the zone, 0 outside (…, n_k, n_s) (N/m)."""
        xi = self.xi(theta1)
        return np.where(self.in_zone(theta1), self.k_len(xi) * self.weight, 0.0)

    def stiffness_curve(self, theta1) -> np.ndarray:
        """Unloaded mesh stiffness Σ k_kj over the zone (N/m), separations ignored."""
        return self.point_stiffness(theta1).sum(axis=(-2, -1))

    def contact_length(self, theta1) -> np.ndarray:
        """Total length of the contact lines in the active zone Σ Δη / cos β_b (m)."""
        return np.where(self.in_zone(theta1), self.weight, 0.0).sum(axis=(-2, -1))

    def pairs_in_contact(self, theta1) -> np.ndarray:
        """Number of tooth pairs (lines) with at least one point in the zone (unloaded)."""
        return self.in_zone(theta1).any(axis=-1).sum(axis=-1)

    def teeth(self, theta1) -> tuple[np.ndarray, np.ndarray]:
        """Pinion and gear tooth numbers on each line (…, n_k): (T mod Z1, T mod Z2)."""
        n0, _ = self.phase(theta1)
        tooth = np.asarray(n0, dtype=np.int64)[..., None] - self.lines
        return np.mod(tooth, self.z1), np.mod(tooth, self.z2)

    def separation(self, theta1) -> np.ndarray:
        """Initial separation δe_kj (…, n_k, n_s): profile + lead + pitch errors (m)."""
        xi = self.xi(theta1)
        c1, l1, c2, l2, ex = self.relief
        profile = tip_relief(xi, self.xi_A, self.xi_E, c1, l1, c2, l2, ex)
        i1, i2 = self.teeth(theta1)
        pitch = (self.e1[i1] + self.e2[i2])[..., None]
        run = np.asarray(self.runout_separation(theta1))[..., None, None]
        return profile + self.lead + pitch + run

    def runout_separation(self, theta1):
        """The run-out part of δe, the same on every point (m), at pinion angles θ1:
        a1c cos θ1 + a1s sin θ1 + a2c cos θ2 + a2s sin θ2, θ2 = θ1 Z1/Z2
        (:func:`runout_coefficients`)."""
        theta1 = np.asarray(theta1, dtype=float)
        a1c, a1s, a2c, a2s = self.runout
        t2 = theta1 * (self.z1 / self.z2)
        return a1c * np.cos(theta1) + a1s * np.sin(theta1) + a2c * np.cos(t2) + a2s * np.sin(t2)

    @property
    def has_runout(self) -> bool:
        """True when a gear body's teeth are eccentric (a once-per-revolution δe)."""
        return any(c != 0.0 for c in self.runout)

    def mean_stiffness(self, n_gauss: int | None = None) -> float:
        """Mean of :meth:`stiffness_curve` over one mesh period (N/m), exact:
        Σ_j S̄0_j of :meth:`mean_slice_sums` with every zone point counted.
        Computed at construction. ``n_gauss`` is accepted and ignored (the
        integration is exact)."""
        return self._mean_stiffness

    def mean_slice_sums(self, q=None, theta1: float = 0.0) -> np.ndarray:
        """S̄ (3, n_s): the slice sums S_p,j = Σ_k k_kj ξ_kj^p (:meth:`slice_sums`)
        averaged over one mesh period at a fixed mesh-DOF displacement ``q``.

        The line positions ξ_kj = ξ_A + p_bt (frac(s) + k) − shift_j sweep the
        whole path once per mesh period at a uniform rate (s = R_b1 θ1 / p_bt),
        so the mean over θ1 of Σ_k g(ξ_kj) is (1/p_bt) ∫ g(ξ) dξ over ξ_A … ξ_E:

            S̄_p,j = (w_j / p_bt) ∫ k_len(ξ) ξ^p 1[Δ_j(ξ) > 0] dξ,
            Δ_j(ξ) = a_j·q + ξ b_j·q − δe_j(ξ)  (tip relief and lead),

        w_j = Δη_j / cos β_b. k_len is linear on each table interval, so a
        two-point Gauss rule on each interval (split at the tip-relief starts,
        the bands of a banded law and the roots of Δ_j) integrates it exactly
        where Δ_j changes sign at most once per interval (1/1024 of the path).
        ``q`` None counts every zone point (the unloaded :meth:`stiffness_curve`).
        The run-out separation, which changes once per revolution, enters Δ_j at
        its value at ``theta1``, the pinion angle of ``q`` (a static state).
        Pitch errors, which differ from tooth to tooth, are left out of Δ_j.
        """
        grid = np.linspace(self.xi_A, self.xi_E, len(self.k_table))
        c1, l1, c2, l2, ex = self.relief
        cuts = [x for x, c, l in ((self.xi_E - l1, c1, l1), (self.xi_A + l2, c2, l2))
                if c > 0 and l > 0 and self.xi_A < x < self.xi_E]
        cuts += [x for x in self.k_bands[:2] if self.xi_A < x < self.xi_E]
        nodes = np.unique(np.concatenate([grid, cuts]))
        # without q every slice integrates over the same intervals: one row, scaled
        # by each slice's weight below
        rows = 1 if q is None else self.n_slices
        lo = np.broadcast_to(nodes[:-1], (rows, len(nodes) - 1))
        hi = np.broadcast_to(nodes[1:], lo.shape)
        if q is not None:
            lo, hi = self._active_parts(np.asarray(q, float), lo, hi,
                                        float(self.runout_separation(theta1)))
        x, w = np.polynomial.legendre.leggauss(2)
        half = 0.5 * (hi - lo)
        xi = (0.5 * (hi + lo))[..., None] + half[..., None] * x           # (n_s, parts, 2)
        kw = self.k_len(xi) * (half[..., None] * w)
        S = np.stack([(kw * xi ** p).sum(axis=(1, 2)) for p in range(3)])
        return S * (self.weight / self.base_pitch)

    def _active_parts(self, q, lo, hi, offset=0.0):
        """Per slice, the parts of each interval [lo, hi] where Δ_j(ξ) > 0: an
        interval whose ends differ in sign is cut at its root (bisection to
        rounding; Δ_j is a polynomial of degree ≤ 2 between the cuts)."""
        c1, l1, c2, l2, ex = self.relief
        a, b = self.A @ q, self.B @ q

        def delta(xi):
            return (a[:, None] + xi * b[:, None] - self.lead[:, None] - offset
                    - tip_relief(xi, self.xi_A, self.xi_E, c1, l1, c2, l2, ex))
        d0, d1 = delta(lo), delta(hi)
        r0, r1 = lo.copy(), hi.copy()
        cross = (d0 > 0) != (d1 > 0)
        for _ in range(60):
            mid = 0.5 * (r0 + r1)
            left = (delta(mid) > 0) == (d0 > 0)
            r0, r1 = np.where(cross & left, mid, r0), np.where(cross & ~left, mid, r1)
        root = 0.5 * (r0 + r1)
        new_lo = np.where(cross & (d1 > 0), root, lo)
        new_hi = np.where(cross & (d0 > 0), root, hi)
        keep = (d0 > 0) | (d1 > 0)
        return np.where(keep, new_lo, lo), np.where(keep, new_hi, lo)

    def mean_tangent(self, q, theta1: float = 0.0) -> np.ndarray:
        """K̄_M (n_m, n_m): the mesh tangent K_M = Σ_active k V Vᵀ averaged over one
        mesh period at the fixed displacement ``q`` (mesh DOFs) of the static state
        at ``theta1``, from the exact mean slice sums (:meth:`mean_slice_sums`):
        K̄_M = Σ_j [S̄0_j A_jA_jᵀ + S̄1_j (A_jB_jᵀ + B_jA_jᵀ) + S̄2_j B_jB_jᵀ]."""
        S0, S1, S2 = self.mean_slice_sums(q, theta1)
        ab = self.A.T @ (S1[:, None] * self.B)
        return self.A.T @ (S0[:, None] * self.A) + ab + ab.T + self.B.T @ (S2[:, None] * self.B)

    # ----- evaluation
    def evaluate(self, q, theta1, backend: str = "numpy", x_R=None,
                 need_K: bool = True, workspace=None) -> MeshState:
        """Approaches, contact forces, F_mesh, Σ f V and K_M at displacement q, angle θ1.

        q: (n_m,) mesh-DOF vector, (n_dof,) global vector (taken at ``dofs``),
        or a batch (B, n_m) with θ1 (B,). x_R: optional rigid-body displacement
        (same forms), added to q: δe_R = −Vᵀ X_R (mounting errors). Returns a
        :class:`MeshState` (batch dimension dropped for a single q and θ1).
        ``workspace``: the caller's work buffers of the backend for repeated
        evaluations (:func:`mesh_workspaces`); None: fresh ones for this call.
        """
        q2, theta, single = self._batch(q, theta1)
        if x_R is not None:
            xr, _, _ = self._batch(x_R, theta[:1] if single else theta)
            q2 = q2 + xr
        state = _backend(backend)(self, q2, theta, need_K, workspace=workspace)
        return state.squeeze() if single else state

    def _batch(self, q, theta1):
        q = np.asarray(q, dtype=float)
        theta = np.atleast_1d(np.asarray(theta1, dtype=float))
        single = q.ndim == 1 and np.ndim(theta1) == 0
        if q.ndim == 1:
            q = q[None, :]
        if q.shape[-1] != self.n_dofs:
            if q.shape[-1] > self.dofs.max():
                q = q[:, self.dofs]
            else:
                raise ValueError(f"q has {q.shape[-1]} columns: expected {self.n_dofs} mesh DOFs "
                                 f"or a global vector with more than {self.dofs.max()} entries")
        if len(q) == 1 and len(theta) > 1:
            q = np.repeat(q, len(theta), axis=0)
        if len(theta) == 1 and len(q) > 1:
            theta = np.repeat(theta, len(q))
        if len(q) != len(theta):
            raise ValueError(f"batch sizes differ: {len(q)} rows of q, {len(theta)} angles")
        return np.ascontiguousarray(q), np.ascontiguousarray(theta), single

    def pattern_coordinates(self, theta1):
        """(ξ, η) of every point (…, n_k, n_s) for contact-pattern plots (m)."""
        xi = self.xi(theta1)
        return xi, np.broadcast_to(self.eta, xi.shape)


def _tangent_basis(A, B, rtol: float = TANGENT_RTOL) -> tuple:
    """(Q, A Q, B Q) of :meth:`GearMesh.tangent_basis`, read-only: Q from the right
    singular vectors of [A; B] whose singular values exceed ``rtol`` times the largest."""
    _, sv, vt = np.linalg.svd(np.vstack([A, B]), full_matrices=False)
    Q = vt[sv > rtol * sv[0]].T
    return tuple(_frozen(x) for x in (Q, A @ Q, B @ Q))


def _slice_products(At, Bt, spur: bool) -> np.ndarray:
    """The per-slice outer products of :meth:`GearMesh._slice_products` from
    Ã = A Q, B̃ = B Q (C-contiguous)."""
    aa = np.einsum("ji,jk->jik", At, At).reshape(len(At), -1)
    if spur:
        return np.ascontiguousarray(aa)
    ab = np.einsum("ji,jk->jik", At, Bt)
    ab = (ab + np.swapaxes(ab, 1, 2)).reshape(len(At), -1)
    bb = np.einsum("ji,jk->jik", Bt, Bt).reshape(len(At), -1)
    return np.ascontiguousarray(np.vstack([aa, ab, bb]))


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a``, made read-only (derived data of an immutable mesh)."""
    a.setflags(write=False)
    return a


def mesh_workspaces(mesh: GearMesh, backend: str):
    """Work buffers for repeated :meth:`GearMesh.evaluate` calls of ``mesh`` on
    ``backend``, owned by the caller (a solver keeps them for its iterations and
    passes them as ``workspace=``): the kernel's
    :class:`tgear.kernels.mesh.MeshWorkspaces`; None for the NumPy twin, which
    needs none."""
    if backend == "taichi":
        from tgear.kernels.mesh import MeshWorkspaces
        return MeshWorkspaces(mesh)
    _backend(backend)          # the name is checked
    return None


def _backend(name: str):
    if name == "numpy":
        from tgear.reference.mesh import mesh_contact
    elif name == "taichi":
        from tgear.kernels.mesh import mesh_contact
    else:
        raise ValueError(f"backend {name!r}: allowed {', '.join(map(repr, BACKENDS))}")
    return mesh_contact


# --------------------------------------------------------------------------- bodies
class _ShaftBody:
    """A gear body carried by a Timoshenko shaft (mesh coordinate η = z − body_center)."""

    def __init__(self, shaft, offset: int, center: float):
        self.shaft, self.offset, self.center = shaft, offset, center
        self.axis = np.array([shaft.axis[0], shaft.axis[1], 0.0])

    def element(self, eta):
        e, zeta = self.shaft.locate(np.asarray(eta) + self.center)
        return e, zeta

    def span(self, e):
        return self.shaft.z[e] - self.center, self.shaft.z[e + 1] - self.center

    def P(self, e, eta):
        lo, hi = self.span(e)
        return self.shaft.elements[e].P((np.asarray(eta) - lo) / (hi - lo))

    def element_dofs(self, e):
        return self.offset + 6 * e + np.arange(12)


class _RigidBody:
    """A rigid gear body with 6 DOFs at the mesh centre (u, θ), u(η) = u0 + θ × η ẑ."""

    def __init__(self, offset: int, axis):
        self.offset, self.axis = offset, np.array([axis[0], axis[1], 0.0])

    def element(self, eta):
        eta = np.atleast_1d(eta)
        return np.zeros(len(eta), dtype=int), eta

    def span(self, e):
        return -np.inf, np.inf

    def P(self, e, eta):
        eta = np.asarray(eta, dtype=float)
        P = np.broadcast_to(np.eye(6), eta.shape + (6, 6)).copy()
        P[..., 0, 4] = eta      # u_x = u0x + η θ_y
        P[..., 1, 3] = -eta     # u_y = u0y − η θ_x
        return P

    def element_dofs(self, e):
        return self.offset + np.arange(6)


# --------------------------------------------------------------------------- build
def half_meshes(config, pair: GearPair) -> tuple[HalfMesh, ...]:
    """The helical half-meshes: one for ``single``, two of opposite hand for ``double_helical``.

    Double helical: the face widths in ``[gear]`` are the total toothed widths
    of both halves; each half has b_h = min(b1, b2)/2, centred at
    ±(gap + b_h)/2; the half at η < 0 has the configured hand, the other the
    opposite one.
    """
    g = config.gear
    h = 1.0 if g.helix_hand == "right" else -1.0
    b = min(g.face_width_pinion, g.face_width_gear)
    if g.arrangement == "double_helical":
        bh, gap = b / 2.0, g.double_helical_gap
        c = 0.5 * (gap + bh)
        return HalfMesh(-c, bh, h), HalfMesh(c, bh, -h)
    return (HalfMesh(0.0, b, h),)


def build_mesh(config, pair: GearPair | None = None, shafts: dict | None = None,
               offsets: dict | None = None, *, n_slices: int | None = None,
               stiffness_model: str | None = None) -> GearMesh:
    """The mesh of ``config`` on the model's shafts (or on rigid bodies).

    shafts/offsets: ``Model.shafts`` and ``Model.offsets``; None gives two
    rigid bodies with 6 DOFs each at the mesh centre (mesh DOFs 0–5 pinion,
    6–11 gear: u_x, u_y, u_z, θ_x, θ_y, θ_z). ``n_slices`` (per half) and
    ``stiffness_model`` override the config.
    """
    pair = pair or GearPair.from_config(config.gear)
    m = config.mesh
    ns = int(n_slices or m.n_slices)
    model = stiffness_model or m.stiffness_model
    halves = half_meshes(config, pair)
    bodies = _bodies(config, pair, shafts, offsets)
    sl = _slices(halves, ns, pair, m)
    lines = _lines(sl["shift"], pair)
    elems = [b.element(sl["eta"]) for b in bodies]
    dofs = np.unique(np.concatenate([bodies[i].element_dofs(e) for i in range(2)
                                     for e in np.unique(elems[i][0])]))
    vecs = [_body_vectors(pair, bodies, h) for h in sl["hand"]]
    A, B = _structure_vectors(bodies, elems, sl["eta"], vecs, dofs)
    groups = _groups(bodies, elems, sl, halves, vecs, dofs)
    e1, e2 = pitch_error_arrays(pair.z1, pair.z2, m.pitch_error_pinion, m.pitch_error_gear,
                                m.random_pitch_error, m.random_seed)
    table = _k_table(config, pair, model)
    bands = _k_bands(config, pair, model)
    relief = (m.tip_relief_pinion, m.tip_relief_length_pinion, m.tip_relief_gear,
              m.tip_relief_length_gear, SHAPE_EXPONENT[m.tip_relief_shape])
    rot = _pinion_rotation(bodies, dofs)
    g = config.gear
    runout = runout_coefficients(pair, g.runout_pinion, g.runout_phase_pinion, g.runout_gear,
                                 g.runout_phase_gear)
    return GearMesh(pair, halves, sl["eta"], sl["hand"], sl["half"], sl["width"], sl["weight"],
                    sl["shift"], sl["lead"], lines, A, B, dofs, table, relief, e1, e2, groups,
                    model, rot, runout=runout, k_bands=bands)


def runout_coefficients(pair: GearPair, e1: float, phase1_deg: float, e2: float,
                        phase2_deg: float) -> tuple:
    """(a1c, a1s, a2c, a2s) of the run-out separation δe_r(θ1) = a1c cos θ1 +
    a1s sin θ1 + a2c cos θ2 + a2s sin θ2 (m), θ2 = θ1 Z1/Z2.

    A geometric eccentricity moves a body's teeth by ε_m relative to its axis,
    as a rigid translation of the flanks; the normal approach changes by n·ε1
    for the pinion and −n·ε2 for the gear (V1 = [n; …], V2 = −[n; …]), so
    δe_r = −n·ε1 + n·ε2 with n·ε = cos β_b (d·ε), the same on every point of the
    contact lines (Velex & Maatar, "A mathematical model for analyzing the
    influence of shape deviations and mounting errors on gear dynamic
    behaviour", J. Sound Vib. 191 (1996) 629–660, the eccentricity term of the
    initial separations). The pinion turns +θ1 about +z: ε1 = e1 (cos(θ1 + φ1),
    sin(θ1 + φ1)); the gear turns −θ2: ε2 = e2 (cos(φ2 − θ2), sin(φ2 − θ2)).
    The transmission error R_b1 θ1 + R_b2 θ2 of a quasi-static mesh therefore
    carries a once-per-revolution component of amplitude e (δ = TE cos β_b).
    """
    d = pair.line_of_action
    cb = math.cos(pair.base_helix_angle)
    p1, p2 = math.radians(phase1_deg), math.radians(phase2_deg)
    return (-e1 * cb * (d[0] * math.cos(p1) + d[1] * math.sin(p1)),
            -e1 * cb * (-d[0] * math.sin(p1) + d[1] * math.cos(p1)),
            e2 * cb * (d[0] * math.cos(p2) + d[1] * math.sin(p2)),
            e2 * cb * (d[0] * math.sin(p2) - d[1] * math.cos(p2)))


def _k_table(config, pair, model: str) -> np.ndarray:
    """k_len on N_TABLE points from ξ_A to ξ_E for the chosen law (tgear.elements.tooth_stiffness).

    ``weber``'s contact law is taken at the nominal single-pair load per unit face
    width F_bt/b = C_m/(R_b1 b) (transverse, the configured input torque); ``iso``
    gets ISO's F_t/b = C_m/(r_1 b) (reference circle) for its low-load factor.
    """
    m = config.mesh
    r1 = _bore_radius(config, pair, "pinion", m.rim_bore_diameter_pinion)
    r2 = _bore_radius(config, pair, "gear", m.rim_bore_diameter_gear)
    torque = config.operating.input_torque
    load = (iso_line_load(torque, pair) if model == "iso"
            else torque / (pair.base_radius1 * pair.face_width))
    return k_len_table(pair, model, CM=m.iso_CM, CR=m.iso_CR, CB=m.iso_CB,
                       E=config.material.youngs_modulus, nu=config.material.poisson_ratio,
                       bore_radius1=r1, bore_radius2=r2, plane_strain=m.tooth_plane_strain,
                       line_load=load, n=N_TABLE)


def _k_bands(config, pair, model: str) -> tuple:
    """(ξ_1, ξ_2, k_double, k_single) of the ``iso`` square wave, () for the other
    laws or where ε_α leaves (1, 2) (one constant band, in the table)."""
    if model != "iso":
        return ()
    m = config.mesh
    load = iso_line_load(config.operating.input_torque, pair)
    breaks, values = iso_bands(pair, m.iso_CM, m.iso_CR, m.iso_CB, load if load > 0 else None)
    if len(values) != 3:
        return ()
    return (float(breaks[1]), float(breaks[2]), float(values[0]), float(values[1]))


def _pinion_rotation(bodies, dofs) -> np.ndarray:
    """Mesh-DOF vector of a unit rigid rotation of the pinion about its axis: θ_z = 1."""
    first, end = bodies[0].offset, bodies[1].offset
    rel = dofs - first
    return ((dofs < end) & (rel % 6 == 5)).astype(float)


def _bodies(config, pair, shafts, offsets):
    if shafts is None:
        return (_RigidBody(0, (0.0, 0.0)), _RigidBody(6, (pair.center_distance, 0.0)))
    names = ("pinion_shaft", "gear_shaft")
    return tuple(_ShaftBody(shafts[n], offsets[n], config.shaft(n).body_center) for n in names)


def _bore_radius(config, pair, side: str, given) -> float:
    """r_int of the Sainsot foundation: the given rim bore, else the radius of the
    gear body's section in the shaft model (m).

    The Timoshenko body elements already carry the body inside that radius (its
    bending and torsion); the annulus from there to the root circle is what the
    Sainsot term adds, so r_int = body section radius counts every part of the
    body once. The section defaults to the root circle (h_f = 1, clipped to 1.4:
    Sainsot's local foundation only). With the bores of the shafts instead, the
    wheel disc's torsion would be counted twice (docs/mesh.md: 9.2 instead of
    12.9 N/(mm·µm) for the paper's gear).
    """
    if given is not None:
        return given / 2.0
    body = config.shaft(side).body_outer_diameter
    if body is None:
        return pair.root_radius1 if side == "pinion" else pair.root_radius2
    return body / 2.0


def _slices(halves, ns, pair, m) -> dict:
    tan_b = math.tan(pair.base_helix_angle)
    eta, hand, half, width = [], [], [], []
    for i, hm in enumerate(halves):
        d = hm.width / ns
        eta.append(hm.center - hm.width / 2 + d * (np.arange(ns) + 0.5))
        hand.append(np.full(ns, hm.hand))
        half.append(np.full(ns, i))
        width.append(np.full(ns, d))
    eta, hand, half, width = (np.concatenate(a) for a in (eta, hand, half, width))
    centers = np.array([hm.center for hm in halves])[half]
    widths = np.array([hm.width for hm in halves])[half]
    lead = lead_modification(eta - centers, widths, m.crowning, m.helix_slope_deviation)
    return {"eta": eta, "hand": hand, "half": half.astype(int), "width": width,
            "weight": width / math.cos(pair.base_helix_angle),
            "shift": hand * eta * tan_b, "lead": lead}


def _lines(shift, pair) -> np.ndarray:
    """Lines k that can reach the zone: floor(min shift/p) ≤ k ≤ floor(ε_α + max shift/p)."""
    p = pair.base_pitch
    lo = math.floor(shift.min() / p)
    hi = math.floor(pair.contact_ratio_profile + shift.max() / p + 1e-9)
    return np.arange(lo, hi + 1)


def _body_vectors(pair, bodies, hand):
    """(c1, c2, e): V1 = c1 + ξ e on the pinion section, V2 = −(c2 + ξ e) on the gear's (6,)."""
    d = pair.line_of_action
    bb = pair.base_helix_angle
    n = math.cos(bb) * d + hand * math.sin(bb) * np.array([0.0, 0.0, 1.0])
    t1 = pair.T1(bodies[0].axis)
    c1 = np.concatenate([n, np.cross(t1 - bodies[0].axis, n)])
    c2 = np.concatenate([n, np.cross(t1 - bodies[1].axis, n)])
    e = np.concatenate([np.zeros(3), np.cross(d, n)])
    return c1, c2, e


def _structure_vectors(bodies, elems, eta, vecs, dofs):
    """A_j, B_j (n_s, n_m) by direct interpolation at every slice centre."""
    ns = len(eta)
    A, B = np.zeros((ns, len(dofs))), np.zeros((ns, len(dofs)))
    for j in range(ns):
        c1, c2, e = vecs[j]
        for i, (cm, sign) in enumerate(((c1, 1.0), (c2, -1.0))):
            el = elems[i][0][j]
            P = bodies[i].P(el, eta[j])
            cols = np.searchsorted(dofs, bodies[i].element_dofs(el))
            A[j, cols] += sign * P.T @ cm
            B[j, cols] += sign * P.T @ e
    return A, B


def _groups(bodies, elems, sl, halves, vecs, dofs) -> dict:
    """Slices sharing (half, pinion element, gear element), with A, B as cubics in t.

    For slice j of group g, t_j = (η_j − c_g)/w_g ∈ [−1, 1] and A_j = Σ_p t^p α_gp,
    B_j = Σ_p t^p β_gp on the 24 local DOFs ``local`` (pinion element DOFs then
    the gear's; a rigid body repeats its 6). Exact: the shape functions are
    cubic in η within an element. Coefficients from interpolation at 4
    Chebyshev points.
    """
    key = np.stack([sl["half"], elems[0][0], elems[1][0]], axis=1)
    starts = np.flatnonzero(np.r_[True, np.any(key[1:] != key[:-1], axis=1)])
    ends = np.r_[starts[1:], len(key)]
    cheb = np.cos(np.pi * (np.arange(4) + 0.5) / 4)
    vander_inv = np.linalg.inv(np.vander(cheb, 4, increasing=True))
    t = np.zeros(len(key))
    out = {"start": starts, "end": ends, "center": [], "halfwidth": [], "local": [], "coef": []}
    for s, e in zip(starts, ends):
        hm = halves[key[s, 0]]
        lo = max(hm.center - hm.width / 2, *(bodies[i].span(key[s, 1 + i])[0] for i in range(2)))
        hi = min(hm.center + hm.width / 2, *(bodies[i].span(key[s, 1 + i])[1] for i in range(2)))
        c, w = 0.5 * (lo + hi), 0.5 * (hi - lo)
        t[s:e] = (sl["eta"][s:e] - c) / w
        local, coef = _group_coefficients(bodies, key[s, 1:], c + w * cheb, vecs[s], dofs)
        out["center"].append(c)
        out["halfwidth"].append(w)
        out["local"].append(local)
        out["coef"].append(_poly_fit(vander_inv, coef))
    out["t"] = t
    for k in ("center", "halfwidth"):
        out[k] = np.array(out[k])
    out["local"] = np.array(out["local"], dtype=np.int64)
    out["coef"] = np.array(out["coef"])
    return out


def _poly_fit(vander_inv, values):
    """Power-basis coefficients (8, 24): rows α_0..α_3, β_0..β_3 from values at 4 nodes."""
    a = vander_inv @ values[:, 0, :]
    b = vander_inv @ values[:, 1, :]
    return np.vstack([a, b])


def _group_coefficients(bodies, el, eta_nodes, vec, dofs):
    """Local DOFs (24,) and A, B at the nodes (4, 2, 24) of one group."""
    c1, c2, e = vec
    local, vals = [], np.zeros((len(eta_nodes), 2, 24))
    col = 0
    for i, (cm, sign) in enumerate(((c1, 1.0), (c2, -1.0))):
        edofs = bodies[i].element_dofs(el[i])
        P = bodies[i].P(el[i], eta_nodes)          # (4, 6, m)
        m = P.shape[-1]
        vals[:, 0, col:col + m] = sign * np.einsum("nsi,s->ni", P, cm)
        vals[:, 1, col:col + m] = sign * np.einsum("nsi,s->ni", P, e)
        idx = np.searchsorted(dofs, edofs)
        local.extend(idx)
        col += m
    local = local + [local[-1]] * (24 - len(local))  # rigid bodies: pad (zero coefficients)
    return np.array(local), vals


# --------------------------------------------------------------------------- contact
@dataclass(frozen=True)
class ContactSolution:
    """Result of :func:`solve_contact`: q (B, n_m), reduced y (B, r), the state there,
    iterations used, converged (B,) flags."""

    q: np.ndarray
    y: np.ndarray
    state: MeshState
    iterations: int
    converged: np.ndarray


def solve_contact(mesh: GearMesh, theta1, stiffness, load, y0=None, *, basis=None,
                  x_R=None, backend: str = "numpy", max_iter: int = 50,
                  workspace=None) -> ContactSolution:
    """Unilateral normal contact for a given load (docs/architecture.md §4), batched over θ1.

    Solves Bᵀ(K q + Σ f V − load) = 0 for q = basis y (basis (n_m, r), default
    the identity), K the structure stiffness on the mesh DOFs ((n_m, n_m) or
    (B, n_m, n_m), e.g. a condensed model), load (n_m,) or (B, n_m). Active-set
    iteration: from the current set, solve the linear problem
    Bᵀ(K + K_M)B y = Bᵀ(load + F_M), F_M = K_M q − Σ f V; points with Δ ≤ 0
    leave, points with Δ > 0 enter; repeat until the set is stable (then the
    piecewise-linear equations hold exactly). A set seen two iterations ago
    (a cycle) triggers a half step. y0: the start (B, r) (default 0).
    ``workspace``: the backend's work buffers (:func:`mesh_workspaces`; None:
    made here for the iterations).
    """
    theta = np.atleast_1d(np.asarray(theta1, dtype=float))
    nb = len(theta)
    T = np.eye(mesh.n_dofs) if basis is None else np.asarray(basis, dtype=float)
    if T.ndim == 1:
        T = T[:, None]
    K = np.broadcast_to(np.asarray(stiffness, dtype=float), (nb, mesh.n_dofs, mesh.n_dofs))
    f = np.broadcast_to(np.asarray(load, dtype=float), (nb, mesh.n_dofs))
    y = np.zeros((nb, T.shape[1])) if y0 is None else np.array(y0, dtype=float).reshape(nb, -1)
    KT = np.einsum("bij,jr->bir", K, T)
    history = []
    ws = mesh_workspaces(mesh, backend) if workspace is None else workspace
    state = mesh.evaluate(y @ T.T, theta, backend, x_R=x_R, workspace=ws)
    for it in range(1, max_iter + 1):
        J = np.einsum("ir,bij,js->brs", T, K + state.K, T)
        r = np.einsum("ir,bi->br", T, np.einsum("bir,br->bi", KT, y) + state.gen_force - f)
        step = np.linalg.solve(J, r[..., None])[..., 0]
        active = state.active
        cycle = np.zeros(nb, dtype=bool)
        if len(history) >= 2:
            cycle = (np.all(history[-2] == active, axis=(1, 2))
                     & ~np.all(history[-1] == active, axis=(1, 2)))
            step[cycle] *= 0.5
        history.append(active)
        y = y - step
        state = mesh.evaluate(y @ T.T, theta, backend, x_R=x_R, workspace=ws)
        done = np.all(state.active == active, axis=(1, 2)) & ~cycle   # full step, same set
        if np.all(done):
            return ContactSolution(y @ T.T, y, state, it, done)
    return ContactSolution(y @ T.T, y, state, max_iter, done)


@dataclass(frozen=True)
class QuasiStaticTE:
    """Quasi-static loaded transmission error of rigid gear bodies over pinion angles.

    theta1 (n,) rad; te (n,): transmission error along the transverse line of
    action R_b1 θ1,el (m; θ1,el the pinion rotation about +z beyond its rigid
    kinematic position, the gear held: positive = the teeth approach);
    approach (n,) = te cos β_b (normal approach, m);
    total_force (n,) normal mesh force (N); stiffness (n,) tangent mesh
    stiffness Σ_active k (N/m); pairs (n,) tooth pairs carrying load;
    load_per_length (n, n_k, n_s) (N/m); force (n, n_k, n_s) (N); xi (n, n_k,
    n_s) and eta (n_s,) positions (m); iterations of the contact algorithm.
    """

    theta1: np.ndarray
    te: np.ndarray
    approach: np.ndarray
    total_force: np.ndarray
    stiffness: np.ndarray
    pairs: np.ndarray
    load_per_length: np.ndarray
    force: np.ndarray
    xi: np.ndarray
    eta: np.ndarray
    iterations: int

    @property
    def peak_to_peak(self) -> float:
        """Peak-to-peak TE (m)."""
        return float(np.ptp(self.te))


def quasi_static_te(model_or_mesh, torque: float, theta1, backend: str = "numpy",
                    max_iter: int = 60) -> QuasiStaticTE:
    """Loaded TE and mesh force of rigid gear bodies (on rigid shafts) under a pinion torque.

    Only the rigid rotation of the pinion body relative to the gear is free:
    q = y e (e: θ_z = 1 at the pinion body nodes), solved by the active-set
    contact algorithm (:func:`solve_contact`) for the torque, for all θ1 at
    once. ``model_or_mesh``: a :class:`GearMesh` or a model with ``mesh`` (or
    with config, gear_pair, shafts, offsets to build one).
    """
    mesh = _mesh_of(model_or_mesh)
    theta = np.atleast_1d(np.asarray(theta1, dtype=float))
    e = mesh.pinion_rotation
    arm = mesh.base_radius1 * math.cos(mesh.base_helix_angle)
    load = np.zeros(mesh.n_dofs)
    load[np.flatnonzero(e)[0]] = torque
    k = mesh.point_stiffness(theta)
    sep = np.where(k > 0, mesh.separation(theta), -np.inf).max(axis=(1, 2))
    force_n = torque / arm
    y0 = (force_n / k.sum(axis=(1, 2)) + np.maximum(sep, 0.0)) / arm
    sol = solve_contact(mesh, theta, np.zeros((mesh.n_dofs, mesh.n_dofs)), load, y0[:, None],
                        basis=e, backend=backend, max_iter=max_iter)
    st = sol.state
    y = sol.y[:, 0]
    return QuasiStaticTE(theta, mesh.base_radius1 * y, arm * y, st.total_force,
                         st.mesh_stiffness, st.active.any(axis=-1).sum(axis=-1),
                         st.force / mesh.weight, st.force, mesh.xi(theta), mesh.eta,
                         sol.iterations)


def _mesh_of(obj) -> GearMesh:
    if isinstance(obj, GearMesh):
        return obj
    mesh = getattr(obj, "mesh", None)
    if isinstance(mesh, GearMesh):
        return mesh
    return build_mesh(obj.config, obj.gear_pair, obj.shafts, obj.offsets)
