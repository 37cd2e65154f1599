"""The nonlinear forces f_S(x_S, v_S, t) of the condensed Newton — the mesh and the
nonlinear bearings — for one speed (:class:`SpeedForces`) or the speeds of a
batch (:class:`BatchForces`): one launch of :mod:`tgear.kernels.forces` (or its
NumPy twin) per evaluation, with the reduced tangents the Newton matrices take.
"""

from __future__ import annotations

import math

import numpy as np

from tgear.elements.bearing import BearingBatch, journal_error

__all__ = ["SpeedForces", "BatchForces", "MixedBearingBatch", "bearing_batch", "contact_loss",
           "film_forces", "forces_workspace", "tangent_basis"]


def tangent_basis(s) -> tuple:
    """(Q, U): the mesh's tangent basis Q (:meth:`GearMesh.tangent_basis`; empty
    for a linear mesh) and U = diag(Q, I) (s, r) over the nonlinear DOFs (the mesh
    block, then the journals' rows): the nonlinear forces' tangents are
    U D Uᵀ with r × r matrices D."""
    nm, n = len(s.mesh_pos), len(s.nl_dofs)
    Q = s.model.mesh.tangent_basis()[0] if s.mesh_model == "nonlinear" else np.zeros((0, 0))
    rm = Q.shape[1]
    U = np.zeros((n, rm + n - nm))
    U[:nm, :rm] = Q
    U[nm:, rm:] = np.eye(n - nm)
    return Q, U


def forces_workspace(mesh, sites, backend, m=1):
    """The nonlinear forces of m states in one launch (:mod:`tgear.kernels.forces`,
    or its NumPy twin): the mesh (None: a linear mesh) and the short bearings of
    the bearing sites ``sites`` (empty: linear bearings)."""
    if backend == "taichi":
        from tgear.kernels.forces import ForcesWorkspace
    else:
        from tgear.reference.forces import ForcesWorkspace
    return ForcesWorkspace(mesh, [b.bearing for b in sites], [b.spin for b in sites], m)


def contact_loss(counts):
    """Share of the zone's points out of contact, from the kernels' counts
    (…, 2) [points in the zone, points in contact] (1: loss of mesh)."""
    return (counts[..., 0] - counts[..., 1]) / np.maximum(counts[..., 0], 1.0)


class SpeedForces:
    """f_S(x_S, v_S, t) of the condensed Newton: mesh + nonlinear bearings.

    A call is one launch of :mod:`tgear.kernels.forces` (mesh and short bearings;
    finite-length bearings, when the model has any, through their own batch) and
    returns (f, tangent): ``tangent()`` builds the reduced tangents (D_x, D_v or
    None) of that evaluation, only when Newton factorises
    (``CondensedNewmark(basis=)``): with U = diag(Q, I) (Q the mesh's tangent
    basis, :meth:`GearMesh.tangent_basis`; the identity on the journals' rows),
    J_x = U D_x Uᵀ and J_v = U D_v Uᵀ, D_x holding Qᵀ K_M Q
    (:meth:`GearMesh.tangent_from_sums` of the kernel's slice sums) and the
    journals' 2 × 2 stiffness blocks, D_v their damping blocks.

    The last evaluation's mesh force, force per line, contact loss and film
    forces are kept for recording. The returned arrays are reused by the next
    call.
    """

    def __init__(self, s):
        self.s = s
        self.n = len(s.nl_dofs)
        self.nm = len(s.mesh_pos)
        self.mesh = s.model.mesh if s.mesh_model == "nonlinear" else None
        sites = list(s.model.bearings) if s.bearing_model == "nonlinear" else []
        finite = any(b.bearing.finite_length for b in sites)
        self.names = [b.name for b in sites]
        self.ws = forces_workspace(self.mesh, [] if finite else sites, s.backend)
        self.ws.omega[0] = s.omega1
        # finite-length bearings (rare): every journal through bearing_batch
        self.batch = bearing_batch([b.bearing for b in sites], s.backend) if finite else None
        self.states = np.zeros((len(sites), 1, 5))
        self.states[:, 0, 4] = [b.spin * s.omega1 for b in sites]
        self.f = self.ws.f[0] if self.batch is None else np.zeros(self.n)
        self._outputs = self.ws.outputs[0]
        self._film = np.zeros((len(s.model.bearings), 2))
        self._jb = self.ws.J[0] if self.batch is None else np.zeros((len(sites), 2, 4))
        self.Q, self.basis = tangent_basis(s)
        rm = self.Q.shape[1]
        nj = self.n - self.nm                      # the journals' rows
        r = rm + nj
        self.dx = np.zeros((r, r))
        self.dv = np.zeros((r, r))
        # the 2×2 journal blocks of D_x, D_v as one fancy index (nb, 2, 2)
        a = rm + 2 * np.arange(nj // 2)[:, None, None]
        self._rows = a + np.arange(2)[None, :, None]
        self._cols = a + np.arange(2)[None, None, :]
        self._rm = rm

    def __call__(self, xs, vs, t):
        """(f, tangent) at (x_S, v_S, t) (class docstring)."""
        ws = self.ws
        ws.theta[0] = self.s.omega1 * t
        if self.batch is None:
            ws.x[0] = xs
            ws.v[0] = vs
        else:
            ws.x[0] = xs[:self.nm]
        ws.launch()
        # one sum over the journals' outputs: a journal on the clearance circle,
        # or a non-finite film force (non-finite input, or an overflow) is a
        # BearingError
        if ws.status[0] != 0.0 or not math.isfinite(self._outputs.sum()):
            journal_error(ws, self.names)
        if self.batch is not None:
            self._finite(xs, vs)
        return self.f, self.tangent

    def _finite(self, xs, vs):
        """The journals through the bearing batch (finite-length bearings)."""
        nm, nb = self.nm, len(self.states)
        self.f[:nm] = self.ws.f[0]
        self.states[:, 0, 0:2] = xs[nm:].reshape(nb, 2)
        self.states[:, 0, 2:4] = vs[nm:].reshape(nb, 2)
        F, J = self.batch.evaluate(self.states)
        self.f[nm:] = -F[:, 0, :].ravel()
        self._jb[:] = -J[:, 0]
        self._film = F[:, 0, :].copy()

    def tangent(self):
        """(D_x, D_v or None) of the last evaluation (reused arrays)."""
        rm = self._rm
        if self.mesh is not None:
            self.dx[:rm, :rm] = self.mesh.tangent_from_sums(self.ws.mesh_ws.slice_sums[0])
        if not len(self._jb):
            return self.dx, None
        self.dx[self._rows, self._cols] = self._jb[:, :, :2]
        self.dv[self._rows, self._cols] = self._jb[:, :, 2:]
        return self.dx, self.dv

    @property
    def mesh_force(self) -> float:
        return float(self.ws.mesh_ws.total_force[0]) if self.mesh is not None else 0.0

    @property
    def line_force(self) -> np.ndarray:
        return self.ws.mesh_ws.line_force[0] if self.mesh is not None else np.zeros(0)

    @property
    def loss(self) -> float:
        """Share of the zone's points out of contact (1: loss of mesh)."""
        return 0.0 if self.mesh is None else float(contact_loss(self.ws.mesh_ws.counts[0]))

    @property
    def separated(self) -> bool:
        """Every point of the zone out of contact (loss of mesh; ``loss`` = 1)."""
        if self.mesh is None:
            return False
        counts = self.ws.mesh_ws.counts
        return counts[0, 1] == 0.0 and counts[0, 0] > 0.0

    @property
    def film(self) -> np.ndarray:
        return self._film if self.batch is not None or not self.ws.n_b else self.ws.film[0]


class MixedBearingBatch:
    """Short and finite bearings in one call: each kind through its own batch."""

    def __init__(self, bearings, backend):
        from tgear.elements.finite_bearing import FiniteBearingBatch
        self.fin = [k for k, b in enumerate(bearings) if b.finite_length]
        self.sho = [k for k, b in enumerate(bearings) if k not in self.fin]
        self.bs = BearingBatch([bearings[k] for k in self.sho], 1, backend=backend) if self.sho else None
        self.bf = FiniteBearingBatch([bearings[k] for k in self.fin], 1, backend=backend)
        nb = len(bearings)
        self.F = np.zeros((nb, 1, 2))
        self.J = np.zeros((nb, 1, 2, 4))

    def evaluate(self, states):
        for idx, batch in ((self.sho, self.bs), (self.fin, self.bf)):
            if idx:
                F, J = batch.evaluate(states[idx])
                self.F[idx], self.J[idx] = F, J
        return self.F, self.J


def bearing_batch(bearings, backend):
    """The hot-path evaluator of the model's bearings (short, finite or mixed)."""
    if any(b.finite_length for b in bearings):
        return MixedBearingBatch(bearings, backend)
    return BearingBatch(bearings, 1, backend=backend)


def film_forces(s, U, V, forces: SpeedForces):
    """Film forces on the journals (nb, 2): the last evaluation's (a reused view),
    or those of the linearised films."""
    if s.bearing_model == "nonlinear":
        return forces.film
    out = np.empty((len(s.model.bearings), 2))
    for i, (site, bs) in enumerate(zip(s.model.bearings, s.static.bearings)):
        d = site.dofs[:2]
        d = s.index(d)
        out[i] = -bs.load - bs.K @ (U[d] - s.U0[d]) - bs.C @ V[d]
    return out


class BatchForces:
    """f_S of the speeds of a batch, with what their reduced tangents are built
    from (the slice sums S of the mesh, J_b: the journals' Jacobians): the
    speeds of a call are one launch of :mod:`tgear.kernels.forces` (a
    workspace per number of states), as :class:`SpeedForces` for one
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
