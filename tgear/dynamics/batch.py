"""Speeds of a sweep integrated in lock step: one kernel launch and one stacked
dense product per step for the whole batch (docs/architecture.md §7).

The B speeds of a batch share the model and the number of time steps per mesh
period, hence the step grid in mesh-period units, the resolved contact events
(:meth:`tgear.dynamics.setup.DynamicSetup.step_events`) and the revolution windows of
the steady-state criterion; only Δt, Ω and the linearised matrices differ. Each
step is the condensed Newmark step of :mod:`tgear.dynamics.integrator` for all speeds at
once:

    x̃ = x + Δt v + (½ − β) Δt² a,   ṽ = v + (1 − γ) Δt a,
    x_lin = A⁻¹F(t) + A⁻¹(c0 M + c1 C) x̃ − A⁻¹C ṽ,     (one stacked product)

A⁻¹F(t) = A⁻¹F_const + Σ m e Ω² (cos φ(t) A⁻¹e_x + sin φ(t) A⁻¹e_y) for the
imbalance; then Newton on the s condensed DOFs, g = x_S − x_S,lin + Y f_S = 0,
each speed leaving the iteration when its own residual is below the bound. The
tangent is low-rank, J = U D Uᵀ (U = diag(Q, I): the mesh's tangent basis, rank
19 of 60 for the spur mesh, and the journals' rows), so the Newton matrices
I + Y J are solved by Woodbury through the inverses of the (B, r, r) matrices
I + G D, G = UᵀYU (one stacked inversion per iteration, stacked products after
it). The forces of the speeds still iterating are one launch of
:mod:`tgear.kernels.forces` (the mesh and B × n_bearings journals). Short
bearings only (finite-length bearings run one speed at a time: :func:`batchable`).

Every speed follows its own Newton path (the mask is per speed) and the kernels
work per state, so the grouping of the speeds changes a result by rounding only
(NumPy's stacked products take other BLAS paths for other stack sizes: ~4e-13
relative). A batched sweep differs from the one-speed driver :func:`tgear.dynamics.setup.run_dynamics` only by rounding
(the products are grouped differently; tests/test_batch.py bounds the
difference). A speed whose Newton fails, or whose bearing state leaves the
clearance, leaves the batch and is reported in ``failed``: the caller reruns it
with the one-speed driver, which has the step halvings and the error messages.

Reference: N. M. Newmark (1959), see :mod:`tgear.dynamics.integrator`.
"""

from __future__ import annotations

import numpy as np

from tgear.dynamics.march import batchable, compiled_reason  # noqa: F401 (batchable: part of this API)
from tgear.dynamics.setup import (EVENT_EPS, SimulationError, Trajectory, DivergenceMonitor,
                       contact_loss, restart_time, run_schedule, tangent_basis,
                       vibration_energy)

__all__ = ["run_batch", "batch_key"]


def batch_key(setup) -> tuple:
    """Setups with equal keys can share a batch (same model, step grid, options)."""
    return (id(setup.model), setup.steps_per_mesh, setup.bearing_model, setup.mesh_model,
            setup.imbalance, setup.backend, len(setup.event_phases), setup.M.shape[0])


class _Stacked:
    """The Newmark data of one (sub-)step length ``fraction`` Δt for the B speeds."""

    def __init__(self, setups, fraction, beta, gamma):
        B = len(setups)
        s0 = setups[0]
        n, ns = s0.M.shape[0], len(s0.nl_dofs)
        nl = s0.nl_dofs
        rows = [s.unbalance.rows if s.imbalance else [] for s in setups]
        nr = len(rows[0])
        self.dt = np.array([s.dt * fraction for s in setups])
        self.c0 = 1.0 / (beta * self.dt ** 2)
        self.c1 = gamma / (beta * self.dt)
        self.PQ = np.empty((B, n, 2 * n))
        self.AF = np.empty((B, n))
        self.H = np.empty((B, n, 2 * nr))
        self.Z = np.empty((B, n, ns))
        self.phase = np.zeros((B, nr))
        self.omega = np.zeros((B, nr))
        for b, s in enumerate(setups):
            c0, c1 = self.c0[b], self.c1[b]
            Ainv = np.linalg.inv(c0 * s.M + c1 * s.C + s.K)
            self.PQ[b, :, :n] = Ainv @ (c0 * s.M + c1 * s.C)
            self.PQ[b, :, n:] = -(Ainv @ s.C)
            self.AF[b] = Ainv @ s.F_const
            for r, (ix, iy, amp, phase, w) in enumerate(rows[b]):
                self.H[b, :, 2 * r] = amp * Ainv[:, ix]
                self.H[b, :, 2 * r + 1] = amp * Ainv[:, iy]
                self.phase[b, r], self.omega[b, r] = phase, w
            self.Z[b] = Ainv[:, nl]
        self.Y = self.Z[:, nl, :]
        self.nr = nr
        self.YU = self.G = None

    def low_rank(self, U):
        """YU = Y U and G = Uᵀ Y U for the tangent basis U
        (:func:`tgear.dynamics.setup.tangent_basis`): the Newton matrices of
        :meth:`_Lockstep._iterate`."""
        self.YU = self.Y @ U
        self.G = U.T @ self.YU

    def x_lin(self, idx, xt, vt, t):
        """A⁻¹ b of the step to t (m,) for the speeds ``idx``."""
        x = _products(self.PQ, idx, np.concatenate([xt, vt], axis=1))
        x += self.AF[idx]
        if self.nr:
            ang = self.phase[idx] + self.omega[idx] * t[:, None]
            trig = np.empty((len(idx), 2 * self.nr))
            trig[:, 0::2], trig[:, 1::2] = np.cos(ang), np.sin(ang)
            x += (self.H[idx] @ trig[:, :, None])[:, :, 0]
        return x

    def back(self, idx, xl, fs):
        """x = x_lin − Z f_S."""
        return xl - _products(self.Z, idx, fs)


def _products(mats, idx, v):
    """Rows mats[b] @ v[j] for the speeds b = idx[j]: one stacked product for the
    whole batch, else one product per speed on views (a fancy-indexed copy of a
    (B, n, 2n) stack would cost more than the products)."""
    if len(idx) == len(mats) and isinstance(mats, np.ndarray):
        return (mats @ v[:, :, None])[:, :, 0]
    return np.array([mats[b] @ v[j] for j, b in enumerate(idx)]).reshape(len(idx), -1)


class _BatchForces:
    """f_S of the speeds of a batch, with what their reduced tangents are built
    from (the slice sums S of the mesh, J_b: the journals' Jacobians): the
    speeds of a call are one launch of :mod:`tgear.kernels.forces` (a
    workspace per number of states), as :class:`tgear.dynamics.setup._Forces` for one
    speed."""

    def __init__(self, setups):
        s0 = setups[0]
        self.setups = setups
        B, ns = len(setups), len(s0.nl_dofs)
        self.nm = len(s0.mesh_pos)
        self.sites = list(s0.model.bearings) if s0.bearing_model == "nonlinear" else []
        self.nb = len(self.sites)
        self.omega1 = np.array([s.omega1 for s in setups])
        self.mesh = s0.model.mesh if s0.mesh_model == "nonlinear" else None
        self.f = np.zeros((B, ns))
        self.Jb = np.zeros((B, self.nb, 2, 4))   # −∂F_film/∂(x, y, ẋ, ẏ) per journal
        nbear = len(s0.model.bearings)
        self.mesh_force = np.zeros(B)
        self.loss = np.zeros(B)
        self.line_force = np.zeros((B, s0.model.mesh.n_lines if self.mesh is not None else 0))
        self.film = np.zeros((B, nbear, 2))
        self.S = np.zeros((B, 3, self.mesh.n_slices if self.mesh is not None else 0))
        self._ws = {}
        self.Q, self.U = tangent_basis(s0)

    def _workspace(self, m):
        ws = self._ws.get(m)
        if ws is None:
            from tgear.dynamics.setup import forces_workspace
            ws = self._ws[m] = forces_workspace(self.mesh, self.sites, self.setups[0].backend, m)
        return ws

    def __call__(self, idx, xs, vs, t):
        """Forces of the speeds ``idx`` at (x_S, v_S) (m, s), times t (m,); returns
        the rows of the speeds whose bearing states are bad (a journal on the
        clearance circle, non-finite forces) as a boolean mask (m,)."""
        ws = self._workspace(len(idx))
        om = self.omega1[idx]
        ws.theta[:] = om * t
        ws.omega[:] = om
        ws.x[:] = xs
        ws.v[:] = vs
        ws.launch()
        self.f[idx] = ws.f
        if self.nb:
            self.Jb[idx] = ws.J
            self.film[idx] = ws.film
        if self.mesh is not None:
            mw = ws.mesh_ws
            self.mesh_force[idx] = mw.total_force
            self.line_force[idx] = mw.line_force
            self.loss[idx] = contact_loss(mw.counts)
            self.S[idx] = mw.slice_sums
        return (ws.status > 0.0) | ~np.isfinite(ws.outputs.sum(axis=1))

    def mesh_tangent(self, sub):
        """Qᵀ K_M Q (m, r_m, r_m) of the last evaluation of the speeds ``sub``."""
        return self.mesh.tangent_from_sums(self.S[sub])


def _inverses(M):
    """(I + G D)⁻¹ of each speed (m, r, r), stacked; a singular one gives NaN for
    that speed only (its Newton then fails and the speed leaves the batch)."""
    try:
        return np.linalg.inv(M)
    except np.linalg.LinAlgError:
        out = np.full_like(M, np.nan)
        for j in range(len(M)):
            try:
                out[j] = np.linalg.inv(M[j])
            except np.linalg.LinAlgError:
                pass
        return out


def _take(a, rows):
    """a[rows] without the copy when ``rows`` (sorted, unique) is every row."""
    return a if len(rows) == len(a) else a[rows]


class _LinStore:
    """Per speed, the step linearised at its last solution (one per step length):
    x_S, v_S, f_S there and the last factorised tangent D, J_v (journals) and
    (I + G D)⁻¹ — the first Newton iterate of the next step of that length."""

    def __init__(self, B, ns, r, nb):
        self.has = np.zeros(B, bool)
        self.x, self.v, self.f = np.zeros((B, ns)), np.zeros((B, ns)), np.zeros((B, ns))
        self.D, self.Mi = np.zeros((B, r, r)), np.zeros((B, r, r))
        self.jvb = np.zeros((B, nb, 2, 2))


class _Lockstep:
    """The state of the B speeds and the step of all of them (see module docstring)."""

    def __init__(self, setups, beta=0.25, gamma=0.5, tol=1e-7, max_iter=30, initial=None):
        self.setups = setups
        s0 = setups[0]
        self.beta, self.gamma, self.max_iter = beta, gamma, max_iter
        self.nl = s0.nl_dofs
        B, n = len(setups), s0.M.shape[0]
        self.dt = np.array([s.dt for s in setups])
        clearance = min(b.bearing.clearance for b in s0.model.bearings)
        self.tol, self.scale = tol, clearance
        self.forces = _BatchForces(setups)
        self._stacked = {}
        self.alive = np.ones(B, bool)
        self.failed = {}        # batch index -> reason
        self.iterations = np.zeros(B, int)
        self.U = np.array([s.U0 for s in setups]) if initial is None else \
            np.array([u for u, _ in initial])
        self.V = np.zeros((B, n)) if initial is None else np.array([v for _, v in initial])
        # M⁻¹ for the accelerations from the equation of motion
        self.Minv = [s.inverse_mass() for s in setups]
        self._lin = {}          # step length (in Δt) -> _LinStore
        self.prev_key = np.full(B, np.nan)   # the step length (in Δt) of each speed's last step
        idx = np.arange(B)
        self.A = self._acceleration(idx, self.U, self.V, np.zeros(B))

    def stacked(self, key):
        st = self._stacked.get(key)
        if st is None:
            st = self._stacked[key] = _Stacked(self.setups, key, self.beta, self.gamma)
            st.low_rank(self.forces.U)
        return st

    def _ut(self, v):
        """Uᵀ v for rows v (m, s)."""
        return v @ self.forces.U

    def _u(self, w):
        """U w for rows w (m, r)."""
        return w @ self.forces.U.T

    def _tangent(self, sub, c1):
        """D (m, r, r) with J = U D Uᵀ: the mesh block Qᵀ K_M Q, then per journal
        J_x + c1 J_v (2 × 2); and J_v of the journals (m, nb, 2, 2)."""
        fo = self.forces
        rm = fo.Q.shape[1]
        m, nb = len(sub), fo.nb
        D = np.zeros((m, rm + 2 * nb, rm + 2 * nb))
        if fo.mesh is not None:
            D[:, :rm, :rm] = fo.mesh_tangent(sub)
        jb = fo.Jb[sub]
        for k in range(nb):
            o = rm + 2 * k
            D[:, o:o + 2, o:o + 2] = jb[:, k, :, :2] + c1[:, :, None] * jb[:, k, :, 2:]
        return D, jb[..., 2:]

    def _solve(self, YU, D, Mi, v):
        """N⁻¹ v = v − Y U D (I + G D)⁻¹ Uᵀ v (Woodbury: N = I + Y U D Uᵀ), with
        Mi = (I + G D)⁻¹ (r × r, :func:`_inverses`): stacked products only."""
        w = Mi @ self._ut(v)[:, :, None]
        return v - (YU @ (D @ w))[:, :, 0]

    def _acceleration(self, idx, U, V, t):
        """a = M⁻¹ (F_ext − C v − K u − P f_S(u, v)) at t (the equation of motion)."""
        F = np.array([self.setups[b].external_force(t[j]) - self.setups[b].C @ V[j]
                      - self.setups[b].K @ U[j] for j, b in enumerate(idx)]).reshape(U.shape)
        if len(self.nl):
            bad = self.forces(idx, U[:, self.nl], V[:, self.nl], t)
            self._drop(idx[bad], "bearing state outside the clearance")
            F[:, self.nl] -= self.forces.f[idx]
        return _products(self.Minv, idx, F)

    def _drop(self, speeds, reason):
        for b in speeds:
            if self.alive[b]:
                self.alive[b] = False
                self.failed[int(b)] = reason

    def restart(self, idx, t):
        self.A[idx] = self._acceleration(idx, self.U[idx], self.V[idx], t)

    def step(self, idx, key, t, h, t_shift):
        """One (sub-)step of length h (= key Δt) from t for the speeds ``idx``."""
        st = self.stacked(key)
        b_, g_ = self.beta, self.gamma
        U, V, A = self.U[idx], self.V[idx], self.A[idx]
        hh = h[:, None]
        xt = U + hh * V + (0.5 - b_) * hh * hh * A
        vt = V + (1.0 - g_) * hh * A
        t_new = t + h
        xl = st.x_lin(idx, xt, vt, t_new)
        if len(self.nl):
            xs, fs, ok = self._newton(idx, key, st, xl, xt, vt, t_new + t_shift)
            xn = st.back(idx, xl, fs)
            xn[:, self.nl] = xs
            self._drop(idx[~ok], "Newton did not converge in the batch")
        else:
            xn = xl
        an = st.c0[idx, None] * (xn - xt)
        vn = vt + g_ * hh * an
        self.U[idx], self.V[idx], self.A[idx] = xn, vn, an
        return t_new

    def _newton(self, idx, key, st, xl, xt, vt, t):
        """Newton of the step for the speeds ``idx``: from the step linearised at the
        speed's last solution when its previous step had the same length (as
        :meth:`tgear.dynamics.integrator.CondensedNewmark.step`), else from x̃_S; a
        predicted start that fails is retried from x̃_S. Returns (x_S, f_S, ok)."""
        nl, nm = self.nl, self.forces.nm
        xs_lin, xt_s, vt_s = xl[:, nl], xt[:, nl], vt[:, nl]
        c1 = st.c1[idx][:, None]
        L = self._lin.get(key)
        if L is None:
            L = self._lin[key] = _LinStore(len(self.setups), len(nl), st.G.shape[1],
                                           self.forces.nb)
        start = xt_s.copy()
        pred = L.has[idx] & (self.prev_key[idx] == key)
        p = np.flatnonzero(pred)
        if len(p):
            b = idx[p]
            D, Mi = _take(L.D, b), _take(L.Mi, b)
            r = _take(L.f, b) - self._u((D @ self._ut(_take(L.x, b))[:, :, None])[:, :, 0])
            if self.forces.nb:
                z = vt_s[p] - _take(L.v, b) + c1[p] * (_take(L.x, b) - xt_s[p])
                zb = z[:, nm:].reshape(len(p), -1, 2, 1)
                r[:, nm:] += (_take(L.jvb, b) @ zb).reshape(len(p), -1)
            rhs = xs_lin[p] - (_take(st.Y, b) @ r[:, :, None])[:, :, 0]
            start[p] = self._solve(_take(st.YU, b), D, Mi, rhs)
        xs, fs, ok, lin = self._iterate(idx, st, xs_lin, xt_s, vt_s, c1, t, start, key)
        retry = np.flatnonzero(~ok & pred)
        if len(retry):
            xs2, fs2, ok2, lin2 = self._iterate(idx[retry], st, xs_lin[retry], xt_s[retry],
                                                vt_s[retry], c1[retry], t[retry],
                                                xt_s[retry].copy(), key)
            xs[retry], fs[retry], ok[retry] = xs2, fs2, ok2
            for a, a2 in zip(lin, lin2):
                a[retry] = a2
        # the linearisation the next step of this length starts from: this step's
        # last factorised tangent, or the stored one (kept) when none was factorised
        new = ok & lin[0]
        keep = ok & ~lin[0] & L.has[idx]
        j = np.flatnonzero(new | keep)
        b = idx[j]
        L.x[b] = xs[j]
        L.v[b] = vt_s[j] + c1[j] * (xs[j] - xt_s[j])
        L.f[b] = fs[j]
        j = np.flatnonzero(new)
        b = idx[j]
        L.D[b], L.jvb[b], L.Mi[b] = lin[1][j], lin[2][j], lin[3][j]
        L.has[b] = True
        self.prev_key[idx] = key
        return xs, fs, ok

    def _iterate(self, idx, st, xs_lin, xt_s, vt_s, c1, t, xs, key):
        """Newton on g = x_S − x_S,lin + Y f_S for the speeds ``idx``, masked per
        speed; the bound is that of the one-speed driver (tol · min(1, key) ·
        clearance). Returns (x_S, f_S, ok, (factorised (m,), D, J_v of the
        journals, (I + G D)⁻¹) of each speed's last factorised iteration)."""
        m, ns = xs.shape
        bound = self.tol * min(1.0, key) * self.scale
        fs = np.zeros((m, ns))
        ok = np.zeros(m, bool)
        r = st.G.shape[1]
        lin = (np.zeros(m, bool), np.zeros((m, r, r)), np.zeros((m, self.forces.nb, 2, 2)),
               np.zeros((m, r, r)))
        best_err = np.full(m, np.inf)
        best_x, best_f = xs.copy(), np.zeros((m, ns))
        broken = np.zeros(m, bool)   # a bearing state outside the clearance: no acceptance
        todo = np.arange(m)
        eye = np.eye(r)
        for _ in range(self.max_iter):
            sub = idx[todo]
            x = xs[todo]
            v = vt_s[todo] + c1[todo] * (x - xt_s[todo])
            bad = self.forces(sub, x, v, t[todo])
            f = _take(self.forces.f, sub)
            res = x - xs_lin[todo] + (_take(st.Y, sub) @ f[:, :, None])[:, :, 0]
            err = np.max(np.abs(res), axis=1)
            broken[todo[bad]] = True
            err[bad | ~np.isfinite(err)] = np.inf
            self.iterations[sub] += 1
            conv = err < bound
            fs[todo] = f
            ok[todo[conv]] = True
            better = err < best_err[todo]
            bi = todo[better]
            best_err[bi], best_x[bi], best_f[bi] = err[better], x[better], f[better]
            go = np.flatnonzero(~conv & np.isfinite(err))
            if not len(go):
                todo = todo[:0]
                break
            sub_g, k = sub[go], todo[go]
            D, jvb = self._tangent(sub_g, c1[k])
            Mi = _inverses(eye + _take(st.G, sub_g) @ D)
            lin[0][k], lin[1][k], lin[2][k], lin[3][k] = True, D, jvb, Mi
            xs[k] = x[go] - self._solve(_take(st.YU, sub_g), D, Mi, res[go])
            todo = k
        # not converged: accept the best iterate within 1e3 of the bound, as the
        # one-speed Newton does (a contact point cycling at Δ ≈ 0)
        for j in np.flatnonzero(~ok & ~broken):
            if best_err[j] < 1e3 * bound:
                xs[j], fs[j], ok[j] = best_x[j], best_f[j], True
        return xs, fs, ok, lin


def _advance(ls, idx, n, on_event):
    """Global step n (n Δt → (n + 1) Δt) of the speeds ``idx``, split at the
    resolved contact events exactly as :func:`tgear.dynamics.setup._step_with_events`
    (the events sit at the same step offsets for every speed of a batch)."""
    s0 = ls.setups[0]
    dt = ls.dt[idx]
    t0, t_end = n * dt, (n + 1) * dt
    events = s0.step_events(n)
    if not events:
        ls.step(idx, 1.0, t0, dt, 0.0)
        return t_end
    u0 = 0.0
    for u, u_before, u_after in events:
        sub = ls.alive[idx]
        idx, dt, t0 = idx[sub], dt[sub], t0[sub]
        ls.step(idx, round(u - u0, 9), t0 + u0 * dt, (u - u0) * dt,
                (u_before - u - EVENT_EPS) * dt)
        ls.restart(idx, t0 + (u_after + EVENT_EPS) * dt)
        on_event(idx)
        u0 = u
    if u0 < 1.0:
        sub = ls.alive[idx]
        idx, dt, t0 = idx[sub], dt[sub], t0[sub]
        ls.step(idx, round(1.0 - u0, 9), t0 + u0 * dt, (1.0 - u0) * dt, 0.0)
        ls.restart(idx, (n + 1) * dt)
    return t_end


class _Records:
    """Per-speed buffers: the current transient window (R and RMS of the steady
    criterion) and the recorded revolutions (the Trajectory)."""

    def __init__(self, setups, per_rev, n_rec, forces):
        s0 = setups[0]
        model = s0.model
        B, nb = len(setups), len(model.bearings)
        self.bd = s0.bearing_dofs
        pair = model.gear_pair
        self.te = s0.transmission_error   # the same coordinates for every speed of a batch
        self.win_fm = np.zeros((B, per_rev))
        self.win_fb = np.zeros((B, per_rev, nb, 2))
        self.n_rec = n_rec
        nl = forces.line_force.shape[1]
        self.rec = dict(t=np.zeros((B, n_rec)), fm=np.zeros((B, n_rec)), te=np.zeros((B, n_rec)),
                        fb=np.zeros((B, n_rec, nb, 2)), pos=np.zeros((B, n_rec, nb, 2)),
                        loss=np.zeros((B, n_rec)), lines=np.zeros((B, n_rec, nl)))
        from tgear.dynamics.march import out_layout
        self.lay = out_layout(nb, nl)
        self.linear_bearings = s0.bearing_model != "nonlinear"
        if self.linear_bearings:
            self.load = np.array([[bs.load for bs in s.static.bearings] for s in setups])
            self.Kb = np.array([[bs.K for bs in s.static.bearings] for s in setups])
            self.Cb = np.array([[bs.C for bs in s.static.bearings] for s in setups])
            self.U0b = np.array([s.U0[self.bd] for s in setups])
        self.linear_mesh = s0.mesh_model != "nonlinear"
        if self.linear_mesh:
            self.F0 = np.array([s.static.mesh_force for s in setups])
            self.kbar = np.array([float(np.mean(s.static.mesh_stiffness_curve)) for s in setups]
                                 ) * np.cos(pair.base_helix_angle)
            self.te0 = np.array([s.transmission_error(s.U0) for s in setups])

    def step_rows(self, idx, ls, t, peak):
        """The output rows (m, 1, n_out) of the step the Python lock-step has just
        taken (:func:`tgear.dynamics.march.out_layout`, as the compiled steps give them)."""
        lay, fo, nb = self.lay, ls.forces, len(self.bd)
        U, V = ls.U[idx], ls.V[idx]
        row = np.zeros((len(idx), lay["size"]))
        row[:, lay["t"]] = t
        row[:, lay["fm"]] = fo.mesh_force[idx]
        row[:, lay["te"]] = self.te(U)
        row[:, lay["film"]:lay["pos"]] = fo.film[idx].reshape(len(idx), -1)
        row[:, lay["pos"]:lay["vel"]] = U[:, self.bd].reshape(len(idx), -1)
        row[:, lay["vel"]:lay["vel"] + 2 * nb] = V[:, self.bd].reshape(len(idx), -1)
        row[:, lay["loss"]] = fo.loss[idx]
        row[:, lay["lines"]:lay["peak"]] = fo.line_force[idx]
        row[:, lay["peak"]] = peak
        return row[:, None, :]

    def film(self, idx, rows):
        """Film forces (m, N, nb, 2) of output rows (m, N, n_out): the short
        bearings', or the linearised films' about the static state."""
        lay, nb = self.lay, len(self.bd)
        m, N = rows.shape[:2]
        if not self.linear_bearings:
            return rows[:, :, lay["film"]:lay["pos"]].reshape(m, N, nb, 2)
        pos = rows[:, :, lay["pos"]:lay["vel"]].reshape(m, N, nb, 2) - self.U0b[idx, None]
        vel = rows[:, :, lay["vel"]:lay["vel"] + 2 * nb].reshape(m, N, nb, 2)
        return (-self.load[idx, None] - np.einsum("bkij,bnkj->bnki", self.Kb[idx], pos)
                - np.einsum("bkij,bnkj->bnki", self.Cb[idx], vel))

    def mesh_force(self, idx, rows):
        """F_mesh (m, N) of output rows: the contact's, or the constant stiffness's."""
        if not self.linear_mesh:
            return rows[:, :, self.lay["fm"]]
        return self.F0[idx, None] + self.kbar[idx, None] * (rows[:, :, self.lay["te"]]
                                                            - self.te0[idx, None])

    def window(self, idx, k, rows):
        """Rows (m, N) into the transient windows at positions k (N,)."""
        self.win_fm[idx[:, None], k] = self.mesh_force(idx, rows)
        self.win_fb[idx[:, None], k] = self.film(idx, rows)

    def record(self, idx, k, rows):
        """Rows (m, N) into the records at positions k (m, N)."""
        r, lay, nb = self.rec, self.lay, len(self.bd)
        m, N = rows.shape[:2]
        i = idx[:, None]
        r["t"][i, k] = rows[:, :, lay["t"]]
        r["fm"][i, k] = self.mesh_force(idx, rows)
        r["te"][i, k] = rows[:, :, lay["te"]]
        r["fb"][i, k] = self.film(idx, rows)
        r["pos"][i, k] = rows[:, :, lay["pos"]:lay["vel"]].reshape(m, N, nb, 2)
        r["loss"][i, k] = rows[:, :, lay["loss"]]
        r["lines"][i, k] = rows[:, :, lay["lines"]:lay["peak"]]


def run_batch(setups, *, record_revolutions=None, max_transient_revolutions=None,
              steady_tolerance=None, min_transient_revolutions=1.0, initial=None,
              on_finished=None, cancel=None, steady_state=None, engine="auto", progress=None):
    """Integrate the speeds of ``setups`` in lock step, each until its own steady
    state, then record it — the criterion, the shooting (``steady_state``) and
    the records of :func:`tgear.dynamics.setup.run_dynamics`, speed by speed. The
    period maps of a shooting run in lock step too (a batch shares the period
    in steps); a speed whose shooting does not converge leaves the batch (the
    one-speed driver reruns it and goes on with a transient).

    ``setups``: :class:`tgear.dynamics.setup.DynamicSetup` with one :func:`batch_key`.
    ``engine``: "compiled" runs the steps between two decisions (a revolution's
    end, a record's end) in one launch (:class:`tgear.dynamics.march.CompiledSteps`);
    "python" takes them one at a time with NumPy (:class:`_Lockstep`); "auto"
    (default) the compiled steps where they apply (:func:`tgear.dynamics.march.
    compiled_reason`: not while shooting).
    ``initial``: per speed (U, V) or None. ``on_finished(i, trajectory)`` is called
    as each speed finishes; ``progress(revolutions)`` at the end of each pinion
    revolution while a speed is in its transient (as
    :func:`tgear.dynamics.setup.run_dynamics` calls it). Returns (trajectories {i: Trajectory}, failures {i:
    (rerun, message)}): ``rerun`` is True where the batch could not step the speed
    (Newton, bearing state) and the one-speed driver should run it; False for a
    diverging response (the message says where).
    """
    from tgear.dynamics.periodic import shooting_for
    from tgear.analysis.signals import rms, steady_state_reached
    if not setups:
        return {}, {}
    if len({batch_key(s) for s in setups}) != 1:
        raise ValueError("run_batch: the setups differ in model, steps per mesh period, bearing "
                         "or mesh model, imbalance or backend; group them by batch_key")
    why = batchable(setups[0].model, setups[0].bearing_model)
    if why:
        raise ValueError(f"run_batch: {why}")
    s0 = setups[0]
    per_rev, n_rec, max_rev, tol, lag, n_period = run_schedule(
        s0, record_revolutions, max_transient_revolutions, steady_tolerance, steady_state)
    B = len(setups)
    if initial is not None and all(i is None for i in initial):
        initial = None
    if initial is not None:
        initial = [i if i is not None else (s.U0, np.zeros_like(s.U0))
                   for i, s in zip(initial, setups)]
    ls = _Lockstep(setups, initial=initial)
    rec = _Records(setups, per_rev, n_rec, ls.forces)
    static_force = np.array([s.static.mesh_force for s in setups])
    phase = np.zeros(B, int)                  # 0 transient, 1 recording, 2 finished
    rec_start = np.zeros(B, int)
    history = [[] for _ in range(B)]
    peak = np.full(B, -np.inf)
    first_sep = np.full(B, np.nan)
    sep_steps = np.zeros(B, int)
    monitors = [DivergenceMonitor(s.speed_rpm) for s in setups]
    out, failures = {}, {}
    # shooting (phase 3): each speed's Shooting, its current iterate and result
    shooters, iterates, shot = {}, {}, {}
    if n_period:
        phase[:] = 3
        for b, s in enumerate(setups):
            shooters[b] = shooting_for(s, n_period, max_rev * per_rev, tol)
            iterates[b] = np.concatenate([ls.U[b], ls.V[b]])
        ls.restart(np.arange(B), restart_time(s0, 0, ls.dt))

    step_peak = np.full(B, -np.inf)      # the Python steps' largest F_mesh at events

    def on_event(idx):
        step_peak[idx] = np.maximum(step_peak[idx], ls.forces.mesh_force[idx])

    compiled = None
    why = compiled_reason(ls, n_period) if engine != "python" else "engine='python'"
    if why is None:
        from tgear.dynamics.march import CompiledSteps
        compiled = CompiledSteps(ls, per_rev)
    elif engine == "compiled":
        raise ValueError(f"run_batch: engine='compiled' cannot run this batch: {why}")

    def finish(b, n):
        if b in shot and shot[b].converged and n_rec % n_period == 0:
            # the record integrated the shot state over whole periods: it must repeat
            ok = shooters[b].verify(np.concatenate([ls.U[b], ls.V[b]]), tol)
            shot[b] = shooters[b].result
            if not ok:   # the one-speed driver goes on with a transient
                phase[b] = 2
                ls.alive[b] = False
                failures[b] = (True, f"at {setups[b].speed_rpm:.1f} rpm: {shot[b].message}")
                return
        r = rec.rec
        fm = r["fm"][b]
        pk = max(float(np.max(fm)) if n_rec else 0.0, float(peak[b])) if n_rec else 0.0
        traj = Trajectory(r["t"][b].copy(), fm.copy(), r["te"][b].copy(), r["fb"][b].copy(),
                          r["pos"][b].copy(), r["loss"][b].copy(), r["lines"][b].copy(), pk,
                          rec_start[b] / per_rev, n, int(ls.iterations[b]), float(first_sep[b]),
                          int(sep_steps[b]), (setups[b].full(ls.U[b].copy()),
                                              setups[b].full(ls.V[b].copy())), shot.get(b))
        for key in r:
            r[key][b] = 0.0
        phase[b] = 2
        out[b] = traj
        if on_finished is not None:
            on_finished(b, traj)

    def check(b, t):
        try:
            monitors[b].check(vibration_energy(setups[b], ls.U[b], ls.V[b]), t)
            return True
        except SimulationError as exc:
            phase[b] = 2
            ls.alive[b] = False
            failures[b] = (False, str(exc))
            return False

    def shoot(idx, n):
        """The period maps of the shooting speeds ``idx`` end at step n."""
        restart = []
        for b in idx:
            nxt = shooters[b].next(iterates[b], np.concatenate([ls.U[b], ls.V[b]]))
            if nxt is not None:
                iterates[b] = nxt
            else:
                shot[b] = res = shooters[b].result
                if not res.converged:
                    phase[b] = 2
                    ls.alive[b] = False
                    failures[b] = (True, f"at {setups[b].speed_rpm:.1f} rpm: {res.message}")
                    continue
                nxt = res.state
                phase[b], rec_start[b], peak[b] = 1, n, -np.inf
            ls.U[b], ls.V[b] = np.split(nxt, 2)
            ls.prev_key[b] = np.nan     # a new state: Newton starts from the predictor
            restart.append(b)
        if restart:
            r = np.array(restart)
            ls.restart(r, restart_time(s0, n, ls.dt[r]))
            for b in r[phase[r] == 1]:
                if n_rec == 0:
                    finish(b, n)

    if max_rev * per_rev - 1e-9 <= 0:
        phase[:] = 1
        if n_rec == 0:   # nothing to integrate: the static state is the result
            for b in range(B):
                finish(b, 0)
    n = 0
    while True:
        idx = np.flatnonzero(ls.alive & (phase != 2))
        if not len(idx):
            break
        if cancel is not None and cancel.is_set():
            raise KeyboardInterrupt("cancelled")
        if compiled is not None:
            # a chunk up to the next decision: a revolution's end or a record's end
            N = per_rev - n % per_rev
            r_ = idx[phase[idx] == 1]
            if len(r_):
                N = min(N, int(np.min(rec_start[r_] + n_rec - n)))
            rows = compiled.advance(idx, n, N)
        else:
            N = 1
            step_peak[idx] = -np.inf
            t = _advance(ls, idx, n, on_event)
            rows = rec.step_rows(idx, ls, t, step_peak[idx])
        keep = ls.alive[idx]
        idx, rows = idx[keep], rows[keep]
        steps = n + np.arange(N)          # the steps' indices (each ends at (step + 1) Δt)
        n += N
        t = rows[:, -1, rec.lay["t"]]
        lost = rows[:, :, rec.lay["loss"]] >= 1.0
        if n_period:
            lost &= (phase[idx] != 3)[:, None]   # not while shooting
        has = lost.any(axis=1) & np.isnan(first_sep[idx])
        first_sep[idx[has]] = rows[has, np.argmax(lost[has], axis=1), rec.lay["t"]]
        tr, rc = phase[idx] == 0, phase[idx] == 1
        sep_steps[idx[rc]] += lost[rc].sum(axis=1)
        if tr.any():
            rec.window(idx[tr], steps % per_rev, rows[tr])
        if rc.any():
            rec.record(idx[rc], steps[None, :] - rec_start[idx[rc], None], rows[rc])
            peak[idx[rc]] = np.maximum(peak[idx[rc]], rows[rc, :, rec.lay["peak"]].max(axis=1))
        for j in np.flatnonzero(rc):
            b = idx[j]
            if n - rec_start[b] >= n_rec:
                if check(b, t[j]):
                    finish(b, n)
        if n_period and n % n_period == 0:
            shoot(idx[phase[idx] == 3], n)
        if n % per_rev == 0:
            if progress is not None and tr.any():
                progress(n / per_rev)
            for j in np.flatnonzero(tr):
                b = idx[j]
                if not check(b, t[j]):
                    continue
                history[b].append({"R": np.max(rec.win_fm[b]) / static_force[b],
                                   "rms": rms(rec.win_fb[b])})
                h = history[b]
                steady = (len(h) > lag and n >= min_transient_revolutions * per_rev
                          and steady_state_reached(h[-1 - lag], h[-1], tol))
                if steady or n >= max_rev * per_rev - 1e-9:
                    phase[b], rec_start[b], peak[b] = 1, n, -np.inf
                    if n_rec == 0:
                        finish(b, n)
    for b, reason in ls.failed.items():
        s = setups[b]
        failures[b] = (True, f"at {s.speed_rpm:.1f} rpm: {reason}")
    return out, failures
