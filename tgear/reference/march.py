"""NumPy twin of :mod:`tgear.kernels.march`: a chunk of the compiled steps.

The same arguments and arrays as the kernel (its module docstring), except
``wm``: here the forces workspace itself (:class:`tgear.reference.forces.
ForcesWorkspace`, whose ``io``, ``bp`` are the ``io``, ``bp`` given), since the
twin evaluates the forces with the forces twin. The speeds run one after the
other, each step with NumPy products: the kernel's algorithm written for one
speed at a time.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lu_factor, lu_solve

__all__ = ["march"]


def march(a):
    """The twin of :func:`tgear.kernels.march.march`: the same
    :class:`~tgear.kernels.march.MarchArrays`, the same chunk of steps."""
    (stepm, YU, G, coef, sysm, unb, spd, Qm, Wt, ix, sched, state, Lv, Lm, Lj, ctrl,
     scr, wm, io, bp, out, pi, pf, has_mesh) = a.args()
    n0, N, spm, max_iter, n, s, r, rm, nm, nb, nr, K, nk, P, E, n_out, nj = (int(v) for v in pi)
    beta, gamma, tol, scale, rb1, rb2 = (float(v) for v in pf)
    nl = ix[:s]
    bd = ix[s:s + 2 * nj]
    p_te, g_te = ix[s + 2 * nj], ix[s + 2 * nj + 1]
    ws = wm
    for b in range(state.shape[0]):
        if ctrl[b, 0] == 0 or ctrl[b, 1] != 0:
            continue
        sp = _Speed(b, stepm[b], YU[b], G[b], coef[b], sysm[b], unb[b, :nr], spd[b], Qm[:nm, :rm],
                    Wt, nl, Lv[b], Lm[b], Lj[b], ctrl[b], ws, has_mesh, max_iter, tol, scale,
                    s, r, rm, nm, nb)
        om, dt = spd[b]
        for q in range(N):
            if ctrl[b, 1] != 0:
                break
            nn = n0 + q
            row = sched[nn % spm]
            t0 = nn * dt
            peak = -1e300
            for e in range(int(row[0])):
                if ctrl[b, 1] != 0:
                    break
                key, u0, u1, shift, roff, kind = row[1 + 6 * e:7 + 6 * e]
                k, kind = int(key), int(kind)
                h = (u1 - u0) * dt
                U, V, A = state[b]
                xt = U + h * V + (0.5 - beta) * h * h * A
                vt = V + (1.0 - gamma) * h * A
                t_new = t0 + u0 * dt + h
                st = stepm[b, k]
                xl = st[:, :2 * n] @ np.concatenate([xt, vt]) + st[:, 2 * n]
                if nr:
                    ang = unb[b, :nr, 3] + unb[b, :nr, 4] * t_new
                    trig = np.empty(2 * nr)
                    trig[0::2], trig[1::2] = np.cos(ang), np.sin(ang)
                    xl += st[:, 2 * n + 1:2 * n + 1 + 2 * nr] @ trig
                Z = st[:, 2 * n + 1 + 2 * nr:]
                if s:
                    xs, fs = sp.newton(k, xl[nl], xt[nl], vt[nl], Z[nl], t_new + shift * dt, om)
                    xn = xl - Z @ fs
                    xn[nl] = xs
                else:
                    xn = xl
                an = coef[b, k, 1] * (xn - xt)
                state[b, 0], state[b, 1], state[b, 2] = xn, vt + gamma * h * an, an
                if kind > 0 and ctrl[b, 1] == 0:
                    tr = (nn + 1) * dt if kind == 2 else t0 + roff * dt
                    U, V = state[b, 0], state[b, 1]
                    F = sysm[b, :, 3 * n] - sysm[b, :, n:2 * n] @ V - sysm[b, :, 2 * n:3 * n] @ U
                    for ixr, iyr, amp, ph, w in unb[b, :nr]:
                        F[int(ixr)] += amp * np.cos(ph + w * tr)
                        F[int(iyr)] += amp * np.sin(ph + w * tr)
                    if s:
                        f, bad = sp.forces(U[nl], V[nl], tr, om)
                        if bad:
                            ctrl[b, 1] = 1
                        F[nl] -= f
                    state[b, 2] = sysm[b, :, :n] @ F
                    if kind == 1 and has_mesh:
                        peak = max(peak, float(ws.mesh_ws.total_force[b]))
            o = 3
            out[b, q, 0] = (nn + 1) * dt
            if has_mesh:
                mw = ws.mesh_ws
                out[b, q, 1] = mw.total_force[b]
                out[b, q, o + 6 * nj + 1:o + 6 * nj + 1 + nk] = mw.line_force[b]
                zone, active = mw.counts[b]
                out[b, q, o + 6 * nj] = (zone - active) / max(zone, 1.0)
            else:
                out[b, q, 1] = 0.0
                out[b, q, o + 6 * nj] = 0.0
            out[b, q, 2] = rb1 * state[b, 0, p_te] + rb2 * state[b, 0, g_te]
            out[b, q, o:o + 2 * nj] = ws.film[b].ravel() if nb else 0.0
            out[b, q, o + 2 * nj:o + 4 * nj] = state[b, 0, bd]
            out[b, q, o + 4 * nj:o + 6 * nj] = state[b, 1, bd]
            out[b, q, n_out - 1] = peak


class _Speed:
    """Newton of one speed's steps (its rows of the kernel's arrays)."""

    def __init__(self, b, stepm, YU, G, coef, sysm, unb, spd, Q, Wt, nl, Lv, Lm, Lj, ctrl, ws,
                 has_mesh, max_iter, tol, scale, s, r, rm, nm, nb):
        self.b, self.YU, self.G, self.coef = b, YU, G, coef
        self.Q, self.Wt, self.Lv, self.Lm, self.Lj, self.ctrl = Q, Wt, Lv, Lm, Lj, ctrl
        self.ws, self.has_mesh = ws, has_mesh
        self.max_iter, self.tol, self.scale = max_iter, tol, scale
        self.s, self.r, self.rm, self.nm, self.nb = s, r, rm, nm, nb

    def forces(self, x, v, t, om):
        """(f_S, bad): bad when a journal is on the clearance circle or gives a
        non-finite output (the workspace evaluates all its rows; the others'
        inputs are unchanged, so are their outputs)."""
        ws, b = self.ws, self.b
        ws.theta[b], ws.omega[b] = om * t, om
        ws.x[b], ws.v[b] = x, v
        ws.launch()
        bad = ws.status[b] > 0.0 or not np.isfinite(ws.outputs[b].sum())
        return ws.f[b].copy(), bad

    def ut(self, v):
        return np.concatenate([self.Q.T @ v[:self.nm], v[self.nm:]])

    def u(self, w):
        return np.concatenate([self.Q @ w[:self.rm], w[self.rm:]])

    def solve(self, k, D, lu, v):
        """v − Y U D (I + G D)⁻¹ Uᵀ v, ``lu``: (factors, interchanges) of I + G D."""
        return v - self.YU[k, :self.s, :self.r] @ (D @ lu_solve(lu, self.ut(v)))

    def tangent(self, c1):
        ws, b, rm, nb = self.ws, self.b, self.rm, self.nb
        D = np.zeros((self.r, self.r))
        if self.has_mesh:
            S = ws.mesh_ws.slice_sums[b].ravel()[:self.Wt.shape[1]]
            D[:rm, :rm] = (self.Wt @ S).reshape(rm, rm)
        J = ws.J[b]
        for jn in range(nb):
            o = rm + 2 * jn
            D[o:o + 2, o:o + 2] = J[jn, :, :2] + c1 * J[jn, :, 2:]
        return D, J[:, :, 2:].reshape(nb, 4).copy()

    def newton(self, k, xs_lin, xt_s, vt_s, Y, t, om):
        s, r, nm, nb = self.s, self.r, self.nm, self.nb
        c1 = self.coef[k, 2]
        bound = self.tol * min(1.0, self.coef[k, 3]) * self.scale
        ctrl, Lv, Lm, Lj = self.ctrl, self.Lv, self.Lm, self.Lj
        pred = ctrl[4 + k] != 0 and ctrl[3] == k
        start = xt_s.copy()
        if pred:
            D, Mi = Lm[k, 0, :r, :r], (Lm[k, 1, :r, :r], Lm[k, 2, 0, :r].astype(int))
            rv = Lv[k, 2, :s] - self.u(D @ self.ut(Lv[k, 0, :s]))
            z = vt_s - Lv[k, 1, :s] + c1 * (Lv[k, 0, :s] - xt_s)
            for jn in range(nb):
                o = nm + 2 * jn
                rv[o:o + 2] += Lj[k, jn].reshape(2, 2) @ z[o:o + 2]
            start = self.solve(k, D, Mi, xs_lin - Y @ rv)
        for attempt in range(2):
            x = start.copy()
            ok, lin, broken, best = False, None, False, (np.inf, None, None)
            f = np.zeros(s)
            for _ in range(self.max_iter):
                v = vt_s + c1 * (x - xt_s)
                f, bad = self.forces(x, v, t, om)
                res = x - xs_lin + Y @ f
                err = float(np.max(np.abs(res)))
                if bad or not np.isfinite(err):
                    broken = broken or bad
                    err = np.inf
                ctrl[2] += 1
                if err < bound:
                    ok = True
                    break
                if err < best[0]:
                    best = (err, x.copy(), f.copy())
                if not np.isfinite(err):
                    break
                D, jv = self.tangent(c1)
                N_ = np.eye(r) + self.G[k, :r, :r] @ D
                Mi = lu_factor(N_, check_finite=False)
                if not np.all(np.diag(Mi[0])):
                    # singular: as a NaN inverse would, it makes the
                    # next iterate non-finite (one evaluation more; broken with journals)
                    ctrl[2] += 1
                    broken = broken or nb > 0
                    break
                lin = (D, Mi, jv)
                x = x - self.solve(k, D, Mi, res)
            if not ok and not broken and best[0] < 1e3 * bound:
                ok, x, f = True, best[1], best[2]
            if ok or not pred:
                break
            start = xt_s.copy()
        if not ok:
            ctrl[1] = 2
        else:
            if lin is not None or ctrl[4 + k] != 0:
                Lv[k, 0, :s], Lv[k, 2, :s] = x, f
                Lv[k, 1, :s] = vt_s + c1 * (x - xt_s)
            if lin is not None:
                Lm[k, 0, :r, :r], Lm[k, 1, :r, :r], Lm[k, 2, 0, :r] = lin[0], lin[1][0], lin[1][1]
                Lj[k, :nb] = lin[2]
                ctrl[4 + k] = 1
        ctrl[3] = k
        return x, f
