"""NumPy/SciPy twin of ``tgear.kernels.finite_bearing``: finite-length journal bearing.

The oracle of the Taichi kernels, written independently of them: the Reynolds
equation is assembled as a SciPy sparse matrix and the cavitation problem is solved
exactly (to round-off) by a primal–dual active-set iteration with a sparse direct
solve per iteration; the Jacobian comes from the FORWARD sensitivity equations on
the final active set (the kernel uses the adjoint), so the two paths share nothing
but the discretisation. Physics, frames and sources: :mod:`tgear.elements.finite_bearing`.

Dimensionless problem (``solve_film``)
--------------------------------------
H = h/C = 1 − X cos θ − Y sin θ (X = x/C, Y = y/C), Z = z/R ∈ [−L/D, L/D],
p = (6 μ R²/C²) Π:

    ∂/∂θ (H³ ∂Π/∂θ) + ∂/∂Z (H³ ∂Π/∂Z) = g(θ) = a sin θ + b cos θ,        (R1)

a = (Ω x − 2 ẏ)/C, b = (−Ω y − 2 ẋ)/C (1/s), i.e. g = G/C with the short bearing's
G = Ω ∂h/∂θ + 2 ∂h/∂t; Π(θ, ±L/D) = 0, periodic in θ. Force on the journal
F = −∫∫ p (cos θ, sin θ) R dθ dz = (6 μ R⁴/C²) f, f = −∫∫ Π (cos θ, sin θ) dθ dZ.

Grid (shared with the kernel): θ_i = i Δθ (i < n_theta, Δθ = 2π/n_theta, periodic),
Z_j = j ΔZ (j < n_z, ΔZ = (L/D)/n_z): only the half Z ≥ 0 is solved (symmetry
Π(Z) = Π(−Z), mirror ghost at j = −1); Π = 0 at j = n_z. Finite volumes (cell
area A_ij = Δθ ΔZ, half of it at j = 0) with H³ at the θ-faces θ_i + Δθ/2 and at
the nodes for Z, so the system matrix M (A × the negative discrete operator) is
symmetric, an M-matrix, and the problem reads M Π + q = 0 with q = A g.
Second order in Δθ and ΔZ; f by the (trapezoidal) cell sums f = −2 Σ A Π n.

Cavitation
----------
* ``"swift_stieber"``: the linear complementarity problem Π ≥ 0, w = M Π + q ≥ 0,
  Π·w = 0 (Swift–Stieber / Reynolds condition: Π = ∂Π/∂n = 0 on the free boundary,
  the obstacle-problem form of Christopherson 1941 and Cryer 1971), solved by the
  primal–dual active-set method (Hintermüller, Ito & Kunisch 2002, SIAM J. Optim.
  13, 865–888; finite termination for M-matrices).
* ``"gumbel"``: the linear problem on the whole film, then Π ← max(Π, 0)
  (half-Sommerfeld), as the short bearing does.
* ``"jfo"``: mass-conserving (Jakobsson–Floberg–Olsson) cavitation in the
  complementarity form of Giacopini et al. (2010): Π ≥ 0 and the void height
  r = (1 − ϑ)H ≥ 0, Π r = 0, M Π − T r + q = 0 (:func:`solve_film_jfo`,
  :func:`jfo_transport`; the fill quasi-static in the frame of the line of centres),
  solved by an active-set iteration on the partition, Jacobian by complex step;
  needs ``film_start="max_film"`` (the flooded supply line).
* ``film_start="max_film"``: also Π = 0 on the axial line of maximum film thickness
  (the grid line nearest θ_m + π): Raimondi & Boyd's (1958) full-bearing condition,
  the film starting where the oil is supplied. Default ``"free"``: no supply line.
* ``fixed``: an optional (n_theta, n_z) bool mask of nodes held at Π = 0 in the
  housing frame — axial grooves at ambient supply pressure (:func:`groove_mask`;
  Lund & Thomsen 1978's two-axial-groove bearing: two 20° grooves at ±90° from the
  load). Those nodes leave the system like the supply line (Dirichlet); with
  ``fixed=None`` (or all False) the plain 360° film is unchanged. Not with ``"jfo"``.

Arrays of :func:`force_many` (as the kernel)
--------------------------------------------
params (nb, 4) [R, L, C, μ]; states (nb, m, 5) [x, y, ẋ, ẏ, Ω]; out (nb, m, 11)
[F_x, F_y, ∂F/∂(x, y, ẋ, ẏ) row-major, status]; pressure (nb, m, n_theta, n_z) the
dimensionless Π of the half film (read as the initial active set, written back);
fixed (n_theta, n_z) bool or None, the Dirichlet (groove) nodes, shared by all rows.
status 0 ok, 1 ε ≥ 1, 2 non-finite input; such rows hold zeros.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["CAVITATION", "FILM_START", "FilmSolution", "Grid", "grid", "film_matrix",
           "database_packed", "long_bearing_half_sommerfeld", "long_bearing_reynolds",
           "solve_film", "force_many", "dimensional", "max_film_index", "solve_film_jfo",
           "JfoSolution", "jfo_split", "jfo_transport", "jfo_fluxes", "groove_mask"]

CAVITATION = ("swift_stieber", "gumbel", "jfo")
FILM_START = ("free", "max_film")
#: nodes with Π ≤ POSITIVE·max Π count as cavitated in the Jacobian (the kink of
#: max(Π, 0) at Π = 0: symmetric states put nodes exactly on it).
POSITIVE = 1e-10


@dataclass(frozen=True)
class Grid:
    """The (θ, Z) grid of the half film: nodes, faces, steps and cell areas."""

    n_theta: int
    n_z: int
    ld: float
    theta: np.ndarray     # (n_theta,) node angles
    theta_f: np.ndarray   # (n_theta,) face angles θ_i + Δθ/2
    dtheta: float
    dz: float
    area: np.ndarray      # (n_theta, n_z) cell areas (half at j = 0)


@lru_cache(maxsize=32)
def grid(n_theta, n_z, ld):
    """The grid of ``n_theta`` × ``n_z`` nodes for L/D = ``ld`` (cached)."""
    n_theta, n_z, ld = int(n_theta), int(n_z), float(ld)
    if n_theta < 8 or n_z < 2 or not ld > 0:
        raise ValueError(f"need n_theta >= 8, n_z >= 2, L/D > 0; got {n_theta}, {n_z}, {ld}")
    dth = 2 * np.pi / n_theta
    dz = ld / n_z
    th = dth * np.arange(n_theta)
    area = np.full((n_theta, n_z), dth * dz)
    area[:, 0] *= 0.5
    for a in (th, area):
        a.setflags(write=False)
    return Grid(n_theta, n_z, ld, th, th + dth / 2, dth, dz, area)


def _operator(g, cf, cn):
    """Sparse A × (−discrete operator) with face coefficients cf (θ) and node cn (Z).

    cf[i] multiplies (Π_i − Π_{i+1}) between nodes i and i+1 (scaled by 1/Δθ²),
    cn[i] the Z differences on θ-line i (scaled by 1/ΔZ²). Returns CSR (N, N),
    N = n_theta n_z, node (i, j) at row i n_z + j.
    """
    nt, nz = g.n_theta, g.n_z
    idx = np.arange(nt * nz).reshape(nt, nz)
    A = g.area
    et = (cf / g.dtheta**2)[:, None] * np.ones(nz)          # face i+1/2 coefficient
    ez = (cn / g.dz**2)[:, None] * np.ones(nz)
    rows, cols, vals = [], [], []
    # θ couplings, both directions (row (i, j) with its east and west neighbours)
    east = np.roll(idx, -1, axis=0)
    west = np.roll(idx, 1, axis=0)
    et_w = np.roll(et, 1, axis=0)                             # face i−1/2
    rows += [idx.ravel(), idx.ravel()]
    cols += [east.ravel(), west.ravel()]
    vals += [(-A * et).ravel(), (-A * et_w).ravel()]
    # Z couplings: j → j+1 (absent at j = n_z − 1: Dirichlet), doubled at j = 0 (mirror)
    up = np.where(np.arange(nz) == 0, 2.0, 1.0)[None, :] * ez
    rows.append(idx[:, :-1].ravel())
    cols.append(idx[:, 1:].ravel())
    vals.append((-A * up)[:, :-1].ravel())
    rows.append(idx[:, 1:].ravel())
    cols.append(idx[:, :-1].ravel())
    vals.append((-A * ez)[:, 1:].ravel())
    diag = A * (et + et_w + 2 * ez)
    rows.append(idx.ravel())
    cols.append(idx.ravel())
    vals.append(diag.ravel())
    N = nt * nz
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(N, N))


def film_matrix(X, Y, g):
    """M(X, Y): the symmetric FV matrix of (R1) (CSR, N × N) on grid ``g``."""
    hf = 1 - X * np.cos(g.theta_f) - Y * np.sin(g.theta_f)
    hn = 1 - X * np.cos(g.theta) - Y * np.sin(g.theta)
    return _operator(g, hf**3, hn**3)


def film_matrix_derivatives(X, Y, g):
    """∂M/∂X and ∂M/∂Y (CSR), from ∂H³/∂X = −3H² cos θ, ∂H³/∂Y = −3H² sin θ."""
    hf = 1 - X * np.cos(g.theta_f) - Y * np.sin(g.theta_f)
    hn = 1 - X * np.cos(g.theta) - Y * np.sin(g.theta)
    dX = _operator(g, -3 * hf**2 * np.cos(g.theta_f), -3 * hn**2 * np.cos(g.theta))
    dY = _operator(g, -3 * hf**2 * np.sin(g.theta_f), -3 * hn**2 * np.sin(g.theta))
    return dX, dY


def groove_mask(grooves, n_theta, n_z):
    """(n_theta, n_z) bool: the nodes of the axial grooves ``grooves`` (Π = 0 there).

    ``grooves``: pairs (centre, width) in degrees, θ from +x towards +y (the
    housing frame of the module docstring); a groove spans the full length and
    holds the nodes θ_i with |θ_i − centre| ≤ width/2 (modulo 360°, to 1e-9 of a
    step); a groove narrower than the grid holds its nearest node. The pad edges
    are on nodes — second order in Δθ — when centre ± width/2 are multiples of
    360°/n_theta (e.g. 20° grooves at 90° and 270° with n_theta a multiple of 36).
    Supply at ambient pressure as in Lund & Thomsen (1978, "A calculation method and
    data for the dynamic coefficients of oil-lubricated journal bearings", ASME,
    pp. 1–28), whose two-axial-groove table tests/test_finite_bearing_lund.py checks.
    """
    n_theta, n_z = int(n_theta), int(n_z)
    dth = 360.0 / n_theta
    th = dth * np.arange(n_theta)
    line = np.zeros(n_theta, bool)
    for centre, width in grooves:
        d = np.abs((th - float(centre) + 180.0) % 360.0 - 180.0)
        inside = d <= 0.5 * float(width) + 1e-9 * dth
        if not inside.any():
            inside[np.argmin(d)] = True
        line |= inside
    return np.repeat(line[:, None], n_z, axis=1)


def max_film_index(X, Y, n_theta):
    """Grid line nearest the maximum film thickness θ_m + π (θ_m = atan2(Y, X))."""
    th = np.arctan2(Y, X) + np.pi if (X != 0.0 or Y != 0.0) else np.pi
    return int(np.floor(th / (2 * np.pi / n_theta) + 0.5)) % n_theta


@dataclass(frozen=True)
class FilmSolution:
    """One dimensionless film: Π (n_theta, n_z), f (2,), ∂f/∂(X, Y, a, b) (2, 4)."""

    pressure: np.ndarray
    f: np.ndarray
    jac: np.ndarray
    active: np.ndarray   # (n_theta, n_z) bool: nodes where the Reynolds equation holds
    iterations: int


def _lcp_active_set(M, q, free, start):
    """Primal–dual active set for Π ≥ 0, MΠ + q ≥ 0, Π(MΠ + q) = 0 on ``free`` nodes.

    ``start``: initial active (pressurised) set. Returns Π, the final set, iterations
    and the LU factor of M on it. Tiny round-off violations (|·| ≤ 1e-13 of the
    scale) are not allowed to flip a node, which rules out cycling on degenerate
    nodes (Π = w = 0).
    """
    act = start & free
    seen = set()
    for it in range(1, 201):
        P = np.zeros(q.size)
        I = np.flatnonzero(act)
        lu = None
        if I.size:
            lu = spla.splu(M[I][:, I].tocsc())
            P[I] = lu.solve(-q[I])
        w = M @ P + q
        sp_, sw = max(np.abs(P).max(), 1e-300), max(np.abs(w).max(), 1e-300)
        new = free & ((act & (P > -1e-13 * sp_)) | (~act & (w < -1e-13 * sw)))
        key = new.tobytes()
        if (new == act).all() or key in seen:
            return np.maximum(P, 0.0), act, it, lu
        seen.add(key)
        act = new
    raise RuntimeError("active-set iteration did not terminate in 200 iterations")


def solve_film(X, Y, a, b, n_theta, n_z, ld, cavitation="swift_stieber", film_start="free",
               active=None, fixed=None):
    """Solve (R1) with cavitation: Π, f = −2 Σ A Π n and ∂f/∂(X, Y, a, b).

    ``active``: optional initial guess of the pressurised set (n_theta, n_z) bool
    (default: the convergent region g < 0). ``fixed``: optional (n_theta, n_z) bool
    mask of nodes held at Π = 0 (grooves, :func:`groove_mask`). With a = b = 0 the
    film carries no
    pressure (f = 0); the Jacobian is then the one-sided derivative along a > 0,
    ∂f/∂(a, b) evaluated at (a, b) = (1, 0) (f is positively homogeneous of degree 1
    in (a, b)) and ∂f/∂(X, Y) = 0 — the convention of the short bearing (ψ = 0).

    Jacobian: forward sensitivities on the final active set I (where Π > 1e-10 max Π
    for Swift–Stieber; everywhere but the supply line for Gümbel):
    M_II ∂Π_I/∂ξ = −(∂M/∂ξ Π + ∂q/∂ξ)_I, ∂f/∂ξ = −2 Σ_K A n ∂Π/∂ξ (K: nodes with
    Π > 1e-10 max Π), the exact derivative of the discrete solution wherever the
    active set is locally constant.
    """
    if cavitation not in CAVITATION:
        raise ValueError(f"cavitation must be one of {CAVITATION}, got {cavitation!r}")
    if film_start not in FILM_START:
        raise ValueError(f"film_start must be one of {FILM_START}, got {film_start!r}")
    fixed = _fixed_mask(fixed, n_theta, n_z)
    if cavitation == "jfo":
        if fixed is not None:
            raise ValueError("cavitation='jfo' has no groove (fixed-node) option")
        return solve_film_jfo(X, Y, a, b, n_theta, n_z, ld, film_start, active)
    g = grid(n_theta, n_z, ld)
    zero_rhs = a == 0.0 and b == 0.0
    if zero_rhs:
        a, b = 1.0, 0.0
    M = film_matrix(X, Y, g)
    gth = a * np.sin(g.theta) + b * np.cos(g.theta)
    q = (g.area * gth[:, None]).ravel()
    free = np.ones((n_theta, n_z), bool)
    if film_start == "max_film":
        free[max_film_index(X, Y, n_theta)] = False
    if fixed is not None:
        free &= ~fixed
    free = free.ravel()
    if cavitation == "swift_stieber":
        start = (np.broadcast_to(gth[:, None] < 0, (n_theta, n_z)) if active is None
                 else np.asarray(active, bool)).ravel()
        P, act, iters, lu = _lcp_active_set(M, q, free, start)
        keep = act & (P > POSITIVE * P.max())
        if not np.array_equal(keep, act):   # tiny pressures: cavitated for the Jacobian
            act = keep
            lu = spla.splu(M[np.flatnonzero(act)][:, np.flatnonzero(act)].tocsc()) \
                if act.any() else None
    else:
        act = free
        I = np.flatnonzero(act)
        lu = spla.splu(M[I][:, I].tocsc())
        P_lin = np.zeros(q.size)
        P_lin[I] = lu.solve(-q[I])
        keep = act & (P_lin > POSITIVE * P_lin.max())
        P = np.maximum(P_lin, 0.0)
        iters = 1
    n2 = -2 * (g.area[..., None] * np.stack([np.cos(g.theta), np.sin(g.theta)], -1)[:, None, :])
    n2 = n2.reshape(-1, 2)                      # ∂f/∂Π per node
    f = n2.T @ P
    jac = np.zeros((2, 4))
    I = np.flatnonzero(act)
    if I.size:
        dMX, dMY = film_matrix_derivatives(X, Y, g)
        Pfull = P if cavitation == "swift_stieber" else P_lin
        rhs = np.stack([-(dMX @ Pfull), -(dMY @ Pfull),
                        -(g.area * np.sin(g.theta)[:, None]).ravel(),
                        -(g.area * np.cos(g.theta)[:, None]).ravel()], axis=1)
        dP = np.zeros((q.size, 4))
        dP[I] = lu.solve(np.ascontiguousarray(rhs[I]))
        jac = n2[keep].T @ dP[keep]
    if zero_rhs:
        f = np.zeros(2)
        jac[:, :2] = 0.0
        P = np.zeros_like(P)
    return FilmSolution(P.reshape(n_theta, n_z), f, jac, act.reshape(n_theta, n_z), iters)


def _fixed_mask(fixed, n_theta, n_z):
    """``fixed`` as an (n_theta, n_z) bool array, or None when it holds no node."""
    if fixed is None:
        return None
    fixed = np.asarray(fixed, bool)
    if fixed.shape != (n_theta, n_z):
        raise ValueError(f"fixed must be ({n_theta}, {n_z}), got {fixed.shape}")
    return fixed if fixed.any() else None


def dimensional(params_row, state, f, jac):
    """F (2,) and J (2, 4) = ∂F/∂(x, y, ẋ, ẏ) from the dimensionless f, ∂f/∂(X, Y, a, b).

    F = K f, K = 6 μ R⁴/C²; X = x/C, a = (Ω x − 2ẏ)/C, b = (−Ω y − 2ẋ)/C, so
    ∂/∂x = (∂_X + Ω ∂_a)/C, ∂/∂y = (∂_Y − Ω ∂_b)/C, ∂/∂ẋ = −2 ∂_b/C, ∂/∂ẏ = −2 ∂_a/C.
    """
    R, L, C, mu = params_row
    om = state[4]
    K = 6 * mu * R**4 / C**2
    fX, fY, fa, fb = jac.T
    J = np.stack([fX + om * fa, fY - om * fb, -2 * fb, -2 * fa], axis=1) * (K / C)
    return K * np.asarray(f), J


def _unpack(params_row, state):
    R, L, C, mu = params_row
    x, y, vx, vy, om = state
    return x / C, y / C, (om * x - 2 * vy) / C, (-om * y - 2 * vx) / C, L / (2 * R)


def force_many(params, states, n_theta, n_z, pressure=None, out=None, tol=1e-12,
               max_sweeps=200000, cavitation="swift_stieber", film_start="free", omega=None,
               fixed=None):
    """Twin of ``tgear.kernels.finite_bearing.force_many`` (same signature).

    params (nb, 4), states (nb, m, 5) -> out (nb, m, 11); ``pressure``
    (nb, m, n_theta, n_z) gives the initial active set (Π > 0) and receives the
    solution; ``fixed`` (n_theta, n_z) bool: nodes held at Π = 0 (grooves).
    ``tol``, ``max_sweeps`` and ``omega`` (the kernel's SOR controls) are accepted
    and ignored: the solve here is direct.
    """
    params = np.asarray(params, dtype=float)
    states = np.asarray(states, dtype=float)
    nb, m = states.shape[:2]
    res = np.zeros((nb, m, 11))
    for bi in range(nb):
        for i in range(m):
            st = states[bi, i]
            if not (np.isfinite(st).all() and np.isfinite(params[bi]).all()):
                res[bi, i, 10] = 2
                continue
            X, Y, a, b, ld = _unpack(params[bi], st)
            if X * X + Y * Y >= 1.0:
                res[bi, i, 10] = 1
                continue
            act = None if pressure is None else pressure[bi, i] > 0
            if act is not None and not act.any():
                act = None
            sol = solve_film(X, Y, a, b, n_theta, n_z, ld, cavitation, film_start, act, fixed)
            F, J = dimensional(params[bi], st, sol.f, sol.jac)
            res[bi, i, :2] = F
            res[bi, i, 2:10] = J.ravel()
            if pressure is not None:
                pressure[bi, i] = sol.pressure
    if out is None:
        return res
    out[...] = res
    return out


# ------------------------------------------------------------------ force database

def _hermite_basis(t, h):
    """Rows [value at 0, value at 1, slope at 0, slope at 1] of the cubic Hermite
    basis on a cell of length h, and their derivatives d/du (u = t h); shape (4, n)."""
    t2, t3 = t * t, t * t * t
    v = np.array([2 * t3 - 3 * t2 + 1, 3 * t2 - 2 * t3, (t3 - 2 * t2 + t) * h, (t3 - t2) * h])
    d = np.array([(6 * t2 - 6 * t) / h, (6 * t - 6 * t2) / h, 3 * t2 - 4 * t + 1, 3 * t2 - 2 * t])
    return v, d


def _table_parts(tables, off):
    ne, na = int(tables[off]), int(tables[off + 1])
    eps_max, fbar0 = tables[off + 2], tables[off + 3:off + 5]
    eps = tables[off + 5:off + 5 + ne]
    data = tables[off + 5 + ne:off + 5 + ne + ne * na * 8].reshape(ne, na, 2, 4)
    return ne, na, eps_max, fbar0, eps, data


def database_packed(work, tables):
    """Twin of ``tgear.kernels.finite_bearing.database_packed``: in place on (nb, m, 21).

    Per row: ε e^{iθ_m} = (x + iy)/C, a + ib = r e^{iψ} = ((Ωx − 2ẏ) + i(−Ωy − 2ẋ))/C,
    α = θ_m + ψ; f = Rot(−α) f̄₀ + ε f̃(ε, α) with f̃ the tensor cubic Hermite
    interpolant G(t, u) = b(t)ᵀ [corner values and slopes] b(u) of the table;
    F = (6 μ R⁴/C²) r Rot(θ_m) f, and J by the chain rule through (ε, θ_m, r, ψ).
    Status 2 for non-finite input, 1 for ε ≥ 1, 3 beyond the table (rows zeroed).
    """
    flat = work.reshape(-1, work.shape[-1])
    res = np.zeros((flat.shape[0], 11))
    for off in np.unique(flat[:, 9]).astype(int):
        rows = np.flatnonzero(flat[:, 9] == off)
        ne, na, eps_max, fbar0, enodes, data = _table_parts(tables, off)
        x, y, vx, vy, om, R, L, C, mu = flat[rows, :9].T
        X, Y = x / C, y / C
        eps = np.hypot(X, Y)
        a, b = (om * x - 2 * vy) / C, (-om * y - 2 * vx) / C
        r = np.hypot(a, b)
        tm = np.where(eps > 0, np.arctan2(Y, X), 0.0)
        psi = np.where(r > 0, np.arctan2(b, a), 0.0)
        alpha = np.mod(tm + psi, 2 * np.pi)
        finite = np.isfinite(flat[rows, :9]).all(axis=1)
        status = np.where(~finite, 2, np.where(eps >= 1, 1, np.where(eps > eps_max, 3, 0)))
        X, Y, a, b, om = (np.where(finite, v, 0.0) for v in (X, Y, a, b, om))
        R, L, C, mu = (np.where(finite, v, 1.0) for v in (R, L, C, mu))
        eps, r = np.hypot(X, Y), np.hypot(a, b)
        tm = np.where(eps > 0, np.arctan2(Y, X), 0.0)
        psi = np.where(r > 0, np.arctan2(b, a), 0.0)
        alpha = np.mod(tm + psi, 2 * np.pi)
        e = np.minimum(eps, eps_max)
        i = np.clip(np.searchsorted(enodes, e, side="right") - 1, 0, ne - 2)
        he = enodes[i + 1] - enodes[i]
        te = (e - enodes[i]) / he
        ha = 2 * np.pi / na
        l0 = np.minimum(np.floor(alpha / ha).astype(int), na - 1)
        ta = alpha / ha - l0
        l1 = (l0 + 1) % na
        be, dbe = _hermite_basis(te, he)
        ba, dba = _hermite_basis(ta, ha)
        # corner matrix G[n, c, p, q]: p over (value@i, value@i+1, ε-slope@i, ε-slope@i+1),
        # q over (value@l0, value@l1, α-slope@l0, α-slope@l1)
        G = np.empty((rows.size, 2, 4, 4))
        for p, (ie, de) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
            for q, (il, da) in enumerate(((l0, 0), (l1, 0), (l0, 2), (l1, 2))):
                G[:, :, p, q] = data[i + ie, il, :, de + da]
        ft = np.einsum("pn,ncpq,qn->nc", be, G, ba)
        fte = np.einsum("pn,ncpq,qn->nc", dbe, G, ba)
        fta = np.einsum("pn,ncpq,qn->nc", be, G, dba)
        Jm = np.array([[0.0, -1.0], [1.0, 0.0]])
        f0 = np.einsum("nij,j->ni", _rot_stack(-alpha), fbar0)
        f0a = -f0 @ Jm.T
        f = f0 + e[:, None] * ft
        fa = f0a + e[:, None] * fta
        fe = ft + e[:, None] * fte
        qv = ft @ Jm.T + fta
        Rm = _rot_stack(tm)
        K = (6 * mu * R**4 / C**2)[:, None]
        F = K * r[:, None] * np.einsum("nij,nj->ni", Rm, f)
        dF = np.stack([K * r[:, None] * np.einsum("nij,nj->ni", Rm, v) for v in (fe, qv)]
                      + [K * np.einsum("nij,nj->ni", Rm, v) for v in (f, fa)], axis=-1)
        # columns: ∂/∂ε, (1/ε)∂/∂θ_m, ∂/∂r, (1/r)∂/∂ψ -> ∂/∂(X, Y, a, b)
        cm, sm, cp, sp = np.cos(tm), np.sin(tm), np.cos(psi), np.sin(psi)
        T = np.zeros((rows.size, 4, 4))
        T[:, 0, 0], T[:, 1, 0], T[:, 0, 1], T[:, 1, 1] = cm, -sm, sm, cm
        T[:, 2, 2], T[:, 3, 2], T[:, 2, 3], T[:, 3, 3] = cp, -sp, sp, cp
        dXYab = np.einsum("nck,nkj->ncj", dF, T)
        dX, dY, da_, db_ = np.moveaxis(dXYab, -1, 0)
        J = np.stack([(dX + om[:, None] * da_), (dY - om[:, None] * db_), -2 * db_, -2 * da_],
                     axis=-1) / C[:, None, None]
        out = np.zeros((rows.size, 11))
        out[:, :2] = F
        out[:, 2:10] = J.reshape(rows.size, 8)
        out[status != 0] = 0.0
        out[:, 10] = status
        res[rows] = out
    work[..., 10:21] = res.reshape(work.shape[:2] + (11,))
    return work


def _rot_stack(t):
    c, s = np.cos(t), np.sin(t)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


# ------------------------------------------------------------ long-bearing limits

def long_bearing_half_sommerfeld(eps):
    """Infinitely long bearing, Gümbel (half-Sommerfeld) film, per unit Z and unit a.

    f = (−2ε²/((2 + ε²)(1 − ε²)), π ε/((2 + ε²)√(1 − ε²))) for the journal at (ε, 0),
    Ω > 0 (radial component towards the centre, tangential along the rotation), so
    that F/L = (6 μ Ω R³/C²) f: the classical long-bearing load components
    W_r = 12 μ Ω R³ L ε²/(C² (2 + ε²)(1 − ε²)), W_t = 6π μ Ω R³ L ε/(C² (2 + ε²)√(1 − ε²))
    (Sommerfeld 1904 with Gümbel's p ≥ 0 cut; Hamrock, Schmid & Jacobson 2004,
    *Fundamentals of Fluid Film Lubrication*, ch. 10, "infinitely long journal
    bearings", half-Sommerfeld solution).
    """
    e = float(eps)
    return np.array([-2 * e * e / ((2 + e * e) * (1 - e * e)),
                     np.pi * e / ((2 + e * e) * np.sqrt(1 - e * e))])


def long_bearing_reynolds(eps, n_gauss=96):
    """Infinitely long bearing with Reynolds (Swift–Stieber) conditions, film starting
    at the maximum film thickness: f per unit Z and unit a (as above), and the
    cavitation angle φ₂ from the maximum film.

    With φ from the maximum film (H = 1 + ε cos φ; the journal at (ε, 0), θ = φ + π),
    H³ Π' = H − H*, Π(0) = 0 and Π(φ₂) = Π'(φ₂) = 0 ⇒ H* = H(φ₂) and
    ∫₀^{φ₂} (H − H*)/H³ dφ = 0 (the classical Reynolds-condition long bearing, e.g.
    Hamrock et al. 2004 ch. 10; Pinkus & Sternlicht 1961). φ₂ by Brent's method,
    integrals by Gauss–Legendre; f = −∫ Π (cos θ, sin θ) dθ = ∫ Π (cos φ, sin φ) dφ
    = ∫₀^{φ₂} Π'(q) (sin φ₂ − sin q, cos q − cos φ₂) dq (integration by parts).
    """
    from scipy.optimize import brentq

    e = float(eps)
    s, w = np.polynomial.legendre.leggauss(n_gauss)

    def rule(p2):
        q = (s + 1) * p2 / 2
        return q, w * p2 / 2

    def H(q):
        return 1 + e * np.cos(q)

    def end_pressure(p2):
        q, wq = rule(p2)
        return np.sum(wq * (H(q) - H(p2)) / H(q) ** 3)

    p2 = brentq(end_pressure, np.pi + 1e-9, 2 * np.pi - 1e-9, xtol=1e-15, rtol=1e-15)
    q, wq = rule(p2)
    dP = (H(q) - H(p2)) / H(q) ** 3
    f = np.array([np.sum(wq * dP * (np.sin(p2) - np.sin(q))),
                  np.sum(wq * dP * (np.cos(q) - np.cos(p2)))])
    return f, p2


# ------------------------------------------------------ mass-conserving cavitation (JFO)

def jfo_split(X, Y, a, b, theta):
    """(ω_c, s): the Couette speed and the squeeze part of the source, s (n_theta,).

    In the frame turning with the line of centres (θ_m, speed φ̇) the source
    g = a sin θ + b cos θ = G/C splits into a Couette part ω_c ∂H/∂θ, with
    ω_c = Ω − 2φ̇ = (aX − bY)/ε² and ∂H/∂θ = X sin θ − Y cos θ, and a squeeze part
    s = g − ω_c ∂H/∂θ = −2ε̇ cos(θ − θ_m) (2 ∂H/∂t in that frame). Steady running
    (ẋ = ẏ = 0) gives ω_c = Ω, s = 0. At ε = 0 the frame is undefined: ω_c = 0 and
    s = g (a pure squeeze film). Analytic in (X, Y, a, b) for ε > 0.
    """
    e2 = X * X + Y * Y
    g = a * np.sin(theta) + b * np.cos(theta)
    if e2 == 0:
        return 0.0 * a, g
    wc = (a * X - b * Y) / e2
    return wc, g - wc * (X * np.sin(theta) - Y * np.cos(theta))


def jfo_transport(X, Y, a, b, g, free):
    """T (CSR, N × N): the void terms of the JFO cell balance, so that the film reads
    M Π − T r + q = 0 (M, q as for Swift–Stieber; r = (1 − ϑ) H the void height).

    Cell k (area A): the Couette flux of the void, first-order upwind,
    A |ω_c| (r_k − r_up)/Δθ (up = k − 1 in θ for ω_c > 0, k + 1 for ω_c < 0), and
    the squeeze of the fluid-filled part, A s_k r_k / H_k (ϑ frozen in the frame of
    the line of centres: ∂(ϑH)/∂t ≈ ϑ ∂H/∂t). Columns of fixed (supply) nodes are
    dropped (r = 0 there: flooded).
    """
    nt, nz = g.n_theta, g.n_z
    wc, s = jfo_split(X, Y, a, b, g.theta)
    H = 1 - X * np.cos(g.theta) - Y * np.sin(g.theta)
    idx = np.arange(nt * nz).reshape(nt, nz)
    up = np.roll(idx, 1 if np.real(wc) >= 0 else -1, axis=0).ravel()
    c = wc if np.real(wc) >= 0 else -wc                   # |ω_c| (analytic)
    A = g.area.ravel()
    diag = A * (c / g.dtheta + np.repeat(s / H, nz))
    off = -A * c / g.dtheta * np.ones(nt * nz)
    keep = free[up]
    rows = np.concatenate([idx.ravel(), idx.ravel()[keep]])
    cols = np.concatenate([idx.ravel(), up[keep]])
    vals = np.concatenate([diag, off[keep]])
    T = sp.csr_matrix((vals, (rows, cols)), shape=(nt * nz, nt * nz))
    return T


def _jfo_system(X, Y, a, b, g, free, press):
    """The square system K u = −q on the partition ``press`` (pressurised free nodes;
    the other free nodes are cavitated): u = [Π on press; r on the cavitated nodes]."""
    M = film_matrix(X, Y, g)
    T = jfo_transport(X, Y, a, b, g, free)
    gth = a * np.sin(g.theta) + b * np.cos(g.theta)
    q = (g.area * gth[:, None]).ravel()
    F = np.flatnonzero(free)
    Ip, Ic = np.flatnonzero(press & free), np.flatnonzero(~press & free)
    K = sp.hstack([M[F][:, Ip], -T[F][:, Ic]]).tocsc()
    return K, q[F], Ip, Ic


def solve_film_jfo(X, Y, a, b, n_theta, n_z, ld, film_start="max_film", press=None):
    """Mass-conserving (JFO) film: Π, r, f and ∂f/∂(X, Y, a, b) (twin of the kernel).

    The complementarity form of Giacopini, Fowell, Dini & Strozzi (2010, "A
    mass-conserving complementarity formulation to study lubricant films in the
    presence of cavitation", J. Tribol. 132, 041702, eq. 8–10): Π ≥ 0, r ≥ 0, Π r = 0
    with the cell balance M Π − T r + q = 0 (:func:`jfo_transport`) — in full film
    (r = 0) the Swift–Stieber/Reynolds equation, in the cavitated zone (Π = 0) the
    transport of the fill ϑ = 1 − r/H by the Couette flow (Jakobsson & Floberg 1957,
    Olsson 1965; Elrod 1981's universal-variable scheme is the same balance). Needs a
    supply: ``film_start="max_film"`` (Π = 0, r = 0 on the axial line of maximum film:
    a flooded supply line; with no supply the steady film drains through the ends).

    Solved by an active-set iteration on the partition (pressurised / cavitated), one
    sparse LU per iteration; the Jacobian is the derivative on the final partition by
    complex-step differentiation of the partitioned linear system (exact to round-off).
    """
    if film_start != "max_film":
        raise ValueError("cavitation='jfo' needs film_start='max_film' (a flooded supply "
                         f"line), got {film_start!r}")
    g = grid(n_theta, n_z, ld)
    zero_rhs = a == 0.0 and b == 0.0
    if zero_rhs:
        a, b = 1.0, 0.0
    free = np.ones((n_theta, n_z), bool)
    free[max_film_index(X, Y, n_theta)] = False
    free = free.ravel()
    gth = a * np.sin(g.theta) + b * np.cos(g.theta)
    act = (np.broadcast_to(gth[:, None] <= 0, (n_theta, n_z)).ravel() if press is None
           else np.asarray(press, bool).ravel()) & free
    seen = set()
    for it in range(1, 201):
        K, qF, Ip, Ic = _jfo_system(X, Y, a, b, g, free, act)
        u = spla.spsolve(K, -qF)
        P, r = np.zeros(free.size), np.zeros(free.size)
        P[Ip], r[Ic] = u[:Ip.size], u[Ip.size:]
        sc = max(np.abs(u).max(), 1e-300)
        new = free & ((act & (P > -1e-13 * sc)) | (~act & (r < -1e-13 * sc)))
        key = new.tobytes()
        if (new == act).all() or key in seen:
            break
        seen.add(key)
        act = new
    else:
        raise RuntimeError("JFO active-set iteration did not terminate in 200 iterations")
    P, r = np.maximum(P, 0.0), np.maximum(r, 0.0)
    act = act & (P > POSITIVE * P.max())      # tiny pressures: cavitated (the kernel's flags)
    if act.sum() != Ip.size:
        _, _, Ip, _ = _jfo_system(X, Y, a, b, g, free, act)
    n2 = -2 * (g.area[..., None] * np.stack([np.cos(g.theta), np.sin(g.theta)], -1)[:, None, :])
    n2 = n2.reshape(-1, 2)
    f = n2.T @ P
    jac = np.zeros((2, 4))
    h = 1e-30
    for k in range(4):
        z = [complex(v) for v in (X, Y, a, b)]
        z[k] += 1j * h
        Kc, qc, _, _ = _jfo_system(*z, g, free, act)
        uc = spla.spsolve(Kc.astype(complex), -qc)
        Pc = np.zeros(free.size, complex)
        Pc[Ip] = uc[:Ip.size]
        jac[:, k] = n2.T @ (Pc.imag / h)
    if zero_rhs:
        f, P, r = np.zeros(2), np.zeros_like(P), np.zeros_like(r)
        jac[:, :2] = 0.0
    return JfoSolution(P.reshape(n_theta, n_z), r.reshape(n_theta, n_z), f, jac,
                       act.reshape(n_theta, n_z), it)


@dataclass(frozen=True)
class JfoSolution:
    """A JFO film: Π and the void height r = (1 − ϑ) H (n_theta, n_z), f, ∂f/∂(X, Y, a, b)."""

    pressure: np.ndarray
    void: np.ndarray
    f: np.ndarray
    jac: np.ndarray
    active: np.ndarray
    iterations: int

    def fill(self, X, Y):
        """The fill fraction ϑ = 1 − r/H (1 in the full film)."""
        n_theta = self.pressure.shape[0]
        th = 2 * np.pi * np.arange(n_theta) / n_theta
        return 1 - self.void / (1 - X * np.cos(th) - Y * np.sin(th))[:, None]


def jfo_fluxes(X, Y, a, b, n_theta, n_z, ld, pressure, void):
    """Discrete mass balance of a JFO film (dimensionless fluxes of the half film).

    Returns (q_face, leak, supply): q_face (n_theta,) the circumferential flux through
    the θ-faces i + ½ of the half film, Σ_j w_j (ω_c (H̃ − r_up) − H³_f ∂Π/∂θ) (w_j = ΔZ,
    half at j = 0; r from the upwind node; H̃ the face film of the scheme's Couette
    source); leak (n_theta,) what line i loses: the axial outflow through the end
    Z = L/D, Δθ H³_i Π_{i, n_z−1}/ΔZ, plus the squeeze sink Σ_j A s ϑ; supply the net
    inflow at the supply line. Mass conservation: q_face[i] − q_face[i−1] + leak[i] = 0
    on every free line, and supply = Σ leak (what enters through the supply line
    leaves through the ends).
    """
    g = grid(n_theta, n_z, ld)
    wc, s = jfo_split(X, Y, a, b, g.theta)
    H = 1 - X * np.cos(g.theta) - Y * np.sin(g.theta)
    Hf = 1 - X * np.cos(g.theta_f) - Y * np.sin(g.theta_f)
    # H̃ at the faces: H̃_{i+½} − H̃_{i−½} = Δθ ∂H/∂θ(θ_i), the scheme's Couette source
    kap = (g.dtheta / 2) / np.sin(g.dtheta / 2)
    Ht = 1 - kap * (X * np.cos(g.theta_f) + Y * np.sin(g.theta_f))
    w = np.full(n_z, g.dz)
    w[0] *= 0.5
    r_up = void if wc >= 0 else np.roll(void, -1, axis=0)   # upwind node of face i + ½
    dP = (np.roll(pressure, -1, axis=0) - pressure) / g.dtheta
    q_face = (w * (wc * (Ht[:, None] - r_up) - (Hf**3)[:, None] * dP)).sum(axis=1)
    fill = 1 - void / H[:, None]
    leak = (g.dtheta * H**3 * pressure[:, -1] / g.dz
            + (g.area * s[:, None] * fill).sum(axis=1))
    i0 = max_film_index(X, Y, n_theta)
    supply = q_face[i0] - q_face[i0 - 1] + leak[i0]
    return q_face, leak, supply
