"""Static solution of the transmission (the paper's §2.3, eq. P5; docs/architecture.md §6).

1. Rigid-body position X_R: each shaft a rigid body (x, y, θ_x, θ_y) in its two
   bearings, in equilibrium under the static mesh load, its weight, the
   coupling springs and the nonlinear static bearing forces F_b0. It gives the
   journal eccentricities, the operating centre distance and pressure angle and
   the shaft tilts, which the mesh sees as mounting errors.
2. Static deformed shape: Newton-Raphson on the total displacement U = X_R + X_0,

       (K_S + K_C) U + f_M(U, θ1) − Σ F_b0(U) = F_ext,

   with the unilateral contact of the mesh (active set updated at every
   iteration) and the brake rotation held (the torsional rigid mode). This is
   the paper's eq. (5) written on U: K_S X_R = 0 for a rigid motion and the
   mounting errors δe_R = −Vᵀ X_R enter the mesh through U.
3. Quasi-static transmission error and mesh stiffness over one mesh period,
   solved when first read (a dynamic set-up with the nonlinear mesh reads
   none of them, and so saves a sizeable share of its static solution).

Units SI. The bearing ``load`` is the force the journal transmits to the
bearing (= −F_b0, the film force on the journal reversed), i.e. the external
load the film carries.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from tgear.blas import one_blas_thread
from tgear.elements.mesh import mesh_workspaces
from tgear.model.loads import brake_dof, rigid_modes, static_loads
from tgear.model.assembly import Model

__all__ = ["solve_static", "StaticResult", "BearingState", "StaticError", "static_state"]


class StaticError(RuntimeError):
    """The static Newton iteration did not converge (says where and how badly)."""


@dataclass(frozen=True)
class BearingState:
    """A journal at its static position."""

    name: str
    position: np.ndarray          # journal centre (x, y) from the bearing centre (m)
    eccentricity_ratio: float
    attitude_angle: float         # rad, signed (+x towards +y) from the load line to the line of centres
    load: np.ndarray              # (2,) load carried by the film (N) = −F_b0
    K: np.ndarray                 # (2, 2) −∂F/∂(x, y), N/m
    C: np.ndarray                 # (2, 2) −∂F/∂(ẋ, ẏ), N·s/m
    speed: float                  # journal speed (rad/s, sign = direction)


@dataclass(frozen=True)
class StaticResult:
    """Static solution at one pinion speed (see the module docstring).

    The curves over the mesh period (``transmission_error``, ``mesh_force_curve``,
    ``mesh_stiffness_curve``) are solved at their first read, on the backend of
    the :func:`solve_static` call, from its state at θ1 = 0; a StaticError of
    those positions is raised there. A pickled result carries them solved.
    """

    speed_rpm: float
    displacement: np.ndarray          # U = X_R + X_0 (n_dof,)
    rigid_displacement: np.ndarray    # X_R (n_dof,)
    mesh_force: float                 # F_mesh at θ1 = 0 (N)
    nominal_mesh_force: float         # C_m / (R_b1 cos β_b) (N)
    bearings: tuple
    theta1: np.ndarray                # pinion angles over one mesh period (rad)
    center_distance: float
    operating_pressure_angle: float
    shaft_tilts: dict                 # shaft -> (θ_x, θ_y) of the rigid-body position (rad)
    mesh_state: object                # MeshState at θ1 = 0 (load distribution)
    iterations: int
    # () -> (TE, F_mesh, k_mesh) at theta1: the static states there (static_states)
    solve_curves: object = field(default=None, repr=False, compare=False)

    @cached_property
    def _curves(self) -> tuple:
        return self.solve_curves()

    def __getstate__(self):
        """Pickled with its curves solved (the closure that solves them stays here)."""
        state = dict(self.__dict__, solve_curves=None)
        state["_curves"] = self._curves
        return state

    @property
    def transmission_error(self) -> np.ndarray:
        """R_b1 θ_z1 + R_b2 θ_z2 at the body centres (m) at ``theta1``."""
        return self._curves[0]

    @property
    def mesh_force_curve(self) -> np.ndarray:
        """F_mesh(θ1) (N) at ``theta1``."""
        return self._curves[1]

    @property
    def mesh_stiffness_curve(self) -> np.ndarray:
        """The tangent Σ k over the active points (N/m) at ``theta1``."""
        return self._curves[2]

    @property
    def elastic_displacement(self) -> np.ndarray:
        """X_0 = U − X_R."""
        return self.displacement - self.rigid_displacement

    @property
    def mean_transmission_error(self) -> float:
        return float(np.mean(self.transmission_error))

    @property
    def transmission_error_ptp(self) -> float:
        return float(np.ptp(self.transmission_error))


# ----------------------------------------------------------------- bearings

def _journal_speeds(model: Model, omega1: float) -> np.ndarray:
    return np.array([b.spin * omega1 for b in model.bearings])


def bearing_terms(model: Model, U, V, omega1, params=None, backend="numpy"):
    """Film forces on the journals and their Jacobians at displacement U, velocity V
    (n_dof,), or at m states U, V (m, n_dof).

    Returns F (nb, 2) and J (nb, 2, 4) = ∂F/∂(x, y, ẋ, ẏ); (nb, m, 2) and
    (nb, m, 2, 4) for m states.
    """
    d = model.bearing_dofs
    U2 = np.atleast_2d(U)
    states = np.empty((len(model.bearings), len(U2), 5))
    states[:, :, 0:2] = np.moveaxis(U2[:, d], 1, 0)
    states[:, :, 2:4] = 0.0 if V is None else np.moveaxis(np.atleast_2d(V)[:, d], 1, 0)
    states[:, :, 4] = _journal_speeds(model, omega1)[:, None]
    from tgear.elements.finite_bearing import force_many_mixed
    res = force_many_mixed([b.bearing for b in model.bearings], states, short_backend=backend,
                           finite_backend="database" if backend == "taichi" else "database-numpy")
    if np.ndim(U) == 1:
        res = res[:, 0, :]
    return res[..., 0:2], res[..., 2:10].reshape(res.shape[:-1] + (2, 4))


def _bearing_state(site, U, F, J, omega) -> BearingState:
    pos = U[site.dofs[:2]].copy()
    load = -F
    c = site.bearing.clearance
    cross = load[0] * pos[1] - load[1] * pos[0]
    phi = np.arctan2(cross, load @ pos)  # signed from +x to +y, as ShortBearing.equilibrium
    return BearingState(site.name, pos, float(np.hypot(*pos) / c), float(phi), load,
                        -J[:, :2].copy(), -J[:, 2:].copy(), float(omega))


# ----------------------------------------------------------------- residual

def _assemble(model: Model, U, theta1, omega1, F_ext, backend, workspace=None):
    """Residual K U + f_M − F_b − F_ext and the tangent's block on the nonlinear
    DOFs (:attr:`Model.nonlinear_dofs`: the mesh and journal DOFs, sorted, each once
    — a bearing may sit on a gear-body node), K + K_M + K_b there (the tangent
    equals K elsewhere). One state: U (n_dof,), θ1; :func:`_assemble_many` for m.
    ``workspace``: the mesh evaluations' buffers
    (:func:`tgear.elements.mesh.mesh_workspaces`; None: fresh ones)."""
    r, T_nl, st, F, J = _assemble_many(model, U[None], np.atleast_1d(theta1), omega1, F_ext,
                                       backend, workspace)
    return r[0], T_nl[0], st.squeeze(), F[:, 0], J[:, 0]


def _assemble_many(model: Model, U, theta1, omega1, F_ext, backend, workspace=None):
    """:func:`_assemble` of m states U (m, n_dof) at the angles θ1 (m,): residuals
    (m, n_dof), blocks (m, s, s), the batched MeshState, F_b (nb, m, 2) and
    J_b (nb, m, 2, 4)."""
    K = model.K_dense
    r = U @ K.T - F_ext
    mesh = model.mesh
    st = mesh.evaluate(U[:, mesh.dofs], theta1, backend=backend, workspace=workspace)
    nl = model.nonlinear_dofs
    T_nl = np.repeat(K[np.ix_(nl, nl)][None], len(U), axis=0)
    r[:, mesh.dofs] += st.gen_force
    m = np.searchsorted(nl, mesh.dofs)
    T_nl[:, m[:, None], m] += st.K
    F, J = bearing_terms(model, U, None, omega1, backend=backend)
    d = model.bearing_dofs
    for i in range(len(model.bearings)):
        r[:, d[i]] -= F[i]
        j = np.searchsorted(nl, d[i])
        T_nl[:, j[:, None], j] -= J[i, :, :, :2]
    return r, T_nl, st, F, J


class _NewtonMatrix:
    """Solves with the static Newton matrix T = K + K_M + K_b on the free DOFs.

    T differs from K only on the block of the nonlinear DOFs (mesh, journals; the
    held brake DOF left out if it is one of them). Until a base is set each solve
    factorises the sparse T (SuperLU). With a base B (the converged tangent of a
    static state: :meth:`set_base`, factorised once; Z = B⁻¹P, Y = PᵀZ),
    T = B + P Δ Pᵀ and each solve is, by the Sherman–Morrison–Woodbury identity in
    the form without Δ⁻¹,

        T⁻¹ r = w − Z (I + Δ Y)⁻¹ Δ w_S,   w = B⁻¹ r,

    two sparse triangular solves and s × s work instead of a factorisation
    (Hager, "Updating the inverse of a matrix", SIAM Review 31 (1989), eq. (1.1)).
    The positions of a static solution along the mesh period start from the
    converged state at θ1 = 0, so Δ stays small there. A poor base costs
    iterations, never accuracy: convergence is judged on the true residual."""

    def __init__(self, model: Model, free):
        self.model, self.free = model, free
        pos = np.full(model.n_dof, -1)
        pos[free] = np.arange(len(free))
        at = pos[model.nonlinear_dofs]
        self.keep = np.flatnonzero(at >= 0)       # rows of T_nl on free DOFs
        self.nl = at[self.keep]
        self.base = None                          # SuperLU factors of B

    def _block(self, T_nl):
        return T_nl[np.ix_(self.keep, self.keep)]

    def _sparse_lu(self, T_nl):
        """SuperLU factors of T: the sparse K on the free DOFs with its nonlinear
        block replaced by ``T_nl``'s (for the paper's spur model far cheaper than a
        dense 420 × 420 inverse: ``tgear bench``)."""
        import scipy.sparse as sp
        from scipy.sparse.linalg import splu
        if not hasattr(self, "_K_free"):
            self._K_free = sp.csc_matrix(self.model.K[self.free][:, self.free])
            self._K_nl = self.model.K_dense[np.ix_(self.free, self.free)][np.ix_(self.nl, self.nl)]
        d = sp.coo_matrix(self._block(T_nl) - self._K_nl)
        n = len(self.free)
        T = self._K_free + sp.csc_matrix((d.data, (self.nl[d.row], self.nl[d.col])), shape=(n, n))
        try:
            return splu(T.tocsc())
        except RuntimeError as exc:       # SuperLU: "Factor is exactly singular"
            raise StaticError(f"static Newton: the tangent stiffness is singular ({exc}); "
                              "is a shaft left without support?") from None

    def set_base(self, T_nl):
        """Factorise the tangent with nonlinear block ``T_nl`` as the base B;
        Z = B⁻¹ P (the columns of B⁻¹ on the nonlinear DOFs), Y = Pᵀ Z."""
        self.base = self._sparse_lu(T_nl)
        eye = np.zeros((len(self.free), len(self.nl)))
        eye[self.nl, np.arange(len(self.nl))] = 1.0
        self.Z = self.base.solve(eye)
        self.Y = self.Z[self.nl]
        self.B_nl = self._block(T_nl)

    def solve(self, T_nl, rhs):
        """T⁻¹ rhs (free DOFs) for the tangent with nonlinear block ``T_nl``; or,
        with a base, m of them: T_nl (m, s, s), rhs (m, n_free)."""
        if self.base is None:
            return self._sparse_lu(T_nl).solve(rhs)
        w = self.base.solve(np.asarray(rhs, float).T).T
        delta = T_nl[..., self.keep[:, None], self.keep] - self.B_nl
        c = np.linalg.solve(np.eye(len(self.nl)) + delta @ self.Y,
                            delta @ w[..., self.nl, None])[..., 0]
        return w - c @ self.Z.T


@one_blas_thread()
def static_state(model: Model, omega1: float, theta1: float, U0, F_ext, *, backend="numpy",
                 tol=1e-12, max_iter=60, newton=None, workspace=None):
    """Newton-Raphson with the contact active set on the full model at one angle.

    The brake θ_z is held. Converges when the residual is below 1e-9 of the
    load scale, or below its round-off floor (:func:`_converged`), and the
    increment below ``tol`` times the clearance scale (m) — or the residual is
    at its floor, where further increments are rounding noise.
    ``newton``: a :class:`_NewtonMatrix` to solve with, kept across the
    positions of a static solution (the first converged tangent becomes its
    base). ``workspace``: the buffers of the mesh evaluations
    (:func:`tgear.elements.mesh.mesh_workspaces`; None: made here for the
    iterations). Returns (U, MeshState, F_b (nb, 2), J_b (nb, 2, 4), iterations).
    """
    ws = mesh_workspaces(model.mesh, backend) if workspace is None else workspace
    fixed = brake_dof(model)
    free = np.setdiff1d(np.arange(model.n_dof), [fixed])
    keep_base = newton is not None
    newton = newton or _NewtonMatrix(model, free)
    U = np.array(U0, dtype=float)
    U[fixed] = 0.0
    load_scale = max(np.abs(F_ext).max(), 1.0)
    length_scale = min(b.bearing.clearance for b in model.bearings)
    reseats = 0
    for it in range(1, max_iter + 1):
        r, T_nl, st, F, J = _assemble(model, U, theta1, omega1, F_ext, backend, ws)
        if not st.active.any():
            # teeth apart: the pinion's rotation has no stiffness (a singular
            # tangent); rotate it rigidly back into contact first
            U = U + _rigid_mesh_load(model, theta1, backend, base=U, workspace=ws)[1]
            U[fixed] = 0.0
            r, T_nl, st, F, J = _assemble(model, U, theta1, omega1, F_ext, backend, ws)
            reseats += 1
            if not st.active.any():
                raise StaticError(f"static Newton at θ1 = {theta1:.6f} rad, "
                                  f"{omega1 * 60 / (2 * np.pi):.1f} rpm: the teeth stay apart "
                                  "after turning the pinion into contact")
        du = _damped_step(model, U[None], free, newton.solve(T_nl, -r[free])[None])[0]
        U_old = U.copy()
        U[free] += du
        if _converged(model, U_old[None], r[None], du[None], free, tol * length_scale * 1e3,
                      1e-9 * load_scale)[0]:
            r, T_nl, st, F, J = _assemble(model, U, theta1, omega1, F_ext, backend, ws)
            if keep_base and newton.base is None:
                newton.set_base(T_nl)
            return U, st, F, J, it
    raise StaticError(f"static Newton did not converge at θ1 = {theta1:.6f} rad, "
                      f"{omega1 * 60 / (2 * np.pi):.1f} rpm after {max_iter} iterations: "
                      f"residual {np.abs(r[free]).max():.3e} N, last increment {np.abs(du).max():.3e} m"
                      + (f"; the teeth came apart {reseats} times" if reseats else ""))


@one_blas_thread()
def static_states(model: Model, omega1: float, theta1, U0, F_ext, *, backend="numpy",
                  tol=1e-12, max_iter=60, newton=None, workspace=None):
    """The static states at the pinion angles ``theta1`` (m,), by Newton in lock
    step from U0 (:func:`static_state`'s iteration and convergence test for each
    angle; the residuals and the Woodbury solves of all angles stacked, the
    converged ones held). ``newton``: a :class:`_NewtonMatrix` with its base set (the
    converged tangent of a nearby state). ``workspace`` as for
    :func:`static_state`. Returns U (m, n_dof) and the batched MeshState at the
    solutions."""
    ws = mesh_workspaces(model.mesh, backend) if workspace is None else workspace
    fixed = brake_dof(model)
    free = np.setdiff1d(np.arange(model.n_dof), [fixed])
    theta1 = np.asarray(theta1, dtype=float)
    if newton is None or newton.base is None:
        out = [static_state(model, omega1, th, U0, F_ext, backend=backend, tol=tol,
                            max_iter=max_iter, newton=newton, workspace=ws)[0] for th in theta1]
        U = np.array(out)
        return U, model.mesh.evaluate(U[:, model.mesh.dofs], theta1, backend=backend,
                                      workspace=ws)
    U = np.repeat(np.asarray(U0, dtype=float)[None], len(theta1), axis=0)
    U[:, fixed] = 0.0
    load_scale = max(np.abs(F_ext).max(), 1.0)
    length_scale = min(b.bearing.clearance for b in model.bearings)
    done = np.zeros(len(theta1), bool)
    for _ in range(max_iter):
        # every angle is evaluated each iteration (the converged ones stay put): the
        # kernels' workspaces keep their size, and no evaluation depends on when
        # the others converged
        r, T_nl, st, _, _ = _assemble_many(model, U, theta1, omega1, F_ext, backend, ws)
        if done.all():
            return U, st
        du = newton.solve(T_nl, -r[:, free])
        du = _damped_step(model, U, free, du)
        du[done] = 0.0
        conv = _converged(model, U, r, du, free, tol * length_scale * 1e3, 1e-9 * load_scale)
        U[:, free] += du
        done |= conv
    if done.all():          # converged at the last iteration
        return U, _assemble_many(model, U, theta1, omega1, F_ext, backend, ws)[2]
    i = int(np.flatnonzero(~done)[0])
    raise StaticError(f"static Newton did not converge at θ1 = {theta1[i]:.6f} rad, "
                      f"{omega1 * 60 / (2 * np.pi):.1f} rpm after {max_iter} iterations: "
                      f"residual {np.abs(r[i, free]).max():.3e} N, last increment "
                      f"{np.abs(du[i]).max():.3e} m")


#: multiple of the unit round-off in the residual's floor (:func:`_converged`)
ROUNDOFF_FACTOR = 16.0


def _converged(model, U, r, du, free, step_tol, residual_tol) -> np.ndarray:
    """(m,) bool: the states U (m, n_dof) with residuals r and increments du
    (m, n_free) have converged.

    The residual r = K U + f_M − F_b − F_ext is computed in floating point, so
    it cannot fall below its round-off floor, entry by entry
    ρ_i = c ε Σ_j |K_ij| |U_j| (Higham, *Accuracy and Stability of Numerical
    Algorithms*, 2nd ed., 2002, §3.5: |fl(K U) − K U| ≤ γ_n |K| |U|), with
    c = ``ROUNDOFF_FACTOR`` and ε float64's machine epsilon (twice the unit
    round-off). K is the structure's K_S + K_C; the mesh and film terms, far
    softer in a stiff model, are covered by ``residual_tol``. Converged: every
    |r_i| below max(``residual_tol``, ρ_i), and either the largest increment below
    ``step_tol`` or every |r_i| below ρ_i (at the floor the increments are
    rounding noise: a stiff model's Newton stalls there, not converges)."""
    floor = ROUNDOFF_FACTOR * np.finfo(float).eps * (np.abs(U) @ model.K_abs.T)[:, free]
    res = np.abs(r[:, free])
    small = (res <= np.maximum(residual_tol, floor)).all(axis=1)
    at_floor = (res <= floor).all(axis=1)
    return small & ((np.abs(du).max(axis=1) < step_tol) | at_floor)


def _damped_step(model, U, free, du):
    """The Newton increments ``du`` (m, n_free) of the states U (m, n_dof), each
    shortened so that no journal moves more than a fifth of its clearance in one
    iteration and no journal leaves the clearance (one scale per state, the
    bearings in turn, halved while a journal would reach 0.995 c)."""
    full = np.zeros((len(U), model.n_dof))
    full[:, free] = du
    scale = np.ones(len(U))
    for site in model.bearings:
        d = site.dofs[:2]
        c = site.bearing.clearance
        step = np.hypot(full[:, d[0]], full[:, d[1]])
        scale = np.where(step > 0.2 * c, np.minimum(scale, 0.2 * c / np.maximum(step, 1e-300)),
                         scale)
        while True:
            new = U[:, d] + scale[:, None] * full[:, d]
            out = (np.hypot(new[:, 0], new[:, 1]) >= 0.995 * c) & (scale > 1e-6)
            if not out.any():
                break
            scale[out] *= 0.5
    return scale[:, None] * du


# ------------------------------------------------------------- rigid bodies

def _pinion_rotation(model: Model) -> np.ndarray:
    """(n_dof,) unit rigid rotation of the pinion shaft: θ_z = 1 at every node."""
    o, sh = model.offsets["pinion_shaft"], model.shafts["pinion_shaft"]
    rot = np.zeros(model.n_dof)
    rot[o + 5: o + sh.n_dof: 6] = 1.0
    return rot


def _rigid_mesh_load(model: Model, theta1: float, backend: str, base=None, workspace=None):
    """The pinion's rigid rotation that makes the mesh transmit C_m, and its
    generalised mesh force: δ with the mesh torque on the pinion t(U_0 + δ r) = C_m
    (r: unit rotation θ_z of every pinion node; U_0 = ``base``, zero by default:
    rigid bodies at their centres). A 1-D Newton on δ, doubling δ while the
    teeth are apart (the drive flanks close for δ > 0; a δ ≤ 0 with the teeth
    apart restarts from |δ|). Returns (f_M (n_dof,), δ r (n_dof,)); a
    StaticError when no rotation brings the teeth into contact. ``workspace`` as
    for :func:`static_state`."""
    mesh = model.mesh
    ws = mesh_workspaces(mesh, backend) if workspace is None else workspace
    torque = model.config.operating.input_torque
    base = np.zeros(model.n_dof) if base is None else np.asarray(base, float)
    rot = _pinion_rotation(model)
    delta = torque / (model.gear_pair.base_radius1 ** 2 * max(mesh.mean_stiffness(), 1.0))
    for _ in range(200):
        st = mesh.evaluate((base + delta * rot)[mesh.dofs], theta1, backend=backend,
                           workspace=ws)
        t = st.gen_force @ rot[mesh.dofs]
        kt = rot[mesh.dofs] @ st.K @ rot[mesh.dofs]
        if kt <= 0:
            delta = 2.0 * delta if delta > 0 else abs(delta) + 1e-9
            continue
        step = (torque - t) / kt
        delta += step
        if abs(step) < 1e-14 * abs(delta):
            break
    if not (np.isfinite(delta) and kt > 0):
        raise StaticError(f"the pinion could not be turned into mesh contact at θ1 = "
                          f"{theta1:.6f} rad (rotation {delta:.3e} rad): do the gears mesh at "
                          "this centre distance?")
    f = np.zeros(model.n_dof)
    f[mesh.dofs] = mesh.evaluate((base + delta * rot)[mesh.dofs], theta1, backend=backend,
                                 workspace=ws).gen_force
    return f, delta * rot


def _rigid_body_position(model: Model, omega1, F_ext, f_mesh, backend):
    """X_R: per shaft, R_sᵀ (F_ext − f_M − K_C R_s r + F_b(R_s r)) = 0 by Newton.

    The shafts' problems are independent (a journal's film depends on its own
    position only, and R_sᵀ K R_s' = 0 between shafts), so their Newton
    iterations run in lock step on one film evaluation of all journals per
    iteration; a shaft that has converged is held. Each shaft's iterates are
    those of its own Newton alone."""
    shafts = ("pinion_shaft", "gear_shaft")
    R = {sh: rigid_modes(model, sh) for sh in shafts}
    rhs = {sh: R[sh].T @ (F_ext - f_mesh) for sh in shafts}
    KR = {sh: R[sh].T @ (model.K @ R[sh]) for sh in shafts}
    sites = {sh: [i for i, b in enumerate(model.bearings) if b.shaft == sh] for sh in shafts}
    Rd = {sh: np.array([R[sh][model.bearings[i].dofs[:2]] for i in sites[sh]]) for sh in shafts}
    c = {sh: min(model.bearings[i].bearing.clearance for i in sites[sh]) for sh in shafts}
    r = {sh: np.zeros(4) for sh in shafts}
    pending, res = list(shafts), {}
    for _ in range(100):
        U = sum(R[sh] @ r[sh] for sh in shafts)
        F, J = bearing_terms(model, U, None, omega1, backend=backend)
        for sh in list(pending):
            # R_sᵀ F_b and R_sᵀ K_b R_s over this shaft's journals (K_b = −∂F/∂u)
            g = res[sh] = rhs[sh] - KR[sh] @ r[sh] + np.einsum("bik,bi->k", Rd[sh], F[sites[sh]])
            Jg = KR[sh] - np.einsum("bik,bij,bjl->kl", Rd[sh], J[sites[sh]][:, :, :2], Rd[sh])
            dr = np.linalg.solve(Jg, g)
            step = np.abs(R[sh] @ dr).max()
            if step > 0.1 * c[sh]:
                dr *= 0.1 * c[sh] / step
            r[sh] = _keep_inside(model, sh, R[sh], r[sh], dr)
            if (np.abs(R[sh] @ dr).max() < 1e-13 * c[sh] * 1e3
                    and np.abs(g).max() < 1e-9 * max(np.abs(rhs[sh]).max(), 1)):
                pending.remove(sh)
        if not pending:
            break
    else:
        raise StaticError(f"rigid-body position of the {pending[0]} did not converge at "
                          f"{omega1 * 60 / (2 * np.pi):.1f} rpm: residual {np.abs(res[pending[0]]).max():.3e}")
    return sum(R[sh] @ r[sh] for sh in shafts), {sh: (float(r[sh][2]), float(r[sh][3]))
                                                 for sh in shafts}


def _keep_inside(model, shaft, R, r, dr):
    """r + s dr with the largest s = 2⁻ᵏ (down to 1e-8) that keeps the shaft's
    journals inside 0.995 of their clearances; r if none does."""
    s = 1.0
    while s > 1e-8:
        U = R @ (r + s * dr)
        ok = all(np.hypot(*U[b.dofs[:2]]) < 0.995 * b.bearing.clearance
                 for b in model.bearings if b.shaft == shaft)
        if ok:
            return r + s * dr
        s *= 0.5
    return r


# ------------------------------------------------------------------ driver

@one_blas_thread()
def solve_static(model: Model, speed_rpm: float, *, n_positions: int = 24,
                 backend: str = "numpy", workspace=None) -> StaticResult:
    """Rigid-body position, static deformed shape and quasi-static TE at ``speed_rpm``.

    ``n_positions`` pinion positions over one mesh period give the transmission
    error and mesh stiffness curves. BLAS runs on one thread inside
    (:mod:`tgear.blas`), the curves' solution too. ``workspace``: the buffers of the mesh
    evaluations (:func:`tgear.elements.mesh.mesh_workspaces` of ``model.mesh`` and
    ``backend``) for a caller that solves several speeds; None: made for this
    solution (small next to the solution itself).
    """
    if not (np.isfinite(speed_rpm) and speed_rpm > 0):
        from tgear.config import ConfigError
        raise ConfigError(f"speed_rpm = {speed_rpm!r}: must be a finite number > 0")
    omega1 = speed_rpm * 2 * np.pi / 60
    F_ext = static_loads(model)
    ws = mesh_workspaces(model.mesh, backend) if workspace is None else workspace
    f_mesh, rot = _rigid_mesh_load(model, 0.0, backend, workspace=ws)
    X_R, tilts = _rigid_body_position(model, omega1, F_ext, f_mesh, backend)
    U, st0, F, J, it = static_state(model, omega1, 0.0, X_R + rot, F_ext, backend=backend,
                                    workspace=ws)
    theta = np.arange(n_positions) * model.mesh.mesh_angle / n_positions

    @one_blas_thread()
    def curves():
        # from the state at θ1 = 0, with its converged tangent as the Woodbury base
        # (buffers of their own: the curves are solved at their first read)
        cws = mesh_workspaces(model.mesh, backend)
        newton = _NewtonMatrix(model, np.setdiff1d(np.arange(model.n_dof), [brake_dof(model)]))
        newton.set_base(_assemble(model, U, 0.0, omega1, F_ext, backend, cws)[1])
        Ui, st = static_states(model, omega1, theta, U, F_ext, backend=backend, newton=newton,
                               workspace=cws)
        te = np.array([transmission_error(model, u) for u in Ui])
        return te, np.asarray(st.total_force, float), np.asarray(st.mesh_stiffness, float)
    omegas = _journal_speeds(model, omega1)
    bearings = tuple(_bearing_state(s, U, F[i], J[i], omegas[i]) for i, s in enumerate(model.bearings))
    a, alpha = _operating_geometry(model, X_R)
    pair = model.gear_pair
    nominal = model.config.operating.input_torque / (pair.base_radius1 * np.cos(pair.base_helix_angle))
    return StaticResult(float(speed_rpm), U, X_R, float(st0.total_force), float(nominal), bearings,
                        theta, a, alpha, tilts, st0, it, curves)


def transmission_error(model: Model, U) -> float:
    """R_b1 θ_z1 + R_b2 θ_z2 at the body-centre nodes (m along the line of action)."""
    from tgear.model.loads import body_center_node
    pair = model.gear_pair
    return float(pair.base_radius1 * U[body_center_node(model, "pinion_shaft") + 5]
                 + pair.base_radius2 * U[body_center_node(model, "gear_shaft") + 5])


def _operating_geometry(model: Model, X_R):
    from tgear.model.loads import body_center_node
    p = body_center_node(model, "pinion_shaft")
    g = body_center_node(model, "gear_shaft")
    pair = model.gear_pair
    dx = pair.center_distance + X_R[g] - X_R[p]
    dy = X_R[g + 1] - X_R[p + 1]
    a = float(np.hypot(dx, dy))
    return a, float(np.arccos(np.clip((pair.base_radius1 + pair.base_radius2) / a, -1, 1)))
