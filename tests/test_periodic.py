"""Periodic steady state by shooting (tgear.dynamics.periodic), against independent references:
the integrator's own steps (the Newmark recursion matrix), the closed-form harmonic
response of a damped oscillator (and its second-order convergence in the step), a
long transient of the paper's spur model, and the one-speed driver for the batch."""

import numpy as np
import pytest

from tgear.dynamics import periodic as P
from tgear.dynamics.integrator import CondensedNewmark


# ----------------------------------------------------------------- linear pieces

def _chain(n=4, k=2e6, m=1.5, grounded=True):
    """A spring–mass chain (grounded at one end, or free-free) with Rayleigh damping."""
    K = np.zeros((n, n))
    for i in range(n - 1):
        K[np.ix_([i, i + 1], [i, i + 1])] += k * np.array([[1, -1], [-1, 1]])
    if grounded:
        K[0, 0] += k
    M = np.diag(m * (1 + np.arange(n) / n))
    C = 20.0 * M + 2e-5 * K
    return M, C, K


def test_newmark_step_matrix_is_the_integrators_step():
    """T of the free system against CondensedNewmark stepping the same system
    (no nonlinear DOFs): 20 steps, 1e-12 of the state."""
    M, C, K = _chain()
    h = 2e-5
    rng = np.random.default_rng(1)
    x, v = rng.normal(size=4) * 1e-5, rng.normal(size=4) * 1e-2
    nm = CondensedNewmark(M, C, K, np.zeros(0, int), h)
    a = nm.initial_acceleration(x, v, np.zeros(4), np.zeros(0))
    z = np.concatenate([x, v])
    T = P.newmark_step_matrix(M, C, K, h)
    for k in range(20):
        x, v, a, _ = nm.step(x, v, a, (k + 1) * h, np.zeros(4), None)
        z = T @ z
    assert np.allclose(z, np.concatenate([x, v]), rtol=0, atol=1e-12 * np.abs(z).max())
    Phi = P.linear_monodromy(M, C, K, h, 20)
    assert np.allclose(Phi, np.linalg.matrix_power(T, 20), rtol=1e-12, atol=1e-14)


def _oscillator_period_map(m, c, k, F0, Omega, n_steps):
    T = 2 * np.pi / Omega
    h = T / n_steps
    nm = CondensedNewmark(np.array([[m]]), np.array([[c]]), np.array([[k]]), np.zeros(0, int), h)

    def period_map(z):
        x, v = z[:1].copy(), z[1:].copy()
        a = nm.initial_acceleration(x, v, np.array([F0]), np.zeros(0))
        for j in range(n_steps):
            x, v, a, _ = nm.step(x, v, a, (j + 1) * h, np.array([F0 * np.cos(Omega * (j + 1) * h)]),
                                 None)
        return np.concatenate([x, v])
    return period_map, h


@pytest.mark.parametrize("ratio", [0.5, 0.9, 1.6])
def test_shooting_finds_the_harmonic_response_of_an_oscillator(ratio):
    """m ẍ + c ẋ + k x = F cos Ωt: the closed-form steady state x = X cos(Ωt − φ),
    X = F / √((k − mΩ²)² + (cΩ)²). The period map is affine and the chord model
    exact, so the shooting converges on the second map (residual ≤ 1e-9); the
    state matches the closed form to 2e-3 with 128 steps per period and the error
    falls ×4 (second order, 3.5–4.5) when the step halves."""
    m, k, zeta, F0 = 2.0, 8e5, 0.05, 100.0
    c = 2 * zeta * np.sqrt(k * m)
    Omega = ratio * np.sqrt(k / m)
    X = F0 / np.hypot(k - m * Omega ** 2, c * Omega)
    phi = np.arctan2(c * Omega, k - m * Omega ** 2)
    exact = np.array([X * np.cos(-phi), -Omega * X * np.sin(-phi)])
    errs = []
    for n_steps in (128, 256):
        pmap, h = _oscillator_period_map(m, c, k, F0, Omega, n_steps)
        lin = P.LinearShooting(np.array([[m]]), np.array([[c]]), np.array([[k]]), h, n_steps)
        sh = P.Shooting(lin, np.zeros(2), tol=1e-9, max_periods=5)
        res = P.solve_periodic(pmap, np.zeros(2), sh)
        assert res.converged and res.periods == 2, res.residuals
        scale = np.array([X, Omega * X])
        errs.append(np.max(np.abs(res.state - exact) / scale))
    assert errs[0] < 2e-3
    assert 3.5 < errs[0] / errs[1] < 4.5, errs


def test_rigid_mode_is_bordered_out():
    """A free-free chain (a rigid translation no spring holds, like the drive line's
    free rotation) under zero-mean periodic forcing: I − Φ̄ is singular there; the
    bordered chord solve finds the periodic state (residual ≤ 1e-9 within 4 maps)
    without moving the rigid displacement of the start, and rigid_modes finds
    exactly that one mode."""
    M, C, K = _chain(grounded=False)
    C = 1e-3 * K           # damping of the flexible modes only, as the modal damping
    R = P.rigid_modes(M, K)
    assert R.shape == (4, 1)
    assert np.allclose(np.abs(R[:, 0]) / np.abs(R[0, 0]), 1.0)
    Omega, n_steps = 900.0, 96
    h = 2 * np.pi / Omega / n_steps
    nm = CondensedNewmark(M, C, K, np.zeros(0, int), h)
    f = np.array([1.0, 0.0, 0.0, -1.0]) * 50.0   # zero net force

    def pmap(z):
        x, v = z[:4].copy(), z[4:].copy()
        a = nm.initial_acceleration(x, v, f, np.zeros(0))
        for j in range(n_steps):
            x, v, a, _ = nm.step(x, v, a, (j + 1) * h, f * np.cos(Omega * (j + 1) * h), None)
        return np.concatenate([x, v])

    lin = P.LinearShooting(M, C, K, h, n_steps)
    x0 = np.concatenate([np.full(4, 3e-6), np.zeros(4)])     # a rigid offset to keep
    sh = P.Shooting(lin, np.zeros(8), tol=1e-9, max_periods=6)
    res = P.solve_periodic(pmap, x0, sh)
    assert res.converged and res.periods <= 4, res.residuals
    rigid = lambda z: float((R[:, 0] @ M @ z[:4]))  # noqa: E731
    assert rigid(res.state) == pytest.approx(rigid(x0), rel=1e-8)
    assert np.allclose(pmap(res.state), res.state, rtol=0, atol=1e-9 * np.abs(res.state).max())


def test_anderson_beats_the_plain_iteration():
    """x = G x + b with ρ(G) = 0.97 (n = 6): Anderson with memory 6 reaches 1e-10
    in at most 9 updates; the plain iteration is still above 1e-3 after 100."""
    rng = np.random.default_rng(3)
    Q = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    G = Q @ np.diag([0.97, -0.9, 0.8, 0.5, 0.3, -0.2]) @ Q.T
    b = rng.normal(size=6)
    xs = np.linalg.solve(np.eye(6) - G, b)
    x, hx, hf = np.zeros(6), [], []
    for k in range(1, 10):
        x = P.anderson_step(x, G @ x + b - x, hx, hf, memory=6)
        if np.linalg.norm(x - xs) < 1e-10 * np.linalg.norm(xs):
            break
    assert np.linalg.norm(x - xs) < 1e-10 * np.linalg.norm(xs)
    y = np.zeros(6)
    for _ in range(100):
        y = G @ y + b
    assert np.linalg.norm(y - xs) > 1e-3 * np.linalg.norm(xs)


# ----------------------------------------------------------------- the schedule

@pytest.fixture(scope="module")
def spur_model():
    from tgear.config import default_config_path, load_config
    from tgear.model.assembly import build_model
    return build_model(load_config(default_config_path("paper_spur")))


def _setup(model, speed, **kw):
    from tgear.dynamics.setup import setup_dynamics
    return setup_dynamics(model, speed, steps_per_mesh=32, reduction_cutoff_hz=24e3, **kw)


def test_forcing_period_and_modes(spur_model):
    """The period in mesh periods: 1, Z1 (pinion imbalance), lcm(Z1, Z2); 'auto'
    shoots below one pinion revolution (the mesh period); 'periodic' over the
    hunting period is an error naming the field, the period and the way out."""
    from tgear.config import load_config
    from tgear.model.assembly import build_model
    m = spur_model
    z1, z2 = m.gear_pair.z1, m.gear_pair.z2
    assert P.forcing_period_meshes(m, imbalance=False) == 1
    assert P.forcing_period_meshes(m) == z1 * z2            # 26 and 157: coprime
    s_both = _setup(m, 5000.0)
    s_none = _setup(m, 5000.0, imbalance=False)
    assert P.periodic_steps(s_none, "auto", 20) == 32
    assert P.periodic_steps(s_both, "auto", 20) is None
    assert P.periodic_steps(s_none, "transient", 20) is None
    with pytest.raises(ValueError, match=r"solver.steady_state = 'periodic'.*4082 mesh periods.*"
                                         r"hunting period.*imbalance_\*_mm = 0"):
        P.periodic_steps(s_both, "periodic", 20)
    with pytest.raises(ValueError, match="allowed auto, periodic, transient"):
        P.periodic_steps(s_none, "shooting", 20)
    cfg = load_config(m.config.source, {"operating.imbalance_gear_mm": 0.0})
    s_pin = _setup(build_model(cfg), 5000.0)
    assert P.forcing_period_meshes(s_pin.model) == z1
    assert P.periodic_steps(s_pin, "auto", 20) is None       # a revolution: no gain
    assert P.periodic_steps(s_pin, "periodic", 20) == z1 * 32
    assert P.periodic_steps(s_pin, "periodic", 0) is None    # no transient asked for
    assert P.periodic_steps(s_none, "auto", 0.01) is None    # budget below a mesh period
    with pytest.raises(ValueError, match=r"the pinion \(imbalance\) turns once in 26") as err:
        P.periodic_steps(s_pin, "periodic", 0.5)
    assert "gear" not in str(err.value).split("pinion revolutions")[1].split("more than")[0]
    # pitch errors: one pinion tooth off makes the response repeat once per revolution
    errs = [0.0] * z1
    errs[5] = 20.0
    pitched = build_model(load_config(m.config.source, {"mesh.pitch_error_pinion_um": errs}))
    assert P.forcing_period_meshes(pitched, imbalance=False) == z1
    s_pitch = _setup(pitched, 5000.0, imbalance=False)
    assert P.periodic_steps(s_pitch, "auto", 20) is None
    assert P.periodic_steps(s_pitch, "periodic", 20) == z1 * 32
    # a constant mesh without imbalance: constant forcing, nothing to shoot
    s_lin = _setup(m, 5000.0, imbalance=False, mesh_model="linear")
    assert P.periodic_steps(s_lin, "periodic", 20) is None


# ----------------------------------------------------------------- the spur model

def _summary(s, traj):
    R = traj.mesh_force_peak / s.static.mesh_force
    rms = np.sqrt(np.mean(np.sum(traj.bearing_force ** 2, -1), 0))
    return R, rms


@pytest.fixture(scope="module")
def spur_runs(spur_model):
    """One speed, no imbalance (mesh-periodic): a tight transient (steady
    tolerance 1e-5) as the reference, the default transient and the shooting."""
    from tgear.dynamics.run import run_dynamics
    s = _setup(spur_model, 5000.0, imbalance=False)
    ref = run_dynamics(s, record_revolutions=1, steady_tolerance=1e-5, max_transient_revolutions=40,
                       steady_state="transient")
    tra = run_dynamics(s, record_revolutions=1, steady_state="transient")
    per = run_dynamics(s, record_revolutions=1, steady_state="periodic")
    return s, ref, tra, per


def test_shooting_matches_a_long_transient(spur_runs):
    """R and the RMS bearing reactions of the shot periodic state within 3e-4 of a
    transient settled to 1e-5 (the shooting stops at a state residual of 5e-4 of
    the vibration), with at most a quarter of the default transient's steps
    before the record."""
    s, ref, tra, per = spur_runs
    assert ref.periodic is None and per.periodic.converged
    R0, rms0 = _summary(s, ref)
    R1, rms1 = _summary(s, per)
    assert abs(R1 / R0 - 1) < 3e-4
    assert np.max(np.abs(rms1 / rms0 - 1)) < 3e-4
    assert per.transient_revolutions <= 0.25 * tra.transient_revolutions
    assert per.periodic.periods * 32 == round(per.transient_revolutions * 26 * 32)


def test_shot_record_is_periodic(spur_runs):
    """The record from the shot state repeats mesh period by mesh period: the mesh
    force of the last recorded mesh period against the first within 1e-4 of its
    range (measured 1.5e-5), every bearing's film force within 1e-3 of its RMS
    (measured 5e-4)."""
    s, ref, tra, per = spur_runs
    n = s.steps_per_mesh
    fm = per.mesh_force
    assert np.max(np.abs(fm[-n:] - fm[:n])) < 1e-4 * np.ptp(fm)
    fb = per.bearing_force
    drift = np.max(np.abs(fb[-n:] - fb[:n]), axis=(0, 2))
    assert np.all(drift < 1e-3 * _summary(s, per)[1])


def test_not_converged_goes_on_with_a_transient(spur_model, monkeypatch):
    """A shooting cut short (two maps) leaves its best state to the transient, which
    settles as usual: R within 1e-3 of the reference, the result says so."""
    from tgear.dynamics.run import run_dynamics
    monkeypatch.setattr(P, "MAX_PERIODS", 2)
    s = _setup(spur_model, 5000.0, imbalance=False)
    traj = run_dynamics(s, record_revolutions=1, steady_state="periodic")
    assert not traj.periodic.converged and traj.periodic.periods == 2
    assert "not periodic" in traj.periodic.message
    assert traj.transient_revolutions >= 2 / 26 + 2.0    # two windows at least
    ref = run_dynamics(s, record_revolutions=1, steady_state="transient")
    assert abs(_summary(s, traj)[0] / _summary(s, ref)[0] - 1) < 1e-3


def test_rejected_shot_state_goes_on_with_a_transient(spur_model, monkeypatch):
    """When the record from the shot state does not repeat it (Shooting.verify: an
    unstable orbit; forced here), the transient goes on from the record's end and
    the record is taken again: the result says rejected, R stays that of the
    transient within 1e-3. verify itself: the converged state passes with a drift
    below the tolerance, a perturbed one fails."""
    from tgear.dynamics.run import run_dynamics
    s = _setup(spur_model, 5000.0, imbalance=False)
    calls = []
    real = P.Shooting.verify

    def reject(self, x_end, tolerance):
        calls.append(real(self, x_end, tolerance))
        assert calls[-1] and self.record_drift < tolerance
        assert not real(self, x_end + 2e-2 * (x_end - self.x_static), tolerance)
        return False
    monkeypatch.setattr(P.Shooting, "verify", reject)
    traj = run_dynamics(s, record_revolutions=1, steady_state="periodic")
    assert calls == [True]
    assert not traj.periodic.converged and "rejected" in traj.periodic.message
    assert traj.transient_revolutions >= traj.periodic.periods / 26 + 1 + 1
    monkeypatch.undo()
    ref = run_dynamics(s, record_revolutions=1, steady_state="transient")
    assert abs(_summary(s, traj)[0] / _summary(s, ref)[0] - 1) < 1e-3


def test_continuation_starts_the_shooting_closer(spur_runs, spur_model):
    """From the neighbouring speed's final state (continued_state) the shooting
    starts closer — the first period map's relative residual is smaller than from
    the static state — and needs no more periods."""
    from tgear.dynamics.setup import continued_state
    from tgear.dynamics.run import run_dynamics
    s, ref, tra, per = spur_runs
    s2 = _setup(spur_model, 5100.0, imbalance=False)
    cold = run_dynamics(s2, record_revolutions=1, steady_state="periodic")
    U, V = per.final_state
    warm = run_dynamics(s2, record_revolutions=1, steady_state="periodic",
                        initial=continued_state(s2, (U, V, s.static.displacement, s.speed_rpm)))
    assert cold.periodic.converged and warm.periodic.converged
    assert warm.periodic.residuals[0] < 0.5 * cold.periodic.residuals[0]
    assert warm.periodic.periods <= cold.periodic.periods
    assert abs(warm.mesh_force_peak / cold.mesh_force_peak - 1) < 1e-3


def test_batch_shoots_as_the_one_speed_driver(spur_model, monkeypatch):
    """Three speeds shot in lock step on the compiled steps: the records of the
    one-speed steps (1e-9), their shooting residuals (1e-6: ratios of small
    norms); a speed whose shooting is cut short goes on with a transient in the
    batch, as the one-speed run does."""
    from tgear.dynamics.run import run_batch
    from tgear.dynamics.run import run_dynamics
    setups = [_setup(spur_model, sp, imbalance=False) for sp in (3500.0, 4500.0, 6000.0)]
    serial = [run_dynamics(s, record_revolutions=0.5, steady_state="periodic") for s in setups]
    out, failures = run_batch(setups, record_revolutions=0.5, steady_state="periodic")
    assert not failures
    for a, b in zip(serial, (out[i] for i in range(3))):
        assert a.periodic.converged and b.periodic.converged
        assert a.periodic.periods == b.periodic.periods and a.steps == b.steps
        assert a.newton_iterations == b.newton_iterations
        assert np.allclose(a.periodic.residuals, b.periodic.residuals, rtol=1e-6)
        scale = np.max(np.abs(a.bearing_force))
        assert np.max(np.abs(a.bearing_force - b.bearing_force)) < 1e-9 * scale
        assert abs(b.mesh_force_peak / a.mesh_force_peak - 1) < 1e-9
    monkeypatch.setattr(P, "MAX_PERIODS", 2)
    out, failures = run_batch(setups[:1], record_revolutions=0.5, steady_state="periodic")
    one = run_dynamics(setups[0], record_revolutions=0.5, steady_state="periodic")
    assert not failures and not out[0].periodic.converged
    assert "not periodic" in out[0].periodic.message
    assert out[0].steps == one.steps and out[0].transient_revolutions == one.transient_revolutions
    assert abs(out[0].mesh_force_peak / one.mesh_force_peak - 1) < 1e-9


def test_batch_goes_on_from_a_rejected_shot_state(spur_model, monkeypatch):
    """A speed whose record does not repeat its shot state (verify fails; forced)
    goes on with a transient in the batch and records again, as the one-speed
    run does; the result carries the verify message."""
    from tgear.dynamics.run import run_batch

    def reject(self, x_end, tolerance):
        self.record_drift, self.converged = 1.0, False
        self.failure = "the record drifted (test)"
        return False
    monkeypatch.setattr(P.Shooting, "verify", reject)
    s = _setup(spur_model, 4500.0, imbalance=False)
    from tgear.dynamics.run import run_dynamics
    out, failures = run_batch([s], record_revolutions=0.5, steady_state="periodic")
    one = run_dynamics(s, record_revolutions=0.5, steady_state="periodic")
    assert not failures and "drifted (test)" in out[0].periodic.message
    assert out[0].steps == one.steps and out[0].transient_revolutions == one.transient_revolutions
    assert out[0].transient_revolutions > out[0].periodic.periods / 26 + 0.5
