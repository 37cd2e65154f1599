"""The compiled steps: :mod:`tgear.kernels.march` (or its NumPy twin,
:mod:`tgear.reference.march`) runs a chunk of steps of every speed of a batch —
one speed, or B speeds in lock step — in one launch.

:class:`CompiledSteps` packs a :class:`tgear.dynamics.batch.BatchState` — the
Newmark matrices per step length (:class:`tgear.dynamics.batch.StackedSteps`),
the restarts' M⁻¹, C, K, the imbalance rows, the contact-event schedule of the
mesh period (:func:`tgear.dynamics.events.mesh_period_schedule`) — into the
kernel's arrays once, and then advances the speeds of ``idx`` by N steps per
call, returning one output row per step (:func:`out_layout`: what the run
tracker, :class:`tgear.dynamics.run.RunTracker`, records). It has the interface
of the one-speed steps (:class:`tgear.dynamics.stepper.OneSpeedSteps`).
Eligible: :func:`tgear.dynamics.batch.batchable`.
"""

from __future__ import annotations

import numpy as np

from tgear.dynamics.batch import BatchState, batchable
from tgear.dynamics.events import mesh_period_schedule, restart_time

__all__ = ["CompiledSteps", "one_speed_reason", "out_layout"]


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


def one_speed_reason(setup) -> str | None:
    """None when the compiled steps can run ``setup``'s speed, else why not
    (:func:`tgear.dynamics.batch.batchable`), decided before any step."""
    return batchable(setup.model, setup.bearing_model, setup.mesh_model)


class CompiledSteps:
    """The compiled steps of the speeds of ``setups`` (one :func:`tgear.dynamics.
    batch.batch_key`) from ``initial`` (per speed (U, V)) or their static states:
    the kernel's arrays, and its chunks of steps (:meth:`advance`).

    ``max_steps``: the longest chunk (one revolution)."""

    STATUS = {1: "bearing state outside the clearance",
              2: "Newton did not converge in the batch"}

    def __init__(self, setups, max_steps: int, initial=None):
        from tgear.kernels.march import PF, PI, MarchArrays, scratch_size, step_columns
        ls = BatchState(setups, initial=initial)
        self.setups = setups
        s0 = setups[0]
        fo = ls.forces
        B, n = len(setups), s0.M.shape[0]
        s = len(ls.nl)
        nm, nb = fo.nm, fo.nb
        rm = fo.Q.shape[1]
        r = fo.U.shape[1]
        self.backend = s0.backend
        self.sched, keys = mesh_period_schedule(s0)
        K = len(keys)
        nr = len(s0.unbalance.rows) if s0.imbalance else 0
        cols = step_columns(n, nr, s)
        self.stepm = np.zeros((B, K, n, cols["width"]))
        self.YU = np.zeros((B, K, max(s, 1), max(r, 1)))
        self.G = np.zeros((B, K, max(r, 1), max(r, 1)))
        self.coef = np.zeros((B, K, 4))
        for k, key in enumerate(keys):
            st = ls.stacked(key)      # packed here: the kernel's copy is the one used
            self.stepm[:, k, :, cols["PQ"]] = st.PQ
            self.stepm[:, k, :, cols["AF"]] = st.AF[..., None]
            self.stepm[:, k, :, cols["H"]] = st.H
            self.stepm[:, k, :, cols["Z"]] = st.Z
            if s:
                self.YU[:, k, :s, :r], self.G[:, k, :r, :r] = st.YU, st.G
            self.coef[:, k] = np.stack([st.dt, st.c0, st.c1, np.full(B, key)], axis=1)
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
        self.uva = np.zeros((B, 3, n))
        self.uva[:, 0], self.uva[:, 1], self.uva[:, 2] = ls.U, ls.V, ls.A
        # the batch state's U, V, A are views of the kernel's state
        ls.U, ls.V, ls.A = self.uva[:, 0], self.uva[:, 1], self.uva[:, 2]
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
        self.arrays = MarchArrays(
            stepm=self.stepm, YU=self.YU, G=self.G, coef=self.coef, sysm=self.sysm,
            unb=self.unb, spd=self.spd, Qm=self.Qm, Wt=self.Wt, ix=self.ix, sched=self.sched,
            state=self.uva, Lv=self.Lv, Lm=self.Lm, Lj=self.Lj, ctrl=self.ctrl, scr=self.scr,
            wm=self.wm, io=self.io, bp=self.bp, out=self.out, pi=self.pi, pf=self.pf,
            has_mesh=self.has_mesh)
        self.ls = ls
        self.alive, self.failed, self.iterations = ls.alive, ls.failed, ls.iterations
        self.errors = {}

    def state(self, b: int) -> tuple:
        """(U, V) of speed b now (copies)."""
        return self.uva[b, 0].copy(), self.uva[b, 1].copy()

    def set_state(self, b: int, x, n: int) -> None:
        """Speed b restarts from x = [U, V] at the start of step n: the acceleration
        from the equation of motion; Newton's next start is the step's predictor."""
        ls = self.ls
        self.uva[b, 0], self.uva[b, 1] = np.split(np.asarray(x, float), 2)
        self.ctrl[b, 3] = -1
        idx = np.array([b])
        ls.restart(idx, restart_time(self.setups[b], n, ls.dt[idx]))

    def revive(self, b: int) -> None:
        """Speed b steps again after a failure (the caller sets a new state)."""
        self.alive[b] = True
        self.failed.pop(b, None)

    def _march(self):
        if self.backend == "taichi":
            from tgear.kernels.march import march
        else:
            from tgear.reference.march import march
        march(self.arrays)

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
            ls.drop([idx[j]], self.STATUS.get(int(status[j]), f"status {status[j]}"))
        bad = ~np.isfinite(self.uva[idx].reshape(len(idx), -1).sum(axis=1))
        ls.drop(idx[bad & (status == 0)], "the state is not finite")
        return self.out[idx, :N]
