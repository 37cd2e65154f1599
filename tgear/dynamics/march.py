"""The lock-step batch's steps compiled: :mod:`tgear.kernels.march` (or its
NumPy twin, :mod:`tgear.reference.march`) runs a chunk of steps of every speed
of a batch in one launch.

:class:`CompiledSteps` packs a :class:`tgear.dynamics.batch._Lockstep` — its per-step-
length matrices (:class:`tgear.dynamics.batch._Stacked`), the restarts' M⁻¹, C, K, the
imbalance rows, the contact-event schedule of the mesh period — into the
kernel's arrays once, and then advances the speeds of ``idx`` by N steps per
call, returning one output row per step (:func:`out_layout`:
the quantities :func:`tgear.dynamics.batch.run_batch` records). The lock-step's U, V, A
become views of the kernel's state, so the batch driver reads the states
between chunks as before. Eligible: :func:`compiled_reason`.
"""

from __future__ import annotations

import numpy as np

from tgear.dynamics.setup import EVENT_EPS

__all__ = ["CompiledSteps", "batchable", "compiled_reason", "out_layout"]


def out_layout(nb: int, nk: int) -> dict:
    """Column offsets of a step's output row: [t, F_mesh, transmission error, film
    forces (2 n_b), journal positions (2 n_b), journal velocities (2 n_b),
    contact loss, force per line (n_k), the largest F_mesh at the step's events]."""
    o = {"t": 0, "fm": 1, "te": 2, "film": 3}
    o["pos"] = o["film"] + 2 * nb
    o["vel"] = o["pos"] + 2 * nb
    o["loss"] = o["vel"] + 2 * nb
    o["lines"] = o["loss"] + 1
    o["peak"] = o["lines"] + nk
    o["size"] = o["peak"] + 1
    return o


def compiled_reason(ls, n_period) -> str | None:
    """None when the lock-step ``ls`` can run compiled, else why not."""
    return _reason(n_period, ls.forces.mesh)


def batchable(model, bearing_model="nonlinear") -> str | None:
    """None when the model's sweeps with ``bearing_model`` can be batched, else why
    not (a message): the nonlinear finite-length bearings have no batched
    evaluation (linear bearings are part of the linear structure)."""
    from tgear.elements.finite_bearing import FiniteBearing
    if bearing_model != "nonlinear":
        return None
    if any(isinstance(b.bearing, FiniteBearing) for b in model.bearings):
        return "finite-length bearings are evaluated one speed at a time"
    return None


def one_speed_reason(setup, **run_options) -> str | None:
    """None when the compiled steps can run ``setup``'s speed alone
    (``run_options`` as :func:`tgear.dynamics.batch.run_batch` takes them:
    ``record_revolutions``, ``max_transient_revolutions``, ``steady_tolerance``),
    else why not — the checks of :func:`tgear.dynamics.batch.run_batch` and
    :func:`compiled_reason`, made before any step."""
    from tgear.dynamics.setup import run_schedule
    why = batchable(setup.model, setup.bearing_model)
    if why:
        return why
    n_period = run_schedule(setup, run_options.get("record_revolutions"),
                            run_options.get("max_transient_revolutions"),
                            run_options.get("steady_tolerance"))[5]
    return _reason(n_period, setup.model.mesh if setup.mesh_model == "nonlinear" else None)


def _reason(n_period, mesh) -> str | None:
    if n_period:
        return "the periodic steady state (shooting) steps one step at a time"
    if mesh is not None and not mesh.slice_table_fits:
        return "the mesh grid is too fine for the slice-product table"
    return None


def schedule(s0) -> tuple:
    """(sched (spm, 1 + 6 E), step lengths [1.0, …]) of the mesh period: per step,
    its sub-steps (key, u0, u, time shift, restart offset, restart kind) as
    :func:`tgear.dynamics.batch._advance` takes them (:meth:`DynamicSetup.step_events`)."""
    spm = s0.steps_per_mesh
    keys = [1.0]
    rows = []
    for p in range(spm):
        subs = []
        events = s0.step_events(p)
        if not events:
            subs.append((1.0, 0.0, 1.0, 0.0, 0.0, 0))
        else:
            u0 = 0.0
            for u, u_before, u_after in events:
                subs.append((round(u - u0, 9), u0, u, u_before - u - EVENT_EPS,
                             u_after + EVENT_EPS, 1))
                u0 = u
            if u0 < 1.0:
                subs.append((round(1.0 - u0, 9), u0, 1.0, 0.0, 1.0, 2))
        rows.append(subs)
        for sub in subs:
            if sub[0] not in keys:
                keys.append(sub[0])
    E = max(len(r) for r in rows)
    sched = np.zeros((spm, 1 + 6 * E))
    for p, subs in enumerate(rows):
        sched[p, 0] = len(subs)
        for e, (key, u0, u, shift, roff, kind) in enumerate(subs):
            sched[p, 1 + 6 * e:7 + 6 * e] = (keys.index(key), u0, u, shift, roff, kind)
    return sched, keys


class CompiledSteps:
    """The kernel's arrays for the lock-step ``ls`` and its chunks of steps.

    ``max_steps``: the longest chunk (one revolution)."""

    STATUS = {1: "bearing state outside the clearance",
              2: "Newton did not converge in the batch"}

    def __init__(self, ls, max_steps: int):
        from tgear.kernels.march import PF, PI, scratch_size
        setups = ls.setups
        s0 = setups[0]
        fo = ls.forces
        B, n = len(setups), s0.M.shape[0]
        s = len(ls.nl)
        nm, nb = fo.nm, fo.nb
        rm = fo.Q.shape[1]
        r = fo.U.shape[1]
        self.backend = s0.backend
        self.sched, keys = schedule(s0)
        K = len(keys)
        nr = len(s0.unbalance.rows) if s0.imbalance else 0
        W1 = 2 * n + 1 + 2 * nr + s
        self.stepm = np.zeros((B, K, n, W1))
        self.YU = np.zeros((B, K, max(s, 1), max(r, 1)))
        self.G = np.zeros((B, K, max(r, 1), max(r, 1)))
        self.coef = np.zeros((B, K, 4))
        for k, key in enumerate(keys):
            st = ls.stacked(key)
            self.stepm[:, k, :, :2 * n] = st.PQ
            self.stepm[:, k, :, 2 * n] = st.AF
            self.stepm[:, k, :, 2 * n + 1:2 * n + 1 + 2 * nr] = st.H
            self.stepm[:, k, :, 2 * n + 1 + 2 * nr:] = st.Z
            if s:
                self.YU[:, k, :s, :r], self.G[:, k, :r, :r] = st.YU, st.G
            self.coef[:, k] = np.stack([st.dt, st.c0, st.c1, np.full(B, key)], axis=1)
            ls._stacked.pop(key)        # the kernel's copy is the one used
        self.sysm = np.zeros((B, n, 3 * n + 1))
        self.unb = np.zeros((B, max(nr, 1), 5))
        for b, su in enumerate(setups):
            self.sysm[b, :, :n] = ls.Minv[b]
            self.sysm[b, :, n:2 * n] = su.C
            self.sysm[b, :, 2 * n:3 * n] = su.K
            self.sysm[b, :, 3 * n] = su.F_const
            for i, row in enumerate(su.unbalance.rows if nr else []):
                self.unb[b, i] = row
        self.spd = np.stack([fo.omega1, ls.dt], axis=1)
        self.Qm = np.zeros((max(nm, 1), max(rm, 1)))
        P, nk = 0, 0
        self.Wt = np.zeros((1, 1))
        if fo.mesh is not None:
            self.Qm[:nm, :rm] = fo.Q
            self.Wt = np.ascontiguousarray(fo.mesh._slice_products().T)
            P = self.Wt.shape[1]
        nk = fo.line_force.shape[1]
        p_te, g_te, rb1, rb2 = s0.te_terms
        self.ix = np.concatenate([np.asarray(ls.nl, np.int32).ravel(),
                                  np.asarray(s0.bearing_dofs, np.int32).ravel(),
                                  [p_te, g_te]]).astype(np.int32)
        self.state = np.zeros((B, 3, n))
        self.state[:, 0], self.state[:, 1], self.state[:, 2] = ls.U, ls.V, ls.A
        ls.U, ls.V, ls.A = self.state[:, 0], self.state[:, 1], self.state[:, 2]
        self.Lv = np.zeros((B, K, 3, max(s, 1)))
        self.Lm = np.zeros((B, K, 3, max(r, 1), max(r, 1)))
        self.Lj = np.zeros((B, K, max(nb, 1), 4))
        self.ctrl = np.zeros((B, 4 + K), np.int32)
        self.ctrl[:, 2] = ls.iterations
        self.ctrl[:, 3] = -1
        self.scr = np.zeros((B, scratch_size(n, s, r, nb)))
        self.ws = fo._workspace(B) if s else None
        self.wm = np.zeros(1)
        if self.ws is not None:   # the kernel reads the mesh work array; the twin, the workspace
            if self.backend != "taichi":
                self.wm = self.ws
            elif self.ws.mesh_ws is not None:
                self.wm = self.ws.mesh_ws.work
        self.io = self.ws.io if self.ws is not None else np.zeros((B, 1))
        self.bp = self.ws.bp if self.ws is not None else np.zeros((1, 5))
        nj = len(s0.model.bearings)
        self.lay = out_layout(nj, nk)
        self.out = np.zeros((B, max_steps, self.lay["size"]))
        E = (self.sched.shape[1] - 1) // 6
        self.pi = np.array([0, 0, s0.steps_per_mesh, ls.max_iter, n, s, r, rm, nm, nb, nr, K,
                            nk, P, E, self.lay["size"], nj], np.int32)
        assert len(self.pi) == len(PI)
        self.pf = np.array([ls.beta, ls.gamma, ls.tol, ls.scale, rb1, rb2])
        assert len(self.pf) == len(PF)
        self.has_mesh = fo.mesh is not None
        self.ls = ls

    def _march(self):
        if self.backend == "taichi":
            from tgear.kernels.march import march
        else:
            from tgear.reference.march import march
        march(self.stepm, self.YU, self.G, self.coef, self.sysm, self.unb, self.spd, self.Qm,
              self.Wt, self.ix, self.sched, self.state, self.Lv, self.Lm, self.Lj, self.ctrl,
              self.scr, self.wm, self.io, self.bp, self.out, self.pi, self.pf, self.has_mesh)

    def advance(self, idx, n0: int, N: int) -> np.ndarray:
        """Steps n0 … n0 + N − 1 of the speeds ``idx``: their output rows (m, N,
        n_out). A speed the kernel could not
        step, or whose state is not finite, leaves the lock-step (``ls.alive``)
        with the reason."""
        ls = self.ls
        if N > self.out.shape[1]:
            raise ValueError(f"a chunk of {N} steps: at most {self.out.shape[1]}")
        self.ctrl[:, 0] = 0
        self.ctrl[idx, 0] = 1
        self.ctrl[idx, 1] = 0
        self.pi[0], self.pi[1] = n0, N
        self._march()
        ls.iterations[idx] = self.ctrl[idx, 2]
        status = self.ctrl[idx, 1]
        for j in np.flatnonzero(status):
            ls._drop([idx[j]], self.STATUS.get(int(status[j]), f"status {status[j]}"))
        bad = ~np.isfinite(self.state[idx].reshape(len(idx), -1).sum(axis=1))
        ls._drop(idx[bad & (status == 0)], "the state is not finite")
        return self.out[idx, :N]
