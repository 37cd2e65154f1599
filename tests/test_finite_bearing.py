"""Validation of the finite-length journal bearing (tgear.elements.finite_bearing, kernels, twin).

Tiers and tolerances (each stated where it is asserted):
* limits: L/D → 0 to Ocvirk's short bearing (error ∝ (L/D)², < 1 % at L/D = 1/16);
  L/D → ∞ to the long bearing — Gümbel film to the half-Sommerfeld closed form and
  Swift–Stieber film (starting at the maximum film) to the Reynolds-condition long
  bearing, both extrapolated in D/L (< 0.5 %), with first-order end effects;
* a published table: Raimondi & Boyd (1958), L/D = 1, 1/2, 1/4, ε = 0.1…0.97:
  Sommerfeld number and attitude angle;
* observed second-order convergence in the grid spacing;
* twins: PSOR kernel vs the sparse direct + active-set twin (< 1e-9), database
  kernel vs its NumPy twin (< 1e-12);
* derivatives: Jacobians against central differences (direct < 1e-6, database
  < 1e-6);
* the force database against the direct solve, its disk cache and fallbacks;
* equilibrium, symmetry and errors.

The force databases of this module are built in a temporary cache folder
(``TGEAR_CACHE_DIR``) on small grids, so the module stays quick.
"""

import math
import os

import numpy as np
import pytest

from tgear.elements import finite_bearing as fbm
from tgear.elements.bearing import BearingEquilibrium, BearingError, ShortBearing
from tgear.elements.finite_bearing import FiniteBearing, FiniteBearingBatch, force_many
from tgear.kernels import finite_bearing as kfb
from tgear.reference import bearing_closed_form as cf
from tgear.reference import finite_bearing as rfb

SMALL = dict(n_theta=48, n_z=6, db_n_eps=16, db_n_alpha=32)   # test grid and table
B12 = FiniteBearing(0.070, 0.050, 75e-6, 0.01, name="B1", **SMALL)   # paper Table 3
B34 = FiniteBearing(0.090, 0.065, 55e-6, 0.01, name="B3", **SMALL)
OMEGA1 = 525.0
OMEGA2 = -525.0 * 26 / 157


@pytest.fixture(scope="module", autouse=True)
def tmp_cache(tmp_path_factory):
    """Every database of this module goes to a fresh temporary cache folder."""
    old = os.environ.get("TGEAR_CACHE_DIR")
    path = tmp_path_factory.mktemp("tgear_cache")
    os.environ["TGEAR_CACHE_DIR"] = str(path)
    saved = dict(fbm._DB_MEMORY)
    fbm._DB_MEMORY.clear()
    yield path
    fbm._DB_MEMORY.clear()
    fbm._DB_MEMORY.update(saved)
    if old is None:
        del os.environ["TGEAR_CACHE_DIR"]
    else:
        os.environ["TGEAR_CACHE_DIR"] = old


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def random_states(b, n, seed, eps_max=0.9, squeeze=0.3):
    """(n, 5) moving-journal states: ε ≤ eps_max, Ω of both signs, a few with Ω = 0,
    one still centred journal (zero film source) and one at rest on the +x axis."""
    rng = np.random.default_rng(seed)
    eps = eps_max * np.sqrt(rng.uniform(0, 1, n))
    ang = rng.uniform(0, 2 * np.pi, n)
    om = rng.choice([-1.0, 1.0], n) * rng.uniform(50.0, 600.0, n)
    om[:2] = 0.0
    C = b.clearance
    st = np.stack([eps * C * np.cos(ang), eps * C * np.sin(ang),
                   *(squeeze * C * np.maximum(np.abs(om), 100) * rng.normal(size=(2, n))), om], -1)
    if n >= 4:
        st[2] = [0.0, 0.0, 0.0, 0.0, OMEGA1]
        st[3] = [0.4 * C, 0.0, 0.0, 0.0, OMEGA1]
    return st


def steady_f(eps, ld, n_theta, n_z, cavitation="swift_stieber", film_start="free"):
    """Dimensionless f of a journal at rest at (ε, 0), Ω > 0 (a = ε, b = 0 per unit Ω)."""
    return rfb.solve_film(eps, 0.0, eps, 0.0, n_theta, n_z, ld, cavitation, film_start).f


# ------------------------------------------------------------------ limits

def test_short_bearing_limit():
    """L/D → 0: F → Ocvirk's short bearing (Ocvirk 1952, NACA TN 2808), radial and
    tangential components, ε = 0.3 and 0.6. The error falls like (L/D)² (ratio > 3
    per halving of L/D) and is < 1 % at L/D = 1/16 (grid 144 × 24: its own error,
    ~1e-3, is below that). Swift–Stieber tends to Gümbel's cut here because the film
    decouples into θ-lines, each of which cavitates exactly where G > 0."""
    for eps in (0.3, 0.6):
        fr, ft = cf.ocvirk_force_components(eps)
        errs = []
        for ld in (1 / 4, 1 / 8, 1 / 16):
            f = steady_f(eps, ld, 144, 24)
            scale = 6 / (2 * ld) ** 3          # F/(μ Ω R L³/C²) = 6 f / (L/R)³
            errs.append(max(abs(-f[0] * scale / fr - 1), abs(f[1] * scale / ft - 1)))
        assert errs[-1] < 0.01
        assert errs[0] / errs[1] > 3 and errs[1] / errs[2] > 3
        phi = math.atan2(f[1], -f[0])
        assert abs(phi - float(cf.attitude_angle(eps))) < 0.01  # rad


def test_short_bearing_limit_dynamic_coefficients():
    """L/D → 0: the Jacobian (stiffness and damping) of the finite film → the short
    bearing's (closed-form-validated, tests/test_bearing.py) at the same state, the
    journal at Ocvirk's equilibrium position for a load along −y (ε = 0.3, 0.6):
    max error of K and of C, each relative to its largest entry, falls with L/D
    (ratio > 2.5 from L/D = 1/8 to 1/16; observed 3.1–3.3) and is < 1.5 % at
    L/D = 1/16 (observed 0.4 % and 1.0 %), grid 288 × 16."""
    om = 300.0
    for eps in (0.3, 0.6):
        errs = []
        for ld in (1 / 8, 1 / 16):
            kw = dict(diameter=0.08, length=0.08 * ld, clearance=60e-6, viscosity=0.02)
            fb = FiniteBearing(**kw, n_theta=288, n_z=16)
            ang = -math.pi / 2 + float(cf.attitude_angle(eps))
            x, y = eps * fb.clearance * math.cos(ang), eps * fb.clearance * math.sin(ang)
            _, J = fb.force(x, y, 0.0, 0.0, om, backend="numpy")
            _, Js = ShortBearing(**kw).force(x, y, 0.0, 0.0, om, backend="numpy")
            errs.append(max(rel(J[:, :2], Js[:, :2]), rel(J[:, 2:], Js[:, 2:])))
        assert errs[1] < 0.015 and errs[0] / errs[1] > 2.5, errs


@pytest.mark.parametrize("eps", [0.3, 0.7])
def test_long_bearing_limits(eps):
    """L/D → ∞, per unit length, against the infinitely long bearing:

    * Gümbel film → the half-Sommerfeld closed form (Hamrock, Schmid & Jacobson 2004,
      ch. 10: W_r = 12 μΩR³L ε²/(C²(2+ε²)(1−ε²)), W_t = 6πμΩR³L ε/(C²(2+ε²)√(1−ε²)));
    * Swift–Stieber film starting at the maximum film (film_start = "max_film") →
      the Reynolds-condition long bearing (:func:`long_bearing_reynolds`).

    The end effects are first order in D/L (error ratio 1.7–2.3 between L/D = 8 and
    16); the Richardson extrapolation 2 f(16) − f(8) matches both limits to < 0.5 %
    (observed ≤ 0.1 %), and f(16) alone is within 8 %.
    """
    cases = (("gumbel", "free", rfb.long_bearing_half_sommerfeld(eps)),
             ("swift_stieber", "max_film", rfb.long_bearing_reynolds(eps)[0]))
    for cav, start, ref in cases:
        f8, f16 = (steady_f(eps, ld, 96, 8 * ld, cav, start) / (2 * ld) for ld in (8, 16))
        assert rel(f16, ref) < 0.08
        e8, e16 = np.abs(f8 / ref - 1), np.abs(f16 / ref - 1)
        assert np.all((e8 / e16 > 1.7) & (e8 / e16 < 2.3))
        assert rel(2 * f16 - f8, ref) < 5e-3


def test_free_swift_stieber_long_bearing_drifts():
    """Without a supply line (film_start = "free") a long Swift–Stieber film does NOT
    tend to the Reynolds long bearing: its level is set only by the ends, and it
    drifts towards a shifted full-Sommerfeld film (attitude → 90°, tangential force →
    twice the half-Sommerfeld one). Documented behaviour: at L/D = 8, ε = 0.3 the
    attitude exceeds 80° and the tangential force is > 1.4× half-Sommerfeld, while
    at L/D = 1 both conditions agree with Raimondi & Boyd (next test)."""
    f = steady_f(0.3, 8.0, 96, 64) / 16
    ref = rfb.long_bearing_half_sommerfeld(0.3)
    assert math.degrees(math.atan2(f[1], -f[0])) > 80
    assert f[1] / ref[1] > 1.4


# Raimondi & Boyd (1958), full journal bearing, Reynolds (Swift–Stieber) conditions,
# film starting at the maximum film. S = (R/C)² μ N/P at ε = 0.1, 0.2, 0.4, 0.6, 0.8,
# 0.9, 0.97 (h0/C = 0.9 … 0.03), as quoted from Raimondi & Boyd by ibell/pdsim
# (PDSim/core/bearings.py, citing Hamrock) and by a MathWorks answer (L/D = 1).
RB_EPS = (0.1, 0.2, 0.4, 0.6, 0.8, 0.9, 0.97)
RB_S = {1.0: (1.33, 0.631, 0.264, 0.121, 0.0446, 0.0188, 0.00474),
        0.5: (4.31, 2.03, 0.779, 0.319, 0.0923, 0.0313, 0.00609),
        0.25: (16.2, 7.57, 2.83, 1.07, 0.261, 0.0736, 0.0101)}
# Attitude angles (deg) of the same table as reproduced in the design handbooks
# (e.g. Shigley's Mechanical Engineering Design, table of Raimondi & Boyd's full
# bearing), quoted from the printed table; this solver reproduces every entry to
# < 0.6°, which cross-checks the transcription.
RB_PHI = {1.0: (79.5, 74.02, 63.10, 50.58, 36.24, 26.45, 15.47),
          0.5: (81.62, 74.94, 61.45, 48.14, 33.31, 23.66, 13.75),
          0.25: (82.31, 75.18, 60.86, 46.72, 31.04, 21.85, 12.22)}


@pytest.mark.parametrize("ld", [1.0, 0.5, 0.25])
def test_raimondi_boyd(ld):
    """Raimondi & Boyd (1958): S within 2 % for ε ≤ 0.9 and 4 % at ε = 0.97 (their
    three-digit table; observed ≤ 1.3 % and ≤ 3.1 %), attitude within 1° (observed
    ≤ 0.53°), with their boundary condition (Swift–Stieber, p = 0 on the line of
    maximum film), grid 144 × 24. S = (R/C)² μ (Ω/2π) L D / W = (L/D)/(3π |f|).
    The free film (no supply line) is within 2.5 % in S for ε ≥ 0.2 as well."""
    for k, eps in enumerate(RB_EPS):
        f = steady_f(eps, ld, 144, 24, film_start="max_film")
        S = ld / (3 * math.pi * np.hypot(*f))
        phi = math.degrees(math.atan2(f[1], -f[0]))
        assert abs(S / RB_S[ld][k] - 1) < (0.02 if eps <= 0.9 else 0.04), (eps, S)
        assert abs(phi - RB_PHI[ld][k]) < 1.0, (eps, phi)
        if 0.2 <= eps <= 0.9:
            f = steady_f(eps, ld, 144, 24)
            assert abs(ld / (3 * math.pi * np.hypot(*f)) / RB_S[ld][k] - 1) < 0.025


def test_raimondi_boyd_through_equilibrium():
    """The same through the public API: an L/D = 1 bearing (film_start = "max_film",
    grid 144 × 24) under the load of Raimondi & Boyd's S = 0.121 sits at ε = 0.6
    (± 0.01) with attitude 50.58° (± 1°) and reports that S."""
    b = FiniteBearing(0.050, 0.050, 50e-6, 0.02, name="RB", n_theta=144, n_z=24,
                      film_start="max_film")
    om = 300.0
    W = (b.radius / b.clearance) ** 2 * b.viscosity * om / (2 * math.pi) * b.length \
        * b.diameter / 0.121
    res = b.equilibrium([0.0, -W], om)
    assert isinstance(res, BearingEquilibrium)
    assert abs(res.eccentricity_ratio - 0.6) < 0.01
    assert abs(math.degrees(res.attitude_angle) - 50.58) < 1.0
    assert abs(b.raimondi_boyd_sommerfeld([0.0, -W], om) - 0.121) < 1e-12
    assert res.residual <= 1e-8 * W


# ------------------------------------------------------------------ discretisation

@pytest.mark.parametrize("cavitation", ("swift_stieber", "gumbel"))  # jfo: its own file
def test_second_order_grid_convergence(cavitation):
    """Observed order of the force in the grid spacing (Δθ and ΔZ halved together,
    40 × 4 … 320 × 32, L/D = 0.714, ε = 0.5 with squeeze): successive differences
    give an order in [1.7, 2.3] on the two finest pairs (observed 1.98–2.07)."""
    fs = np.array([rfb.solve_film(0.5, 0.0, 0.3, -0.4, 40 * k, 4 * k, 0.714, cavitation).f
                   for k in (1, 2, 4, 8)])
    d = np.linalg.norm(np.diff(fs, axis=0), axis=1)
    orders = np.log2(d[:-1] / d[1:])
    assert np.all((orders > 1.7) & (orders < 2.3)), orders


def test_mirror_symmetry():
    """Reflection y → −y, ẏ → −ẏ, Ω → −Ω maps the grid onto itself: F_y and the
    odd Jacobian entries change sign, to < 1e-12 (twin) and 1e-10 (kernel)."""
    st = random_states(B12, 12, seed=4)
    mir = st * np.array([1, -1, 1, -1, -1])
    sgn = np.array([1, -1, 1, -1, 1, -1, -1, 1, -1, 1])
    for backend, tol in (("numpy", 1e-12), ("taichi", 1e-10)):
        a = force_many([B12], st[None], backend=backend)[0]
        b = force_many([B12], mir[None], backend=backend)[0]
        assert rel(b[:, :10] * sgn, a[:, :10]) < tol


# ------------------------------------------------------------------ twins

@pytest.mark.parametrize("cavitation", ("swift_stieber", "gumbel"))  # jfo: its own file
@pytest.mark.parametrize("film_start", rfb.FILM_START)
def test_kernel_matches_twin(cavitation, film_start):
    """PSOR kernel (tol = 1e-13) vs sparse direct + active-set twin: F and J agree to
    < 1e-9 of each state's largest entry, for moving journals of both bearings
    (including Ω = 0, a still centred journal and a journal at rest on +x)."""
    params = np.stack([B12.params, B34.params])
    st = np.stack([random_states(B12, 8, seed=1), random_states(B34, 8, seed=2)])
    ref = rfb.force_many(params, st, 48, 6, cavitation=cavitation, film_start=film_start)
    out = kfb.force_many(params, st, 48, 6, tol=1e-13, cavitation=cavitation,
                         film_start=film_start)
    assert not out[..., 10].any()
    for cols in (slice(0, 2), slice(2, 10)):
        scale = np.maximum(np.abs(ref[..., cols]).max(axis=-1, keepdims=True), 1e-300)
        err = np.abs(out[..., cols] - ref[..., cols]) / scale
        zero = np.abs(ref[..., cols]).max(axis=-1) == 0     # F of the still journal
        assert np.all(err[~zero] < 1e-9)
        assert np.all(np.abs(out[..., cols][zero]) < 1e-300 + 1e-20)


def test_warm_start_and_status():
    """Warm start: a second solve from the converged field reproduces the result
    (< 1e-9) — the tolerance-level dependence on the start is all there is.
    Status: ε ≥ 1 → 1, NaN → 2, too few sweeps → 3, rows zeroed."""
    params = B12.params[None]
    st = random_states(B12, 4, seed=5)[None]
    P = np.zeros((1, 4, 48, 6))
    A = np.zeros((1, 4, 2, 48, 6))
    a = kfb.force_many(params, st, 48, 6, pressure=P, adjoint=A, tol=1e-12).copy()
    b = kfb.force_many(params, st, 48, 6, pressure=P, adjoint=A, tol=1e-12)
    assert rel(b[..., :10], a[..., :10]) < 1e-9
    bad = st.copy()
    bad[0, 0, 0] = 1.01 * B12.clearance
    bad[0, 1, 2] = np.nan
    out = kfb.force_many(params, bad, 48, 6)
    assert out[0, :, 10].tolist()[:2] == [1.0, 2.0] and not out[0, :2, :10].any()
    out = kfb.force_many(params, st, 48, 6, max_sweeps=3)
    assert np.all(out[0, 1:, 10] == 3.0)
    ref = rfb.force_many(params, bad, 48, 6)
    assert ref[0, :2, 10].tolist() == [1.0, 2.0]


def test_direct_solves_keep_no_state_on_the_bearing():
    """A bearing's direct Taichi solves leave it as it was: without a FilmStart every
    call starts from zero (bit-identical answers, whatever ran before); the
    caller's FilmStart keeps the last field, and a solve from it agrees to the
    solve's tolerance (< 1e-9)."""
    b = FiniteBearing(0.070, 0.050, 75e-6, 0.01, name="B1", **SMALL)
    before = dict(vars(b))
    x, y, vx, vy, om = random_states(b, 3, seed=9)[2].tolist()
    cold = b.force(x, y, vx, vy, om, backend="taichi")
    b.force(0.3 * x, y, vx, vy, om, backend="taichi")          # another state between
    again = b.force(x, y, vx, vy, om, backend="taichi")
    assert vars(b) == before
    for u, v in zip(cold, again):
        np.testing.assert_array_equal(u, v)
    start = fbm.FilmStart()
    first = b.force(x, y, vx, vy, om, backend="taichi", start=start)
    field = start.pressure.copy()
    assert np.abs(field).max() > 0
    warm = b.force(x, y, vx, vy, om, backend="taichi", start=start)
    assert rel(warm[0], first[0]) < 1e-9 and rel(warm[1], first[1]) < 1e-9
    assert start.fields(1, b.n_theta, b.n_z)[0] is start.pressure
    assert not start.fields(2, b.n_theta, b.n_z)[0].any()          # another m: from zero


# ------------------------------------------------------------------ derivatives

def central_differences(fun, st, steps):
    """∂F/∂(state[:4]) by central differences, (n, 2, 4)."""
    J = np.zeros((st.shape[0], 2, 4))
    for c in range(4):
        sp, sm = st.copy(), st.copy()
        sp[:, c] += steps[c]
        sm[:, c] -= steps[c]
        J[:, :, c] = (fun(sp) - fun(sm)) / (2 * steps[c])
    return J


@pytest.mark.parametrize("cavitation", ("swift_stieber", "gumbel"))  # jfo: its own file
def test_direct_jacobian_against_finite_differences(cavitation):
    """The linearised (sensitivity) Jacobian of the direct solve vs central
    differences of the twin's force (steps 1e-7 C and 1e-7 C·600/s): < 1e-6 of each
    state's largest entry (observed ~1e-9; a difference step that moves a node
    across the free boundary would show up here)."""
    b = FiniteBearing(0.070, 0.050, 75e-6, 0.01, name="B1", n_theta=48, n_z=6,
                      cavitation=cavitation)
    st = random_states(b, 8, seed=7)[4:]
    C = b.clearance
    steps = (1e-7 * C, 1e-7 * C, 1e-7 * C * 600, 1e-7 * C * 600)
    fun = lambda s: force_many([b], s[None], backend="numpy")[0, :, :2]  # noqa: E731
    Jfd = central_differences(fun, st, steps)
    J = force_many([b], st[None], backend="numpy")[0, :, 2:10].reshape(-1, 2, 4)
    err = np.abs(J - Jfd).max(axis=(1, 2)) / np.abs(J).max(axis=(1, 2))
    assert np.all(err < 1e-6), err


def test_zero_source_jacobian_convention():
    """A still centred journal carries no pressure (F = 0); its Jacobian is the
    one-sided derivative along a > 0 (as the short bearing's ψ = 0 convention):
    ∂F/∂x = (Ω K/C) f(0, α=0) and ∂F/∂ẏ = −(2K/C) f(0, 0), ∂F/∂(x, y) w.r.t. the
    film shape itself zero — the same in the kernel, the twin and the database."""
    st = np.array([[[0.0, 0.0, 0.0, 0.0, OMEGA1]]])
    outs = [force_many([B12], st, backend=k)[0, 0] for k in fbm.BACKENDS]
    for o in outs:
        assert not o[:2].any()
        assert abs(o[2]) > 0 and abs(o[2] / (-OMEGA1 / 2 * o[5]) - 1) < 1e-9
    f0 = rfb.solve_film(0.0, 0.0, 1.0, 0.0, 48, 6, B12.length_to_diameter).f
    K = B12.force_scale / B12.clearance
    assert rel(outs[1][[2, 6]], OMEGA1 * K * f0) < 1e-9
    assert rel(outs[0][2:10], outs[1][2:10]) < 1e-9


# ------------------------------------------------------------------ database

def _database_errors(b, n, seed, eps_max):
    """|F_db − F_direct|/|F_direct| and ε of n random moving journals of bearing b."""
    st = random_states(b, n, seed=seed, eps_max=eps_max)[None]
    d = force_many([b], st, backend="database")
    ref = force_many([b], st, backend="taichi")
    F, Fr = d[0, :, :2], ref[0, :, :2]
    nz = np.hypot(*Fr.T) > 0
    assert not d[0, ~nz, :2].any()
    err = np.hypot(*(F - Fr)[nz].T) / np.hypot(*Fr[nz].T)
    return err, np.hypot(*st[0, nz, :2].T) / b.clearance, d, st


def test_database_matches_direct_and_twin():
    """The force database (table 16 × 32 on the coarse 48 × 6 test grid) vs the
    direct solve on the same grid, 120 random moving journals, ε ≤ 0.85: median error
    < 1e-3 of |F|, max < 6e-3 for ε < 0.6 and < 3e-2 overall (observed 4e-4, 2.4e-3,
    1.9e-2: on this coarse grid the discrete force has kinks wherever a node changes
    side of the free boundary, and depends on the grid orientation — the floor of
    any interpolation; the default 96 × 12 grid is checked in the slow test below).
    Database kernel vs its NumPy twin: < 1e-12."""
    err, eps, d, st = _database_errors(B12, 120, 11, 0.85)
    assert np.median(err) < 1e-3, np.median(err)
    assert err[eps < 0.6].max() < 6e-3 and err.max() < 3e-2, (err[eps < 0.6].max(), err.max())
    dn = force_many([B12], st, backend="database-numpy")
    assert rel(d, dn) < 1e-12
    big = random_states(B12, 1200, seed=13, eps_max=0.95)[None]   # the parallel kernel
    assert rel(force_many([B12], big, backend="database"),
               force_many([B12], big, backend="database-numpy")) < 1e-12


@pytest.mark.slow
def test_database_default_grid():
    """Default grid (96 × 12) and table (28 × 64), L/D = 0.714 (a long build), 300
    random moving journals up to ε = 0.95 against the direct solve: median < 3e-4;
    max < 1e-3 (ε < 0.5), 3e-3 (0.5–0.8), 6e-3 (0.8–0.9), 8e-3 (0.9–0.95)
    (observed 4e-4, 1.2e-3, 3.2e-3, 4.2e-3; docs/finite_bearing.md)."""
    b = FiniteBearing(0.070, 0.050, 75e-6, 0.01, name="B1")
    err, eps, _, _ = _database_errors(b, 300, 11, 0.95)
    assert np.median(err) < 3e-4
    for lo, hi, tol in ((0, 0.5, 1e-3), (0.5, 0.8, 3e-3), (0.8, 0.9, 6e-3), (0.9, 0.96, 8e-3)):
        k = (eps >= lo) & (eps < hi)
        assert err[k].max() < tol, (lo, hi, err[k].max())


def test_database_jacobian_against_finite_differences():
    """The database Jacobian is the exact derivative of the interpolant: central
    differences of the database force agree to < 1e-6 (observed ~1e-9), also near
    the centre (ε = 1e-4) where the table's f = f₀(α) + ε f̃ split keeps it regular."""
    st = random_states(B12, 10, seed=12)
    st[0, :2] = [1e-4 * B12.clearance, -0.5e-4 * B12.clearance]
    C = B12.clearance
    steps = (1e-8 * C, 1e-8 * C, 1e-8 * C * 600, 1e-8 * C * 600)
    fun = lambda s: force_many([B12], s[None], backend="database")[0, :, :2]  # noqa: E731
    Jfd = central_differences(fun, st[2:], steps)
    J = force_many([B12], st[None][:, 2:], backend="database")[0, :, 2:10].reshape(-1, 2, 4)
    err = np.abs(J - Jfd).max(axis=(1, 2)) / np.abs(J).max(axis=(1, 2))
    assert np.all(err < 1e-6), err
    near = force_many([B12], st[None, :1], backend="database")[0, 0]
    assert np.all(np.isfinite(near)) and abs(near[2]) < 1e3 * abs(near[5]) * OMEGA1


def test_database_beyond_table_falls_back_to_direct():
    """Beyond the table (ε > db_eps_max) the database rows are the direct solve's."""
    b = FiniteBearing(0.070, 0.050, 75e-6, 0.01, name="edge", n_theta=48, n_z=6,
                      db_n_eps=12, db_n_alpha=16, db_eps_max=0.6)
    st = np.array([[[0.8 * b.clearance, 0.1 * b.clearance, 0.0, 0.0, OMEGA1],
                    [0.3 * b.clearance, 0.0, 0.0, 0.0, OMEGA1]]])
    d = force_many([b], st, backend="database")
    ref = force_many([b], st, backend="numpy")
    assert rel(d[0, 0, :10], ref[0, 0, :10]) < 1e-8
    assert not d[..., 10].any()


def test_database_cache(tmp_cache):
    """Built once per geometry into TGEAR_CACHE_DIR (fdb-<hash>.npz), read back
    identically after the memory cache is cleared; a corrupt file is rebuilt; the
    key changes with L/D, the grid and the cavitation model, not with D, C or μ."""
    b = FiniteBearing(0.070, 0.050, 75e-6, 0.01, name="cache", n_theta=32, n_z=4,
                      db_n_eps=8, db_n_alpha=12)
    db = b.database
    files = list(tmp_cache.glob("fdb-*.npz"))
    path = tmp_cache / f"fdb-{fbm._key_hash(b.geometry_key)}.npz"
    assert path in files
    fbm._DB_MEMORY.clear()
    again = b.database
    assert again is not db and np.array_equal(again.table(), db.table())
    path.write_bytes(b"not an npz file")
    fbm._DB_MEMORY.clear()
    assert np.allclose(b.database.table(), db.table(), rtol=1e-9, atol=1e-14)
    same = FiniteBearing(0.140, 0.100, 20e-6, 0.05, n_theta=32, n_z=4, db_n_eps=8,
                         db_n_alpha=12)
    assert same.geometry_key == b.geometry_key
    for other in (dict(n_theta=40), dict(cavitation="gumbel"), dict(film_start="max_film")):
        kw = dict(n_theta=32, n_z=4, db_n_eps=8, db_n_alpha=12) | other
        assert FiniteBearing(0.070, 0.050, 75e-6, 0.01, **kw).geometry_key != b.geometry_key
    assert FiniteBearing(0.070, 0.060, 75e-6, 0.01, n_theta=32, n_z=4, db_n_eps=8,
                         db_n_alpha=12).geometry_key != b.geometry_key
    assert fbm.cache_dir() == tmp_cache


def test_batch_hot_path():
    """FiniteBearingBatch: the paper's four bearings in one launch (two geometries,
    two tables), same result as force_many, views overwritten in place; a bad state
    raises BearingError naming the bearing."""
    bs = [B12, FiniteBearing(0.070, 0.050, 75e-6, 0.01, name="B2", **SMALL), B34,
          FiniteBearing(0.090, 0.065, 55e-6, 0.01, name="B4", **SMALL)]
    batch = FiniteBearingBatch(bs, m=2)
    st = np.stack([random_states(b, 6, seed=20 + k)[4:] for k, b in enumerate(bs)])
    F, J = batch.evaluate(st)
    ref = force_many(bs, st, backend="database")
    assert rel(F, ref[..., :2]) < 1e-14 and rel(J.reshape(4, 2, 8), ref[..., 2:10]) < 1e-14
    assert batch.tables.size == 2 * B12.database.table().size
    st[2, 1, 0] = 2 * B34.clearance
    with pytest.raises(BearingError, match="'B3'.*ε = 2"):
        batch.evaluate(st)


# ------------------------------------------------------------------ equilibrium, API

def test_equilibrium_paper_bearings():
    """The paper's bearings (Table 3) under half the static mesh force (as in
    test_bearing.py): Newton converges (|F + load| ≤ 1e-9 W), K = −J, C = −J at the
    position, C symmetric to 1e-6 (a property of the squeeze operator), and the
    finite bearing sits further out than the short bearing (it carries less at the
    same ε); Ω < 0 mirrors the attitude angle. Direct Taichi and twin agree (< 1e-6)."""
    d = np.array([math.sin(math.radians(20)), math.cos(math.radians(20))])
    load = -5218.6 * d / 2
    for b, om in ((B12, OMEGA1), (B34, OMEGA2)):
        res = b.equilibrium(load, om)
        tw = b.equilibrium(load, om, backend="numpy")
        short = ShortBearing(b.diameter, b.length, b.clearance, b.viscosity).equilibrium(load, om)
        W = np.hypot(*load)
        assert res.residual <= 1e-9 * W
        assert abs(res.eccentricity_ratio - tw.eccentricity_ratio) < 1e-6
        assert res.eccentricity_ratio > short.eccentricity_ratio + 0.05
        assert math.copysign(1, res.attitude_angle) == math.copysign(1, om)
        F, J = b.force(*res.position, 0.0, 0.0, om)
        assert np.allclose(res.K, -J[:, :2]) and np.allclose(res.C, -J[:, 2:])
        assert rel(res.C, res.C.T) < 1e-6
        assert abs(res.sommerfeld - b.sommerfeld_number(load, om)) < 1e-15


def test_errors_name_bearing_eps_and_speed():
    """BearingError for ε ≥ 1, non-finite input, Ω = 0 in equilibrium, overload, bad
    parameters and the (absent) tilted model; messages name the bearing, ε, Ω."""
    with pytest.raises(BearingError, match=r"'B1'.*ε = 1\.2.*Ω = 525"):
        B12.force(1.2 * B12.clearance, 0.0, 0.0, 0.0, OMEGA1)
    for backend in fbm.BACKENDS:
        with pytest.raises(BearingError, match="'B1'.*non-finite"):
            B12.force(np.nan, 0.0, 0.0, 0.0, OMEGA1, backend=backend)
    with pytest.raises(BearingError, match="'B1'.*Ω = 0"):
        B12.equilibrium([0.0, -100.0], 0.0)
    with pytest.raises(BearingError, match="'B1'.*max_eccentricity"):
        B12.equilibrium([0.0, -1e9], OMEGA1)
    with pytest.raises(BearingError, match="clearance"):
        FiniteBearing(0.070, 0.050, 0.04, 0.01, name="bad")
    with pytest.raises(BearingError, match="cavitation"):
        FiniteBearing(0.070, 0.050, 75e-6, 0.01, cavitation="mass")
    with pytest.raises(BearingError, match="tilt"):
        B12.force_tilted(0, 0, 0, 0, 0, 0, 0, 0, OMEGA1)
    with pytest.raises(ValueError, match="backend"):
        B12.force(0.0, 0.0, 0.0, 0.0, OMEGA1, backend="cuda")


def test_from_config_and_mixed_batch():
    """from_config reads the SI section (and the optional finite keys);
    force_many_mixed routes short and finite bearings to their models."""
    from types import SimpleNamespace

    sec = SimpleNamespace(diameter=0.070, length=0.050, clearance=75e-6, viscosity=0.01,
                          name="B1", finite_n_theta=48, finite_n_z=6, cavitation="gumbel")
    b = FiniteBearing.from_config(sec)
    assert (b.n_theta, b.n_z, b.cavitation, b.film_start) == (48, 6, "gumbel", "free")
    sb = ShortBearing(0.070, 0.050, 75e-6, 0.01, "S")
    one = random_states(B12, 7, seed=30)[4:]
    st = np.stack([one, one])
    mixed = fbm.force_many_mixed([sb, B12], st, short_backend="numpy",
                                 finite_backend="numpy")
    from tgear.elements.bearing import force_many as short_many

    assert rel(mixed[0], short_many([sb], st[:1], backend="numpy")[0]) < 1e-15
    assert rel(mixed[1], force_many([B12], st[1:], backend="numpy")[0]) < 1e-15
    # the finite film carries less than the short one at L/D = 0.71, same state
    assert np.all(np.hypot(*mixed[1, :, :2].T) < np.hypot(*mixed[0, :, :2].T))
