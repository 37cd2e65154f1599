"""The one-speed steps: the condensed Newmark–Newton step
(:class:`tgear.dynamics.integrator.CondensedNewmark`) over the sub-steps of the
contact-event schedule (:func:`tgear.dynamics.events.substeps`), with step
halvings where Newton fails, for the run tracker (:mod:`tgear.dynamics.run`).

:class:`OneSpeedSteps` has the interface of the compiled steps
(:class:`tgear.dynamics.march.CompiledSteps`) for a batch of one: ``advance``
returns one output row per step in the layout of
:func:`tgear.dynamics.march.out_layout`; a speed it cannot step leaves
(``alive``), with the :class:`~tgear.dynamics.setup.SimulationError` that says
where in ``errors``.
"""

from __future__ import annotations

import numpy as np

from tgear.dynamics.events import SubStepKind, restart_time, substeps
from tgear.dynamics.forces import SpeedForces
from tgear.dynamics.integrator import CondensedNewmark, NewtonFailure
from tgear.dynamics.march import out_layout
from tgear.dynamics.setup import SimulationError
from tgear.elements.bearing import BearingError

__all__ = ["OneSpeedSteps", "MAX_HALVINGS"]

MAX_HALVINGS = 3


class OneSpeedSteps:
    """The steps of the setup ``s`` from ``initial`` (U, V) or its static state at
    rest; ``cancel`` (a ``threading.Event``) is tested at every step."""

    def __init__(self, s, initial=None, cancel=None):
        self.setups = [s]
        self.s = s
        self.cancel = cancel
        clearance = min(b.bearing.clearance for b in s.model.bearings)
        self.forces = SpeedForces(s)
        self.integ = {_dt_key(s, s.dt): _integrator(s, s.dt, 1e-7, clearance, self.forces.basis)}
        if initial is None:
            U, V = s.U0.copy(), np.zeros_like(s.U0)
        else:
            U, V = (np.array(a, dtype=float) for a in initial)
        fs0, _ = self.forces(U[s.nl_dofs], V[s.nl_dofs], 0.0)
        A = self.integ[_dt_key(s, s.dt)].initial_acceleration(U, V, s.external_force(0.0), fs0)
        self._state = [U, V, A]
        self.alive = np.ones(1, bool)
        self.failed, self.errors = {}, {}
        self.lay = out_layout(len(s.model.bearings), len(self.forces.line_force))
        self._bd = s.bearing_dofs
        self._film_rows = s.bearing_model == "nonlinear"

    @property
    def iterations(self) -> np.ndarray:
        """Force evaluations of the Newton iterations so far (restarts not counted)."""
        return np.array([sum(nm.evaluations for nm in self.integ.values())])

    def state(self, b: int) -> tuple:
        """(U, V) now (copies)."""
        U, V, _ = self._state
        return U.copy(), V.copy()

    def set_state(self, b: int, x, n: int) -> None:
        """Restart from x = [U, V] at the start of step n: the acceleration from the
        equation of motion; Newton's next start is the step's predictor."""
        U, V = (np.array(a) for a in np.split(np.asarray(x, float), 2))
        self._state = [U, V, _restart_acceleration(self.s, self.forces, U, V,
                                                   restart_time(self.s, n))]

    def revive(self, b: int) -> None:
        """Step again after a failure (the caller sets a new state)."""
        self.alive[0] = True
        self.failed.pop(0, None)
        self.errors.pop(0, None)

    def advance(self, idx, n0: int, N: int) -> np.ndarray:
        """Steps n0 … n0 + N − 1: their output rows (1, N, n_out)."""
        lay, s, fo = self.lay, self.s, self.forces
        rows = np.zeros((1, N, lay["size"]))
        U, V, A = self._state
        nb = len(self._bd)
        for k in range(N):
            if self.cancel is not None and self.cancel.is_set():
                raise KeyboardInterrupt("cancelled")
            try:
                U, V, A, t, peak = self._step_with_events(U, V, A, n0 + k)
            except SimulationError as exc:
                self.alive[0] = False
                self.failed[0], self.errors[0] = str(exc), exc
                break
            row = rows[0, k]
            row[lay["t"]] = t
            row[lay["fm"]] = fo.mesh_force
            row[lay["te"]] = s.transmission_error(U)
            if self._film_rows:
                row[lay["film"]:lay["pos"]] = fo.film.ravel()
            row[lay["pos"]:lay["vel"]] = U[self._bd].ravel()
            row[lay["vel"]:lay["vel"] + 2 * nb] = V[self._bd].ravel()
            row[lay["loss"]] = fo.loss
            row[lay["lines"]:lay["peak"]] = fo.line_force
            row[lay["peak"]] = peak
        self._state = [U, V, A]
        return rows

    def _step_with_events(self, U, V, A, n):
        """Step n (from n Δt to (n + 1) Δt) over its sub-steps
        (:func:`tgear.dynamics.events.substeps`): after a sub-step ending at a
        contact event, or at the end of a split step, the acceleration restarts
        from the equation of motion; the mesh force right after an event is
        kept for R (the peak of the jump's response). Returns (U, V, A, t,
        the largest F_mesh after the step's events or −1e300)."""
        s, integ, forces = self.s, self.integ, self.forces
        dt = s.dt
        t0, t_end = n * dt, (n + 1) * dt
        peak = -1e300
        for sub in substeps(s, n):
            h = (sub.end - sub.start) * dt if sub.kind else None
            U, V, A, _ = _step(s, integ, forces, U, V, A, t0 + sub.start * dt, h,
                               t_shift=sub.force_shift * dt)
            if sub.kind == SubStepKind.EVENT:
                A = _restart_acceleration(s, forces, U, V, t0 + sub.restart * dt)
                peak = max(peak, forces.mesh_force)
            elif sub.kind == SubStepKind.END:
                A = _restart_acceleration(s, forces, U, V, t_end)
        return U, V, A, t_end, peak


def _integrator(s, dt, tol, scale, basis) -> CondensedNewmark:
    """The condensed Newmark integrator of a step length, its reference load the
    constant loads (F(t) differs from them at the imbalance DOFs only)."""
    nm = CondensedNewmark(s.M, s.C, s.K, s.nl_dofs, dt, tol=tol, scale=scale, basis=basis)
    nm.set_reference_load(s.F_const, s.unbalance.dofs if s.imbalance else ())
    return nm


def _dt_key(s, dt):
    return round(dt / s.dt, 9)


def _restart_acceleration(s, forces, U, V, t_eval):
    """a = M⁻¹ (F_ext − C v − K u − P f_S(u, v)) with the forces evaluated at t_eval."""
    F = s.external_force(t_eval) - s.C @ V - s.K @ U
    if len(s.nl_dofs):
        fs, _ = forces(U[s.nl_dofs], V[s.nl_dofs], t_eval)
        F[s.nl_dofs] -= fs
    return s.inverse_mass() @ F


def _step(s, integ, forces, U, V, A, t, dt=None, t_shift=0.0, level=0):
    """One step of size dt (default: the setup's), halving on Newton failure
    (MAX_HALVINGS times). ``t_shift`` offsets the time the forces see (a sub-step
    ending just before a contact event)."""
    dt = s.dt if dt is None else dt
    key = _dt_key(s, dt)
    if key not in integ:
        base = integ[_dt_key(s, s.dt)]
        # the Newton bound shrinks with the step, so that the velocity error
        # γ/(βh) δ it leaves stays that of a full step (sub-steps, halvings)
        integ[key] = _integrator(s, dt, base.tol * min(1.0, key), base.scale, base.U)
    nm = integ[key]
    t_new = t + dt
    F = s.external_force(t_new)
    f_S = None
    if len(s.nl_dofs):
        f_S = forces if t_shift == 0.0 else (lambda xs, vs, tt: forces(xs, vs, tt + t_shift))
    try:
        Un, Vn, An, info = nm.step(U, V, A, t_new, F, f_S)
        return Un, Vn, An, t_new
    except BearingError as exc:
        raise SimulationError(f"at {s.speed_rpm:.1f} rpm, t = {t_new:.6e} s: {exc}",
                              s.speed_rpm, t_new) from None
    except NewtonFailure as exc:
        if level >= MAX_HALVINGS:
            dof = _dof_name(s.model, s.physical_dof(exc.worst) if exc.worst >= 0 else -1)
            raise SimulationError(
                f"Newton did not converge at {s.speed_rpm:.1f} rpm, t = {t_new:.6e} s after "
                f"{MAX_HALVINGS} step halvings: residual {exc.residual:.3e} m at {dof}",
                s.speed_rpm, t_new) from None
        U1, V1, A1, t1 = _step(s, integ, forces, U, V, A, t, dt / 2, t_shift, level + 1)
        return _step(s, integ, forces, U1, V1, A1, t1, dt / 2, t_shift, level + 1)


def _dof_name(model, dof: int) -> str:
    from tgear.elements.shaft import DOF_NAMES
    for name in ("gear_shaft", "pinion_shaft"):
        o = model.offsets[name]
        if dof >= o:
            node, k = divmod(dof - o, 6)
            return f"{name} z = {model.shafts[name].z[node] * 1e3:.1f} mm {DOF_NAMES[k]}"
    return f"DOF {dof}"

