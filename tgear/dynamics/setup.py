"""Dynamic response at one speed: Newmark + Newton-Raphson + unilateral contact
(the paper's eq. P4 with nonlinear bearings, P6 with bearings linearised at the
static position; docs/architecture.md §6).

The unknown is the total displacement U = X_R + X (rigid-body position plus
elastic displacement), which is the paper's eq. (4) with K_S X_R = 0:

    M Ü + (C + Ω1 G) U̇ + (K_S + K_C) U + f_M(U, θ1(t)) − Σ F_b(U, U̇) = F_ext(t)

* C: modal damping ζ on every flexible mode of the linearised conservative
  system (see :mod:`tgear.analysis.linearise`), G the gyroscopic matrix;
* f_M: the mesh forces of the contact grid (unilateral) at θ1 = Ω1 t;
* F_b: the short-bearing film forces (``"nonlinear"``), or
  F_b0 − K_b (u − u0) − C_b u̇ (``"linear"``, P6) whose K_b, C_b move to the
  constant left-hand side;
* F_ext: weight, input torque C_m at the motor, the brake torque of the static
  solution (so the static state is an equilibrium at t = 0), imbalance.

The constant Newmark matrix of the linear part is factorised once; Newton runs
on the condensed nonlinear DOFs (:class:`tgear.dynamics.integrator.CondensedNewmark`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tgear.analysis.eigen import modal_damping_matrix
from tgear.analysis.linearise import linear_system
from tgear.analysis.static import solve_static
from tgear.dynamics.events import contact_event_phases, event_offsets
from tgear.model.loads import Imbalance, brake_dof, static_loads

__all__ = ["SimulationError", "DynamicSetup", "setup_dynamics", "steps_per_mesh_at",
           "continued_state", "reduce_structure"]


class SimulationError(RuntimeError):
    """A dynamic simulation failed; the message says where (speed, time, residual)."""

    def __init__(self, message, speed_rpm=None, time=None):
        super().__init__(message)
        self.speed_rpm, self.time = speed_rpm, time


@dataclass(kw_only=True)
class DynamicSetup:
    """Everything a time integration at one speed needs (built by :func:`setup_dynamics`,
    by keyword)."""

    model: object
    speed_rpm: float
    omega1: float
    bearing_model: str
    mesh_model: str
    static: object
    linear: object
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    F_const: np.ndarray
    nl_dofs: np.ndarray
    mesh_pos: np.ndarray
    bearing_pos: np.ndarray
    dt: float
    steps_per_mesh: int
    imbalance: bool
    backend: str
    unbalance: object = None
    event_phases: np.ndarray = None   # mesh-period fractions of resolved contact events
    reduction: object = None          # tgear.analysis.reduction.Reduction, or None: the full model
    U0: np.ndarray = None             # the static state in the integration coordinates
    # derived once on first use, not inputs
    Minv: np.ndarray = field(default=None, init=False, repr=False)   # M⁻¹ (inverse_mass)
    _events: dict = field(default=None, init=False, repr=False)      # step_events' table
    _te: tuple = field(default=None, init=False, repr=False)         # te_terms

    # The integration runs in the coordinates of M, C, K: the physical DOFs, or the
    # Craig–Bampton coordinates of ``reduction`` whose first ones are the retained
    # physical DOFs (mesh and journal DOFs, body centres, brake). These map between
    # the two; a physical DOF read during a run must be retained.
    def index(self, dofs) -> np.ndarray:
        """The integration coordinates of physical DOFs ``dofs`` (same shape)."""
        return np.asarray(dofs) if self.reduction is None else self.reduction.index(dofs)

    def full(self, U) -> np.ndarray:
        """A state (n,) of the integration coordinates as physical DOFs."""
        return U if self.reduction is None else self.reduction.expand(U)

    def coordinates(self, U_full) -> np.ndarray:
        """Physical DOFs (n_dof,) → integration coordinates."""
        return U_full if self.reduction is None else self.reduction.coordinates(U_full)

    @property
    def bearing_dofs(self) -> np.ndarray:
        """(nb, 2) journal (u_x, u_y) in the integration coordinates."""
        return self.index(self.model.bearing_dofs)

    @property
    def te_terms(self) -> tuple:
        """(pinion θ_z, gear θ_z coordinates, R_b1, R_b2) of the transmission error."""
        te = self._te
        if te is None:
            from tgear.model.loads import body_center_node
            pair = self.model.gear_pair
            p, g = self.index([body_center_node(self.model, "pinion_shaft") + 5,
                               body_center_node(self.model, "gear_shaft") + 5])
            te = self._te = (int(p), int(g), pair.base_radius1, pair.base_radius2)
        return te

    def transmission_error(self, U):
        """R_b1 θ_z1 + R_b2 θ_z2 (:func:`tgear.analysis.static.transmission_error`) of a state
        (n,), or of states (m, n) row by row."""
        p, g, rb1, rb2 = self.te_terms
        te = rb1 * U[..., p] + rb2 * U[..., g]
        return float(te) if np.ndim(te) == 0 else te

    def physical_dof(self, i: int) -> int:
        """The physical DOF of integration coordinate ``i`` (a retained one)."""
        return int(i) if self.reduction is None else int(self.reduction.retained[i])

    def step_events(self, n: int) -> list:
        """The resolved contact events inside step n (from n Δt to (n + 1) Δt) as
        (u, u_before, u_after): the sub-step boundary u ∈ (0, 1] in units of Δt
        and the exact offsets of the event(s) there (they differ from u when an
        event lies within ``EVENT_SNAP`` of a step boundary and is moved onto it).

        The events repeat every mesh period, i.e. every ``steps_per_mesh`` steps,
        at fixed offsets: they are located by the step index, never by comparing
        an accumulated time with the closed-form instants (whose rounding drift
        made sub-steps of ~1e-9 Δt, see :func:`event_offsets`)."""
        if self.event_phases is None or not len(self.event_phases):
            return []
        if self._events is None:
            self._events = event_offsets(self.event_phases, self.steps_per_mesh)
        return self._events.get(n % self.steps_per_mesh, [])

    def inverse_mass(self) -> np.ndarray:
        """M⁻¹ (computed on first use, kept): the accelerations from the equation of
        motion at restarts (contact events, shooting)."""
        if self.Minv is None:
            self.Minv = np.linalg.inv(self.M)
        return self.Minv

    def external_force(self, t: float) -> np.ndarray:
        """F_ext(t): the constant loads plus the imbalance at time t."""
        F = self.F_const.copy()
        return self.unbalance.add_to(F, t) if self.imbalance else F


def steps_per_mesh_at(model, speed_rpm, steps_per_mesh=None) -> int:
    """Time steps per mesh period at ``speed_rpm``: ``steps_per_mesh`` when given
    (exactly), else the config's ``solver.steps_per_mesh`` raised so that
    Δt = T_m / n stays below ``solver.max_time_step_us`` (when set). The bound keeps
    the ringing of the tooth modes after a spur line's entry resolved at low speed,
    where a fixed count per (long) mesh period would not (docs/dynamics.md)."""
    if steps_per_mesh:
        return int(steps_per_mesh)
    cfg = model.config.solver
    n = int(cfg.steps_per_mesh)
    if cfg.max_time_step:
        period = model.gear_pair.mesh_period(speed_rpm * 2 * np.pi / 60)
        n = max(n, int(np.ceil(period / cfg.max_time_step - 1e-9)))
    return n


def setup_dynamics(model, speed_rpm, *, bearing_model="nonlinear", mesh_model="nonlinear",
                   steps_per_mesh=None, imbalance=True, backend="taichi", static=None,
                   zeta=None, resolve_contact_events=True,
                   reduction_cutoff_hz=None) -> DynamicSetup:
    """Linear matrices, constant loads and the nonlinear DOF map for one speed.

    ``resolve_contact_events``: split the time steps at the instants when a whole
    contact line enters or leaves the zone (see :func:`contact_event_phases`), so
    that the stiffness jump of a spur line does not make R depend on where it
    falls inside a step (docs/dynamics.md). A no-op where no line switches at
    once (helical sets).

    ``reduction_cutoff_hz``: integrate a Craig–Bampton reduction of the linear
    structure (:func:`reduce_structure`) keeping the fixed-interface modes below
    it; None: the config's ``solver.reduction_cutoff_kHz``; 0: the full model."""
    if bearing_model not in ("linear", "nonlinear"):
        raise ValueError(f"bearing_model = {bearing_model!r}: allowed 'linear', 'nonlinear'")
    if mesh_model not in ("linear", "nonlinear"):
        raise ValueError(f"mesh_model = {mesh_model!r}: allowed 'linear', 'nonlinear'")
    n_steps = steps_per_mesh_at(model, speed_rpm, steps_per_mesh)
    if n_steps < 8:
        raise ValueError(f"steps_per_mesh = {n_steps}: at least 8 are needed to resolve the mesh period")
    if static is None:
        # the static solution on the set-up's kernels, except with finite-length
        # bearings, whose direct solves keep a warm start between calls: on the
        # NumPy path the static state does not depend on what ran before
        finite = any(b.bearing.finite_length for b in model.bearings)
        static = solve_static(model, speed_rpm, backend="numpy" if finite else backend)
    lin = linear_system(model, speed_rpm, static=static, zeta=zeta)
    omega1 = speed_rpm * 2 * np.pi / 60
    M = lin.M
    C = lin.G.copy()          # the damping other than the modal one
    K = lin.K_structure.copy()
    U0 = static.displacement
    F = static_loads(model)
    brake = brake_dof(model)
    F[brake] += (model.K_dense @ U0)[brake]  # the brake torque that held the static state
    parts = []
    if mesh_model == "nonlinear":
        parts.append(model.mesh.dofs)
    else:
        # f_M ≈ f_M0 + K̄_M (U − U0): constant mesh stiffness about the static state;
        # its mean over the static positions (read by the runs) solved here, so that
        # a StaticError of those positions is one of the set-up
        static.mesh_stiffness_curve
        st = model.mesh.evaluate(U0, 0.0, backend="numpy")
        f0 = np.zeros(model.n_dof)
        f0[model.mesh.dofs] = st.gen_force
        K = K + lin.K_mesh
        F = F - f0 + lin.K_mesh @ U0
    bd = model.bearing_dofs
    if bearing_model == "nonlinear":
        parts.append(bd.ravel())
    else:
        K = K + lin.K_bearing
        C = C + lin.C_bearing
        for site, bs in zip(model.bearings, static.bearings):
            F[site.dofs[:2]] += -bs.load + bs.K @ U0[site.dofs[:2]]
    # mesh DOFs first (one contiguous block), then each journal's (u_x, u_y)
    nl = np.concatenate(parts) if parts else np.zeros(0, int)
    if len(np.unique(nl)) != len(nl):
        raise ValueError("a bearing node lies among the gear-body nodes: move the bearing "
                         "outside the body span")
    pos = {d: i for i, d in enumerate(nl)}
    mesh_pos = np.array([pos[d] for d in model.mesh.dofs]) if mesh_model == "nonlinear" else np.zeros(0, int)
    bearing_pos = (np.array([[pos[d] for d in row] for row in bd]) if bearing_model == "nonlinear"
                   else np.zeros((0, 2), int))
    dt = model.gear_pair.mesh_period(omega1) / n_steps
    phases = (contact_event_phases(model.mesh) if resolve_contact_events
              and mesh_model == "nonlinear" else np.zeros(0))
    unbalance = Imbalance(model, omega1)
    cutoff = (model.config.solver.reduction_cutoff if reduction_cutoff_hz is None
              else float(reduction_cutoff_hz) or None)
    red, U0i = None, U0
    if cutoff:
        rs = reduce_structure(model, M, K, F, nl, cutoff, U0)
        red = rs.reduction
        # what K_conservative adds to K (films, mean mesh) and the linear films'
        # damping act on retained DOFs
        K_cons = rs.K + red.matrix_on_retained(lin.K_conservative - K)
        C_films = red.matrix_on_retained(lin.C_bearing if bearing_model == "linear"
                                         else np.zeros_like(M))
        # ζ on every mode of the reduced model (its M and K_conservative): as close
        # to the full model's R and RMS as the projected full-model damping Tᵀ C T
        # (docs/dynamics.md), without the full model's eigen-solution
        C = modal_damping_matrix(rs.M, K_cons, lin.zeta) + omega1 * rs.G + C_films
        M, K, F = rs.M, rs.K, red.vector(F)
        nl = red.index(nl)
        unbalance = unbalance.remapped(lambda d: red.index([d])[0])
        U0i = red.coordinates(U0)
    else:
        C = lin.C_modal + C
    return DynamicSetup(model=model, speed_rpm=float(speed_rpm), omega1=omega1,
                        bearing_model=bearing_model, mesh_model=mesh_model, static=static,
                        linear=lin, M=M, C=C, K=K, F_const=F, nl_dofs=nl, mesh_pos=mesh_pos,
                        bearing_pos=bearing_pos, dt=dt, steps_per_mesh=n_steps,
                        imbalance=imbalance, backend=backend, unbalance=unbalance,
                        event_phases=phases, reduction=red, U0=U0i)


@dataclass(frozen=True)
class ReducedStructure:
    """A Craig–Bampton basis T and the structure's matrices on it (read-only; cached
    together in ``model.reductions``)."""

    reduction: object     # tgear.analysis.reduction.Reduction
    M: np.ndarray         # Tᵀ M T
    K: np.ndarray         # Tᵀ K T
    G: np.ndarray         # Tᵀ G T per unit pinion speed (rad/s)


def reduce_structure(model, M, K, F, nl, cutoff_hz, U0) -> ReducedStructure:
    """The Craig–Bampton reduction (:func:`tgear.analysis.reduction.craig_bampton`) of the
    step's linear structure: retained are the nonlinear DOFs, the journals, the
    six DOFs of both body centres (imbalance, transmission error) and the brake;
    the load pattern F (weight, torques) gives a static-correction vector, so
    that the static state U0 lies in the reduced space (checked: 1e-8).
    The basis uses the symmetric part of K (linearised films are not symmetric)."""
    from tgear.model.loads import body_center_node
    from tgear.analysis.reduction import craig_bampton
    extra = [model.bearing_dofs.ravel()] + [
        body_center_node(model, sh) + np.arange(6) for sh in ("pinion_shaft", "gear_shaft")]
    extra.append([brake_dof(model)])
    retained = list(nl)
    seen = set(retained)
    for d in np.concatenate([np.asarray(e, int) for e in extra]):
        if int(d) not in seen:
            seen.add(int(d))
            retained.append(int(d))
    # the basis depends on the loads' interior part only (the brake torque, which
    # differs between speeds, acts on a retained DOF)
    F_interior = np.array(F, dtype=float)
    F_interior[retained] = 0.0
    key = (float(cutoff_hz), tuple(retained), _digest(M), _digest(K), _digest(F_interior))
    rs = model.reductions.get(key)
    if rs is None:
        red = craig_bampton(M, 0.5 * (K + K.T), np.array(retained, int), cutoff_hz=cutoff_hz,
                            load_vectors=F)
        rs = ReducedStructure(red, *(_read_only(red.matrix(A)) for A in (M, K, model.G)))
        if len(model.reductions) >= 8:      # linear bearings: a basis per speed
            model.reductions.pop(next(iter(model.reductions), None), None)
        model.reductions[key] = rs
    red = rs.reduction
    err = np.linalg.norm(red.expand(red.coordinates(U0)) - U0) / max(np.linalg.norm(U0), 1e-300)
    if err > 1e-8:
        raise SimulationError(f"reduction_cutoff_kHz = {cutoff_hz / 1e3:g}: the reduced basis "
                              f"misses the static state by {err:.2e} (relative)")
    return rs


def _read_only(a) -> np.ndarray:
    a.setflags(write=False)
    return a


def _digest(a) -> bytes:
    """A 128-bit digest of an array's values (a cache key)."""
    import hashlib
    a = np.ascontiguousarray(a, dtype=float)
    return hashlib.blake2b(a.view(np.uint8), digest_size=16).digest() + bytes(str(a.shape), "ascii")


def continued_state(s: DynamicSetup, previous) -> tuple:
    """Initial (U, V) at this speed from the final state of a run at a neighbouring
    speed (continuation): the elastic displacement about the static state is kept,
    the velocities are scaled by the speed ratio (the response is driven at
    harmonics of the rotation). Both runs start and end at whole forcing
    periods (pinion revolutions, or mesh periods when the steady state was shot
    without imbalance), so the phase of the forcing matches."""
    U_prev, V_prev, static_prev, speed_prev = previous
    U = s.static.displacement + (U_prev - static_prev)
    V = V_prev * (s.speed_rpm / speed_prev)
    return s.coordinates(U), s.coordinates(V)

