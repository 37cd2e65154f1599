"""The state of a batch of speeds stepped in lock step (:class:`BatchState`), and
the Newmark matrices of each step length for all of them (:class:`StackedSteps`):
what the compiled steps (:mod:`tgear.dynamics.march`) pack into their arrays.

The B speeds of a batch share the model and the number of time steps per mesh
period, hence the step grid in mesh-period units, the resolved contact events
(:mod:`tgear.dynamics.events`) and the revolution windows of the steady-state
criterion; only Δt, Ω and the linearised matrices differ. Each step is the
condensed Newmark step of :mod:`tgear.dynamics.integrator` for all speeds:

    x̃ = x + Δt v + (½ − β) Δt² a,   ṽ = v + (1 − γ) Δt a,
    x_lin = A⁻¹F(t) + A⁻¹(c0 M + c1 C) x̃ − A⁻¹C ṽ,

A⁻¹F(t) = A⁻¹F_const + Σ m e Ω² (cos φ(t) A⁻¹e_x + sin φ(t) A⁻¹e_y) for the
imbalance; then Newton on the s condensed DOFs, g = x_S − x_S,lin + Y f_S = 0,
each speed leaving the iteration when its own residual is below the bound. The
tangent is low-rank, J = U D Uᵀ (U = diag(Q, I): the mesh's tangent basis, rank
19 of 60 for the spur mesh, and the journals' rows), so the Newton matrices
I + Y J are solved by Woodbury through the (r, r) matrices I + G D, G = UᵀYU.
Short bearings only (finite-length bearings run one speed at a time:
:func:`batchable`).

Reference: N. M. Newmark (1959), see :mod:`tgear.dynamics.integrator`.
"""

from __future__ import annotations

import numpy as np

from tgear.dynamics.forces import BatchForces

__all__ = ["BatchState", "StackedSteps", "batch_key", "batchable"]


def batch_key(setup) -> tuple:
    """Setups with equal keys can share a batch (same model, step grid, options)."""
    return (id(setup.model), setup.steps_per_mesh, setup.bearing_model, setup.mesh_model,
            setup.imbalance, setup.backend, len(setup.event_phases), setup.M.shape[0])


def batchable(model, bearing_model="nonlinear", mesh_model="nonlinear") -> str | None:
    """None when the model's speeds can be stepped in lock step by the compiled
    steps, else why not (a message): the nonlinear finite-length bearings have no
    batched evaluation (linear bearings are part of the linear structure), and a
    mesh grid too fine for the slice-product table is evaluated one speed at a time."""
    if bearing_model == "nonlinear" and any(b.bearing.finite_length for b in model.bearings):
        return "finite-length bearings are evaluated one speed at a time"
    if mesh_model == "nonlinear" and not model.mesh.slice_table_fits:
        return "the mesh grid is too fine for the slice-product table"
    return None


class StackedSteps:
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
        the compiled steps."""
        self.YU = self.Y @ U
        self.G = U.T @ self.YU


class BatchState:
    """U, V, A of the B speeds, which of them are still stepping (``alive``, the
    reason of each that left in ``failed``), the Newton evaluations per speed,
    the forces of the restarts (:class:`tgear.dynamics.forces.BatchForces`) and the
    step matrices per step length (:meth:`stacked`)."""

    def __init__(self, setups, beta=0.25, gamma=0.5, tol=1e-7, max_iter=30, initial=None):
        self.setups = setups
        s0 = setups[0]
        self.beta, self.gamma, self.max_iter = beta, gamma, max_iter
        self.nl = s0.nl_dofs
        B, n = len(setups), s0.M.shape[0]
        self.dt = np.array([s.dt for s in setups])
        clearance = min(b.bearing.clearance for b in s0.model.bearings)
        self.tol, self.scale = tol, clearance
        self.forces = BatchForces(setups)
        self.alive = np.ones(B, bool)
        self.failed = {}        # batch index -> reason
        self.iterations = np.zeros(B, int)
        self.U = np.array([s.U0 for s in setups]) if initial is None else \
            np.array([u for u, _ in initial])
        self.V = np.zeros((B, n)) if initial is None else np.array([v for _, v in initial])
        # M⁻¹ for the accelerations from the equation of motion
        self.Minv = [s.inverse_mass() for s in setups]
        self.A = self.acceleration(np.arange(B), self.U, self.V, np.zeros(B))

    def stacked(self, key) -> StackedSteps:
        """The step matrices of the step length ``key`` Δt for every speed."""
        st = StackedSteps(self.setups, key, self.beta, self.gamma)
        st.low_rank(self.forces.U)
        return st

    def acceleration(self, idx, U, V, t):
        """a = M⁻¹ (F_ext − C v − K u − P f_S(u, v)) at t (the equation of motion)."""
        F = np.array([self.setups[b].external_force(t[j]) - self.setups[b].C @ V[j]
                      - self.setups[b].K @ U[j] for j, b in enumerate(idx)]).reshape(U.shape)
        if len(self.nl):
            bad = self.forces(idx, U[:, self.nl], V[:, self.nl], t)
            self.drop(idx[bad], "bearing state outside the clearance")
            F[:, self.nl] -= self.forces.f[idx]
        return np.array([self.Minv[b] @ F[j] for j, b in enumerate(idx)]).reshape(len(idx), -1)

    def drop(self, speeds, reason):
        """The speeds ``speeds`` leave the batch, with ``reason``."""
        for b in speeds:
            if self.alive[b]:
                self.alive[b] = False
                self.failed[int(b)] = reason

    def restart(self, idx, t):
        """The accelerations of the speeds ``idx`` from the equation of motion at t."""
        self.A[idx] = self.acceleration(idx, self.U[idx], self.V[idx], t)
