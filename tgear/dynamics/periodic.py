"""Periodic steady state by shooting: P(x) = x over one forcing period.

Under forcing of period T (the mesh period; the pinion's or the gear's
revolution when it carries an imbalance or pitch errors; the hunting period with
both: :func:`forcing_period_meshes`) a stable response settles to a T-periodic
state. Its state at t = 0, x* = (U*, V*), is a fixed point of the
period map P: the state after integrating one period T = N Δt from x with the
time integration of :mod:`tgear.dynamics.setup` (Newmark, Newton, contact events).
A transient reaches x* as fast as its slowest mode decays, which under 3 %
modal damping takes several revolutions; shooting solves P(x) = x directly
(T. J. Aprille, T. N. Trick, "Steady-state analysis of nonlinear circuits with
periodic inputs", Proc. IEEE 60 (1972) 108–114, eq. (6)).

Newton's matrix I − ∂P/∂x is replaced by the constant I − Φ̄, Φ̄ = T_h^N the
monodromy matrix of the Newmark recursion of the system linearised about the
static state (bearing films' K_b, C_b; the mesh tangent averaged over one mesh
period). The chord map

    G(x) = x + (I − Φ̄)⁻¹ (P(x) − x)

would be Newton's if the response were linear with the mean mesh stiffness; its
fixed point is x*. It is accelerated by Anderson mixing (type II, memory m):
x_{k+1} = x_k + f_k − (ΔX_k + ΔF_k) γ_k, γ_k = argmin ‖f_k − ΔF_k γ‖,
f_k = G(x_k) − x_k (D. G. Anderson, "Iterative procedures for nonlinear
integral equations", J. ACM 12 (1965) 547–560; H. F. Walker, P. Ni, "Anderson
acceleration for fixed-point iterations", SIAM J. Numer. Anal. 49 (2011)
1715–1735, Algorithm AA).

The norm is the energy scaling ‖x‖² = Σ K_ii U_i² + M_ii V_i² (every
coordinate in √J); converged when ‖P(x) − x‖ ≤ tol ‖P(x) − x_s‖ (x_s the static
state): the periodic orbit's state repeats to ``tol`` of its vibration. Like
Newton, shooting can converge onto an unstable periodic orbit: the caller
integrates a record of whole periods from x* and checks that it repeats
(:meth:`Shooting.verify`).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import gcd

import numpy as np

__all__ = ["forcing_period_meshes", "newmark_step_matrix", "linear_tangent", "linear_monodromy",
           "rigid_modes", "LinearShooting", "PeriodicResult", "Shooting",
           "solve_periodic", "anderson_step", "periodic_steps", "shooting_for"]

#: Anderson memory (previous iterates kept in the least-squares mixing).
ANDERSON_MEMORY = 6
#: At most this many period maps (then the transient goes on from the best state).
MAX_PERIODS = 40
#: The shooting's tolerance as a fraction of the steady tolerance on R and RMS.
TOLERANCE_FRACTION = 0.1
#: The vibration a residual is measured against is at least this fraction of the
#: static state's norm (a constant forcing: nothing vibrates).
VIBRATION_FLOOR = 1e-9
#: Rigid-body modes: |ω²| below this fraction of max K_ii / M_ii. Rounding puts a
#: free rotation at ~1e-16 of it (paper spur: ω² = −4e-5 against 3e11); 1e-12 keeps
#: four orders from that and counts no mode above 0.1 Hz there as rigid (bordering
#: a physical mode out would hide it from the chord step and the norm).
RIGID_REL = 1e-12


def forcing_period_meshes(model, imbalance: bool = True, mesh: bool = True) -> int:
    """The forcing period in mesh periods: 1 (the mesh: its stiffness and
    modifications repeat every base pitch), times Z1 when a pinion tooth differs
    from the others (its pitch error) or the pinion carries an imbalance, Z2 for
    the gear's; both give their least common multiple Z1 Z2 / gcd (the hunting
    period). ``mesh``: False for a constant (linear) mesh, whose pitch errors do
    not act."""
    op, pair, g = model.config.operating, model.gear_pair, model.config.gear
    n = 1
    errors = (model.mesh.e1, model.mesh.e2) if mesh else (np.zeros(1), np.zeros(1))
    runout = (g.runout_pinion, g.runout_gear) if mesh else (0.0, 0.0)
    for e, err, run, z in ((op.imbalance_pinion, errors[0], runout[0], pair.z1),
                           (op.imbalance_gear, errors[1], runout[1], pair.z2)):
        if (imbalance and e > 0.0) or np.ptp(err) > 0.0 or run > 0.0:
            n = n * z // gcd(n, z)
    return int(n)


STEADY_STATE_MODES = ("auto", "periodic", "transient")


def periodic_steps(s, mode: str, max_transient_revolutions: float):
    """Time steps of one forcing period when the steady state is to be found by
    shooting, else None. ``mode``: "transient" (never), "periodic" (always; an
    error when the period exceeds ``max_transient_revolutions``), "auto" (where
    the period is shorter than a pinion revolution and within the budget, i.e.
    the mesh period: no imbalance, no pitch errors; over a revolution the
    shooting needs as many periods as the transient needs windows, 3 at
    2000–6000 rpm, ``tgear bench --only steady``). Nothing to shoot (None) when
    no transient is asked for, or the forcing is constant (a linear mesh and no
    imbalance: the static state is the answer)."""
    if mode not in STEADY_STATE_MODES:
        raise ValueError(f"solver.steady_state = {mode!r}: allowed {', '.join(STEADY_STATE_MODES)}")
    if mode == "transient" or not max_transient_revolutions > 0:
        return None        # no transient asked for: nothing to shoot either
    nonlinear_mesh = s.mesh_model == "nonlinear"
    if not nonlinear_mesh and not (s.imbalance and s.unbalance.rows):
        return None
    pair = s.model.gear_pair
    meshes = forcing_period_meshes(s.model, s.imbalance, nonlinear_mesh)
    revs = meshes / pair.z1
    if mode == "auto":
        return meshes * s.steps_per_mesh if revs < 1.0 and revs <= max_transient_revolutions else None
    if revs > max_transient_revolutions:
        raise ValueError(
            f"solver.steady_state = 'periodic': the forcing repeats every {meshes} mesh periods "
            f"({revs:g} pinion revolutions: {_period_reason(s, nonlinear_mesh)}), more than "
            f"solver.max_transient_revolutions = {max_transient_revolutions:g}; raise it, use "
            "'auto' or 'transient', or remove an imbalance (operating.imbalance_*_mm = 0)")
    return meshes * s.steps_per_mesh


def _period_reason(s, nonlinear_mesh) -> str:
    """Which parts of the model set the forcing period (for messages)."""
    op, pair, mesh = s.model.config.operating, s.model.gear_pair, s.model.mesh
    g = s.model.config.gear
    parts = []
    for who, e, err, run, z in (("pinion", op.imbalance_pinion, mesh.e1, g.runout_pinion, pair.z1),
                                ("gear", op.imbalance_gear, mesh.e2, g.runout_gear, pair.z2)):
        why = [w for w, on in (("imbalance", s.imbalance and e > 0.0),
                               ("pitch errors", nonlinear_mesh and np.ptp(err) > 0.0),
                               ("run-out", nonlinear_mesh and run > 0.0)) if on]
        if why:
            parts.append(f"the {who} ({' and '.join(why)}) turns once in {z} mesh periods")
    if len(parts) == 2:
        parts.append("together the hunting period Z1 Z2 / gcd(Z1, Z2)")
    return "; ".join(parts) or "the mesh period"


def newmark_step_matrix(M, C, K, h, beta=0.25, gamma=0.5) -> np.ndarray:
    """T (2n × 2n): (U, V)_{k+1} = T (U, V)_k of the Newmark recursion of the free
    linear system M ü + C u̇ + K u = 0, the accelerations eliminated through the
    equation of motion (which Newmark satisfies at every step):

        a_k = −M⁻¹ (K u_k + C v_k),
        ũ = u_k + h v_k + (½ − β) h² a_k,  ṽ = v_k + (1 − γ) h a_k,
        (M + γ h C + β h² K) a_{k+1} = −K ũ − C ṽ,
        u_{k+1} = ũ + β h² a_{k+1},  v_{k+1} = ṽ + γ h a_{k+1}

    (N. M. Newmark, "A method of computation for structural dynamics", J. Eng.
    Mech. Div. ASCE 85 (1959), eqs. (4)–(5))."""
    M, C, K = (np.asarray(X, float) for X in (M, C, K))
    n = M.shape[0]
    I, Z = np.eye(n), np.zeros((n, n))
    a = -np.linalg.solve(M, np.hstack([K, C]))              # a_k = a @ (u, v)
    ut = np.hstack([I, h * I]) + (0.5 - beta) * h * h * a
    vt = np.hstack([Z, I]) + (1.0 - gamma) * h * a
    a1 = -np.linalg.solve(M + gamma * h * C + beta * h * h * K, K @ ut + C @ vt)
    return np.vstack([ut + beta * h * h * a1, vt + gamma * h * a1])


def linear_tangent(s) -> tuple:
    """(K_t, C_t) in the setup's coordinates: its K, C plus the tangents of its
    nonlinear forces at the static state (:mod:`tgear.analysis.linearise`): the mean mesh
    stiffness K̄_M over a mesh period, the films' K_b, C_b at the static journal
    positions — the system whose free response the shooting's Φ̄ models."""
    lin = s.linear
    K = np.array(s.K, float)
    C = np.array(s.C, float)
    extra_k, extra_c = [], []
    if s.mesh_model == "nonlinear":
        extra_k.append(lin.K_mesh)
    if s.bearing_model == "nonlinear":
        extra_k.append(lin.K_bearing)
        extra_c.append(lin.C_bearing)
    red = s.reduction
    for X, out in [(x, K) for x in extra_k] + [(x, C) for x in extra_c]:
        out += X if red is None else red.matrix(X)
    return K, C


def linear_monodromy(M, C, K, h, n_steps) -> np.ndarray:
    """Φ̄ = T_h^N (:func:`newmark_step_matrix`), by repeated squaring."""
    return np.linalg.matrix_power(newmark_step_matrix(M, C, K, h), int(n_steps))


def rigid_modes(M, K, rel: float = RIGID_REL) -> np.ndarray:
    """(n, r) mass-normalised modes of K v = ω² M v (symmetric part of K) with
    |ω²| below ``rel`` times the largest diagonal ratio K_ii / M_ii: the
    rigid-body motions no spring holds (the drive line's free rotation between
    the motor and brake torques). Their displacement is not fixed by the
    periodicity (Φ̄ has the eigenvalue 1 there)."""
    import scipy.linalg as sla
    Ks = 0.5 * (K + K.T)
    scale = float(np.max(np.abs(np.diag(Ks)) / np.diag(M)))
    n_probe = min(6, M.shape[0])
    lam, vec = sla.eigh(Ks, M, subset_by_index=[0, n_probe - 1])
    return vec[:, np.abs(lam) < rel * scale]


class LinearShooting:
    """The linear model of the period map that drives the shooting (module
    docstring): the chord solve (I − Φ̄) δ = r, bordered so that δ moves no
    rigid-body displacement (E^T δ = 0, E = (M R, 0)), and the energy-scaled
    norm with the rigid displacements projected out."""

    def __init__(self, M, C, K, h, n_steps):
        import scipy.linalg as sla
        M = np.asarray(M, float)
        n = M.shape[0]
        self.n = n
        self.R = rigid_modes(M, K)
        self.MR = M @ self.R
        phi = linear_monodromy(M, C, K, h, n_steps)
        nr = self.R.shape[1]
        # I − Φ̄ is singular on the rigid modes: (R, 0) is its null space (a rigid
        # displacement repeats), (0, R) lies outside its range (a rigid velocity
        # change is no drift of a periodic state): border with both
        E = np.zeros((2 * n, nr))
        E[:n] = self.MR
        L = np.zeros((2 * n, nr))
        L[n:] = self.R
        A = np.block([[np.eye(2 * n) - phi, L], [E.T, np.zeros((nr, nr))]])
        self._lu = sla.lu_factor(A, check_finite=False)
        self.weight = np.sqrt(np.concatenate([np.abs(np.diag(K)), np.diag(M)]))

    @classmethod
    def from_setup(cls, s, n_steps) -> "LinearShooting":
        """For a :class:`tgear.dynamics.setup.DynamicSetup` (:func:`linear_tangent`)."""
        K, C = linear_tangent(s)
        return cls(s.M, C, K, s.dt, n_steps)

    def chord(self, r) -> np.ndarray:
        """δ with (I − Φ̄) δ = r and no rigid-body displacement."""
        import scipy.linalg as sla
        rhs = np.concatenate([r, np.zeros(self.R.shape[1])])
        return sla.lu_solve(self._lu, rhs, check_finite=False)[:2 * self.n]

    def project(self, x) -> np.ndarray:
        """x without its rigid-body displacement (M-orthogonal projection)."""
        out = np.array(x, float)
        if self.R.shape[1]:
            out[:self.n] -= self.R @ (self.MR.T @ out[:self.n])
        return out

    def norm(self, x) -> float:
        """The energy-scaled norm of x without rigid-body displacement."""
        return float(np.linalg.norm(self.weight * self.project(x)))


def anderson_step(x, f, hist_x, hist_f, memory=ANDERSON_MEMORY, weight=None):
    """One Anderson (type II) update of the fixed-point iteration x ← x + f.

    ``hist_x``, ``hist_f``: lists of the previous iterates and their f (updated
    in place, at most ``memory`` kept); ``weight``: the norm's scaling of the
    least-squares problem. Returns the next iterate (Walker & Ni 2011, AA)."""
    w = np.ones_like(x) if weight is None else weight
    hist_x.append(x.copy())
    hist_f.append(f.copy())
    if len(hist_x) > memory + 1:
        del hist_x[0], hist_f[0]
    if len(hist_x) == 1:
        return x + f
    dX = np.diff(np.array(hist_x), axis=0).T
    dF = np.diff(np.array(hist_f), axis=0).T
    gamma = np.linalg.lstsq(w[:, None] * dF, w * f, rcond=1e-10)[0]
    return x + f - (dX + dF) @ gamma


@dataclass
class PeriodicResult:
    """The outcome of a shooting (:class:`Shooting`)."""

    state: np.ndarray       # (U, V) stacked: P(x) of the best iterate
    converged: bool
    residuals: list         # ‖P(x) − x‖ / ‖P(x) − x_s‖ of each period map (inf: it failed)
    periods: int            # period maps integrated
    message: str = ""
    record_drift: float = float("nan")   # ‖x(record end) − x*‖ / ‖x* − x_s‖ (Shooting.verify)


class Shooting:
    """The iteration for P(x) = x, fed one period map at a time (module docstring),
    so that one speed or a lock-step batch of speeds can drive it.

    ``linear``: the :class:`LinearShooting` (chord solve, norm); ``x_static``: the
    static state (the vibration is measured from it); converged when the
    relative residual is at most ``tol``; at most ``max_periods`` maps.
    Safeguard: an iterate whose residual exceeds twice the best one discards
    the Anderson history and restarts from the best iterate with a chord step
    halved each time; so does a map the integration could not complete (an
    extrapolated state outside the clearance, Newton)."""

    def __init__(self, linear: LinearShooting, x_static, *, tol, max_periods,
                 memory=ANDERSON_MEMORY):
        self.linear, self.x_static = linear, np.asarray(x_static, float)
        self.tol, self.max_periods, self.memory = float(tol), int(max_periods), memory
        self.residuals = []
        self.best = None       # (relative residual, x, P(x), chord step)
        self.damping = 1.0
        self._hx, self._hf = [], []
        self.converged = False
        self.failure = ""
        self.record_drift = float("nan")

    def next(self, x, px):
        """Given P(x) of the iterate x (None: the map failed): the next iterate, or
        None when finished (:attr:`result`)."""
        lin = self.linear
        if px is None:
            rel = np.inf
        else:
            rel = lin.norm(px - x) / self._scale(px)
        self.residuals.append(rel)
        if rel <= self.tol:
            self.best, self.converged = (rel, x, px, None), True
            return None
        if self.best is None and px is None:
            return None
        if self.best is None or rel < self.best[0]:
            self.best = (rel, x, px, lin.chord(px - x))
            nxt = anderson_step(x, self.best[3], self._hx, self._hf, self.memory, lin.weight)
        elif rel > 2.0 * self.best[0]:
            # the mixing went astray: forget the history, a shorter chord step from the best
            self._hx.clear()
            self._hf.clear()
            self.damping *= 0.5
            nxt = self.best[1] + self.damping * self.best[3]
        else:
            nxt = anderson_step(x, lin.chord(px - x), self._hx, self._hf, self.memory, lin.weight)
        return nxt if len(self.residuals) < self.max_periods else None

    def _scale(self, px) -> float:
        """The vibration ‖P(x) − x_s‖, floored at VIBRATION_FLOOR ‖x_s‖ (a response
        that barely moves converges on its rounding)."""
        lin = self.linear
        return max(lin.norm(px - self.x_static), VIBRATION_FLOOR * lin.norm(self.x_static), 1e-300)

    def verify(self, x_end, tolerance) -> bool:
        """After a record of whole periods from the converged state x*: its end
        state x_end must repeat x* to ``tolerance`` of the vibration (the steady
        tolerance, 10× the shooting's). A drift beyond it means the shot orbit is
        not the stable steady state (or not converged enough): the result is
        marked not converged, with the drift, and the caller goes on with a
        transient. Returns True when it repeats."""
        x_star = self.best[2]
        self.record_drift = self.linear.norm(x_end - x_star) / self._scale(x_star)
        if self.record_drift <= tolerance:
            return True
        self.converged = False
        self.failure = (f"the record from the shot state drifted by {self.record_drift:.2e} of "
                        f"the vibration (> {tolerance:g}): not a stable periodic state")
        return False

    @property
    def result(self) -> PeriodicResult:
        k = len(self.residuals)
        drift = self.record_drift
        if self.converged:
            return PeriodicResult(self.best[2], True, self.residuals, k, record_drift=drift)
        state = None if self.best is None else self.best[2]
        best = np.inf if self.best is None else self.best[0]
        head = (f"converged in {k} periods, then rejected" if self.best is not None
                and best <= self.tol else
                f"not periodic to {self.tol:g} after {k} periods (best {best:.2e})")
        return PeriodicResult(state, False, self.residuals, k,
                              head + (f"; {self.failure}" if self.failure else ""),
                              record_drift=drift)


def solve_periodic(period_map, x0, shooting: Shooting, recoverable=(RuntimeError,)) -> PeriodicResult:
    """Run ``shooting`` with ``period_map(x)`` → P(x) from x0. A map raising one of
    ``recoverable`` counts as failed (the iteration goes on from its best state;
    the first map's failure propagates)."""
    x = np.array(x0, float)
    while x is not None:
        try:
            px = period_map(x)
        except recoverable as exc:
            if shooting.best is None:
                raise
            shooting.failure = f"a period map failed: {exc}"
            px = None
        x = shooting.next(x, px)
    return shooting.result


def shooting_for(s, n_steps, max_steps, steady_tolerance) -> Shooting:
    """The :class:`Shooting` of a setup: period of ``n_steps`` steps, at most
    ``max_steps`` steps (and :data:`MAX_PERIODS` maps), tolerance
    ``TOLERANCE_FRACTION`` × the steady tolerance."""
    x_static = np.concatenate([s.U0, np.zeros_like(s.U0)])
    return Shooting(LinearShooting.from_setup(s, n_steps), x_static,
                    tol=TOLERANCE_FRACTION * steady_tolerance,
                    max_periods=max(1, min(MAX_PERIODS, int(max_steps // n_steps))))
