"""Validation of the short journal bearing (tgear.elements.bearing, its kernel and twin).

Tiers and tolerances (each stated where it is asserted):
* closed forms: Ocvirk's load and attitude angle (< 1e-8), Friswell et al.'s eight
  dynamic coefficients (< 1e-6), Adiletta et al.'s nonlinear π-film force for
  moving journals (< 1e-8), the first-order moment of a tilted centred journal;
* a published table: Friswell et al. (2010) Example 5.5.1 (to its printed digits);
* derivatives: the Jacobian against central finite differences (< 1e-6);
* twins: Taichi kernel against the NumPy twin (< 1e-12);
* observed convergence of the tilted (θ, z) grid;
* the paper's four bearings (Table 3) under half the static mesh force.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from tgear.elements.bearing import (BearingBatch, BearingError, ShortBearing, force_many, pack_params,
                           reaction_on_housing)
from tgear.kernels import bearing as kb
from tgear.reference import bearing as rb
from tgear.reference import bearing_closed_form as cf

BACKENDS = ["taichi", "numpy"]
B12 = ShortBearing(0.070, 0.050, 75e-6, 0.01, name="B1")  # paper Table 3, bearings 1 & 2
B34 = ShortBearing(0.090, 0.065, 55e-6, 0.01, name="B3")  # bearings 3 & 4
OMEGA1 = 525.0
OMEGA2 = -525.0 * 26 / 157  # the gear turns the other way


def rel(a, b, scale=None):
    a, b = np.asarray(a), np.asarray(b)
    s = np.max(np.abs(b)) if scale is None else scale
    return float(np.max(np.abs(a - b)) / s)


def random_states(b, n, seed, eps_max=0.95, omega_zero=0):
    """Random moving-journal states of bearing b: ε ≤ eps_max, Ω of both signs."""
    rng = np.random.default_rng(seed)
    eps = rng.uniform(0.0, eps_max, n)
    ang = rng.uniform(0.0, 2 * np.pi, n)
    om = rng.choice([-1.0, 1.0], n) * rng.uniform(20.0, 600.0, n)
    om[:omega_zero] = 0.0
    x, y = eps * b.clearance * np.cos(ang), eps * b.clearance * np.sin(ang)
    vx, vy = 0.4 * b.clearance * np.maximum(np.abs(om), 100) * rng.normal(size=(2, n))
    return x, y, vx, vy, om


def ocvirk_state_force(b, eps, backend):
    """Film force of a journal at rest at (ε C, 0), Ω = 525 rad/s."""
    F, _ = b.force(eps * b.clearance, 0.0, 0.0, 0.0, OMEGA1, backend=backend)
    return F


# ------------------------------------------------------------------ closed forms

@pytest.mark.parametrize("backend", BACKENDS)
def test_ocvirk_load_and_attitude(backend):
    """|F| = Ocvirk's W and φ from tan φ = π√(1−ε²)/(4ε), ε = 0.05…0.95, rel < 1e-8.

    The journal sits on +x, so the load (−F) makes the angle φ with it; F_r, F_t are
    Ocvirk's radial and tangential components (Ocvirk 1952, NACA TN 2808).
    """
    eps = np.linspace(0.05, 0.95, 19)
    F = ocvirk_state_force(B12, eps, backend)
    scale = B12.viscosity * OMEGA1 * B12.radius * B12.length**3 / B12.clearance**2
    W = np.hypot(F[:, 0], F[:, 1])
    assert np.max(np.abs(W / (scale * cf.ocvirk_load_factor(eps)) - 1)) < 1e-8
    phi = np.arctan2(F[:, 1], -F[:, 0])  # from the load line (−F) to +x, positive for Ω > 0
    assert np.max(np.abs(phi - cf.attitude_angle(eps))) < 1e-8
    fr, ft = cf.ocvirk_force_components(eps)
    assert np.max(np.abs(-F[:, 0] / (scale * fr) - 1)) < 1e-8
    assert np.max(np.abs(F[:, 1] / (scale * ft) - 1)) < 1e-8


@pytest.mark.parametrize("backend", BACKENDS)
def test_equilibrium_matches_ocvirk(backend):
    """equilibrium() under Ocvirk's W(ε) returns that ε (rel < 1e-8) and φ (< 1e-8 rad)."""
    for eps in (0.05, 0.2, 0.5, 0.8, 0.95):
        W = B12.viscosity * OMEGA1 * B12.radius * B12.length**3 / B12.clearance**2 * float(
            cf.ocvirk_load_factor(eps))
        for om in (OMEGA1, -OMEGA1):
            res = B12.equilibrium([0.0, -W], om, backend=backend)
            assert abs(res.eccentricity_ratio / eps - 1) < 1e-8
            assert abs(res.attitude_angle - math.copysign(float(cf.attitude_angle(eps)), om)) < 1e-8
            assert res.residual <= 1e-10 * W
            assert abs(res.sommerfeld / float(cf.sommerfeld_from_eccentricity(eps)) - 1) < 1e-12


def test_sommerfeld_quartic_inverts_ocvirk():
    """Friswell's quartic in ε² and the Ocvirk relation are the same curve (< 1e-10)."""
    for eps in (0.01, 0.1, 0.4, 0.7, 0.95, 0.99):
        s_s = cf.sommerfeld_from_eccentricity(eps)
        assert abs(cf.eccentricity_from_sommerfeld(s_s) - eps) < 1e-10


@pytest.mark.parametrize("backend", BACKENDS)
def test_friswell_dynamic_coefficients(backend):
    """K_bar, C_bar at the equilibrium = Friswell et al. (2010) §5.5 a_ij, b_ij (< 1e-6).

    Load along −y (their −v) with Ω > 0 is their frame as is; a load at 110° and
    Ω < 0 goes through :func:`coefficients_in_frame` (rotation + mirror image).
    """
    for eps in (0.1, 0.3, 0.5, 0.7, 0.9):
        a, b = cf.friswell_coefficients(eps)
        W = B34.viscosity * abs(OMEGA2) * B34.radius * B34.length**3 / B34.clearance**2 * float(
            cf.ocvirk_load_factor(eps))
        res = B34.equilibrium([0.0, -W], abs(OMEGA2), backend=backend)
        assert rel(res.K_bar, a) < 1e-6 and rel(res.C_bar, b) < 1e-6
        lam = math.radians(110.0)
        res = B34.equilibrium(W * np.array([math.cos(lam), math.sin(lam)]), OMEGA2, backend=backend)
        assert rel(res.K_bar, cf.coefficients_in_frame(a, lam, -1)) < 1e-6
        assert rel(res.C_bar, cf.coefficients_in_frame(b, lam, -1)) < 1e-6
        assert np.allclose(res.C, res.C.T, rtol=0, atol=1e-9 * np.abs(res.C).max())  # C symmetric


def test_friswell_example_5_5_1():
    """Friswell et al. (2010) Example 5.5.1: D = 100 mm, L = 30 mm, C = 0.1 mm,
    μ = 0.1 Pa·s, 1500 rpm, 525 N. Published (4 digits): K = [[12.81, 16.39],
    [−25.06, 8.815]] MN/m, C = [[232.9, −81.92], [−81.92, 294.9]] kN·s/m. Checked
    to half a unit of the last printed digit (rel < 5e-4)."""
    b = ShortBearing(0.100, 0.030, 0.1e-3, 0.1, name="Friswell 5.5.1")
    res = b.equilibrium([0.0, -525.0], 1500 * 2 * math.pi / 60)
    K_pub = np.array([[12.81, 16.39], [-25.06, 8.815]]) * 1e6
    C_pub = np.array([[232.9, -81.92], [-81.92, 294.9]]) * 1e3
    assert np.all(np.abs(res.K / K_pub - 1) < 5e-4)
    assert np.all(np.abs(res.C / C_pub - 1) < 5e-4)


@pytest.mark.parametrize("backend", BACKENDS)
def test_moving_journal_against_adiletta(backend):
    """Random moving journals (squeeze, whirl, Ω < 0, Ω = 0) vs Adiletta et al. (1996)
    closed form, rel < 1e-8 of |F|; includes the sign(0) trap states B = 0
    (y + 2ẋ/Ω = 0: ẋ = −Ωy/2, and journals at rest on the ±x axis) and A = 0."""
    b = B12
    x, y, vx, vy, om = random_states(b, 400, seed=1, eps_max=0.95, omega_zero=20)
    vx[20:80] = -om[20:80] * y[20:80] / 2        # B = 0 exactly
    vy[80:120] = om[80:120] * x[80:120] / 2      # A = 0 exactly
    y[120:140], vx[120:140], vy[120:140] = 0.0, 0.0, 0.0  # at rest on the x axis
    F, _ = b.force(x, y, vx, vy, om, backend=backend)
    Fc = cf.closed_form_force(b.radius, b.length, b.clearance, b.viscosity, x, y, vx, vy, om)
    err = np.max(np.abs(F - Fc), axis=1) / np.maximum(np.hypot(*Fc.T), 1e-300)
    assert np.max(err) < 1e-8


def test_adiletta_published_formula_and_its_trap():
    """The published dimensionless formula agrees with the A, B form away from the trap
    (< 1e-12), and its literal α fails at y + 2ẋ = 0 with x − 2ẏ > 0, where the robust
    α = atan2 gives Ocvirk's steady force — so the trap states above do test something."""
    rng = np.random.default_rng(3)
    X, Y = rng.uniform(-0.6, 0.6, (2, 200))
    Xp, Yp = rng.normal(0, 0.3, (2, 200))
    alpha_pub = cf.adiletta_alpha_published(X, Y, Xp, Yp)
    f_pub = cf.adiletta_force_dimensionless(X, Y, Xp, Yp, alpha=alpha_pub)
    f_rob = cf.adiletta_force_dimensionless(X, Y, Xp, Yp)
    assert rel(f_pub, f_rob) < 1e-12
    b = B12
    F = cf.closed_form_force(b.radius, b.length, b.clearance, b.viscosity,
                             0.5 * b.clearance * X[:50], 0.5 * b.clearance * Y[:50],
                             Xp[:50] * OMEGA1 * b.clearance, Yp[:50] * OMEGA1 * b.clearance, OMEGA1)
    f_dim = cf.adiletta_force_dimensionless(0.5 * X[:50], 0.5 * Y[:50], Xp[:50], Yp[:50])
    scale = b.viscosity * OMEGA1 * b.radius * b.length**3 / (4 * b.clearance**2)
    assert rel(F, scale * f_dim) < 1e-12
    eps = 0.5
    trap = cf.adiletta_force_dimensionless(eps, 0.0, 0.0, 0.0,
                                           alpha=cf.adiletta_alpha_published(eps, 0.0, 0.0, 0.0))
    good = cf.adiletta_force_dimensionless(eps, 0.0, 0.0, 0.0)
    fr, ft = cf.ocvirk_force_components(eps)
    assert rel(good / 4, np.array([-fr, ft])) < 1e-12  # f = 4 (−F_r, F_t) in these units
    assert rel(trap, good) > 0.5


@pytest.mark.parametrize("eps", [0.5, 0.95, 0.99])
def test_gauss_points_reach_machine_precision(eps):
    """Zone quadrature in Sommerfeld's variable: 16, 24, 32 points vs 96 points agree to
    < 1e-12 (ε = 0.5, 0.95) and < 5e-12 (0.99), over zones that start anywhere relative
    to the thinnest film (squeeze velocities rotate the zone)."""
    b = B12
    n = 64
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    st = np.zeros((1, n, 5))
    st[0, :, 0] = eps * b.clearance
    st[0, :, 2:4] = 0.5 * b.clearance * OMEGA1 * np.stack([np.cos(ang), np.sin(ang)], -1)
    st[0, :, 4] = OMEGA1
    ref = rb.aligned_force(b.params[None], st, 96)
    tol = 1e-12 if eps < 0.99 else 5e-12
    for ng in (16, 24, 32):
        out = rb.aligned_force(b.params[None], st, ng)
        for cols in (slice(0, 2), slice(2, 6), slice(6, 10)):
            assert rel(out[..., cols], ref[..., cols]) < tol
    assert rb.N_GAUSS == kb.N_GAUSS == 16
    coarse = rb.aligned_force(b.params[None], st, 8)
    assert rel(coarse[..., :2], ref[..., :2]) > 1e-12  # the check can fail


# ------------------------------------------------------------------ derivatives

def central_fd(fun, q, steps):
    """Central differences of fun (returns [..., k]) with respect to q[..., j]."""
    cols = []
    for j, h in enumerate(steps):
        qp, qm = q.copy(), q.copy()
        qp[..., j] += h
        qm[..., j] -= h
        cols.append((fun(qp) - fun(qm)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_jacobian_against_finite_differences(backend):
    """J = ∂F/∂(x, y, ẋ, ẏ) vs central differences (steps 1e-6 C, 1e-6 C|Ω|):
    of the model itself (rel < 1e-6 of max|J|), and of Adiletta's closed form
    (independent of the quadrature, rel < 1e-6)."""
    b = B12
    x, y, vx, vy, om = random_states(b, 60, seed=4, eps_max=0.9)
    q = np.stack([x, y, vx, vy], -1)
    _, J = b.force(x, y, vx, vy, om, backend=backend)
    s = np.array([b.clearance, b.clearance, b.clearance * 500, b.clearance * 500]) * 1e-6

    def model(qq):
        return b.force(qq[:, 0], qq[:, 1], qq[:, 2], qq[:, 3], om, backend=backend)[0]

    def closed(qq):
        return cf.closed_form_force(b.radius, b.length, b.clearance, b.viscosity,
                                    qq[:, 0], qq[:, 1], qq[:, 2], qq[:, 3], om)

    for fun in (model, closed):
        Jfd = central_fd(fun, q, s)
        for Kpos, Kfd in ((J[..., :2], Jfd[..., :2]), (J[..., 2:], Jfd[..., 2:])):
            err = np.max(np.abs(Kpos - Kfd), axis=(1, 2)) / np.max(np.abs(Kpos), axis=(1, 2))
            assert np.max(err) < 1e-6


def test_no_pressure_state():
    """A = B = 0 (centred and still, or the half-speed whirl ẏ = Ωx/2, ẋ = −Ωy/2):
    no film pressure, F = 0 exactly; J is finite (one-sided, zone (π, 2π))."""
    b = B12
    x, y = 0.3 * b.clearance, -0.2 * b.clearance
    for state in ((0.0, 0.0, 0.0, 0.0), (x, y, -OMEGA1 * y / 2, OMEGA1 * x / 2)):
        for backend in BACKENDS:
            F, J = b.force(*state, OMEGA1, backend=backend)
            assert np.all(F == 0.0) and np.all(np.isfinite(J)) and np.abs(J).max() > 0


def test_mirror_symmetry_of_negative_speed():
    """Reflection across the x axis: F(x, y, ẋ, ẏ, −Ω) = P F(x, −y, ẋ, −ẏ, Ω),
    P = diag(1, −1), and J transforms as P J Q, Q = diag(1, −1, 1, −1) (rel < 1e-12)."""
    b = B34
    x, y, vx, vy, om = random_states(b, 50, seed=5)
    F1, J1 = b.force(x, y, vx, vy, -om)
    F2, J2 = b.force(x, -y, vx, -vy, om)
    P = np.diag([1.0, -1.0])
    assert rel(F1, F2 @ P) < 1e-12
    Q = np.diag([1.0, -1.0, 1.0, -1.0])
    assert rel(J1, P @ J2 @ Q) < 1e-12


# ------------------------------------------------------------------ twins

def test_kernel_matches_twin_aligned():
    """Taichi vs NumPy twin, 4 different bearings in one launch, serial (4×200 states)
    and parallel (4×400) kernels: rel < 1e-12 of max|F| and of max|J| per state."""
    bearings = [B12, B12, B34, B34]
    params = pack_params(bearings)
    for m in (200, 400):
        st = np.stack([np.stack(random_states(b, m, seed=10 + i), -1)
                       for i, b in enumerate(bearings)])
        a, t = kb.force_many(params, st), rb.force_many(params, st)
        assert np.all(a[..., 10] == 0) and np.all(t[..., 10] == 0)
        for cols in (slice(0, 2), slice(2, 10)):
            scale = np.max(np.abs(t[..., cols]), axis=-1, keepdims=True)
            assert np.max(np.abs(a[..., cols] - t[..., cols]) / scale) < 1e-12


def test_packed_kernel_matches_twin():
    """The packed in-place kernel (one array) vs its twin, serial and parallel (< 1e-12)."""
    bearings = [B12, B12, B34, B34]
    for m in (3, 300):
        st = np.stack([np.stack(random_states(b, m, seed=30 + i), -1)
                       for i, b in enumerate(bearings)])
        work = np.zeros((4, m, 20))
        work[..., :5] = st
        work[..., 5:9] = pack_params(bearings)[:, None, :]
        a, t = kb.force_packed(work.copy()), rb.force_packed(work.copy())
        assert np.array_equal(a[..., :9], work[..., :9]) and np.all(a[..., 19] == 0)
        for cols in (slice(9, 11), slice(11, 19)):
            scale = np.max(np.abs(t[..., cols]), axis=-1, keepdims=True)
            assert np.max(np.abs(a[..., cols] - t[..., cols]) / scale) < 1e-12


def tilted_states(b, n, seed, tilt_room=0.9):
    """Random tilted moving journals whose both ends stay inside the clearance."""
    rng = np.random.default_rng(seed)
    x, y, vx, vy, om = random_states(b, n, seed, eps_max=0.6)
    eps = np.hypot(x, y) / b.clearance
    tilt = rng.uniform(0, tilt_room, n) * (0.95 - eps) * b.clearance / (b.length / 2)
    ta = rng.uniform(0, 2 * np.pi, n)
    vt = 0.3 * b.clearance / b.length * np.abs(om) * rng.normal(size=(2, n))
    return np.stack([x, y, tilt * np.cos(ta), tilt * np.sin(ta), vx, vy, vt[0], vt[1], om], -1)


def test_kernel_matches_twin_tilted():
    """Tilted kernel vs twin (serial 2×2 and parallel 2×40 states, 16×8 grid):
    rel < 1e-12 of max|F|, max|M| and max|J| per state."""
    params = pack_params([B12, B34])
    for m in (2, 40):
        st = np.stack([tilted_states(B12, m, 20), tilted_states(B34, m, 21)])
        a, t = kb.force_tilted_many(params, st, 16, 8), rb.force_tilted_many(params, st, 16, 8)
        assert np.all(a[..., 36] == 0) and np.all(t[..., 36] == 0)
        for cols in (slice(0, 2), slice(2, 4), slice(4, 36)):
            scale = np.max(np.abs(t[..., cols]), axis=-1, keepdims=True)
            assert np.max(np.abs(a[..., cols] - t[..., cols]) / scale) < 1e-12


# ------------------------------------------------------------------ tilted journal

@pytest.mark.parametrize("backend", BACKENDS)
def test_tilt_zero_reproduces_aligned(backend):
    """θ = θ̇ = 0: forces and the (x, y, ẋ, ẏ) Jacobian equal the aligned ones
    (rel < 1e-10), moments vanish (|M| < 1e-12 |F| L)."""
    b = B34
    x, y, vx, vy, om = random_states(b, 40, seed=6, eps_max=0.9)
    z = np.zeros_like(x)
    F, J = b.force(x, y, vx, vy, om, backend=backend)
    Ft, Mt, Jt = b.force_tilted(x, y, z, z, vx, vy, z, z, om, n_theta=32, n_z=4, backend=backend)
    assert rel(Ft, F) < 1e-10
    assert rel(Jt[:, :2, [0, 1, 4, 5]], J) < 1e-10
    assert np.max(np.abs(Mt)) < 1e-12 * np.max(np.abs(F)) * b.length


def test_tilted_jacobian():
    """Tilted Jacobian. Tilt columns: the quadrature nodes do not depend on θ, so J
    equals central differences of the discrete force (rel < 1e-6). All columns:
    J is the quadrature of the exact derivative, so it matches differences of the
    force within the grid's discretisation error (< 2e-2 at 64×16)."""
    b = B12
    st = tilted_states(b, 20, seed=7)[None]
    params = b.params[None]
    out = kb.force_tilted_many(params, st, 64, 16)[0]
    J = out[:, 4:36].reshape(-1, 4, 8)
    C, L, om = b.clearance, b.length, 500.0
    steps = np.array([C, C, C / L, C / L, C * om, C * om, C / L * om, C / L * om]) * 1e-6
    Jfd = central_fd(lambda s: kb.force_tilted_many(params, s, 64, 16)[0, :, :4], st, steps)
    scale = np.max(np.abs(J), axis=(1, 2))[:, None, None]
    tilt_cols = [2, 3, 6, 7]
    assert np.max(np.abs(J[..., tilt_cols] - Jfd[..., tilt_cols]) / scale) < 1e-6
    assert np.max(np.abs(J - Jfd) / scale) < 2e-2


def test_tilted_grid_convergence():
    """Observed convergence of the tilted grid on a loaded, tilted, moving journal.
    Against a 512×48 reference: errors fall with every refinement; fitted order
    ≥ 2 in θ (n_theta = 8…64 at n_z = 32) and in z (n_z = 4…16 at n_theta = 512)."""
    b = B12
    C, L = b.clearance, b.length
    x, y = 0.5 * C * math.cos(-1.0), 0.5 * C * math.sin(-1.0)
    st = np.array([[[x, y, 0.2 * C / (L / 2), 0.1 * C / (L / 2), 0.05 * C * OMEGA1,
                     -0.02 * C * OMEGA1, 0.02 * C / L * OMEGA1, 0.01 * C / L * OMEGA1, OMEGA1]]])
    params = b.params[None]
    ref = kb.force_tilted_many(params, st, 512, 48)[0, 0, :4]

    def err(nt, nz):
        r = kb.force_tilted_many(params, st, nt, nz)[0, 0, :4]
        return max(rel(r[:2], ref[:2]), rel(r[2:], ref[2:]))

    for ns, errs in (((8, 16, 32, 64), [err(n, 32) for n in (8, 16, 32, 64)]),
                     ((4, 8, 16), [err(512, n) for n in (4, 8, 16)])):
        assert all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
        slope = np.polyfit(np.log(ns), np.log(errs), 1)[0]
        assert slope <= -2.0, (ns, errs, slope)
    assert err(32, 12) < 1e-4  # the default grid


@pytest.mark.parametrize("backend", BACKENDS)
def test_pure_tilt_of_centred_journal(backend):
    """Centred, still journal, pure tilt τ: the net force vanishes (p(θ+π, z) = p(θ, −z),
    |F| < 1e-12 |M|/L) but not the moment. To first order in τ (derived in
    docs/bearing.md): M = (π μ R L⁵ Ω / (240 C³)) (−θ_y, θ_x), the error falling as τ²
    (rel < 1e-2·(τL/2C)²·100). The moment turns with the tilt (rel < 1e-3)."""
    b, om = B12, OMEGA1
    C, L, R, mu = b.clearance, b.length, b.radius, b.viscosity
    k1 = math.pi * mu * R * L**5 * om / (240 * C**3)
    errs = []
    for frac in (0.01, 0.001):
        tau = frac * C / (L / 2)
        F, M, _ = b.force_tilted(0, 0, 0, tau, 0, 0, 0, 0, om, backend=backend)
        assert np.max(np.abs(F)) < 1e-12 * np.max(np.abs(M)) / L
        errs.append(abs(M[0] / (-k1 * tau) - 1))
        assert errs[-1] < frac**2
    assert 80 < errs[0] / errs[1] < 120  # second-order error
    tau = 0.1 * C / (L / 2)
    _, M0, _ = b.force_tilted(0, 0, tau, 0, 0, 0, 0, 0, om, n_theta=64, n_z=16, backend=backend)
    for a in (0.7, 2.0):
        _, Ma, _ = b.force_tilted(0, 0, tau * math.cos(a), tau * math.sin(a), 0, 0, 0, 0, om,
                                  n_theta=64, n_z=16, backend=backend)
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        assert rel(Ma, rot @ M0) < 1e-3


# ------------------------------------------------------------------ the paper's bearings

def paper_loads():
    """Half the static mesh force per bearing, C_m = 255 N·m, spur (β_b = 0), α = 20°.

    F_mesh = C_m / (R_b1 cos β_b), R_b1 = ½·26·4 mm·cos 20°. The mesh force on the
    pinion is −F_mesh d, on the gear +F_mesh d, d = (sin α, cos α).
    """
    alpha = math.radians(20.0)
    rb1 = 0.5 * 26 * 4e-3 * math.cos(alpha)
    f_mesh = 255.0 / rb1
    d = np.array([math.sin(alpha), math.cos(alpha)])
    return f_mesh, -0.5 * f_mesh * d, 0.5 * f_mesh * d


def test_paper_bearings_table3():
    """Bearings 1&2 (Ω1 = 525 rad/s) and 3&4 (Ω2 = −525·26/157 rad/s) under half the
    static mesh force: ε (rel < 1e-8, against Friswell's quartic), φ (< 1e-8 rad,
    Ocvirk) and K, C (rel < 1e-6, Friswell's coefficients rotated into the frame)."""
    f_mesh, load_pinion, load_gear = paper_loads()
    assert abs(f_mesh - 5218.6) < 0.1
    rows = []
    for b, load, om in ((B12, load_pinion, OMEGA1), (B34, load_gear, OMEGA2)):
        res = b.equilibrium(load, om)
        W = float(np.hypot(*load))
        eps = cf.eccentricity_from_sommerfeld(res.sommerfeld)
        assert abs(res.eccentricity_ratio / eps - 1) < 1e-8
        assert abs(res.attitude_angle - math.copysign(float(cf.attitude_angle(eps)), om)) < 1e-8
        lam = math.atan2(load[1], load[0])
        a, bb = cf.friswell_coefficients(eps)
        K = W / b.clearance * cf.coefficients_in_frame(a, lam, np.sign(om))
        Cb = W / (b.clearance * abs(om)) * cf.coefficients_in_frame(bb, lam, np.sign(om))
        assert rel(res.K, K) < 1e-6 and rel(res.C, Cb) < 1e-6
        assert np.allclose(res.film_force, -load, rtol=0, atol=1e-9 * W)
        rows.append((b.name, om, W, res))
    print(f"\npaper bearings, C_m = 255 N·m, F_mesh = {f_mesh:.1f} N (L/D = "
          f"{B12.length_to_diameter:.2f}, {B34.length_to_diameter:.2f}: above the "
          "short-bearing range)")
    for name, om, W, r in rows:
        print(f"  {name}: Ω = {om:8.3f} rad/s, W = {W:.1f} N, S_s = {r.sommerfeld:.4f}, "
              f"ε = {r.eccentricity_ratio:.4f}, φ = {math.degrees(r.attitude_angle):.2f}°, "
              f"position = {np.round(r.position * 1e6, 3)} µm")
        print(f"      K (MN/m) = {np.round(r.K / 1e6, 3).tolist()}, "
              f"C (kN·s/m) = {np.round(r.C / 1e3, 3).tolist()}")


# ------------------------------------------------------------------ API and errors

def test_force_many_four_bearings_one_call():
    """One launch for 4 different bearings equals 4 separate evaluations (< 1e-14)."""
    bearings = [B12, ShortBearing(0.07, 0.05, 75e-6, 0.01, "B2"), B34,
                ShortBearing(0.09, 0.065, 55e-6, 0.01, "B4")]
    st = np.array([[[20e-6, -30e-6, 1e-3, 0.0, OMEGA1]], [[-10e-6, -40e-6, 0.0, 2e-3, OMEGA1]],
                   [[5e-6, 25e-6, 0.0, 0.0, OMEGA2]], [[15e-6, 20e-6, -1e-3, 0.0, OMEGA2]]])
    for backend in BACKENDS:
        out = force_many(bearings, st, backend=backend)
        for i, b in enumerate(bearings):
            F, J = b.force(*st[i, 0], backend=backend)
            assert rel(out[i, 0, :2], F) < 1e-14 and rel(out[i, 0, 2:10], J.ravel()) < 1e-14
    bad = st.copy()
    bad[3, 0, :2] = [60e-6, 40e-6]  # ε = 1.31 in B4
    with pytest.raises(BearingError, match=r"'B4'.*ε = 1\.31.*Ω = -86\.9"):
        force_many(bearings, bad)
    for backend in BACKENDS:  # the packed single-array hot path
        batch = BearingBatch(bearings, backend=backend)
        F, J = batch.evaluate(st)
        ref = force_many(bearings, st, backend=backend)
        assert np.array_equal(F, ref[..., :2])
        assert np.array_equal(J, ref[..., 2:10].reshape(4, 1, 2, 4))
        with pytest.raises(BearingError, match=r"'B4'.*ε = 1\.31.*Ω = -86\.9"):
            batch.evaluate(bad)
        bad2 = st.copy()
        bad2[1, 0, 2] = np.nan
        with pytest.raises(BearingError, match=r"'B2'.*non-finite"):
            batch.evaluate(bad2)


@pytest.mark.parametrize("backend", BACKENDS)
def test_errors_name_bearing_eccentricity_speed(backend):
    b = B12
    with pytest.raises(BearingError, match=r"'B1'.*ε = 1\.2\b.*Ω = 525"):
        b.force(1.2 * b.clearance, 0.0, 0.0, 0.0, OMEGA1, backend=backend)
    with pytest.raises(BearingError, match=r"'B1'.*ε = 1\b.*Ω = 525"):
        b.force(0.0, -b.clearance, 0.0, 0.0, OMEGA1, backend=backend)
    with pytest.raises(BearingError, match=r"'B1'.*non-finite.*Ω = 525.*eccentricity"):
        b.force([0.0, np.nan], 0.0, 0.0, 0.0, OMEGA1, backend=backend)
    with pytest.raises(BearingError, match=r"'B1'.*non-finite.*Ω = inf"):
        b.force(0.0, 0.0, 0.0, 0.0, np.inf, backend=backend)
    with pytest.raises(BearingError, match=r"'B1'.*ε = 1\.02.*bearing end.*Ω = 525"):
        b.force_tilted(0.0, 0.0, 0.0, 1.02 * b.clearance / (b.length / 2), 0, 0, 0, 0, OMEGA1,
                       backend=backend)
    with pytest.raises(BearingError, match=r"'B1'.*Ω = 0 rad/s.*eccentricity"):
        b.equilibrium([0.0, -1000.0], 0.0, backend=backend)
    with pytest.raises(BearingError, match=r"'B1'.*non-finite load"):
        b.equilibrium([np.nan, -1000.0], OMEGA1, backend=backend)
    too_big = (r"'B1'.*W = 1e\+10 N.*Ω = 525.*ε = 0\.9996.*> max_eccentricity = 0\.999"
               r".*cannot carry")
    with pytest.raises(BearingError, match=too_big):
        b.equilibrium([0.0, -1e10], OMEGA1, backend=backend)


def test_forces_stay_finite_near_the_wall():
    """ε = 1 − 1e-9: finite forces and Jacobian, no NaN/inf."""
    b = B12
    F, J = b.force((1 - 1e-9) * b.clearance, 0.0, 0.0, 0.0, OMEGA1)
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(J))


def test_construction_config_and_housing():
    sec = SimpleNamespace(diameter=0.07, length=0.05, clearance=75e-6, viscosity=0.01, name="B2")
    b = ShortBearing.from_config(sec)
    assert b == ShortBearing(0.07, 0.05, 75e-6, 0.01, "B2")
    with pytest.raises(AttributeError):
        b.length = 1.0  # frozen
    with pytest.raises(BearingError, match="'bad'.*clearance"):
        ShortBearing(0.07, 0.05, -1e-6, 0.01, "bad")
    with pytest.raises(ValueError, match="backend"):
        b.force(0, 0, 0, 0, 1.0, backend="cuda")
    F, _ = b.force(30e-6, -20e-6, 0, 0, OMEGA1)
    assert np.array_equal(reaction_on_housing(F), -F)
    assert np.array_equal(b.reaction_on_housing(F), -F)
    F, J = b.force(np.zeros((3, 1)), np.zeros(4), 0.0, 0.0, OMEGA1)  # broadcasting
    assert F.shape == (3, 4, 2) and J.shape == (3, 4, 2, 4)
    res = b.equilibrium([0.0, 0.0], OMEGA1)  # no load: centred
    assert res.eccentricity_ratio == 0.0 and np.all(res.film_force == 0.0)


def test_bench_runs():
    """The benchmark helper runs and reports (no timing is asserted)."""
    from tgear.bench.bearing import bench_bearing

    res = bench_bearing(sizes=(4,), repeats=1)
    assert {r["model"] for r in res["rows"]} == {"aligned", "tilted"}
    assert res["hot_path_us"] > 0 and all(v > 0 for v in res["compile_s"].values())


def test_ocvirk_initial_eccentricity_inverts_the_sommerfeld_number():
    """The equilibrium's initial guess (bisection) gives back the ε whose S_s (the
    reference closed form) it was given (< 1e-13) and agrees with Friswell's
    quartic (< 1e-10 up to ε = 0.99, as in the test above), stops at the lower bound for a light load and says None
    beyond max_eccentricity."""
    from tgear.elements.bearing import _ocvirk_eccentricity
    for eps in (1e-6, 0.01, 0.1, 0.4, 0.7, 0.95, 0.99, 0.999):
        s_s = float(cf.sommerfeld_from_eccentricity(eps))
        found = _ocvirk_eccentricity(s_s, 0.9999)
        assert abs(found - eps) < 1e-13
        if eps <= 0.99:   # the quartic's roots lose digits nearer ε = 1
            assert abs(found - cf.eccentricity_from_sommerfeld(s_s)) < 1e-10
    assert _ocvirk_eccentricity(1e30, 0.9) == 1e-12
    assert _ocvirk_eccentricity(float(cf.sommerfeld_from_eccentricity(0.95)), 0.9) is None
