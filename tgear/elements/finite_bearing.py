"""Finite-length journal bearing (plain 360° or axially grooved): Reynolds on a (θ, z) grid.

An alternative to the short bearing of :mod:`tgear.elements.bearing` (docs/architecture.md §5): the
paper's bearings have L/D ≈ 0.71–0.72, where the short-bearing approximation
neglects the circumferential pressure flow and over-predicts the film pressure.
Same frame, signs and public API as :class:`tgear.elements.bearing.ShortBearing`.

=====================================  ==============================================
:class:`FiniteBearing`                 parameters (frozen) + force, equilibrium,
                                       database
:class:`ForceDatabase`                 the tabulated dimensionless force (cached on
                                       disk), :func:`load_or_build_database`
:func:`force_many`                     several bearings, packed (nb, m, 11) layout
:class:`FiniteBearingBatch`            the solver's hot path (one launch, database)
:func:`force_many_mixed`               short and finite bearings in one call
``tgear.kernels.finite_bearing``       Taichi kernels (PSOR solve, database lookup)
``tgear.reference.finite_bearing``     their NumPy/SciPy twins (the oracle)
=====================================  ==============================================

Model
-----
Journal centre (x, y) from the bearing centre, θ from +x, Ω > 0 from +x to +y,
h = C − x cos θ − y sin θ, and the Reynolds equation with squeeze (Reynolds 1886;
e.g. Hamrock, Schmid & Jacobson 2004, *Fundamentals of Fluid Film Lubrication*,
2nd ed., ch. 7 and 10):

    (1/R²) ∂/∂θ (h³ ∂p/∂θ) + ∂/∂z (h³ ∂p/∂z) = 6 μ (Ω ∂h/∂θ + 2 ∂h/∂t) = 6 μ G,

G = Ω(x sin θ − y cos θ) − 2(ẋ cos θ + ẏ sin θ) as in the short bearing (which is
this equation without the θ term); p = 0 at z = ±L/2, periodic in θ. Solved on the
half Z = z/R ∈ [0, L/D] (symmetry) by second-order finite volumes; cavitation:

* ``cavitation="swift_stieber"`` (default): p ≥ 0 with the complementarity
  condition — the Swift–Stieber / Reynolds condition p = ∂p/∂n = 0 on the free
  boundary (Swift 1932, Stieber 1933; obstacle-problem form: Cryer 1971), solved as
  a linear complementarity problem (projected SOR in the kernel, primal–dual
  active set + sparse LU in the twin);
* ``cavitation="gumbel"``: the linear problem, then p ← max(p, 0) (half-Sommerfeld,
  like the short bearing) — used to validate the long-bearing limit.
* ``cavitation="jfo"``: mass-conserving Jakobsson–Floberg–Olsson cavitation (the
  fill ϑ carried by the Couette flow through the cavitated zone; complementarity
  form of Giacopini, Fowell, Dini & Strozzi 2010, J. Tribol. 132, 041702; Elrod
  1981), the fill quasi-static in the frame of the line of centres; needs
  ``film_start="max_film"`` (a flooded supply line); no database (direct solves).
  Steady and supplied at the maximum film it equals Swift–Stieber exactly
  (docs/finite_bearing.md, "JFO cavitation").
* ``film_start="max_film"``: also p = 0 on the axial line of maximum film (the grid
  line nearest θ_m + π): Raimondi & Boyd's (1958) full-bearing boundary condition
  (the film starts where the oil is supplied). The default ``"free"`` imposes
  nothing there (a submerged bearing with ambient pressure at both ends). NB: with
  ``"free"`` and Swift–Stieber, a very long bearing does not tend to the long
  bearing with Reynolds conditions: the pressure level of the nearly 1-D film is
  set only by the ends, and the solution drifts towards a shifted full-Sommerfeld
  film (attitude → 90°, tests and docs/finite_bearing.md); for L/D ≲ 1 the two
  conditions agree to ~2 % in load (tested against Raimondi & Boyd).
* ``grooves=((centre_deg, width_deg), ...)``: axial grooves fixed in the housing
  (θ from +x towards +y), full length, at ambient supply pressure: p = 0 on their
  nodes (a Dirichlet set of the grid, ``fixed`` in the kernel and the twin). Lund &
  Thomsen's (1978) two-axial-groove bearing — two 20° grooves at the horizontal
  split, load vertical between them — is ``grooves=((90, 20), (270, 20))`` with the
  load along +x: their frame (x along the load, rotation from x to y) is then ours,
  and their table of ε, φ, K_ij C/W, B_ij Cω/W is reproduced within 2 % on K_xx,
  K_xy, K_yy, B_xx and 2.2–3.1 % on B_xy, B_yy (Lund, J. W. & Thomsen, K. K. 1978,
  "A calculation method and data for the dynamic coefficients of oil-lubricated
  journal bearings", *Topics in Fluid Film Bearing and Rotor Bearing System Design
  and Optimization*, ASME, pp. 1–28; tests/test_finite_bearing_lund.py). Grooves
  break the rotation invariance: no force database (direct solves), no JFO.

F = −∫∫ p (cos θ, sin θ) R dθ dz is the force ON THE JOURNAL (housing: −F).
J = ∂F/∂(x, y, ẋ, ẏ) [..., 2, 4]: for the direct solve, the exact derivative of
the discrete solution on its active set (linearised Reynolds equation: forward
sensitivities in the twin, two adjoint solves in the kernel); it matches central
differences wherever the active set does not change inside the difference step
(tests: < 1e-6). For the database, the derivative of the interpolant.

Force database
--------------
By rotational symmetry, with a = (Ωx − 2ẏ)/C, b = (−Ωy − 2ẋ)/C (so that
G/C = a sin θ + b cos θ), r = √(a² + b²), ψ = atan2(b, a), ε e^{iθ_m} = (x + i y)/C:

    F = (6 μ R⁴/C²) · r · Rot(θ_m) · f(ε, α),   α = θ_m + ψ,

f being the dimensionless force of a journal on +x under the film source
sin(θ + α) (the cavitation problem is positively homogeneous of degree 1 in its
source). The table is therefore 2-D (ε, α) for each geometry (L/D, grid,
cavitation, film start) — the invariance a 3-D table in (ε, ε̇/Ω, εφ̇/Ω) would
contain, with the magnitude r taken out exactly. Steady running is α = 0 (Ω > 0)
or π (Ω < 0); pure squeeze towards the wall is α = ∓π/2. To keep the Jacobian
regular at the centre the table holds f̃ in f = f₀(α) + ε f̃(ε, α),
f₀(α) = Rot(−α) f̄₀ (the exact invariant of the centred journal), so
(1/ε) ∂F/∂θ_m = K r Rot(θ_m)(J f̃ + ∂f̃/∂α) has no 1/ε. f̃ is interpolated by
bicubic Hermite patches whose node derivatives come from cubic splines (not-a-knot
in ε on nodes uniform in −ln(1 − ε), periodic in α): the tensor-product cubic
spline, C¹ everywhere. Built once per geometry by the PSOR kernel, cached on disk
(``$TGEAR_CACHE_DIR`` or the user cache dir, ``tgear/finite_bearing/``, keyed by a
hash of the geometry and table parameters). Beyond the table's ε range (0.95 by
default) the database falls back to the direct solve.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import tempfile
import functools
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tgear.elements.bearing import (BearingEquilibrium, BearingError, JournalGeometry, ShortBearing,
                                    equilibrium_result)
from tgear.elements.bearing import force_many as short_force_many

__all__ = ["FiniteBearing", "ForceDatabase", "FiniteBearingBatch", "force_many",
           "force_many_mixed", "load_or_build_database", "cache_dir", "BACKENDS",
           "DATABASE_VERSION", "pack_work", "FilmStart"]

#: ``force`` backends: direct PSOR kernel, direct twin, database (Taichi lookup),
#: database (NumPy lookup twin).
BACKENDS = ("taichi", "numpy", "database", "database-numpy")
DATABASE_VERSION = 1
_DB_MEMORY: dict = {}


def _kernel():
    from tgear.kernels import finite_bearing as mod
    return mod


def _twin():
    from tgear.reference import finite_bearing as mod
    return mod


# ------------------------------------------------------------------ the bearing

@dataclass(frozen=True)
class FiniteBearing(JournalGeometry):
    """A journal bearing of finite length (plain 360°, or axially grooved), solved on a
    (θ, z) grid.

    diameter D, length L, radial clearance C (m), viscosity μ (Pa·s) as for
    :class:`tgear.elements.bearing.ShortBearing`; ``n_theta`` nodes around the bearing and
    ``n_z`` on the half length (grid steps 2π/n_theta and (L/D)/n_z in Z = z/R;
    the defaults 96 × 12 give ~2e-3 relative force error at ε = 0.5–0.9, L/D ≈ 0.7:
    docs/finite_bearing.md); ``cavitation`` and ``film_start`` as in the module
    docstring. ``tol``: PSOR stopping tolerance of the direct Taichi solve.
    ``db_n_eps``, ``db_n_alpha``, ``db_eps_max``: the force database's table.

    ``grooves``: axial grooves fixed in the housing, ((centre, width), ...) in
    degrees, θ from +x towards +y (the direction of Ω > 0): full-length grooves at
    ambient supply pressure, p = 0 on their nodes
    (:func:`tgear.reference.finite_bearing.groove_mask`); default () = the plain
    360° bearing. E.g. Lund & Thomsen's (1978) two-axial-groove bearing with the
    load along +x: ``grooves=((90, 20), (270, 20))`` (two 160° pads; validated
    against their table, tests/test_finite_bearing_lund.py). Groove edges on grid
    nodes (centre ± width/2 multiples of 360°/n_theta) keep the scheme second
    order. A grooved film is not rotation invariant, so it has no force database:
    :func:`force_many` and :class:`FiniteBearingBatch` solve it directly (~ms per
    evaluation); not with ``cavitation = "jfo"``.
    """

    finite_length = True

    diameter: float
    length: float
    clearance: float
    viscosity: float
    name: str = ""
    n_theta: int = 96
    n_z: int = 12
    cavitation: str = "swift_stieber"
    film_start: str = "free"
    tol: float = 1e-10
    db_n_eps: int = 28
    db_n_alpha: int = 64
    db_eps_max: float = 0.95
    grooves: tuple = ()

    def __post_init__(self):
        self._check_geometry()
        if not (int(self.n_theta) == self.n_theta >= 8 and int(self.n_z) == self.n_z >= 2):
            raise BearingError(f"bearing {self.name!r}: need integer n_theta >= 8 and "
                               f"n_z >= 2, got {self.n_theta}, {self.n_z}")
        if self.cavitation not in _twin().CAVITATION:
            raise BearingError(f"bearing {self.name!r}: cavitation must be one of "
                               f"{_twin().CAVITATION}, got {self.cavitation!r}")
        if self.film_start not in _twin().FILM_START:
            raise BearingError(f"bearing {self.name!r}: film_start must be one of "
                               f"{_twin().FILM_START}, got {self.film_start!r}")
        if self.cavitation == "jfo" and self.film_start != "max_film":
            raise BearingError(f"bearing {self.name!r}: cavitation = 'jfo' needs film_start = "
                               f"'max_film' (a flooded supply line; got film_start = "
                               f"{self.film_start!r}): with no supply a mass-conserving film "
                               "drains through the ends")
        object.__setattr__(self, "grooves", _check_grooves(self.grooves, self.name))
        if self.grooves and self.cavitation == "jfo":
            raise BearingError(f"bearing {self.name!r}: grooves are not supported with "
                               "cavitation = 'jfo' (use 'swift_stieber' or 'gumbel')")
        if not 0.1 <= self.db_eps_max < 1.0 or self.db_n_eps < 6 or self.db_n_alpha < 8:
            raise BearingError(f"bearing {self.name!r}: bad database table "
                               f"({self.db_n_eps}, {self.db_n_alpha}, {self.db_eps_max})")

    @classmethod
    def from_config(cls, section):
        """From a config ``[[bearing]]`` section (SI attributes diameter, length,
        clearance, viscosity, name; optional finite_n_theta, finite_n_z, cavitation,
        film_start — docs/finite_bearing.md lists the keys the schema needs)."""
        kw = {}
        for key, attr, conv in (("n_theta", "finite_n_theta", int), ("n_z", "finite_n_z", int),
                                ("cavitation", "cavitation", str),
                                ("film_start", "film_start", str)):
            v = getattr(section, attr, None)
            if v is not None:
                kw[key] = conv(v)
        return cls(float(section.diameter), float(section.length), float(section.clearance),
                   float(section.viscosity), str(getattr(section, "name", "")), **kw)


    @property
    def fixed_nodes(self):
        """(n_theta, n_z) bool mask of the groove nodes (Π = 0), or None (no grooves)."""
        if not self.grooves:
            return None
        return _twin().groove_mask(self.grooves, self.n_theta, self.n_z)

    @property
    def force_scale(self) -> float:
        """K = 6 μ R⁴/C² (N·s): F = K r Rot(θ_m) f(ε, α) with r in 1/s."""
        return 6 * self.viscosity * self.radius**4 / self.clearance**2

    @staticmethod
    def reaction_on_housing(F):
        """Force of the film on the housing: −F (Newton's third law)."""
        return -np.asarray(F)

    @property
    def geometry_key(self) -> dict:
        """What the dimensionless problem (and its database) depends on."""
        extra = {"grooves": [list(g) for g in self.grooves]} if self.grooves else {}
        return dict(**extra, version=DATABASE_VERSION,
                    ld=float(repr_round(self.length_to_diameter)),
                    n_theta=int(self.n_theta), n_z=int(self.n_z), cavitation=self.cavitation,
                    film_start=self.film_start, n_eps=int(self.db_n_eps),
                    n_alpha=int(self.db_n_alpha), eps_max=float(self.db_eps_max))

    @property
    def database(self) -> "ForceDatabase":
        """This geometry's force database (memory, then disk cache, else built: the
        build is a long first call, docs/benchmarks.md)."""
        return load_or_build_database(self)

    # ------------------------------------------------------------------ forces
    def force(self, x, y, vx, vy, omega, backend="taichi", start=None):
        """Film force on the journal and its Jacobian; arguments broadcast.

        Returns F [..., 2] (N) and J [..., 2, 4] = ∂F/∂(x, y, ẋ, ẏ). ``backend``:
        ``"taichi"`` (direct PSOR solve, from the caller's :class:`FilmStart`
        ``start`` when given — the previous solve's field, left there — else from
        zero), ``"numpy"`` (direct sparse solve), ``"database"`` /
        ``"database-numpy"`` (the interpolated table; direct solve beyond its ε
        range). Raises BearingError for ε ≥ 1 or non-finite input.
        """
        args = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, vx, vy, omega)))
        shape = args[0].shape
        states = np.stack([a.reshape(-1) for a in args], axis=-1)[None]
        out = force_many([self], states, backend=backend, starts=[start])[0]
        return out[:, :2].reshape(shape + (2,)), out[:, 2:10].reshape(shape + (2, 4))

    def force_tilted(self, *args, **kwargs):
        """Not available: the finite bearing is aligned only (use ``tilt = false``)."""
        raise BearingError(f"bearing {self.name!r}: the finite-length bearing has no tilted "
                           "model; set tilt = false or use model = \"short\"")

    def _direct(self, states, backend, start=None):
        """(m, 11) by the direct solve of ``states`` (m, 5), Taichi's from ``start``
        (a :class:`FilmStart`; None: from zero).

        JFO: a journal at the centre (ε < 1e-9) has no line of centres, so no frame
        for the fill; it is solved as the Swift–Stieber film with the same supply
        line (identical for steady states: docs/finite_bearing.md)."""
        st = np.ascontiguousarray(states, dtype=float)
        if self.cavitation == "jfo":
            centre = np.hypot(st[:, 0], st[:, 1]) < 1e-9 * self.clearance
            if centre.any():
                out = np.empty((st.shape[0], 11))
                ss = FiniteBearing(self.diameter, self.length, self.clearance, self.viscosity,
                                   self.name, self.n_theta, self.n_z, "swift_stieber",
                                   self.film_start, self.tol)
                out[centre] = ss._direct(st[centre], backend)
                if (~centre).any():
                    out[~centre] = self._direct_solve(st[~centre], backend, start)
                return out
        return self._direct_solve(st, backend, start)

    def _direct_solve(self, states, backend, start=None):
        st = np.ascontiguousarray(states, dtype=float)[None]
        m = st.shape[1]
        if backend == "numpy":
            return _twin().force_many(self.params[None], st, self.n_theta, self.n_z,
                                      cavitation=self.cavitation,
                                      film_start=self.film_start, fixed=self.fixed_nodes)[0]
        pressure, adjoint = (start or FilmStart()).fields(m, self.n_theta, self.n_z)
        out = _kernel().force_many(self.params[None], st, self.n_theta, self.n_z,
                                   pressure=pressure, adjoint=adjoint, tol=self.tol,
                                   cavitation=self.cavitation, film_start=self.film_start,
                                   fixed=self.fixed_nodes)
        return out[0]

    # ------------------------------------------------------------- equilibrium
    def sommerfeld_number(self, load, omega) -> float:
        """Modified Sommerfeld number S_s = D |Ω| μ L³ / (8 W C²), as the short bearing
        (Friswell et al. 2010); Raimondi & Boyd's S is :meth:`raimondi_boyd_sommerfeld`."""
        W = float(np.linalg.norm(load))
        return self.diameter * abs(omega) * self.viscosity * self.length**3 / (
            8 * W * self.clearance**2)

    def raimondi_boyd_sommerfeld(self, load, omega) -> float:
        """S = (R/C)² μ N / P, N = |Ω|/2π rev/s, P = W/(L D) (Raimondi & Boyd 1958)."""
        W = float(np.linalg.norm(load))
        return ((self.radius / self.clearance) ** 2 * self.viscosity * abs(omega) / (2 * math.pi)
                * self.length * self.diameter / W)

    def equilibrium(self, load, omega, backend="taichi", max_eccentricity=0.99, tol=1e-9,
                    max_iter=60):
        """Static position of the journal under the external ``load`` (N, 2-vector).

        Solves F(x0, y0, 0, 0) + load = 0 by damped Newton with the model's
        Jacobian, from the short-bearing (Ocvirk) solution scaled towards the wall
        (the finite bearing carries less, so it sits further out), |F + load| ≤ tol·W
        (the direct Taichi solve is converged to 1e-12 here). Returns the short
        bearing's :class:`tgear.elements.bearing.BearingEquilibrium` (``sommerfeld`` is the
        modified S_s; Raimondi & Boyd's S from :meth:`raimondi_boyd_sommerfeld`).
        Raises BearingError for non-finite input, Ω = 0, or a load needing
        ε > ``max_eccentricity``.
        """
        load = np.asarray(load, dtype=float).reshape(2)
        omega = float(omega)
        W = float(np.hypot(*load))
        if not (np.isfinite(load).all() and math.isfinite(omega)):
            raise BearingError(f"bearing {self.name!r}: non-finite load {load.tolist()} N or "
                               f"speed Ω = {omega} rad/s (eccentricity undefined)")
        if omega == 0.0:
            raise BearingError(f"bearing {self.name!r}: speed Ω = 0 rad/s: a non-rotating "
                               f"bearing carries no steady load (W = {W:.6g} N; eccentricity "
                               "undefined / ε = 1)")
        solver = self if backend != "taichi" else _tight(self)
        start = FilmStart() if backend == "taichi" else None    # this solution's iterations
        if W == 0.0:
            return solver._result(load, omega, np.zeros(2), 0, 0.0, backend, start)
        short = ShortBearing(self.diameter, self.length, self.clearance, self.viscosity,
                             self.name)
        try:
            eq0 = short.equilibrium(load, omega, backend="numpy", max_eccentricity=0.999)
            q = eq0.position * min(1.0, (1 + eq0.eccentricity_ratio) / 2
                                   / max(eq0.eccentricity_ratio, 1e-12))
        except BearingError:
            sgn = 1.0 if omega > 0 else -1.0
            ang = math.atan2(load[1], load[0]) + sgn * 0.3
            q = 0.95 * self.clearance * np.array([math.cos(ang), math.sin(ang)])
        q, it, res = solver._newton(q, load, omega, W, backend, max_eccentricity, tol, max_iter,
                                    start)
        return solver._result(load, omega, q, it, res, backend, start)

    def _result(self, load, omega, q, it, res, backend, start=None):
        return equilibrium_result(self, load, omega, q, it, res, backend,
                                  force=functools.partial(self.force, start=start))

    def _newton(self, q, load, omega, W, backend, eps_max, tol, max_iter, start=None):
        C = self.clearance
        res = math.inf
        for it in range(max_iter + 1):
            F, J = self.force(q[0], q[1], 0.0, 0.0, omega, backend=backend, start=start)
            r = F + load
            res = float(np.hypot(*r))
            if res <= tol * W:
                return q, it, res
            dq = -np.linalg.solve(J[:, :2], r)
            t = 1.0
            while t > 1e-6:
                qn = q + t * dq
                if np.hypot(*qn) < eps_max * C:
                    Fn, _ = self.force(qn[0], qn[1], 0.0, 0.0, omega, backend=backend,
                                       start=start)
                    if np.hypot(*(Fn + load)) < (1 - 1e-4 * t) * res or t < 1e-3:
                        break
                t /= 2
            if np.hypot(*(q + t * dq)) >= eps_max * C:
                raise BearingError(
                    f"bearing {self.name!r}: load W = {W:.6g} N at Ω = {omega:.6g} rad/s needs "
                    f"eccentricity ε > max_eccentricity = {eps_max} (reached "
                    f"ε = {np.hypot(*q) / C:.6g}): the bearing cannot carry it")
            q = q + t * dq
        raise self._not_converged(max_iter, q, omega, res, W)


def repr_round(v, digits=12):
    """``v`` rounded to ``digits`` significant digits (stable hashing of L/D)."""
    return float(f"{v:.{digits}g}")


def _tight(b):
    """The same bearing with the PSOR tolerance 1e-12 (for equilibrium and tables)."""
    if b.tol <= 1e-12:
        return b
    return FiniteBearing(b.diameter, b.length, b.clearance, b.viscosity, b.name, b.n_theta,
                         b.n_z, b.cavitation, b.film_start, 1e-12, b.db_n_eps, b.db_n_alpha,
                         b.db_eps_max, b.grooves)


def _check_grooves(grooves, name):
    """``grooves`` as a tuple of (centre, width) float pairs (degrees); BearingError if
    malformed, a width outside (0°, 360°) or a total width ≥ 360°."""
    try:
        out = tuple((float(c), float(w)) for c, w in grooves)
    except (TypeError, ValueError) as exc:
        raise BearingError(f"bearing {name!r}: grooves must be ((centre_deg, width_deg), ...),"
                           f" got {grooves!r}") from exc
    for c, w in out:
        if not (math.isfinite(c) and math.isfinite(w) and 0.0 < w < 360.0):
            raise BearingError(f"bearing {name!r}: groove (centre {c}°, width {w}°): need a "
                               "finite centre and 0° < width < 360°")
    if sum(w for _, w in out) >= 360.0:
        raise BearingError(f"bearing {name!r}: grooves {out} cover the whole bearing")
    return out


# ------------------------------------------------------------- batched forces

def _check_status(res, states, bearings, names):
    if not res[..., 10].any():
        return
    b, i = np.argwhere(res[..., 10] != 0)[0]
    s = states[b, i]
    name = names[b] if names is not None else f"#{b}"
    code = int(res[b, i, 10])
    if code == 2:
        raise BearingError(f"bearing {name!r}: non-finite input state {s.tolist()} "
                           f"(Ω = {s[4]} rad/s; eccentricity undefined)")
    C = bearings[b].clearance
    e = math.hypot(s[0], s[1]) / C
    if code == 1:
        raise BearingError(f"bearing {name!r}: eccentricity ratio ε = {e:.6g} >= 1 at "
                           f"Ω = {s[4]:.6g} rad/s: the journal touches or crosses the "
                           "clearance circle")
    raise BearingError(f"bearing {name!r}: the film solve did not converge (status {code}) "
                       f"at ε = {e:.6g}, Ω = {s[4]:.6g} rad/s")


def force_many(bearings, states, backend="database", out=None, names=None, starts=None):
    """Forces and Jacobians of several finite bearings: states (nb, m, 5) [x, y, ẋ, ẏ, Ω]
    -> (nb, m, 11) [F_x, F_y, ∂F/∂(x, y, ẋ, ẏ) row-major, status] (status 0 on return),
    the packed layout of :func:`tgear.elements.bearing.force_many`.

    ``bearings``: a sequence of nb :class:`FiniteBearing`. ``backend``: see
    :data:`BACKENDS`. The direct backends solve bearing by bearing (each with its own
    grid; Taichi's from each bearing's :class:`FilmStart` in ``starts``, None: from
    zero); the database backends evaluate every bearing in one launch. Raises
    BearingError naming the bearing for ε ≥ 1 or non-finite input.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    bearings = list(bearings)
    names = [b.name for b in bearings] if names is None else names
    states = np.asarray(states, dtype=float)
    if states.ndim != 3 or states.shape[0] != len(bearings) or states.shape[2] != 5:
        raise ValueError(f"states must be ({len(bearings)}, m, 5), got {states.shape}")
    res = np.zeros(states.shape[:2] + (11,)) if out is None else out
    if backend in ("taichi", "numpy"):
        for k, b in enumerate(bearings):
            res[k] = b._direct(states[k], backend, None if starts is None else starts[k])
    else:
        batch = FiniteBearingBatch(bearings, m=states.shape[1],
                                   backend="taichi" if backend == "database" else "numpy")
        batch.evaluate(states, check=False)
        res[...] = batch.work[..., 10:21]
    _check_status(res, states, bearings, names)
    return res


def force_many_mixed(bearings, states, short_backend="taichi", finite_backend="database",
                     out=None):
    """Short and finite bearings together: the (nb, m, 11) layout for any mix.

    Rows of :class:`tgear.elements.bearing.ShortBearing` go through
    :func:`tgear.elements.bearing.force_many` (``short_backend``), rows of
    :class:`FiniteBearing` through :func:`force_many` (``finite_backend``).
    """
    bearings = list(bearings)
    states = np.asarray(states, dtype=float)
    res = np.zeros(states.shape[:2] + (11,)) if out is None else out
    fin = [k for k, b in enumerate(bearings) if b.finite_length]
    sho = [k for k, b in enumerate(bearings) if not b.finite_length]
    if sho:
        res[sho] = short_force_many([bearings[k] for k in sho], states[sho],
                                    backend=short_backend)
    if fin:
        res[fin] = force_many([bearings[k] for k in fin], states[fin], backend=finite_backend)
    return res


class FilmStart:
    """Where a bearing's direct Taichi solves start: the pressure Π (1, m, n_theta,
    n_z) and adjoint (1, m, 2, n_theta, n_z) fields, which each solve of m states
    overwrites with its solution. A caller that repeats solves of one bearing (an
    equilibrium's Newton, a batch's solves beyond its table) keeps one, so that the
    next solve starts from the last converged field (a few sweeps instead of
    hundreds); its results then depend on that history to the solve's tolerance,
    which is why the start is the caller's and never the bearing's. Another m or
    grid starts from zero."""

    def __init__(self):
        self._shape = None
        self.pressure = self.adjoint = None

    def fields(self, m: int, n_theta: int, n_z: int):
        """(pressure, adjoint) for m states on the (n_theta, n_z) grid."""
        if self._shape != (m, n_theta, n_z):
            self._shape = (m, n_theta, n_z)
            self.pressure = np.zeros((1, m, n_theta, n_z))
            self.adjoint = np.zeros((1, m, 2, n_theta, n_z))
        return self.pressure, self.adjoint


def pack_work(bearings, m, tables_offsets):
    """The packed database array (nb, m, 21): parameters and table offsets filled in."""
    work = np.zeros((len(bearings), int(m), 21))
    for k, b in enumerate(bearings):
        work[k, :, 5:9] = b.params
        work[k, :, 9] = tables_offsets[k]
    return work


class FiniteBearingBatch:
    """The solver's hot path: finite bearings through their force databases, one launch.

    Owns a packed work array (nb, m, 21) [x, y, ẋ, ẏ, Ω, R, L, C, μ, table offset,
    F (2), J (8), status] and the concatenated tables of the bearings' geometries
    (built or loaded once, :func:`load_or_build_database`). :meth:`evaluate` copies
    the states in, launches :func:`tgear.kernels.finite_bearing.database_packed`
    (two array arguments) and returns views of F (nb, m, 2) and J (nb, m, 2, 4),
    overwritten by the next call. States beyond a table's ε range are solved
    directly, each bearing's from the batch's own :class:`FilmStart` (its previous
    direct solve), so every row is valid; JFO bearings (no database: the
    fill is history-dependent) and grooved bearings (no rotation invariance) get
    :data:`DIRECT_TABLE`, whose range is empty, so each of their rows is a direct
    solve (~ms).
    """

    def __init__(self, bearings, m=1, backend="taichi"):
        self.bearings = list(bearings)
        self.names = [b.name for b in self.bearings]
        if not all(b.finite_length for b in self.bearings):
            raise TypeError("FiniteBearingBatch takes FiniteBearing objects only")
        dbs, offsets, chunks, at = {}, [], [], 0
        for b in self.bearings:
            direct = b.cavitation == "jfo" or bool(b.grooves)
            key = "direct" if direct else _key_hash(b.geometry_key)
            if key not in dbs:
                tab = DIRECT_TABLE if key == "direct" else load_or_build_database(b).table()
                dbs[key] = at
                chunks.append(tab)
                at += tab.size
            offsets.append(dbs[key])
        self.tables = np.ascontiguousarray(np.concatenate(chunks))
        self.work = pack_work(self.bearings, m, offsets)
        self._eval = (_kernel().database_packed if backend == "taichi"
                      else _twin().database_packed)
        self.F = self.work[..., 10:12]
        self.J = self.work[..., 12:20].reshape(self.work.shape[:2] + (2, 4))
        self.starts = [FilmStart() for _ in self.bearings]

    def evaluate(self, states, check=True):
        """states (nb, m, 5) -> (F, J) views; BearingError on bad states."""
        w = self.work
        w[..., :5] = states
        if not np.isfinite(w[..., :5]).all():
            bad = ~np.isfinite(w[..., :5]).all(axis=-1)
            w[bad, :5] = 0.0
            self._eval(w, self.tables)
            w[bad, :5] = np.asarray(states, dtype=float)[bad]
            w[bad, 10:21] = 0.0
            w[bad, 20] = 2.0
        else:
            self._eval(w, self.tables)
        if w[..., 20].any():
            for b, i in np.argwhere(w[..., 20] == 3.0):
                w[b, i, 10:21] = self.bearings[b]._direct(w[b, i, :5][None], "taichi",
                                                          self.starts[b])[0]
            if check:
                _check_status(w[..., 10:21], w[..., :5], self.bearings, self.names)
        return self.F, self.J


# ------------------------------------------------------------------ database

#: a table with an empty ε range (ε_max = −1): every lookup answers status 3 and the
#: batch solves the row directly — the database path of JFO bearings.
DIRECT_TABLE = np.concatenate([[2.0, 8.0, -1.0, 0.0, 0.0], [0.0, 0.5], np.zeros(2 * 8 * 8)])

def cache_dir() -> Path:
    """Where force databases are cached: ``$TGEAR_CACHE_DIR`` if set, else the user
    cache dir (``$XDG_CACHE_HOME`` or ``~/.cache``; ``%LOCALAPPDATA%`` on Windows;
    ``~/Library/Caches`` on macOS) + ``tgear/finite_bearing``."""
    env = os.environ.get("TGEAR_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    if sys.platform.startswith("win"):
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "tgear" / "finite_bearing"


def _key_hash(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]


@dataclass(frozen=True)
class ForceDatabase:
    """The tabulated dimensionless force of one geometry (module docstring).

    eps (n_eps,) nodes (ε₀ = 0, uniform in −ln(1 − ε) up to ``eps_max``); alpha nodes
    2π l/n_alpha; fbar0 (2,) the centred journal's f̄₀; data (n_eps, n_alpha, 2, 4)
    [f̃, ∂f̃/∂ε, ∂f̃/∂α, ∂²f̃/∂ε∂α] per force component in the line-of-centres frame.
    """

    key: dict
    eps: np.ndarray
    n_alpha: int
    fbar0: np.ndarray
    data: np.ndarray
    build_seconds: float = 0.0

    @property
    def eps_max(self) -> float:
        return float(self.eps[-1])

    def table(self) -> np.ndarray:
        """The flat kernel table (layout: :func:`tgear.kernels.finite_bearing.table_layout`)."""
        head = np.array([self.eps.size, self.n_alpha, self.eps_max, *self.fbar0])
        return np.concatenate([head, self.eps, self.data.ravel()])


def eps_nodes(n_eps, eps_max):
    """ε nodes uniform in s = −ln(1 − ε) from 0 to ε_max (dense where the film is thin)."""
    s = np.linspace(0.0, -math.log1p(-eps_max), int(n_eps))
    e = -np.expm1(-s)
    e[-1] = eps_max
    return e


def _rot(t):
    c, s = np.cos(t), np.sin(t)
    return np.moveaxis(np.array([[c, -s], [s, c]]), [0, 1], [-2, -1])


def dimensionless_solve(bearing, X, Y, a, b, tol=1e-12, backend="taichi"):
    """f (n, 2) and ∂f/∂(X, Y, a, b) (n, 2, 4) of the bearing's geometry (grid, L/D, ...).

    Maps the dimensionless problem onto the dimensional solver with R = 1, L = 2 L/D,
    C = 1, μ = 1/6 (K = 1) and Ω = 0, ẋ = −b/2, ẏ = −a/2.
    """
    X, Y, a, b = (np.asarray(v, dtype=float).ravel() for v in (X, Y, a, b))
    n = X.size
    params = np.array([[1.0, 2 * bearing.length_to_diameter, 1.0, 1.0 / 6.0]])
    st = np.zeros((1, n, 5))
    st[0, :, 0], st[0, :, 1], st[0, :, 2], st[0, :, 3] = X, Y, -b / 2, -a / 2
    if backend == "taichi":
        out = _kernel().force_many(params, st, bearing.n_theta, bearing.n_z, tol=tol,
                                   cavitation=bearing.cavitation,
                                   film_start=bearing.film_start, fixed=bearing.fixed_nodes)
    else:
        out = _twin().force_many(params, st, bearing.n_theta, bearing.n_z,
                                 cavitation=bearing.cavitation, film_start=bearing.film_start,
                                 fixed=bearing.fixed_nodes)
    if out[..., 10].any():
        raise BearingError(f"bearing {bearing.name!r}: database solve failed (status "
                           f"{np.unique(out[..., 10]).tolist()})")
    f = out[0, :, :2]
    J = out[0, :, 2:10].reshape(n, 2, 4)
    return f, np.stack([J[..., 0], J[..., 1], -J[..., 3] / 2, -J[..., 2] / 2], axis=-1)


def build_database(bearing, backend="taichi") -> ForceDatabase:
    """Solve the table of ``bearing``'s geometry (n_eps × n_alpha direct solves).

    f(ε_k, α_l) for the journal at (ε_k, 0) under the source sin(θ + α_l) (a = cos α,
    b = sin α); f̄₀ = mean_l Rot(α_l) f(0, α_l) (the centred journal is rotation
    invariant up to the grid); f̃ = (f − Rot(−α) f̄₀)/ε for ε > 0 and f̃(0, α) =
    ∂f/∂X at the centre (the linearised solve); spline derivatives for the Hermite
    data (not-a-knot in ε, periodic in α).
    """
    import time

    from scipy.interpolate import CubicSpline

    t0 = time.perf_counter()
    key = bearing.geometry_key
    eps = eps_nodes(bearing.db_n_eps, bearing.db_eps_max)
    na = int(bearing.db_n_alpha)
    al = 2 * np.pi * np.arange(na) / na
    E, A = np.meshgrid(eps, al, indexing="ij")
    f, jac = dimensionless_solve(bearing, E, 0 * E, np.cos(A), np.sin(A), backend=backend)
    f = f.reshape(eps.size, na, 2)
    jac = jac.reshape(eps.size, na, 2, 4)
    fbar0 = np.mean(np.einsum("lij,lj->li", _rot(al), f[0]), axis=0)
    f0 = np.einsum("lij,j->li", _rot(-al), fbar0)
    ft = np.empty_like(f)
    ft[1:] = (f[1:] - f0[None]) / eps[1:, None, None]
    ft[0] = jac[0, :, :, 0]
    De = CubicSpline(eps, np.eye(eps.size), axis=0).derivative()(eps)
    ring = np.append(al, 2 * np.pi)
    Da = CubicSpline(ring, np.vstack([np.eye(na), np.eye(na)[:1]]), axis=0,
                     bc_type="periodic").derivative()(al)
    fe = np.einsum("ik,kac->iac", De, ft)
    fa = np.einsum("lk,ikc->ilc", Da, ft)
    fea = np.einsum("ik,kac->iac", De, fa)
    data = np.ascontiguousarray(np.stack([ft, fe, fa, fea], axis=-1))
    return ForceDatabase(key, eps, na, fbar0, data, time.perf_counter() - t0)


def load_or_build_database(bearing, backend="taichi") -> ForceDatabase:
    """The database of ``bearing``'s geometry: from memory, the disk cache, or built.

    The cache file ``<cache_dir>/fdb-<hash>.npz`` holds the key it was built for
    (checked on load; a mismatch or an unreadable file is rebuilt). Written
    atomically (temporary file + rename); an unwritable cache only warns.
    """
    if bearing.cavitation == "jfo":
        raise BearingError(f"bearing {bearing.name!r}: cavitation = 'jfo' has no force "
                           "database (its cavitated fill depends on the history, which an "
                           "(ε, α) table cannot hold); it is solved directly")
    if bearing.grooves:
        raise BearingError(f"bearing {bearing.name!r}: a grooved bearing has no force "
                           "database (the grooves are fixed in the housing, so the film is "
                           "not rotation invariant and an (ε, α) table cannot hold it); it "
                           "is solved directly (force_many / FiniteBearingBatch do so)")
    key = bearing.geometry_key
    h = _key_hash(key)
    db = _DB_MEMORY.get(h)
    if db is not None:
        return db
    path = cache_dir() / f"fdb-{h}.npz"
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                if json.loads(str(z["key"])) == key:
                    db = ForceDatabase(key, z["eps"], int(z["n_alpha"]), z["fbar0"], z["data"],
                                       float(z["build_seconds"]))
        except (OSError, ValueError, KeyError):
            db = None
    if db is None:
        db = build_database(bearing, backend=backend)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, key=json.dumps(key, sort_keys=True), eps=db.eps,
                         n_alpha=db.n_alpha, fbar0=db.fbar0, data=db.data,
                         build_seconds=db.build_seconds)
            os.replace(tmp, path)
        except OSError as exc:
            warnings.warn(f"finite-bearing database not cached ({path}): {exc}", stacklevel=2)
    _DB_MEMORY[h] = db
    return db
