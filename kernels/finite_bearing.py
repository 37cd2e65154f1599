"""Taichi kernels of the finite-length journal bearing (``tgear.kernels.finite_bearing``).

Two kernels, one launch each for every bearing and state:

* :func:`force_many` — the direct solve of the Reynolds equation on the (θ, Z) grid
  of the half film by projected SOR (Cryer 1971), warm-started from the caller's
  pressure field, then two adjoint solves (SOR on the final active set) for the
  Jacobian. Same signature as the NumPy/SciPy twin
  :func:`tgear.reference.finite_bearing.force_many` (the oracle; sparse direct
  solve + active-set iteration); discretisation, symbols and sources in that twin
  and in :mod:`tgear.elements.finite_bearing`.
* ``cavitation="jfo"`` in :func:`force_many` — the mass-conserving film
  (``_solve_jfo``: projected SOR with Elrod's switch on Π and the void height r,
  Jacobian by central differences of the frozen-partition problem; twin
  :func:`tgear.reference.finite_bearing.solve_film_jfo`). The ``adjoint`` array then
  holds [r, partition flags] (warm start).
* :func:`database_packed` — the hot path: the tabulated dimensionless force
  (:mod:`tgear.elements.finite_bearing`'s force database) evaluated by bicubic Hermite
  interpolation, in place on one packed array.

Arrays (float64, C-contiguous; ``nb`` bearings, ``m`` states per bearing)
-------------------------------------------------------------------------
params   (nb, 4)       [R, L, C, μ]
states   (nb, m, 5)    [x, y, ẋ, ẏ, Ω]
out      (nb, m, 11)   [F_x, F_y, ∂F/∂(x, y, ẋ, ẏ) row-major, status]
pressure (nb, m, n_theta, n_z)     dimensionless Π of the half film Z ≥ 0 (in/out:
                                   warm start, then the solution; for Gümbel the
                                   unclipped linear solution)
adjoint  (nb, m, 2, n_theta, n_z)  the adjoint fields (in/out, warm start)
work     (nb, m, 21)   [x, y, ẋ, ẏ, Ω, R, L, C, μ, table offset, F (2), J (8), status]
tables   (n,)          concatenated force tables (layout: :func:`table_layout`)

fixed    (n_theta, n_z)  optional bool mask: nodes held at Π = 0 (axial grooves in
                         the housing frame, shared by all rows; not with JFO)

(``pressure``, ``adjoint`` and the coefficient scratch reach the kernel as 2-D views
(nb·m, ·): fewer index computations per node than the 4-/5-D arrays.)

status: 0 ok, 1 ε ≥ 1, 2 non-finite input, 3 SOR not converged in ``max_sweeps``
(direct kernel), 3 outside the table's eccentricity range (database kernel: the
caller falls back to the direct solve). Rows with status ≠ 0 hold zeros.

PSOR iteration, node (i, j) of the half film (D = e_i + e_{i−1} + 2 k_i,
e_i = H³(θ_i + Δθ/2)/Δθ², k_i = H³(θ_i)/ΔZ², mirror ghost Π_{i,−1} = Π_{i,1},
Π_{i,n_z} = 0):

    Π_ij ← max(0, Π_ij + ω ((e_i Π_{i+1,j} + e_{i−1} Π_{i−1,j}
                               + k_i (Π_{i,j+1} + Π_{i,j−1}) − g_i)/D − Π_ij))

(no projection for Gümbel), until the largest change in a sweep is ≤ tol·max Π;
nodes of the ``fixed`` mask (grooves) and of the supply line are skipped (Π = 0).
The adjoint λ_c (c = x, y) solves (D − N) λ_c = −2 n_c on the active set I
(λ = 0 elsewhere), and ∂f_c/∂ξ = −Σ_I λ_c A ((∂(D − N)/∂ξ) Π + ∂g/∂ξ).
"""

# no `from __future__ import annotations`: Taichi reads the annotations as objects

import math

import numpy as np

from tgear.kernels.runtime import _import_taichi, ensure_taichi

ti = _import_taichi()  # import only: no ti.init here

__all__ = ["force_many", "database_packed", "sor_omega", "PACKED_WIDTH", "table_layout",
           "CAVITATION", "FILM_START"]

CAVITATION = ("swift_stieber", "gumbel", "jfo")
FILM_START = ("free", "max_film")
#: columns of the packed in-place array of :func:`database_packed`.
PACKED_WIDTH = 21
_PI = math.pi
#: nodes with Π ≤ POSITIVE·max Π are cavitated for the Jacobian (both backends).
POSITIVE = 1e-10


def sor_omega(n_theta, n_z, ld):
    """SOR factor 2/(1 + √(1 − ρ_J²)) of the uniform film (H = 1) on this grid.

    ρ_J is the Jacobi spectral radius of the slowest mode (constant in θ, a quarter
    wave in Z): ρ_J = (2e + 2k cos(π/(2 n_z)))/(2e + 2k), e = 1/Δθ², k = 1/ΔZ²
    (Young's optimum for consistently ordered matrices).
    """
    e = (n_theta / (2 * _PI)) ** 2
    k = (n_z / ld) ** 2
    rho = (2 * e + 2 * k * math.cos(_PI / (2 * n_z))) / (2 * e + 2 * k)
    return 2.0 / (1.0 + math.sqrt(max(1.0 - rho * rho, 0.0)))


@ti.func
def _nsum(A: ti.template(), q, base, k, kE, kW, j, nz, eE, eW, ez):
    """Neighbour sum e_i A_{i+1,j} + e_{i−1} A_{i−1,j} + Z-neighbours of a field stored
    at A[q, base + i n_z + j] (mirror at j = 0, zero at j = n_z)."""
    S = eE * A[q, base + kE * nz + j] + eW * A[q, base + kW * nz + j]
    if j == 0:
        if nz > 1:
            S += 2.0 * ez * A[q, base + k * nz + 1]
    else:
        S += ez * A[q, base + k * nz + j - 1]
        if j + 1 < nz:
            S += ez * A[q, base + k * nz + j + 1]
    return S


@ti.func
def _start(params: ti.template(), states: ti.template(), out: ti.template(), b, s):
    """Zero the output row; [R, L, C, μ, Ω, X, Y, a, b, zero, inside] of state (b, s):
    a = (Ωx − 2ẏ)/C, b = (−Ωy − 2ẋ)/C; a still centred journal (a = b = 0) gets a = 1
    and zero = 1 (one-sided Jacobian along a > 0); inside = 0 (and status 1) for ε ≥ 1."""
    R, L, C, mu = params[b, 0], params[b, 1], params[b, 2], params[b, 3]
    x, y, vx, vy, om = (states[b, s, 0], states[b, s, 1], states[b, s, 2],
                        states[b, s, 3], states[b, s, 4])
    for c in range(11):
        out[b, s, c] = 0.0
    X, Y = x / C, y / C
    ga, gb = (om * x - 2.0 * vy) / C, (-om * y - 2.0 * vx) / C
    zero = 0.0
    if ga == 0.0 and gb == 0.0:
        zero = 1.0
        ga = 1.0
    inside = 1.0
    if X * X + Y * Y >= 1.0:
        inside = 0.0
        out[b, s, 10] = 1.0
    return ti.Vector([R, L, C, mu, om, X, Y, ga, gb, zero, inside])


@ti.func
def _write_out(out: ti.template(), b, s, R, C, mu, om, f, jac, status):
    """F = K f, J = ∂F/∂(x, y, ẋ, ẏ) from ∂f/∂(X, Y, a, b) (K = 6μR⁴/C²; the chain rule
    of ``tgear.reference.finite_bearing.dimensional``); a row with status ≠ 0 is zeros."""
    K = 6.0 * mu * R * R * R * R / (C * C)
    out[b, s, 0] = K * f[0]
    out[b, s, 1] = K * f[1]
    for c in ti.static(range(2)):
        out[b, s, 2 + 4 * c] = K / C * (jac[c, 0] + om * jac[c, 2])
        out[b, s, 3 + 4 * c] = K / C * (jac[c, 1] - om * jac[c, 3])
        out[b, s, 4 + 4 * c] = -2.0 * K / C * jac[c, 3]
        out[b, s, 5 + 4 * c] = -2.0 * K / C * jac[c, 2]
    if status != 0.0:
        for c in range(10):
            out[b, s, c] = 0.0
        out[b, s, 10] = status


@ti.func
def _film_force(A: ti.template(), q, pb, nt, nz, dth, dz):
    """f = −2 Σ A Π⁺ (cos θ, sin θ) of the field at A[q, pb + ·] (cells halved at j = 0)."""
    f = ti.Vector([0.0, 0.0])
    for k in range(nt):
        th = k * dth
        for j in range(nz):
            p = A[q, pb + k * nz + j]
            if p > 0.0:
                ar = dth * dz
                if j == 0:
                    ar *= 0.5
                f -= 2.0 * ar * p * ti.Vector([ti.cos(th), ti.sin(th)])
    return f


@ti.func
def _supply_line(X, Y, dth, nt):
    """Grid line nearest the maximum film θ_m + π (π for the centred journal)."""
    tm = _PI
    if X != 0.0 or Y != 0.0:
        tm = ti.atan2(Y, X) + _PI
    return ti.cast(ti.floor(tm / dth + 0.5), ti.i32) % nt


@ti.kernel
def _solve(params: ti.types.ndarray(dtype=ti.f64, ndim=2),
           states: ti.types.ndarray(dtype=ti.f64, ndim=3),
           out: ti.types.ndarray(dtype=ti.f64, ndim=3),
           P: ti.types.ndarray(dtype=ti.f64, ndim=2),
           Lm: ti.types.ndarray(dtype=ti.f64, ndim=2),
           coef: ti.types.ndarray(dtype=ti.f64, ndim=2),
           fixed: ti.types.ndarray(dtype=ti.i32, ndim=2),
           nt: ti.i32, nz: ti.i32, tol: ti.f64, max_sweeps: ti.i32, om_sor: ti.f64,
           gumbel: ti.i32, feed: ti.i32, grooved: ti.i32):
    ti.loop_config(block_dim=1)
    for t_ in range(states.shape[0] * states.shape[1]):   # the (b, s) pairs, row-major
        b = t_ // states.shape[1]
        s = t_ % states.shape[1]
        q = b * states.shape[1] + s
        v0 = _start(params, states, out, b, s)
        R, L, C, mu, om = v0[0], v0[1], v0[2], v0[3], v0[4]
        X, Y, ga, gb = v0[5], v0[6], v0[7], v0[8]
        zero = ti.cast(v0[9], ti.i32)
        if v0[10] != 0.0:
            ld = L / (2.0 * R)
            dth = 2.0 * _PI / nt
            dz = ld / nz
            for k in range(nt):
                th = k * dth
                tf = th + 0.5 * dth
                hf = 1.0 - X * ti.cos(tf) - Y * ti.sin(tf)
                hn = 1.0 - X * ti.cos(th) - Y * ti.sin(th)
                coef[q, k * 4 + 0] = hf * hf * hf / (dth * dth)
                coef[q, k * 4 + 1] = hn * hn * hn / (dz * dz)
                coef[q, k * 4 + 2] = ga * ti.sin(th) + gb * ti.cos(th)
                coef[q, k * 4 + 3] = 1.0
            if feed == 1:
                kf = _supply_line(X, Y, dth, nt)
                coef[q, kf * 4 + 3] = 0.0
                for j in range(nz):
                    P[q, kf * nz + j] = 0.0
            if grooved == 1:                  # groove nodes: Π = 0 (Dirichlet)
                for k in range(nt):
                    for j in range(nz):
                        if fixed[k, j] != 0:
                            P[q, k * nz + j] = 0.0
            # ---- projected SOR on the pressure
            sweeps = 0
            conv = 0
            pmax = 0.0
            while sweeps < max_sweeps and conv == 0:
                dmax = 0.0
                pmax = 0.0
                for k in range(nt):
                    if coef[q, k * 4 + 3] != 0.0:
                        kE = (k + 1) % nt
                        kW = (k + nt - 1) % nt
                        eE = coef[q, k * 4 + 0]
                        eW = coef[q, kW * 4 + 0]
                        ez = coef[q, k * 4 + 1]
                        gk = coef[q, k * 4 + 2]
                        D = eE + eW + 2.0 * ez
                        for j in range(nz):
                            if grooved == 0 or fixed[k, j] == 0:
                                S = _nsum(P, q, 0, k, kE, kW, j, nz, eE, eW, ez)
                                old = P[q, k * nz + j]
                                new = old + om_sor * ((S - gk) / D - old)
                                if gumbel == 0 and new < 0.0:
                                    new = 0.0
                                P[q, k * nz + j] = new
                                dmax = ti.max(dmax, ti.abs(new - old))
                                pmax = ti.max(pmax, ti.abs(new))
                sweeps += 1
                if dmax <= tol * pmax:
                    conv = 1
            # ---- force f = −2 Σ A Π⁺ n
            fv = _film_force(P, q, 0, nt, nz, dth, dz)
            f0, f1 = fv[0], fv[1]
            # ---- adjoint: (D − N) λ_c = −2 n_c on I (λ = 0 outside); nodes with
            # Π ≤ POSITIVE·max Π count as cavitated (the kink of max(Π, 0) at Π = 0)
            pcut = POSITIVE * pmax
            for c in range(2):
                for k in range(nt):
                    for j in range(nz):
                        if not _in_set(P, coef, fixed, grooved, q, k, j, nz, gumbel, pcut):
                            Lm[q, (c * nt + k) * nz + j] = 0.0
                asw = 0
                aconv = 0
                while asw < max_sweeps and aconv == 0:
                    dmax = 0.0
                    lmax = 0.0
                    for k in range(nt):
                        if coef[q, k * 4 + 3] != 0.0:
                            kE = (k + 1) % nt
                            kW = (k + nt - 1) % nt
                            eE = coef[q, k * 4 + 0]
                            eW = coef[q, kW * 4 + 0]
                            ez = coef[q, k * 4 + 1]
                            D = eE + eW + 2.0 * ez
                            th = k * dth
                            nc = ti.cos(th)
                            if c == 1:
                                nc = ti.sin(th)
                            for j in range(nz):
                                if _in_set(P, coef, fixed, grooved, q, k, j, nz, gumbel, pcut):
                                    rhs = 0.0
                                    if P[q, k * nz + j] > pcut:
                                        rhs = -2.0 * nc
                                    S = _nsum(Lm, q, c * nt * nz, k, kE, kW, j, nz, eE,
                                              eW, ez)
                                    old = Lm[q, (c * nt + k) * nz + j]
                                    new = old + om_sor * ((S + rhs) / D - old)
                                    Lm[q, (c * nt + k) * nz + j] = new
                                    dmax = ti.max(dmax, ti.abs(new - old))
                                    lmax = ti.max(lmax, ti.abs(new))
                    asw += 1
                    if dmax <= tol * lmax:
                        aconv = 1
                if aconv == 0:
                    conv = 0
            # ---- ∂f/∂(X, Y, a, b) = −Σ_I λ A (∂(D − N)Π + ∂g)
            jac = ti.Matrix.zero(ti.f64, 2, 4)
            for k in range(nt):
                if coef[q, k * 4 + 3] != 0.0:
                    th = k * dth
                    tf = th + 0.5 * dth
                    kE = (k + 1) % nt
                    kW = (k + nt - 1) % nt
                    tw = tf - dth
                    hf = 1.0 - X * ti.cos(tf) - Y * ti.sin(tf)
                    hw = 1.0 - X * ti.cos(tw) - Y * ti.sin(tw)
                    hn = 1.0 - X * ti.cos(th) - Y * ti.sin(th)
                    # ∂e/∂(X, Y), ∂k/∂(X, Y): ∂H³/∂X = −3H² cos θ, ∂H³/∂Y = −3H² sin θ
                    dE = -3.0 * hf * hf * ti.Vector([ti.cos(tf), ti.sin(tf)]) / (dth * dth)
                    dW = -3.0 * hw * hw * ti.Vector([ti.cos(tw), ti.sin(tw)]) / (dth * dth)
                    dZ = -3.0 * hn * hn * ti.Vector([ti.cos(th), ti.sin(th)]) / (dz * dz)
                    for j in range(nz):
                        if _in_set(P, coef, fixed, grooved, q, k, j, nz, gumbel, pcut):
                            p = P[q, k * nz + j]
                            lapz = 0.0
                            if j == 0:
                                if nz > 1:
                                    lapz = 2.0 * (p - P[q, k * nz + 1])
                                else:
                                    lapz = 2.0 * p
                            else:
                                up = 0.0
                                if j + 1 < nz:
                                    up = P[q, k * nz + j + 1]
                                lapz = 2.0 * p - up - P[q, k * nz + j - 1]
                            dXY = (dE * (p - P[q, kE * nz + j]) + dW * (p - P[q, kW * nz + j])
                                   + dZ * lapz)
                            A = dth * dz
                            if j == 0:
                                A *= 0.5
                            for c in ti.static(range(2)):
                                w = -Lm[q, (c * nt + k) * nz + j] * A
                                jac[c, 0] += w * dXY[0]
                                jac[c, 1] += w * dXY[1]
                                jac[c, 2] += w * ti.sin(th)
                                jac[c, 3] += w * ti.cos(th)
            if zero == 1:
                f0, f1 = 0.0, 0.0
                for c in ti.static(range(2)):
                    jac[c, 0] = 0.0
                    jac[c, 1] = 0.0
                for k in range(nt):
                    for j in range(nz):
                        P[q, k * nz + j] = 0.0
            status = 0.0
            if conv == 0:
                status = 3.0
            _write_out(out, b, s, R, C, mu, om, ti.Vector([f0, f1]), jac, status)


@ti.func
def _in_set(P: ti.template(), coef: ti.template(), fixed: ti.template(), grooved, q, k, j, nz,
            gumbel, pcut):
    """Node (k, j) in the active set I of the Jacobian: Π > pcut (Swift–Stieber), or
    any node off the supply line and the grooves (Gümbel)."""
    res = False
    if coef[q, k * 4 + 3] != 0.0 and (grooved == 0 or fixed[k, j] == 0):
        if gumbel == 1 or P[q, k * nz + j] > pcut:
            res = True
    return res


# ------------------------------------------------------ mass-conserving cavitation (JFO)

@ti.func
def _jfo_coef(coef: ti.template(), q, nt, X, Y, a, b, dth, dz, kf):
    """Per θ-line coefficients [e (face H³/Δθ²), k (node H³/ΔZ²), g, free, s/H] of the
    JFO film at (X, Y, a, b); returns ω_c = (aX − bY)/ε² (0 at ε = 0: pure squeeze).
    Twin: ``tgear.reference.finite_bearing.jfo_split`` / ``jfo_transport``."""
    e2 = X * X + Y * Y
    wc = 0.0
    if e2 > 0.0:
        wc = (a * X - b * Y) / e2
    for k in range(nt):
        th = k * dth
        tf = th + 0.5 * dth
        hf = 1.0 - X * ti.cos(tf) - Y * ti.sin(tf)
        hn = 1.0 - X * ti.cos(th) - Y * ti.sin(th)
        g = a * ti.sin(th) + b * ti.cos(th)
        s = g - wc * (X * ti.sin(th) - Y * ti.cos(th))
        coef[q, k * 5 + 0] = hf * hf * hf / (dth * dth)
        coef[q, k * 5 + 1] = hn * hn * hn / (dz * dz)
        coef[q, k * 5 + 2] = g
        coef[q, k * 5 + 3] = 1.0
        coef[q, k * 5 + 4] = s / hn
    coef[q, kf * 5 + 3] = 0.0
    return wc


@ti.func
def _jfo_iterate(Wk: ti.template(), pb, vb, fb, coef: ti.template(), q, nt, nz, wc, dth, tol,
                 max_sweeps, om_sor, fixed, bp, bv):
    """Projected SOR of the JFO film (Π at Wk[q, pb + ·], void r at Wk[q, vb + ·]).

    (One work array with offsets: a ``ti.func`` template instantiated with several
    ndarrays of the same type would be compiled once, for the first of them.)

    Node update (D, S as for Swift–Stieber; c = |ω_c|/Δθ, r_up the upwind void):
    Π* = (S − g − c r_up)/D; Π* ≥ 0: Π ← max(0, Π + ω(Π* − Π)), r = 0; else Π = 0,
    r = (g − S + c r_up)/(c + s/H) — the cell balance with the fill transported by
    the Couette flow (Elrod 1981's switch, as a complementarity: Giacopini et al.
    2010). Sweeps run downstream (the sign of ω_c). ``fixed`` = 1: the partition is
    frozen at the flags Wk[q, fb + ·] (1 = cavitated), the linear problem of the
    Jacobian; convergence is then measured on the deviation from the base solution
    Wk[q, bp + ·], Wk[q, bv + ·]. Returns 1 if converged, 0 if not, −1 if a cavitated
    node has c + s/H ≤ 0 with a positive balance (the quasi-static fill is ill-posed
    there: status 4).
    """
    c = ti.abs(wc) / dth
    dirn = 1
    if wc < 0.0:
        dirn = -1
    sweeps = 0
    conv = 0
    bad = 0
    while sweeps < max_sweeps and conv == 0 and bad == 0:
        dmax = 0.0
        smax = 0.0
        umax = 0.0
        for kk in range(nt):
            k = kk
            if dirn < 0:
                k = ti.cast(nt - 1 - kk, ti.i32)
            if coef[q, k * 5 + 3] != 0.0:
                kE = (k + 1) % nt
                kW = (k + nt - 1) % nt
                ku = kW
                if dirn < 0:
                    ku = kE
                eE = coef[q, k * 5 + 0]
                eW = coef[q, kW * 5 + 0]
                ez = coef[q, k * 5 + 1]
                gk = coef[q, k * 5 + 2]
                beta = coef[q, k * 5 + 4]
                D = eE + eW + 2.0 * ez
                for j in range(nz):
                    S = _nsum(Wk, q, pb, k, kE, kW, j, nz, eE, eW, ez)
                    rup = Wk[q, vb + ku * nz + j]
                    oldp = Wk[q, pb + k * nz + j]
                    oldr = Wk[q, vb + k * nz + j]
                    pstar = (S - gk - c * rup) / D
                    cav = 0
                    if fixed == 1:
                        cav = ti.cast(Wk[q, fb + k * nz + j], ti.i32)
                    elif pstar < 0.0:
                        cav = 1
                    newp, newr = 0.0, 0.0
                    if cav == 0:
                        newp = oldp + om_sor * (pstar - oldp)
                        if fixed == 0 and newp < 0.0:
                            newp = 0.0
                    else:
                        den = c + beta
                        num = gk - S + c * rup
                        if den > 0.0:
                            newr = num / den
                        elif num > 0.0:
                            bad = 1
                    Wk[q, pb + k * nz + j] = newp
                    Wk[q, vb + k * nz + j] = newr
                    dmax = ti.max(dmax, ti.max(ti.abs(newp - oldp), ti.abs(newr - oldr)))
                    umax = ti.max(umax, ti.max(ti.abs(newp), ti.abs(newr)))
                    if fixed == 1:
                        smax = ti.max(smax, ti.max(ti.abs(newp - Wk[q, bp + k * nz + j]),
                                                   ti.abs(newr - Wk[q, bv + k * nz + j])))
        sweeps += 1
        if fixed == 0:
            smax = umax
        # (fixed: relative to the deviation from the base, with a round-off floor)
        if dmax <= tol * smax + fixed * ROUND_OFF * umax:
            conv = 1
    res = conv
    if bad == 1:
        res = -1
    return res


@ti.kernel
def _solve_jfo(params: ti.types.ndarray(dtype=ti.f64, ndim=2),
               states: ti.types.ndarray(dtype=ti.f64, ndim=3),
               out: ti.types.ndarray(dtype=ti.f64, ndim=3),
               P: ti.types.ndarray(dtype=ti.f64, ndim=2),
               Lm: ti.types.ndarray(dtype=ti.f64, ndim=2),
               W2: ti.types.ndarray(dtype=ti.f64, ndim=2),
               coef: ti.types.ndarray(dtype=ti.f64, ndim=2),
               nt: ti.i32, nz: ti.i32, tol: ti.f64, max_sweeps: ti.i32, om_sor: ti.f64,
               fd_step: ti.f64):
    ti.loop_config(block_dim=1)
    for t_ in range(states.shape[0] * states.shape[1]):   # the (b, s) pairs, row-major
        b = t_ // states.shape[1]
        s = t_ % states.shape[1]
        q = b * states.shape[1] + s
        N = nt * nz
        v0 = _start(params, states, out, b, s)
        R, L, C, mu, om = v0[0], v0[1], v0[2], v0[3], v0[4]
        X, Y, ga, gb = v0[5], v0[6], v0[7], v0[8]
        zero = ti.cast(v0[9], ti.i32)
        if v0[10] != 0.0:
            ld = L / (2.0 * R)
            dth = 2.0 * _PI / nt
            dz = ld / nz
            kf = _supply_line(X, Y, dth, nt)
            # work row W2[q]: [Π, r, flags, perturbed Π, perturbed r, ∂f (8)]
            for n in range(N):
                W2[q, n] = P[q, n]
                W2[q, N + n] = Lm[q, n]
            for j in range(nz):               # the flooded supply line: Π = 0, r = 0
                W2[q, kf * nz + j] = 0.0
                W2[q, N + kf * nz + j] = 0.0
            wc = _jfo_coef(coef, q, nt, X, Y, ga, gb, dth, dz, kf)
            conv = _jfo_iterate(W2, 0, N, 2 * N, coef, q, nt, nz, wc, dth, tol, max_sweeps,
                                om_sor, 0, 0, N)
            f = _film_force(W2, q, 0, nt, nz, dth, dz)
            pmax = 0.0
            for n in range(N):
                pmax = ti.max(pmax, W2[q, n])
            for n in range(N):                # partition flags (1 = cavitated)
                W2[q, 2 * N + n] = 0.0
                if W2[q, n] <= POSITIVE * pmax:
                    W2[q, 2 * N + n] = 1.0
            # Jacobian: central differences of the frozen-partition linear problem
            src = ti.sqrt(ga * ga + gb * gb)
            for n in range(8):
                W2[q, 5 * N + n] = 0.0
            for v in range(4):
                hv = fd_step
                if v >= 2:
                    hv = fd_step * src
                for sg in range(2):
                    d = hv
                    if sg == 1:
                        d = -hv
                    Xp, Yp, ap, bp = X, Y, ga, gb
                    if v == 0:
                        Xp += d
                    elif v == 1:
                        Yp += d
                    elif v == 2:
                        ap += d
                    else:
                        bp += d
                    for n in range(N):
                        W2[q, 3 * N + n] = W2[q, n]
                        W2[q, 4 * N + n] = W2[q, N + n]
                    wp = _jfo_coef(coef, q, nt, Xp, Yp, ap, bp, dth, dz, kf)
                    cp = _jfo_iterate(W2, 3 * N, 4 * N, 2 * N, coef, q, nt, nz, wp, dth, tol,
                                      max_sweeps, om_sor, 1, 0, N)
                    if cp != 1:
                        conv = cp
                    fp = _film_force(W2, q, 3 * N, nt, nz, dth, dz)
                    sgn = 1.0
                    if sg == 1:
                        sgn = -1.0
                    for c in ti.static(range(2)):
                        W2[q, 5 * N + c * 4 + v] += sgn * fp[c] / (2.0 * hv)
            jac = ti.Matrix.zero(ti.f64, 2, 4)
            for c in ti.static(range(2)):
                for v in ti.static(range(4)):
                    jac[c, v] = W2[q, 5 * N + c * 4 + v]
            for n in range(N):                # back to the caller: Π, r (warm start)
                P[q, n] = W2[q, n]
                Lm[q, n] = W2[q, N + n]
                Lm[q, N + n] = W2[q, 2 * N + n]
            if zero == 1:
                f = ti.Vector([0.0, 0.0])
                for c in ti.static(range(2)):
                    jac[c, 0] = 0.0
                    jac[c, 1] = 0.0
                for n in range(N):
                    P[q, n] = 0.0
                    Lm[q, n] = 0.0
            status = 0.0
            if conv == 0:
                status = 3.0
            elif conv == -1:
                status = 4.0
            _write_out(out, b, s, R, C, mu, om, f, jac, status)


def _coef_scratch(nb, m, nt, width=4):
    """(nb, m, n_theta, width): the film coefficients of each row, written by the
    kernel before it reads them (a fresh array per call, next to the PSOR solve's
    milliseconds)."""
    return np.zeros((nb, m, nt, width))


def _jfo_scratch(nb, m, nt, nz):
    """(nb·m, 5 n_theta n_z + 8): the JFO work rows [Π, r, flags, perturbed Π and r, ∂f],
    filled by the kernel from ``pressure`` and ``adjoint`` (a fresh array per call)."""
    return np.zeros((nb * m, 5 * nt * nz + 8))


#: central-difference step of the JFO Jacobian (in X, Y; × |(a, b)| in a, b).
JFO_FD_STEP = 1e-5
#: round-off floor (× max |Π, r|) of the frozen-partition solves of the JFO Jacobian.
ROUND_OFF = 1e-15


def force_many(params, states, n_theta, n_z, pressure=None, out=None, tol=1e-12,
               max_sweeps=200000, cavitation="swift_stieber", film_start="free", omega=None,
               adjoint=None, fixed=None):
    """Film forces and Jacobians by projected SOR, every bearing and state in one launch.

    params (nb, 4), states (nb, m, 5) -> out (nb, m, 11) (module docstring).
    ``fixed``: optional (n_theta, n_z) bool mask of nodes held at Π = 0 in the housing
    frame, shared by every row (axial grooves at ambient pressure:
    :func:`tgear.reference.finite_bearing.groove_mask`); None or all False: the plain
    360° film, bit-identical to the solve without the argument. Not with ``"jfo"``.
    ``pressure`` (nb, m, n_theta, n_z) warm start and solution (zeros if None);
    ``adjoint`` (nb, m, 2, n_theta, n_z) the same for the adjoint fields. ``tol``:
    SOR stops when a sweep changes no value by more than tol·max|Π| (tol = 1e-12 puts
    the kernel within ~1e-10 of the exact discrete solution; 1e-8 is enough for
    forces to ~1e-7). ``omega``: SOR factor (default :func:`sor_omega`).
    """
    if cavitation not in CAVITATION:
        raise ValueError(f"cavitation must be one of {CAVITATION}, got {cavitation!r}")
    if film_start not in FILM_START:
        raise ValueError(f"film_start must be one of {FILM_START}, got {film_start!r}")
    params = np.ascontiguousarray(params, dtype=np.float64)
    states = np.ascontiguousarray(states, dtype=np.float64)
    if params.ndim != 2 or params.shape[1] != 4:
        raise ValueError(f"params must be (nb, 4) [R, L, C, mu], got {params.shape}")
    nb, m = states.shape[:2]
    if states.ndim != 3 or states.shape[0] != nb or states.shape[2] != 5 or nb != params.shape[0]:
        raise ValueError(f"states must be ({params.shape[0]}, m, 5), got {states.shape}")
    nt, nz = int(n_theta), int(n_z)
    if nt < 8 or nz < 2:
        raise ValueError(f"need n_theta >= 8 and n_z >= 2, got {nt}, {nz}")
    shape_p = (nb, m, nt, nz)
    if pressure is None:
        pressure = np.zeros(shape_p)
    _check(pressure, shape_p, "pressure")
    if adjoint is None:
        adjoint = np.zeros((nb, m, 2, nt, nz))
    _check(adjoint, (nb, m, 2, nt, nz), "adjoint")
    if out is None:
        out = np.empty((nb, m, 11))
    _check(out, (nb, m, 11), "out")
    bad = ~(np.isfinite(states).all(axis=2) & np.isfinite(params).all(axis=1)[:, None])
    if bad.any():
        states = np.where(bad[..., None], 0.0, states)
        pr = np.where(np.isfinite(params), params, 1.0)
    else:
        pr = params
    lds = pr[:, 1] / (2 * pr[:, 0])
    om = float(omega) if omega is not None else sor_omega(nt, nz, float(np.max(lds)))
    mask = _fixed_mask(fixed, nt, nz)
    ensure_taichi()
    if cavitation == "jfo":
        if mask is not None:
            raise ValueError("cavitation='jfo' has no groove (fixed-node) option")
        if film_start != "max_film":
            raise ValueError("cavitation='jfo' needs film_start='max_film' (a flooded supply "
                             f"line), got {film_start!r}")
        _solve_jfo(pr, states, out, pressure.reshape(nb * m, nt * nz),
                   adjoint.reshape(nb * m, 2 * nt * nz), _jfo_scratch(nb, m, nt, nz),
                   _coef_scratch(nb, m, nt, 5).reshape(nb * m, nt * 5), nt, nz, float(tol),
                   int(max_sweeps), om, JFO_FD_STEP)
    else:
        _solve(pr, states, out, pressure.reshape(nb * m, nt * nz),
               adjoint.reshape(nb * m, 2 * nt * nz),
               _coef_scratch(nb, m, nt).reshape(nb * m, nt * 4),
               _NO_FIXED if mask is None else mask, nt, nz, float(tol), int(max_sweeps), om,
               int(cavitation == "gumbel"), int(film_start == "max_film"), int(mask is not None))
    if bad.any():
        out[bad] = 0.0
        out[bad, 10] = 2.0
    return out


#: the ``fixed`` argument of a plain film (never read: ``grooved`` = 0).
_NO_FIXED = np.zeros((1, 1), dtype=np.int32)


def _fixed_mask(fixed, nt, nz):
    """``fixed`` as a C-contiguous int32 (n_theta, n_z) array, or None if it has no node."""
    if fixed is None:
        return None
    fixed = np.asarray(fixed, dtype=bool)
    if fixed.shape != (nt, nz):
        raise ValueError(f"fixed must be ({nt}, {nz}), got {fixed.shape}")
    return np.ascontiguousarray(fixed, dtype=np.int32) if fixed.any() else None


def _check(a, shape, name):
    if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape
            and a.flags.c_contiguous):
        raise ValueError(f"{name} must be a C-contiguous float64 array of shape {shape}")


# ------------------------------------------------------------------ force database

def table_layout(n_eps, n_alpha):
    """Offsets inside one table (relative to its start) and its total length.

    [n_eps, n_alpha, eps_max, f̄₀x, f̄₀y, ε nodes (n_eps), node data (n_eps, n_alpha, 2, 4)]
    with node data [f̃, ∂f̃/∂ε, ∂f̃/∂α, ∂²f̃/∂ε∂α] per component (x, y in the frame of
    the line of centres), f = f₀(α) + ε f̃(ε, α), f₀(α) = Rot(−α) f̄₀.
    """
    head = 5
    eps_at = head
    data_at = head + n_eps
    return dict(eps=eps_at, data=data_at, length=data_at + n_eps * n_alpha * 8)


@ti.func
def _hermite(t, h):
    """Cubic Hermite basis on [0, 1] for values (h00, h01) and slopes (h10, h11) × h."""
    t2 = t * t
    t3 = t2 * t
    return ti.Vector([2 * t3 - 3 * t2 + 1, -2 * t3 + 3 * t2, (t3 - 2 * t2 + t) * h, (t3 - t2) * h])


@ti.func
def _dhermite(t, h):
    """d/du of the basis above (u = t h)."""
    t2 = t * t
    return ti.Vector([(6 * t2 - 6 * t) / h, (-6 * t2 + 6 * t) / h,
                      3 * t2 - 4 * t + 1, 3 * t2 - 2 * t])


@ti.func
def _db_state(tab: ti.template(), off, R, L, C, mu, x, y, vx, vy, om):
    """[F, J, status] of one journal from the table at ``off`` (see tgear.elements.finite_bearing)."""
    res = ti.Vector.zero(ti.f64, 11)
    X, Y = x / C, y / C
    eps = ti.sqrt(X * X + Y * Y)
    ne = ti.cast(tab[off], ti.i32)
    na = ti.cast(tab[off + 1], ti.i32)
    emax = tab[off + 2]
    if eps >= 1.0:
        res[10] = 1.0
    elif eps > emax:
        res[10] = 3.0
    else:
        cm, sm = 1.0, 0.0
        if eps > 0.0:
            cm, sm = X / eps, Y / eps
        a, bb = (om * x - 2.0 * vy) / C, (-om * y - 2.0 * vx) / C
        r = ti.sqrt(a * a + bb * bb)
        cp, sp = 1.0, 0.0
        if r > 0.0:
            cp, sp = a / r, bb / r
        # α = θ_m + ψ
        ca = cm * cp - sm * sp
        sa = sm * cp + cm * sp
        alpha = ti.atan2(sa, ca)
        if alpha < 0.0:
            alpha += 2.0 * _PI
        # ε cell (binary search on the node list)
        lo, hi = 0, ne - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if tab[off + 5 + mid] <= eps:
                lo = mid
            else:
                hi = mid
        e0 = tab[off + 5 + lo]
        he = tab[off + 5 + lo + 1] - e0
        te = (eps - e0) / he
        ha = 2.0 * _PI / na
        ua = alpha / ha
        ia = ti.cast(ti.floor(ua), ti.i32)
        ia = ti.cast(ti.min(ti.max(ia, 0), na - 1), ti.i32)
        ta = ua - ia
        ia1 = (ia + 1) % na
        be = _hermite(te, he)
        dbe = _dhermite(te, he)
        ba = _hermite(ta, ha)
        dba = _dhermite(ta, ha)
        base = off + 5 + ne
        ft = ti.Vector.zero(ti.f64, 2)
        fte = ti.Vector.zero(ti.f64, 2)
        fta = ti.Vector.zero(ti.f64, 2)
        for c in ti.static(range(2)):
            # corner data: (ε node i, α node l) -> [f, f_ε, f_α, f_εα]
            for ie in ti.static(range(2)):
                for il in ti.static(range(2)):
                    l = ia if il == 0 else ia1
                    q = base + (((lo + ie) * na + l) * 2 + c) * 4
                    v, ve, va, vea = tab[q], tab[q + 1], tab[q + 2], tab[q + 3]
                    # tensor Hermite: value basis index ie / il, slope basis 2 + ie / 2 + il
                    ft[c] += (be[ie] * ba[il] * v + be[2 + ie] * ba[il] * ve
                              + be[ie] * ba[2 + il] * va + be[2 + ie] * ba[2 + il] * vea)
                    fte[c] += (dbe[ie] * ba[il] * v + dbe[2 + ie] * ba[il] * ve
                               + dbe[ie] * ba[2 + il] * va + dbe[2 + ie] * ba[2 + il] * vea)
                    fta[c] += (be[ie] * dba[il] * v + be[2 + ie] * dba[il] * ve
                               + be[ie] * dba[2 + il] * va + be[2 + ie] * dba[2 + il] * vea)
        # f0(α) = Rot(−α) f̄0 and its α-derivative −J Rot(−α) f̄0
        g0x, g0y = tab[off + 3], tab[off + 4]
        f0 = ti.Vector([ca * g0x + sa * g0y, -sa * g0x + ca * g0y])
        f0a = ti.Vector([f0[1], -f0[0]])
        f = f0 + eps * ft
        fa = f0a + eps * fta
        fe = ft + eps * fte                       # ∂f/∂ε
        qv = ti.Vector([-ft[1], ft[0]]) + fta     # (J f + f_α)/ε = J f̃ + f̃_α
        K = 6.0 * mu * R * R * R * R / (C * C)
        rot = ti.Matrix([[cm, -sm], [sm, cm]])
        F = K * r * (rot @ f)
        dF_e = K * r * (rot @ fe)
        dF_t = K * r * (rot @ qv)                 # (1/ε) ∂F/∂θ_m
        dF_r = K * (rot @ f)
        dF_p = K * (rot @ fa)                     # (1/r) ∂F/∂ψ
        dX = cm * dF_e - sm * dF_t
        dY = sm * dF_e + cm * dF_t
        da = cp * dF_r - sp * dF_p
        db = sp * dF_r + cp * dF_p
        for c in ti.static(range(2)):
            res[c] = F[c]
            res[2 + 4 * c] = (dX[c] + om * da[c]) / C
            res[3 + 4 * c] = (dY[c] - om * db[c]) / C
            res[4 + 4 * c] = -2.0 * db[c] / C
            res[5 + 4 * c] = -2.0 * da[c] / C
    return res


@ti.kernel
def _db_serial(work: ti.types.ndarray(dtype=ti.f64, ndim=3),
               tab: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    ti.loop_config(serialize=True)
    for t_ in range(work.shape[0] * work.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // work.shape[1]
        i = t_ % work.shape[1]
        off = ti.cast(work[b, i, 9], ti.i32)
        r = _db_state(tab, off, work[b, i, 5], work[b, i, 6], work[b, i, 7], work[b, i, 8],
                      work[b, i, 0], work[b, i, 1], work[b, i, 2], work[b, i, 3], work[b, i, 4])
        for c in ti.static(range(11)):
            work[b, i, 10 + c] = r[c]


@ti.kernel
def _db_parallel(work: ti.types.ndarray(dtype=ti.f64, ndim=3),
                 tab: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    for t_ in range(work.shape[0] * work.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // work.shape[1]
        i = t_ % work.shape[1]
        off = ti.cast(work[b, i, 9], ti.i32)
        r = _db_state(tab, off, work[b, i, 5], work[b, i, 6], work[b, i, 7], work[b, i, 8],
                      work[b, i, 0], work[b, i, 1], work[b, i, 2], work[b, i, 3], work[b, i, 4])
        for c in ti.static(range(11)):
            work[b, i, 10 + c] = r[c]


#: batches with fewer states run the serial database kernel.
SERIAL_BELOW = 1024


def database_packed(work, tables):
    """In-place database evaluation of the packed array (nb, m, 21) (module docstring).

    Columns 0–9 are read (state, [R, L, C, μ], the table offset into ``tables``),
    columns 10–20 written ([F, J, status]; status 1 for ε ≥ 1, 3 beyond the table's
    ε range: the caller solves those rows directly). Non-finite states are the
    caller's to screen (Taichi's fast math does not see NaN; the wrapper in
    :mod:`tgear.elements.finite_bearing` zeroes them and sets status 2).
    """
    if not (isinstance(work, np.ndarray) and work.dtype == np.float64 and work.ndim == 3
            and work.shape[2] == PACKED_WIDTH and work.flags.c_contiguous):
        raise ValueError(f"work must be a C-contiguous float64 (nb, m, {PACKED_WIDTH}) array")
    ensure_taichi()
    n = work.shape[0] * work.shape[1]
    (_db_serial if n < SERIAL_BELOW else _db_parallel)(work, tables)
    return work
