"""Short hydrodynamic journal bearing (Ocvirk), half-Sommerfeld / Gümbel film.

Paper §2.2, eq. (P2)–(P3); docs/architecture.md §5. Everything SI (m, m/s, rad/s, Pa·s, N).

=====================================  ==============================================
:class:`ShortBearing`                  parameters (frozen) + force, force_tilted,
                                       equilibrium
:class:`BearingEquilibrium`            static position, K, C, Sommerfeld number
:class:`BearingBatch`                  one packed launch of many journals (the
                                       solver's path with finite-length
                                       bearings; short ones go through
                                       :mod:`tgear.kernels.forces`)
:func:`force_many`                     every bearing in one launch (three arrays)
:func:`force_tilted_many`              the same for tilted journals
:class:`BearingError`                  states or loads the model cannot evaluate
``tgear.kernels.bearing``              the Taichi kernels
``tgear.reference.bearing``            their NumPy twins (the oracle)
``tgear.reference.bearing_closed_form``  Ocvirk / Friswell / Adiletta closed forms
=====================================  ==============================================

Frame and signs
---------------
* (x, y): journal centre relative to the bearing centre (m); (ẋ, ẏ) its velocity.
* θ from +x; Ω > 0 turns the journal from +x towards +y (the gear shaft, which turns
  about −z, has Ω < 0 in its bearings).
* h(θ) = C − x cos θ − y sin θ. Short-bearing Reynolds equation (∂p/∂θ neglected):
  ∂/∂z (h³/(12μ) ∂p/∂z) = (Ω/2) ∂h/∂θ + ∂h/∂t with p(±L/2) = 0 gives
  p = (3μ/h³) G (z² − L²/4), G = Ω(x sin θ − y cos θ) − 2(ẋ cos θ + ẏ sin θ)
  (6μ[(Ω/2) ∂h/∂θ + ∂h/∂t] = 3μG), then p ← max(p, 0) (Gümbel). Re-derived here:
  it agrees with docs/architecture.md §5.
* F = −∫∫ p (cos θ, sin θ) R dθ dz = (μ R L³ / 2) ∫_{G<0} (G/h³)(cos θ, sin θ) dθ is
  the film force ON THE JOURNAL (the pressure pushes the journal surface inwards,
  along −(cos θ, sin θ)). The reaction on the housing is −F
  (:func:`reaction_on_housing`). The paper's eq. (P2) is printed with +∫∫ p cos θ …
  and no θ convention; tgear follows docs/architecture.md §5 and the validation below.
* J = ∂F/∂(x, y, ẋ, ẏ) (N/m, N·s/m), shape [..., 2, 4]; K = −J[:, :2], C = −J[:, 2:].

Numerics: G = A sin θ + B cos θ with A = Ωx − 2ẏ, B = −Ωy − 2ẋ, so the zone G < 0
is exactly the half turn θ ∈ (π − ψ, 2π − ψ), ψ = atan2(B, A). It is integrated by
16-point Gauss–Legendre in Sommerfeld's variable γ (1 − ε cos φ = (1 − ε²)/(1 + ε cos γ),
φ from the thinnest film), in which the integrand is a trigonometric polynomial:
≲ 1e-12 relative up to ε = 0.99 (tests). At A = B = 0 (no pressure anywhere: a still
centred journal, or the half-speed whirl ẏ = Ωx/2, ẋ = −Ωy/2) F = 0 and J is the
one-sided derivative over the half turn (π, 2π).

Tilted journal (beyond the paper): θ_x, θ_y about +x, +y; the section at z (from the
bearing centre) sits at x(z) = x + θ_y z, y(z) = y − θ_x z; forces and moments
M = ∫ z ẑ × dF about the bearing centre (:meth:`ShortBearing.force_tilted`).

Validity: short-bearing theory is meant for L/D ≲ 0.5; the paper's bearings have
L/D = 0.71–0.72 (docs/bearing.md); :mod:`tgear.elements.finite_bearing` solves the
Reynolds equation at the bearing's own L/D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["BearingError", "ShortBearing", "BearingEquilibrium", "BearingBatch", "force_many",
           "force_tilted_many", "pack_params", "reaction_on_housing", "BACKENDS"]

BACKENDS = ("taichi", "numpy")


class BearingError(ValueError):
    """A bearing state or load the short-bearing model cannot evaluate.

    Raised for ε ≥ 1 (the journal at or beyond the clearance circle), non-finite
    input, zero speed where a steady film is needed, or a load that needs more than
    the allowed eccentricity. The message names the bearing, ε and Ω.
    """


def _backend(name):
    if name == "taichi":
        from tgear.kernels import bearing as mod
    elif name == "numpy":
        from tgear.reference import bearing as mod
    else:
        raise ValueError(f"backend must be one of {BACKENDS}, got {name!r}")
    return mod


def reaction_on_housing(F):
    """Force of the film on the housing: −F (Newton's third law), same shape."""
    return -np.asarray(F)


def pack_params(bearings):
    """(nb, 4) array [R, L, C, μ] of a sequence of :class:`ShortBearing`."""
    return np.array([b.params for b in bearings], dtype=float)


def force_many(bearings, states, backend="taichi", out=None, names=None):
    """Aligned forces of several bearings in one launch (three array arguments).

    bearings: a sequence of nb :class:`ShortBearing`, or their (nb, 4) parameter
    array from :func:`pack_params` (pack once: it saves the packing at every call;
    then ``names`` labels the error messages). For the solver's per-iteration call,
    :class:`BearingBatch` (one packed array) is cheaper still (docs/benchmarks.md).
    states (nb, m, 5) [x, y, ẋ, ẏ, Ω] ->
    out (nb, m, 11) [F_x, F_y, ∂F/∂(x, y, ẋ, ẏ) row-major, status] (status 0 on
    return). Raises :class:`BearingError` naming the bearing for ε ≥ 1 or
    non-finite input.
    """
    params, names = _params_and_names(bearings, names)
    states = np.asarray(states, dtype=float)
    res = _backend(backend).force_many(params, states, out)
    if res[..., 10].any() or not np.isfinite(res).all():
        _raise_with(res, states, params, names, tilted=False)
    return res


def force_tilted_many(bearings, states, n_theta=32, n_z=12, backend="taichi", out=None,
                      names=None):
    """Tilted forces and moments of several bearings in one launch.

    states (nb, m, 9) [x, y, θ_x, θ_y, ẋ, ẏ, θ̇_x, θ̇_y, Ω] -> out (nb, m, 37)
    [F_x, F_y, M_x, M_y, ∂(F, M)/∂(state[:8]) row-major (4×8), status].
    ``n_theta`` Gauss points per half turn, ``n_z`` along the axis (≤ 64).
    """
    params, names = _params_and_names(bearings, names)
    states = np.asarray(states, dtype=float)
    res = _backend(backend).force_tilted_many(params, states, n_theta, n_z, out)
    if res[..., 36].any() or not np.isfinite(res).all():
        _raise_with(res, states, params, names, tilted=True)
    return res


def _params_and_names(bearings, names):
    if isinstance(bearings, np.ndarray):
        return bearings, names
    return pack_params(bearings), [b.name for b in bearings]


def journal_error(ws, names):
    """Raise the BearingError of the first flagged journal of a forces workspace
    (:class:`tgear.kernels.forces.ForcesWorkspace` or its twin): a journal
    touching the clearance circle, a non-finite input state, or a film force that
    overflowed for a finite state, worded as :class:`BearingBatch` words them."""
    m, nb, nm = ws.m, ws.n_b, ws.n_mesh
    states = np.concatenate([ws.x[:, nm:].reshape(m, nb, 2), ws.v[:, nm:].reshape(m, nb, 2),
                             (ws.omega[:, None] * ws.spins)[:, :, None]], axis=2).transpose(1, 0, 2)
    res = np.concatenate([ws.film, -ws.J.reshape(m, nb, 8), ws.status_b[:, :, None]],
                         axis=2).transpose(1, 0, 2)
    # a non-finite input state is status 2 (the kernel itself cannot test for NaN)
    res[..., -1] = np.where(np.isfinite(states).all(axis=-1), res[..., -1], 2.0)
    _raise_with(res, states, ws.params, names, tilted=False)


def _raise_with(res, states, params, names, tilted):
    flagged = (res[..., -1] != 0) | ~np.isfinite(res).all(axis=-1)
    b, i = np.argwhere(flagged)[0]
    s = states[b, i]
    name = names[b] if names is not None else f"#{b}"
    om = s[-1]
    if res[b, i, -1] == 0:
        raise BearingError(f"bearing {name!r}: the film force overflowed (non-finite) for the "
                           f"finite state {s.tolist()} (Ω = {om} rad/s): the journal velocity "
                           "or speed is far outside any physical range")
    if res[b, i, -1] == 2 or not np.isfinite(params[b]).all():
        raise BearingError(f"bearing {name!r}: non-finite input state {s.tolist()} "
                           f"(Ω = {om} rad/s; eccentricity undefined)")
    C, L = params[b, 2], params[b, 1]
    if tilted:
        x, y, tx, ty = s[:4]
        e = max(math.hypot(x + ty * L / 2, y - tx * L / 2),
                math.hypot(x - ty * L / 2, y + tx * L / 2))
        where = " at a bearing end (tilted journal)"
    else:
        e, where = math.hypot(s[0], s[1]), ""
    raise BearingError(f"bearing {name!r}: eccentricity ratio ε = {e / C:.6g} >= 1{where} "
                       f"at Ω = {om:.6g} rad/s: the journal touches or crosses the "
                       "clearance circle")


class BearingBatch:
    """The model's bearings evaluated in one single-array launch (the solver's path
    when the model has finite-length bearings, :class:`tgear.dynamics.setup._MixedBatch`;
    short bearings alone go through :mod:`tgear.kernels.forces` with the mesh).

    Owns a packed work array (nb, m, 20) [x, y, ẋ, ẏ, Ω, R, L, C, μ, F, J, status]
    (:func:`tgear.kernels.bearing.force_packed`); each :meth:`evaluate` copies the
    states in, launches once and returns views of F (nb, m, 2) and
    J = ∂F/∂(x, y, ẋ, ẏ) (nb, m, 2, 4) — overwritten by the next call.
    """

    def __init__(self, bearings, m=1, backend="taichi"):
        self.names = [b.name for b in bearings]
        self.work = np.zeros((len(bearings), int(m), 20))
        self.work[..., 5:9] = pack_params(bearings)[:, None, :]
        self._mod = _backend(backend)
        self._launch = None
        self.F = self.work[..., 9:11]
        self.J = self.work[..., 11:19].reshape(self.work.shape[:2] + (2, 4))

    def evaluate(self, states):
        """states (nb, m, 5) [x, y, ẋ, ẏ, Ω] -> (F, J) views; BearingError on bad states."""
        self.work[..., :5] = states
        if self.launch().any():
            _raise_with(self.work[..., 9:], self.work[..., :5], self.work[:, 0, 5:9],
                        self.names, tilted=False)
        return self.F, self.J

    def launch(self):
        """Evaluate the states already in ``work[..., :5]``; returns the bad ones
        (nb, m): flagged by the kernel (outside the clearance, …) or not finite.
        The launch is prepared once for ``work`` (``prepare_force_packed``)."""
        if self._launch is None:
            self._launch = self._mod.prepare_force_packed(self.work)
        self._launch()
        return (self.work[..., 19] != 0) | ~np.isfinite(self.work[..., 9:19]).all(axis=-1)


@dataclass(frozen=True)
class BearingEquilibrium:
    """Static equilibrium of a journal under a steady external load.

    eccentricity_ratio: ε = e/C. attitude_angle (rad): signed angle, positive from
    +x towards +y, from the load direction to the line of centres (bearing centre →
    journal centre); in (0, π/2) for Ω > 0, (−π/2, 0) for Ω < 0 (mirror image).
    position (2,): journal centre (x, y) (m). K (2×2, N/m) = −∂F/∂(x, y) and
    C (2×2, N·s/m) = −∂F/∂(ẋ, ẏ) at that position, in the (x, y) frame.
    sommerfeld: modified Sommerfeld number S_s = D |Ω| μ L³ / (8 W C²) (Friswell et
    al. 2010, §5.5). K_bar = K C/W, C_bar = C_b C |Ω| / W (dimensionless; NaN for
    W = 0). residual: |F + load| (N) at the solution.
    """

    bearing: str
    load: np.ndarray
    omega: float
    eccentricity_ratio: float
    attitude_angle: float
    position: np.ndarray
    K: np.ndarray
    C: np.ndarray
    sommerfeld: float
    K_bar: np.ndarray
    C_bar: np.ndarray
    iterations: int = 0
    residual: float = 0.0
    film_force: np.ndarray = field(default=None, repr=False)


def _ocvirk_sommerfeld(eps):
    """S_s(ε) = (1 − ε²)² / (ε √(16 ε² + π²(1 − ε²))) (Ocvirk 1952), the initial guess."""
    return (1 - eps * eps) ** 2 / (eps * math.sqrt(16 * eps * eps + math.pi**2 * (1 - eps * eps)))


def _ocvirk_eccentricity(s_s, eps_max):
    """Root of S_s(ε) = s_s on (0, eps_max), to 1e-15 in ε: bisection of
    log S_s(ε) − log s_s, which decreases in ε (≤ 50 halvings; the
    initial guess of :meth:`ShortBearing.equilibrium`). ``None`` when the root
    lies beyond ``eps_max``."""
    g = lambda e: math.log(_ocvirk_sommerfeld(e)) - math.log(s_s)  # noqa: E731
    lo, hi = 1e-12, eps_max
    if g(lo) <= 0:
        return lo
    if g(hi) > 0:
        return None
    while hi - lo > 1e-15:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:       # no double between them
            break
        if g(mid) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class JournalGeometry:
    """Geometry shared by the plain journal bearing models (short and finite):
    needs the attributes diameter, length, clearance, viscosity.

    ``finite_length``: whether the model solves the Reynolds equation over the
    bearing's finite length (:class:`tgear.elements.finite_bearing.FiniteBearing`)
    or takes the short-bearing closed form; the batched and compiled steps
    evaluate the short form only."""

    finite_length = False

    def _check_geometry(self):
        """BearingError unless D, L, C, μ are finite and > 0 and C < D/2."""
        for key in ("diameter", "length", "clearance", "viscosity"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
                raise BearingError(f"bearing {self.name!r}: {key} must be a finite number "
                                   f"> 0 (SI), got {v!r}")
        if self.clearance >= self.diameter / 2:
            raise BearingError(f"bearing {self.name!r}: clearance {self.clearance} m must be "
                               f"smaller than the radius {self.diameter / 2} m")

    @property
    def radius(self) -> float:
        return self.diameter / 2

    @property
    def params(self) -> np.ndarray:
        """[R, L, C, μ], the kernels' per-bearing parameter row."""
        return np.array([self.radius, self.length, self.clearance, self.viscosity])

    @property
    def length_to_diameter(self) -> float:
        return self.length / self.diameter

    def _not_converged(self, max_iter, q, omega, res, W) -> BearingError:
        """The equilibrium Newton's failure (every bearing model's message)."""
        return BearingError(f"bearing {self.name!r}: equilibrium Newton did not converge in "
                            f"{max_iter} iterations (ε = {np.hypot(*q) / self.clearance:.6g}, "
                            f"Ω = {omega:.6g} rad/s, |F + load| = {res:.3g} N for W = {W:.6g} N)")

    def _result(self, load, omega, q, it, res, backend):
        return equilibrium_result(self, load, omega, q, it, res, backend)


@dataclass(frozen=True)
class ShortBearing(JournalGeometry):
    """A plain short journal bearing: diameter D, length L, radial clearance C (m),
    viscosity μ (Pa·s). The film force acts on the journal; the housing gets −F.
    """

    diameter: float
    length: float
    clearance: float
    viscosity: float
    name: str = ""

    def __post_init__(self):
        self._check_geometry()

    @classmethod
    def from_config(cls, section):
        """From a config ``[[bearing]]`` section (SI attributes diameter, length,
        clearance, viscosity, name)."""
        return cls(float(section.diameter), float(section.length), float(section.clearance),
                   float(section.viscosity), str(getattr(section, "name", "")))


    reaction_on_housing = staticmethod(reaction_on_housing)

    # ------------------------------------------------------------------ forces
    def force(self, x, y, vx, vy, omega, backend="taichi"):
        """Film force on the journal and its Jacobian; arguments broadcast.

        Returns F [..., 2] (N) and J [..., 2, 4] = ∂F/∂(x, y, ẋ, ẏ).
        Raises BearingError for ε ≥ 1 or non-finite input.
        """
        args = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, vx, vy, omega)))
        shape = args[0].shape
        states = np.stack([a.reshape(-1) for a in args], axis=-1)[None]
        out = force_many([self], states, backend=backend)[0]
        return out[:, :2].reshape(shape + (2,)), out[:, 2:10].reshape(shape + (2, 4))

    def force_tilted(self, x, y, tx, ty, vx, vy, vtx, vty, omega, n_theta=32, n_z=12,
                     backend="taichi"):
        """Forces, moments and Jacobian of a tilted journal; arguments broadcast.

        Short-bearing Reynolds on each θ-line with h(θ, z) = C − x(z) cos θ − y(z) sin θ,
        x(z) = x + θ_y z, y(z) = y − θ_x z: ∂/∂z(h³ ∂p/∂z) = 6μ G(θ, z), p(±L/2) = 0,
        p ← max(p, 0). M = ∫ z ẑ × dF about the bearing centre:
        M_x = ∫∫ z p sin θ R dθ dz, M_y = −∫∫ z p cos θ R dθ dz.
        ``n_theta`` Gauss points per half turn, ``n_z`` along the axis.

        Returns F [..., 2] (N), M [..., 2] (N·m), J [..., 4, 8] =
        ∂(F_x, F_y, M_x, M_y)/∂(x, y, θ_x, θ_y, ẋ, ẏ, θ̇_x, θ̇_y). J is the quadrature
        of the exact derivative of the integrand; it differs from the derivative of
        the discrete force by the discretisation error of the pressure-zone edges.
        """
        vals = (x, y, tx, ty, vx, vy, vtx, vty, omega)
        args = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in vals))
        shape = args[0].shape
        states = np.stack([a.reshape(-1) for a in args], axis=-1)[None]
        out = force_tilted_many([self], states, n_theta, n_z, backend=backend)[0]
        return (out[:, :2].reshape(shape + (2,)), out[:, 2:4].reshape(shape + (2,)),
                out[:, 4:36].reshape(shape + (4, 8)))

    # ------------------------------------------------------------- equilibrium
    def sommerfeld_number(self, load, omega) -> float:
        """Modified Sommerfeld number S_s = D |Ω| μ L³ / (8 W C²) (Friswell et al. 2010)."""
        W = float(np.linalg.norm(load))
        return self.diameter * abs(omega) * self.viscosity * self.length**3 / (
            8 * W * self.clearance**2)

    def equilibrium(self, load, omega, backend="taichi", max_eccentricity=0.999,
                    tol=1e-12, max_iter=50):
        """Static position of the journal under the external ``load`` (N, 2-vector).

        Solves F(x0, y0, 0, 0) + load = 0: initial guess from Ocvirk's load relation
        S_s(ε) (1-D root) and attitude angle tan φ = π√(1−ε²)/(4ε) (rotated by sign Ω
        from the load direction), then Newton on the 2-D force balance with the
        model's Jacobian, |F + load| ≤ tol·W. Raises BearingError for non-finite
        input, Ω = 0, or a load needing ε > ``max_eccentricity``.
        """
        load = np.asarray(load, dtype=float).reshape(2)
        omega = float(omega)
        W = float(np.hypot(*load))
        self._check_equilibrium_input(load, omega, W)
        sgn = 1.0 if omega > 0 else -1.0
        if W == 0.0:
            q = np.zeros(2)
            return self._result(load, omega, q, 0, 0.0, backend)
        eps0 = self._initial_eccentricity(W, omega, max_eccentricity)
        phi0 = math.atan2(math.pi * math.sqrt(1 - eps0**2), 4 * eps0)
        ang = math.atan2(load[1], load[0]) + sgn * phi0
        q = eps0 * self.clearance * np.array([math.cos(ang), math.sin(ang)])
        q, it, res = self._newton(q, load, omega, W, backend, max_eccentricity, tol, max_iter)
        return self._result(load, omega, q, it, res, backend)

    def _check_equilibrium_input(self, load, omega, W):
        if not (np.isfinite(load).all() and math.isfinite(omega)):
            raise BearingError(f"bearing {self.name!r}: non-finite load {load.tolist()} N or "
                               f"speed Ω = {omega} rad/s (eccentricity undefined)")
        if omega == 0.0 and W > 0:
            raise BearingError(f"bearing {self.name!r}: speed Ω = 0 rad/s: a non-rotating "
                               f"short bearing carries no steady load (W = {W:.6g} N would "
                               "need eccentricity ε = 1)")
        if omega == 0.0:
            raise BearingError(f"bearing {self.name!r}: speed Ω = 0 rad/s: the equilibrium "
                               "needs a rotating journal (eccentricity undefined)")

    def _initial_eccentricity(self, W, omega, eps_max):
        s_s = self.sommerfeld_number(np.array([W, 0.0]), omega)
        eps0 = _ocvirk_eccentricity(s_s, eps_max)
        if eps0 is None:
            need = _ocvirk_eccentricity(s_s, 1 - 1e-15) or 1.0
            raise BearingError(f"bearing {self.name!r}: load W = {W:.6g} N at Ω = {omega:.6g} "
                               f"rad/s needs eccentricity ε = {need:.6g} > max_eccentricity = "
                               f"{eps_max}: the bearing cannot carry it")
        return eps0

    def _newton(self, q, load, omega, W, backend, eps_max, tol, max_iter):
        C = self.clearance
        for it in range(max_iter + 1):
            F, J = self.force(q[0], q[1], 0.0, 0.0, omega, backend=backend)
            r = F + load
            res = float(np.hypot(*r))
            if res <= tol * W:
                return q, it, res
            dq = -np.linalg.solve(J[:, :2], r)
            t = 1.0
            while np.hypot(*(q + t * dq)) >= eps_max * C and t > 1e-6:
                t /= 2
            q = q + t * dq
        raise self._not_converged(max_iter, q, omega, res, W)


def equilibrium_result(bearing, load, omega, q, it, res, backend, force=None) -> BearingEquilibrium:
    """The :class:`BearingEquilibrium` of any bearing model (short or finite) at the
    journal position q: K, C from the force Jacobian there, the signed attitude
    angle, the modified Sommerfeld number and the dimensionless coefficients.
    ``force``: the force function to use (default ``bearing.force``)."""
    F, J = (force or bearing.force)(q[0], q[1], 0.0, 0.0, omega, backend=backend)
    W = float(np.hypot(*load))
    K, Cb = -J[:, :2], -J[:, 2:]
    if W > 0:
        att = math.atan2(load[0] * q[1] - load[1] * q[0], load @ q)
        s_s = bearing.sommerfeld_number(load, omega)
        kb, cb = K * bearing.clearance / W, Cb * bearing.clearance * abs(omega) / W
    else:
        att = math.copysign(math.pi / 2, omega)
        s_s, kb, cb = math.inf, np.full((2, 2), np.nan), np.full((2, 2), np.nan)
    return BearingEquilibrium(
        bearing=bearing.name, load=load, omega=omega,
        eccentricity_ratio=float(np.hypot(*q) / bearing.clearance), attitude_angle=att,
        position=q, K=K, C=Cb, sommerfeld=s_s, K_bar=kb, C_bar=cb, iterations=it,
        residual=float(np.hypot(*(F + load))) if W > 0 else float(np.hypot(*F)),
        film_force=F)
