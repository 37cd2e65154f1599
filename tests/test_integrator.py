"""Newmark + condensed Newton on problems with known answers.

Tolerances: harmonic steady states (1 and 2 DOF) within 0.5 % in amplitude and
0.005 rad in phase after the transient; energy of an undamped free vibration
conserved to 1e-10 (average acceleration is energy-conserving on linear
systems); observed order 2 ± 0.1 in Δt; the condensed nonlinear solve equals a
direct full-size Newton solve to 1e-9 relative.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from tgear.dynamics.integrator import CondensedNewmark, NewtonFailure


def run_linear(M, C, K, F, dt, n_steps, x0=None, v0=None):
    n = M.shape[0]
    x = np.zeros(n) if x0 is None else x0.copy()
    v = np.zeros(n) if v0 is None else v0.copy()
    nm = CondensedNewmark(M, C, K, [], dt)
    a = nm.initial_acceleration(x, v, F(0.0), None)
    out = [x.copy()]
    for i in range(1, n_steps + 1):
        x, v, a, _ = nm.step(x, v, a, i * dt, F(i * dt), None)
        out.append(x.copy())
    return np.array(out), v


def fit_harmonic(t, y, w):
    """Least-squares amplitude and phase of y ≈ X sin(w t + φ)."""
    A = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    s, c, _ = np.linalg.lstsq(A, y, rcond=None)[0]
    return np.hypot(s, c), np.arctan2(c, s)


def test_one_dof_harmonic_steady_state():
    m, k, zeta = 2.0, 8e4, 0.05
    wn = np.sqrt(k / m)
    c = 2 * zeta * m * wn
    w, F0 = 0.8 * wn, 10.0
    T = 2 * np.pi / w
    dt = T / 200
    n = int(60 * T / dt)
    X, _ = run_linear(sp.csr_matrix([[m]]), sp.csr_matrix([[c]]), sp.csr_matrix([[k]]),
                      lambda t: np.array([F0 * np.sin(w * t)]), dt, n)
    t = np.arange(n + 1) * dt
    last = t > t[-1] - 5 * T
    amp, ph = fit_harmonic(t[last], X[last, 0], w)
    H = 1.0 / (k - m * w ** 2 + 1j * c * w)
    assert amp == pytest.approx(F0 * abs(H), rel=5e-3)
    assert abs(np.angle(np.exp(1j * (ph - np.angle(H))))) < 5e-3


def test_two_dof_harmonic_against_frequency_response():
    M = np.diag([1.0, 3.0])
    K = np.array([[3e4, -1e4], [-1e4, 1e4]])
    C = 1e-4 * K + 2.0 * M
    w, F0 = 90.0, np.array([5.0, 0.0])
    T = 2 * np.pi / w
    dt = T / 200
    n = int(80 * T / dt)
    X, _ = run_linear(sp.csr_matrix(M), sp.csr_matrix(C), sp.csr_matrix(K),
                      lambda t: F0 * np.sin(w * t), dt, n)
    t = np.arange(n + 1) * dt
    last = t > t[-1] - 5 * T
    H = np.linalg.solve(K - w ** 2 * M + 1j * w * C, F0)
    for i in range(2):
        amp, ph = fit_harmonic(t[last], X[last, i], w)
        assert amp == pytest.approx(abs(H[i]), rel=5e-3)
        assert abs(np.angle(np.exp(1j * (ph - np.angle(H[i]))))) < 5e-3


def test_undamped_energy_is_conserved():
    M = np.diag([1.0, 2.0, 1.5])
    K = np.array([[2e4, -1e4, 0], [-1e4, 2e4, -1e4], [0, -1e4, 1e4]])
    x0 = np.array([1e-3, -2e-3, 0.5e-3])
    nm = CondensedNewmark(sp.csr_matrix(M), sp.csr_matrix((3, 3)), sp.csr_matrix(K), [], 1e-3)
    x, v = x0.copy(), np.zeros(3)
    a = nm.initial_acceleration(x, v, np.zeros(3), None)
    e0 = 0.5 * x @ K @ x
    for i in range(5000):
        x, v, a, _ = nm.step(x, v, a, (i + 1) * 1e-3, np.zeros(3), None)
    e = 0.5 * x @ K @ x + 0.5 * v @ M @ v
    assert e == pytest.approx(e0, rel=1e-10)


def test_second_order_convergence_in_dt():
    m, k = 1.0, 1e4
    wn = np.sqrt(k / m)
    t_end = 0.5
    errs, dts = [], []
    for n in (800, 1600, 3200, 6400):  # ωΔt ≤ 0.06: the asymptotic range
        dt = t_end / n
        X, _ = run_linear(sp.csr_matrix([[m]]), sp.csr_matrix((1, 1)), sp.csr_matrix([[k]]),
                          lambda t: np.zeros(1), dt, n, x0=np.array([1.0]))
        errs.append(abs(X[-1, 0] - np.cos(wn * t_end)))
        dts.append(dt)
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - 2.0) < 0.1


def chain(n=5):
    M = np.diag(np.linspace(1.0, 2.0, n))
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += 2e4
        if i + 1 < n:
            K[i, i + 1] = K[i + 1, i] = -1e4
            K[i + 1, i + 1] += 0.0
    C = 1e-4 * K + 0.5 * M
    return M, C, K


def direct_newmark(M, C, K, fnl, F, dt, n_steps, beta=0.25, gamma=0.5):
    """Full-size Newmark-Newton, written independently of the condensed solver."""
    n = M.shape[0]
    x, v = np.zeros(n), np.zeros(n)
    f, _, _ = fnl(x, v)
    a = np.linalg.solve(M, F(0.0) - C @ v - K @ x - f)
    for i in range(1, n_steps + 1):
        t = i * dt
        xp = x + dt * v + (0.5 - beta) * dt ** 2 * a
        vp = v + (1 - gamma) * dt * a
        xn = xp.copy()
        for _ in range(50):
            an = (xn - xp) / (beta * dt ** 2)
            vn = vp + gamma * dt * an
            f, jx, jv = fnl(xn, vn)
            r = M @ an + C @ vn + K @ xn + f - F(t)
            J = M / (beta * dt ** 2) + C * gamma / (beta * dt) + K + jx + jv * gamma / (beta * dt)
            dx = np.linalg.solve(J, -r)
            xn = xn + dx
            if np.abs(dx).max() < 1e-16:
                break
        an = (xn - xp) / (beta * dt ** 2)
        x, v, a = xn, vp + gamma * dt * an, an
    return x


@pytest.mark.parametrize("law", ["cubic", "unilateral", "squeeze"])
def test_condensed_newton_equals_direct_solve(law):
    n = 5
    M, C, K = chain(n)
    nl = np.array([1, 4])
    gap = 2e-4

    def local(xs, vs):
        if law == "cubic":
            return 1e12 * xs ** 3, np.diag(3e12 * xs ** 2), np.zeros((2, 2))
        if law == "unilateral":  # contact spring engaging beyond a gap
            pen = xs - gap
            on = pen > 0
            return 5e5 * pen * on, np.diag(5e5 * on.astype(float)), np.zeros((2, 2))
        return 40.0 * vs * np.abs(vs) * 1e2, np.zeros((2, 2)), np.diag(80.0 * np.abs(vs) * 1e2)

    def full(x, v):
        f = np.zeros(n); jx = np.zeros((n, n)); jv = np.zeros((n, n))
        fs, jxs, jvs = local(x[nl], v[nl])
        f[nl] = fs
        jx[np.ix_(nl, nl)] = jxs
        jv[np.ix_(nl, nl)] = jvs
        return f, jx, jv

    F = lambda t: np.array([0, 0, 30.0 * np.sin(60 * t) + 3.0, 0, 0])
    dt, steps = 2e-3, 400
    ref = direct_newmark(M, C, K, full, F, dt, steps)
    nm = CondensedNewmark(sp.csr_matrix(M), sp.csr_matrix(C), sp.csr_matrix(K), nl, dt,
                          tol=1e-12, scale=1e-3)
    x, v = np.zeros(n), np.zeros(n)
    a = nm.initial_acceleration(x, v, F(0.0), local(x[nl], v[nl])[0])
    for i in range(1, steps + 1):
        x, v, a, info = nm.step(x, v, a, i * dt, F(i * dt), lambda xs, vs, t: local(xs, vs))
    assert np.abs(x - ref).max() < 1e-9 * np.abs(ref).max()
    assert np.abs(ref).max() > 1e-5  # the motion is not trivial


def test_newton_failure_reports_time_and_dof():
    M, C, K = chain(3)
    nm = CondensedNewmark(sp.csr_matrix(M), sp.csr_matrix(C), sp.csr_matrix(K), [2], 1e-3,
                          max_iter=5)
    bad = lambda xs, vs, t: (np.array([np.nan]), np.eye(1), None)
    with pytest.raises(NewtonFailure, match=r"t = 1\.000000e-03 s"):
        nm.step(np.zeros(3), np.zeros(3), np.zeros(3), 1e-3, np.ones(3), bad)


def test_linearised_first_iterate_saves_evaluations_and_changes_nothing():
    """Continuing from the state the integrator returned, Newton starts from the
    step's solution with the forces linearised at the last step: fewer force
    evaluations, the same trajectory to the Newton tolerance (a copied state
    starts from the Newmark predictor instead)."""
    n = 5
    M, C, K = chain(n)
    nl = np.array([1, 4])

    def local(xs, vs, t):
        return 1e12 * xs ** 3, np.diag(3e12 * xs ** 2), np.diag(np.full(2, 1e-3))

    F = lambda t: np.array([0, 0, 30.0 * np.sin(60 * t) + 3.0, 0, 0])
    dt = 2e-3
    out = {}
    for name, carry in (("predicted", lambda x: x), ("newmark", np.copy)):
        nm = CondensedNewmark(sp.csr_matrix(M), sp.csr_matrix(C), sp.csr_matrix(K), nl, dt,
                              tol=1e-12, scale=1e-3)
        x, v = np.zeros(n), np.zeros(n)
        a = nm.initial_acceleration(x, v, F(0.0), local(x[nl], v[nl], 0.0)[0])
        evals = 0
        for i in range(1, 301):
            x, v, a, info = nm.step(carry(x), v, a, i * dt, F(i * dt), local)
            evals += info.iterations
        out[name] = (x, evals)
    (xp, ep), (xn, en) = out["predicted"], out["newmark"]
    assert np.abs(xp - xn).max() < 1e-9 * np.abs(xn).max()
    assert ep < en


@pytest.mark.parametrize("with_velocity", [False, True])
def test_woodbury_newton_on_a_low_rank_tangent_equals_direct_solve(with_velocity):
    """A contact between DOFs 1 and 4 on their relative motion d = uᵀ x_S,
    u = (1, −1)/√2: f = u (k d³ + c ḋ), J_x = 3 k d² u uᵀ, J_v = c u uᵀ, rank 1.
    With ``basis=u`` the integrator solves the 1 × 1 Woodbury system instead of
    the 2 × 2 one; the trajectory equals the independent full-size Newton
    (1e-9 relative, as the dense condensed solve)."""
    n = 5
    M, C, K = chain(n)
    nl = np.array([1, 4])
    u = np.array([1.0, -1.0]) / np.sqrt(2.0)
    kc, cc = 1e12, (30.0 if with_velocity else 0.0)

    def reduced(xs, vs):
        d, dd = u @ xs, u @ vs
        f = u * (kc * d ** 3 + cc * dd)
        return f, np.array([[3 * kc * d ** 2]]), (np.array([[cc]]) if with_velocity else None)

    def full(x, v):
        f = np.zeros(n); jx = np.zeros((n, n)); jv = np.zeros((n, n))
        fs, dx, dv = reduced(x[nl], v[nl])
        f[nl] = fs
        jx[np.ix_(nl, nl)] = dx[0, 0] * np.outer(u, u)
        if dv is not None:
            jv[np.ix_(nl, nl)] = dv[0, 0] * np.outer(u, u)
        return f, jx, jv

    F = lambda t: np.array([0, 0, 30.0 * np.sin(60 * t) + 3.0, 0, 0])
    dt, steps = 2e-3, 400
    ref = direct_newmark(M, C, K, full, F, dt, steps)
    def dense(xs, vs, t):
        f, dx, dv = reduced(xs, vs)
        uu = np.outer(u, u)
        return f, dx[0, 0] * uu, None if dv is None else dv[0, 0] * uu

    evals = {}
    for name, basis, law in (("woodbury", u[:, None], lambda xs, vs, t: reduced(xs, vs)),
                             ("dense", None, dense)):
        nm = CondensedNewmark(sp.csr_matrix(M), sp.csr_matrix(C), sp.csr_matrix(K), nl, dt,
                              tol=1e-12, scale=1e-3, basis=basis)
        x, v = np.zeros(n), np.zeros(n)
        a = nm.initial_acceleration(x, v, F(0.0), reduced(x[nl], v[nl])[0])
        evals[name] = 0
        for i in range(1, steps + 1):
            x, v, a, info = nm.step(x, v, a, i * dt, F(i * dt), law)
            evals[name] += info.iterations
        assert np.abs(x - ref).max() < 1e-9 * np.abs(ref).max(), name
    assert np.abs(ref[nl[0]] - ref[nl[1]]) > 1e-6   # the contact is exercised
    # the same Newton (a wrong basis, e.g. (1, 1)/√2, needs ~2.7× the evaluations)
    assert evals["woodbury"] <= 1.02 * evals["dense"]


@pytest.mark.parametrize("n_changed", [0, 2, 20])
def test_step_products_equal_the_plain_formula(n_changed):
    """The dense step's x_lin = P x̃ + Q ṽ + A⁻¹F (P = A⁻¹(c0 M + c1 C), Q = −A⁻¹C,
    A⁻¹F from the reference load plus the changed columns, or the whole product
    beyond 16) against A⁻¹(F + M c0 x̃ + C(c1 x̃ − ṽ)) solved afresh: 1e-13, with
    and without a reference load, and after refactorising for another step."""
    rng = np.random.default_rng(11)
    n = 40
    Msq = rng.normal(size=(n, n))
    M = Msq @ Msq.T + n * np.eye(n)
    Ksq = rng.normal(size=(n, n))
    K = 1e6 * (Ksq @ Ksq.T + n * np.eye(n))
    C = 1e-4 * K + 5.0 * M
    F_ref = rng.normal(size=n) * 100.0
    F = F_ref.copy()
    F[rng.choice(n, n_changed, replace=False)] += rng.normal(size=n_changed) * 10.0
    xt, vt = rng.normal(size=n) * 1e-5, rng.normal(size=n) * 1e-3
    for dt in (1e-5, 3.7e-6):
        nm = CondensedNewmark(M, C, K, np.arange(3), dt)
        assert nm.dense
        plain = np.linalg.solve(nm.c0 * M + nm.c1 * C + K,
                                F + M @ (nm.c0 * xt) + C @ (nm.c1 * xt - vt))
        scale = np.abs(plain).max()
        assert np.allclose(nm._x_lin(F, xt, vt), plain, rtol=0, atol=1e-13 * scale)
        nm.set_reference_load(F_ref)
        assert np.allclose(nm._x_lin(F, xt, vt), plain, rtol=0, atol=1e-13 * scale)
        nm._factor(dt * 1.5)              # another step length: A⁻¹F_ref follows
        plain = np.linalg.solve(nm.c0 * M + nm.c1 * C + K,
                                F + M @ (nm.c0 * xt) + C @ (nm.c1 * xt - vt))
        assert np.allclose(nm._x_lin(F, xt, vt), plain, rtol=0,
                           atol=1e-13 * np.abs(plain).max())
