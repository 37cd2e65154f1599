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

import math

from dataclasses import dataclass

import numpy as np

from tgear.elements.bearing import BearingBatch, BearingError, journal_error
from tgear.dynamics.integrator import CondensedNewmark, NewtonFailure
from tgear.analysis.linearise import linear_system
from tgear.model.loads import Imbalance, brake_dof, static_loads
from tgear.analysis.eigen import modal_damping_matrix
from tgear.analysis.static import solve_static

__all__ = ["SimulationError", "Trajectory", "run_dynamics", "DynamicSetup", "setup_dynamics",
           "DivergenceMonitor", "vibration_energy", "steps_per_mesh_at", "continued_state"]

MAX_HALVINGS = 3
# A resolved contact event closer than this fraction of a step to a step boundary
# is moved onto the boundary, and events closer than this to each other are merged:
# a Newmark sub-step of length h turns an error δ in x (the Newton tolerance) into
# 2δ/h in the velocity, so near-zero sub-steps must not exist.
EVENT_SNAP = 1e-3
# Offset (in steps) of the forces' time just before / after an event instant.
EVENT_EPS = 1e-7


class SimulationError(RuntimeError):
    """A dynamic simulation failed; the message says where (speed, time, residual)."""

    def __init__(self, message, speed_rpm=None, time=None):
        super().__init__(message)
        self.speed_rpm, self.time = speed_rpm, time


@dataclass
class DynamicSetup:
    """Everything a time integration at one speed needs (built by :func:`setup_dynamics`)."""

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
    Minv: np.ndarray = None           # M⁻¹ once needed (inverse_mass)
    _events: dict = None              # step in period -> [(u, u_before, u_after)], see step_events
    reduction: object = None          # tgear.analysis.reduction.Reduction, or None: the full model
    U0: np.ndarray = None             # the static state in the integration coordinates
    _te: tuple = None                 # (pinion θ_z, gear θ_z coordinates, R_b1, R_b2)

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


def contact_event_phases(mesh, threshold: float = 0.05) -> np.ndarray:
    """Mesh-period fractions at which contact points enter (ξ = ξ_A) or leave
    (ξ = ξ_E) the active zone, kept where the total stiffness that switches at
    that instant exceeds ``threshold`` of the mean mesh stiffness.

    ξ_kj = ξ_A + p_bt (φ + k) − shift_j, so slice j enters at φ = frac(shift_j/p_bt)
    and leaves at φ = frac((ξ_E − ξ_A + shift_j)/p_bt) for every line k. A spur
    line switches all its slices at once (a jump of k_line); a helical line
    enters slice by slice (jumps of k_line / n_slices), which needs no resolution.
    """
    p = mesh.base_pitch
    kA = float(mesh.k_len(np.array([mesh.xi_A]))[0])
    kE = float(mesh.k_len(np.array([mesh.xi_E]))[0])
    phases = np.concatenate([(mesh.shift / p) % 1.0, ((mesh.xi_E - mesh.xi_A + mesh.shift) / p) % 1.0])
    jumps = np.concatenate([kA * mesh.weight, kE * mesh.weight])
    key = np.round(phases, 9) % 1.0
    uniq = np.unique(key)
    total = np.array([jumps[key == u].sum() for u in uniq])
    return uniq[total > threshold * mesh.mean_stiffness()]


def event_offsets(phases, steps_per_mesh: int, snap: float = EVENT_SNAP) -> dict:
    """Where the events at mesh-period fractions ``phases`` fall in the step grid.

    An event at phase φ lies at p = φ N steps into the mesh period (N =
    ``steps_per_mesh``): in step i = ⌊p⌋ at offset u = p − i. An offset within
    ``snap`` of a boundary moves onto it: u < snap becomes the end (u = 1) of step
    i − 1, u > 1 − snap the end of step i; the exact offset (relative to the step
    that holds the event) still times the force evaluations just before and just
    after it. Events in one step closer than ``snap`` are merged.
    Returns {step index in the period: sorted [(u, u_before, u_after)]}: the
    sub-step ends at u; the forces see u_before − ε before and u_after + ε after.
    """
    out: dict = {}
    for ph in np.asarray(phases, float):
        p = (ph % 1.0) * steps_per_mesh
        i = int(np.floor(p))
        u = p - i
        if u < snap:
            i, u_true, u = i - 1, 1.0 + u, 1.0
        else:
            u_true = u
            if u > 1.0 - snap:
                u = 1.0
        out.setdefault(i % steps_per_mesh, []).append((u, u_true, u_true))
    for i, evs in out.items():
        evs.sort()
        merged = [evs[0]]
        for ev in evs[1:]:
            if ev[0] - merged[-1][0] < snap:
                merged[-1] = (merged[-1][0], merged[-1][1], ev[2])
            else:
                merged.append(ev)
        out[i] = merged
    return out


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
        from tgear.elements.finite_bearing import FiniteBearing
        finite = any(isinstance(b.bearing, FiniteBearing) for b in model.bearings)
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
    return DynamicSetup(model, float(speed_rpm), omega1, bearing_model, mesh_model, static, lin,
                        M, C, K, F, nl, mesh_pos, bearing_pos, dt, n_steps, imbalance, backend,
                        unbalance, phases, reduction=red, U0=U0i)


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


def tangent_basis(s: DynamicSetup) -> tuple:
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


class _Forces:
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

    def __init__(self, s: DynamicSetup):
        from tgear.elements.finite_bearing import FiniteBearing
        self.s = s
        self.n = len(s.nl_dofs)
        self.nm = len(s.mesh_pos)
        self.mesh = s.model.mesh if s.mesh_model == "nonlinear" else None
        sites = list(s.model.bearings) if s.bearing_model == "nonlinear" else []
        finite = any(isinstance(b.bearing, FiniteBearing) for b in sites)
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


class _MixedBatch:
    """Short and finite bearings in one call: each kind through its own batch."""

    def __init__(self, bearings, backend):
        from tgear.elements.finite_bearing import FiniteBearing, FiniteBearingBatch
        self.fin = [k for k, b in enumerate(bearings) if isinstance(b, FiniteBearing)]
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
    from tgear.elements.finite_bearing import FiniteBearing
    if any(isinstance(b, FiniteBearing) for b in bearings):
        return _MixedBatch(bearings, backend)
    return BearingBatch(bearings, 1, backend=backend)


@dataclass
class Trajectory:
    """Recorded time series of one run (the last ``record`` steps)."""

    time: np.ndarray
    mesh_force: np.ndarray
    transmission_error: np.ndarray
    bearing_force: np.ndarray      # film force on the journals (n_t, nb, 2)
    journal_position: np.ndarray   # (n_t, nb, 2)
    contact_loss: np.ndarray
    line_force: np.ndarray         # (n_t, n_lines) force per potential contact line (N)
    mesh_force_peak: float         # max F_mesh over the record, contact-event instants included
    transient_revolutions: float
    steps: int
    newton_iterations: int         # force evaluations of the Newton iterations (restarts not counted)
    mesh_separation_time: float = float("nan")   # first instant all contact points are open (s)
    mesh_separated_steps: int = 0                # steps of the record with every contact open
    final_state: tuple = None                    # (U, V) at the end (continuation)
    periodic: object = None                      # tgear.dynamics.periodic.PeriodicResult when shot


def _film_forces(s: DynamicSetup, U, V, forces: _Forces):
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


#: Divergence: the vibration energy, sampled once per revolution window, grows by
#: at least DIVERGENCE_GROWTH per window for DIVERGENCE_WINDOWS windows in a row
#: (after DIVERGENCE_SKIP start-up windows, while the response builds up).
DIVERGENCE_GROWTH = 2.0
DIVERGENCE_WINDOWS = 4
DIVERGENCE_SKIP = 2


def vibration_energy(s: DynamicSetup, U, V) -> float:
    """E = ½ VᵀMV + ½ ΔUᵀ K ΔU about the static state (J): kinetic plus the strain
    energy of the linear structure (and of the linearised films)."""
    dU = U - s.U0
    return 0.5 * float(V @ (s.M @ V)) + 0.5 * float(dU @ (s.K @ dU))


class DivergenceMonitor:
    """Detects a diverging response from the energy at the end of each window.

    A stable, damped system under periodic forcing settles to a periodic state,
    so its energy sampled once per revolution converges; sustained exponential
    growth (×``growth`` per window for ``windows`` windows after ``skip``) means an
    unstable operating point (e.g. linearised films above the stability
    threshold) or a numerical divergence. Raises :class:`SimulationError`."""

    def __init__(self, speed_rpm, growth=DIVERGENCE_GROWTH, windows=DIVERGENCE_WINDOWS,
                 skip=DIVERGENCE_SKIP):
        self.speed, self.growth, self.windows, self.skip = speed_rpm, growth, windows, skip
        self.energies = []

    def check(self, energy: float, t: float) -> None:
        e = self.energies
        e.append(energy)
        if not np.isfinite(energy):
            raise SimulationError(f"diverging response at {self.speed:.6g} rpm, t = {t:.6g} s: "
                                  "the state is no longer finite", self.speed, t)
        tail = e[self.skip:]
        if len(tail) <= self.windows:
            return
        last = tail[-self.windows - 1:]
        ratios = [b / a if a > 0 else np.inf for a, b in zip(last[:-1], last[1:])]
        if min(ratios) >= self.growth:
            rate = (last[-1] / last[0]) ** (1.0 / self.windows) if last[0] > 0 else np.inf
            raise SimulationError(
                f"diverging response at {self.speed:.6g} rpm, t = {t:.6g} s: the vibration "
                f"energy grew ×{rate:.3g} per revolution for {self.windows} revolutions "
                f"({last[0]:.3g} J → {last[-1]:.3g} J): an unstable operating point (e.g. "
                "linearised films above the stability threshold) or a time step too coarse",
                self.speed, t)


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


def run_schedule(s: DynamicSetup, record_revolutions=None, max_transient_revolutions=None,
                 steady_tolerance=None, steady_state=None) -> tuple:
    """(steps per revolution, recorded steps, maximum transient revolutions, steady
    tolerance, lag in windows, steps per shooting period or None) of a run, from
    the arguments or the config (the last: :func:`tgear.dynamics.periodic.periodic_steps`
    of ``steady_state``, default ``solver.steady_state``).

    The lag: a window's R and RMS are compared with the window one forcing period
    earlier — one revolution, or the gear's revolution (≈ Z2/Z1 pinion
    revolutions) when the gear carries an imbalance, whose slow rotating force
    otherwise modulates the gear bearings."""
    cfg = s.model.config.solver
    rec_rev = float(record_revolutions or cfg.record_revolutions)
    max_rev = float(cfg.max_transient_revolutions if max_transient_revolutions is None
                    else max_transient_revolutions)
    tol = float(steady_tolerance or cfg.steady_tolerance)
    z1 = s.model.gear_pair.z1
    per_rev = z1 * s.steps_per_mesh
    lag = 1
    nonlinear_mesh = s.mesh_model == "nonlinear"
    if ((s.imbalance and s.model.config.operating.imbalance_gear > 0)
            or (nonlinear_mesh and (s.model.config.gear.runout_gear > 0
                                    or np.ptp(s.model.mesh.e2) > 0))):
        lag = max(1, int(round(s.model.gear_pair.z2 / z1)))
    from tgear.dynamics.periodic import periodic_steps
    n_period = periodic_steps(s, steady_state or cfg.steady_state, max_rev)
    return per_rev, int(round(rec_rev * per_rev)), max_rev, tol, lag, n_period


def run_dynamics(s: DynamicSetup, *, record_revolutions=None, max_transient_revolutions=None,
                 steady_tolerance=None, min_transient_revolutions=1.0, progress=None,
                 cancel=None, initial=None, steady_state=None) -> Trajectory:
    """Integrate from the static state until steady, then record.

    ``steady_state`` (default: the config's ``solver.steady_state``) says how the
    steady state is reached. "transient": the transient runs in windows of one
    pinion revolution; it ends when R and the RMS bearing reactions of a window
    change by less than ``steady_tolerance`` from the window one forcing period
    earlier (or at ``max_transient_revolutions``). "periodic": the periodic
    state is solved by shooting over one forcing period (:mod:`tgear.dynamics.periodic`;
    its state repeats to a tenth of ``steady_tolerance``), and if that does not
    converge — or the record from it does not repeat to ``steady_tolerance``
    (:meth:`tgear.dynamics.periodic.Shooting.verify`) — the transient goes on from there
    and the record is taken again; "auto": periodic where the forcing period is
    the mesh period (no imbalance, no pitch errors:
    :func:`tgear.dynamics.periodic.periodic_steps`).
    Then ``record_revolutions`` are recorded. ``initial``: (U, V) to start from
    instead of the static state at rest (see :func:`continued_state`); the final
    state is returned in ``Trajectory.final_state``.
    """
    from tgear.analysis.signals import rms, steady_state_reached

    z1 = s.model.gear_pair.z1
    per_rev, n_rec, max_rev, tol, lag, n_period = run_schedule(
        s, record_revolutions, max_transient_revolutions, steady_tolerance, steady_state)
    clearance = min(b.bearing.clearance for b in s.model.bearings)
    peaks = []  # (t, F_mesh) just after the resolved contact events of the record
    forces = _Forces(s)
    integ = {_dt_key(s, s.dt): _integrator(s, s.dt, 1e-7, clearance, forces.basis)}
    if initial is None:
        U = s.U0.copy()
        V = np.zeros_like(U)
    else:
        U, V = (np.array(a, dtype=float) for a in initial)
    t = 0.0
    F0 = s.external_force(0.0)
    fs0, _ = forces(U[s.nl_dofs], V[s.nl_dofs], 0.0)
    A = integ[_dt_key(s, s.dt)].initial_acceleration(U, V, F0, fs0)
    static_force = s.static.mesh_force
    steps = 0
    transient = 0
    bd = s.bearing_dofs

    separation = {"first": float("nan"), "record_steps": 0}
    monitor = DivergenceMonitor(s.speed_rpm)

    def advance(U, V, A, t, n, record=None, recorded=False, shooting=False):
        """n steps; a shooting's period map (``shooting``) is neither monitored
        for divergence nor tracked for loss of mesh (its start may be an
        extrapolated state)."""
        nonlocal steps
        for k in range(n):
            if cancel is not None and cancel.is_set():
                raise KeyboardInterrupt("cancelled")
            # time from the step index: an accumulated t drifts off the event grid
            U, V, A, t = _step_with_events(s, integ, forces, U, V, A, steps, peaks)
            steps += 1
            if not shooting and forces.separated:  # every contact point open: loss of mesh
                if np.isnan(separation["first"]):
                    separation["first"] = t
                if recorded:
                    separation["record_steps"] += 1
            if record is not None:
                record(k, U, V, t)
        if not shooting:
            monitor.check(vibration_energy(s, U, V), t)
        return U, V, A, t

    def make_recorder(n):
        buf = dict(t=np.empty(n), fm=np.empty(n), te=np.empty(n), fb=np.empty((n, len(bd), 2)),
                   pos=np.empty((n, len(bd), 2)), loss=np.empty(n),
                   lines=np.zeros((n, len(forces.line_force))))

        t_b, fm_b, te_b, fb_b, pos_b, loss_b, lines_b = (
            buf[key] for key in ("t", "fm", "te", "fb", "pos", "loss", "lines"))
        mesh_nl = s.mesh_model == "nonlinear"

        def rec(k, U, V, t):
            t_b[k] = t
            fm_b[k] = forces.mesh_force if mesh_nl else _linear_mesh_force(s, U)
            te_b[k] = s.transmission_error(U)
            fb_b[k] = _film_forces(s, U, V, forces)
            pos_b[k] = U[bd]
            loss_b[k] = forces.loss
            lines_b[k] = forces.line_force
        return buf, rec

    shooting = None

    def settle(U, V, A, t):
        """The transient windows (one pinion revolution each, compared ``lag``
        windows apart: run_schedule) until steady or the budget is spent."""
        nonlocal transient
        history = []
        while transient < max_rev * per_rev - 1e-9:
            buf, rec = make_recorder(per_rev)
            U, V, A, t = advance(U, V, A, t, per_rev, rec)
            transient += per_rev
            history.append({"R": np.max(buf["fm"]) / static_force,
                            "rms": rms(buf["fb"])})
            if progress is not None:
                progress(transient / per_rev)
            if (len(history) > lag and transient >= min_transient_revolutions * per_rev
                    and steady_state_reached(history[-1 - lag], history[-1], tol)):
                break
        return U, V, A, t

    def record(U, V, A, t):
        buf, rec = make_recorder(n_rec)
        peaks.clear()  # keep the events of the recorded steps only
        separation["record_steps"] = 0
        U, V, A, t = advance(U, V, A, t, n_rec, rec, recorded=True)
        return U, V, A, t, buf

    if n_period:
        def period_map(x):
            U, V = np.split(x, 2)
            A = _restart_acceleration(s, forces, U, V, restart_time(s, steps))
            U, V, _, _ = advance(U, V, A, steps * s.dt, n_period, shooting=True)
            return np.concatenate([U, V])

        U, V, shooting = _shoot(s, period_map, n_period, U, V, max_rev * per_rev, tol)
        transient = steps
        A = _restart_acceleration(s, forces, U, V, restart_time(s, steps))
        t = steps * s.dt
        if progress is not None:
            progress(transient / per_rev)
    if shooting is None or not shooting.converged:
        U, V, A, t = settle(U, V, A, t)
    U, V, A, t, buf = record(U, V, A, t)
    if shooting is not None and shooting.converged and n_rec % n_period == 0:
        # the record integrated the shot state over whole periods: it must repeat
        if not shooting.verify(np.concatenate([U, V]), tol):
            U, V, A, t = settle(U, V, A, t)
            U, V, A, t, buf = record(U, V, A, t)
    peak = max([float(np.max(buf["fm"]))] + [f for (_, f) in peaks]) if n_rec else 0.0
    return Trajectory(buf["t"], buf["fm"], buf["te"], buf["fb"], buf["pos"], buf["loss"],
                      buf["lines"], peak, transient / per_rev, steps,
                      sum(nm.evaluations for nm in integ.values()),
                      separation["first"], separation["record_steps"], (s.full(U), s.full(V)),
                      None if shooting is None else shooting.result)


def restart_offset(s: DynamicSetup, n: int) -> float:
    """Where (in steps after n Δt) the equation of motion gives the acceleration of
    a state restarted at the start of step n: 0, or just after n Δt when a
    resolved contact event lies on that step boundary (the entering line counted
    in, as the split step before it ends, :func:`_step_with_events`) — at the
    event instant itself the contact set is decided by rounding."""
    events = s.step_events(n - 1)
    if events and events[-1][0] == 1.0:
        return events[-1][2] - 1.0 + EVENT_EPS
    return 0.0


def restart_time(s: DynamicSetup, n: int, dt=None):
    """n Δt + :func:`restart_offset` Δt (``dt``: the step, or steps of a batch)."""
    dt = s.dt if dt is None else dt
    return n * dt + restart_offset(s, n) * dt


def _shoot(s: DynamicSetup, period_map, n_period, U, V, max_steps, steady_tolerance):
    """(U, V, Shooting): the periodic state by shooting from (U, V) over periods
    of ``n_period`` steps (:func:`tgear.dynamics.periodic.solve_periodic`); not converged,
    the best state integrated (or the start when the first map failed)."""
    from tgear.dynamics.periodic import shooting_for, solve_periodic
    shooting = shooting_for(s, n_period, max_steps, steady_tolerance)
    res = solve_periodic(period_map, np.concatenate([U, V]), shooting,
                         recoverable=(SimulationError,))
    if res.state is not None:
        U, V = np.split(res.state, 2)
    return U, V, shooting


def _linear_mesh_force(s, U):
    """F_mesh of the constant-stiffness mesh: F0 + k̄ (δ − δ0) along the LoA (projected)."""
    st0 = s.static
    pair = s.model.gear_pair
    kbar = float(np.mean(st0.mesh_stiffness_curve))
    return st0.mesh_force + kbar * np.cos(pair.base_helix_angle) * (
        s.transmission_error(U) - s.transmission_error(s.U0))


def _integrator(s: DynamicSetup, dt, tol, scale, basis) -> CondensedNewmark:
    """The condensed Newmark integrator of a step length, its reference load the
    constant loads (F(t) differs from them at the imbalance DOFs only)."""
    nm = CondensedNewmark(s.M, s.C, s.K, s.nl_dofs, dt, tol=tol, scale=scale, basis=basis)
    nm.set_reference_load(s.F_const, s.unbalance.dofs if s.imbalance else ())
    return nm


def _dt_key(s, dt):
    return round(dt / s.dt, 9)


def _step_with_events(s: DynamicSetup, integ, forces, U, V, A, n, peaks):
    """Step n (from n Δt to (n + 1) Δt), split at the resolved contact events inside it.

    A sub-step ends at the event (the forces seen just before it: the entering
    line not yet in contact, the leaving one still in); there the acceleration
    restarts from the equation of motion with the new contact set, and the mesh
    force right after the jump is kept for R (it is the peak of the jump's
    response). A split step ends with the acceleration of the equation of motion
    too, so that the shorter sub-step's amplification of the Newton tolerance
    (δ/h² in a) is not carried on. Sub-steps are never shorter than
    ``EVENT_SNAP`` Δt (:func:`event_offsets`)."""
    dt = s.dt
    t0, t_end = n * dt, (n + 1) * dt
    events = s.step_events(n)
    if not events:
        U, V, A, _ = _step(s, integ, forces, U, V, A, t0)
        return U, V, A, t_end
    u0 = 0.0
    for u, u_before, u_after in events:
        h = (u - u0) * dt
        U, V, A, _ = _step(s, integ, forces, U, V, A, t0 + u0 * dt, h,
                           t_shift=(u_before - u - EVENT_EPS) * dt)
        A = _restart_acceleration(s, forces, U, V, t0 + (u_after + EVENT_EPS) * dt)
        peaks.append((t0 + u * dt, forces.mesh_force))
        u0 = u
    if u0 < 1.0:
        U, V, A, _ = _step(s, integ, forces, U, V, A, t0 + u0 * dt, (1.0 - u0) * dt)
        A = _restart_acceleration(s, forces, U, V, t_end)
    return U, V, A, t_end


def _restart_acceleration(s, forces, U, V, t_eval):
    """a = M⁻¹ (F_ext − C v − K u − P f_S(u, v)) with the forces evaluated at t_eval."""
    F = s.external_force(t_eval) - s.C @ V - s.K @ U
    if len(s.nl_dofs):
        fs, _ = forces(U[s.nl_dofs], V[s.nl_dofs], t_eval)
        F[s.nl_dofs] -= fs
    return s.inverse_mass() @ F


def _step(s: DynamicSetup, integ, forces, U, V, A, t, dt=None, t_shift=0.0, level=0):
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
