"""Dynamic response of the full model: frequency-domain reference, low-speed limits,
the spur entry overshoot and its time-step convergence, bearing models, sidebands,
failures. Tolerances are stated per test.
"""

import warnings

import numpy as np
import pytest

import tgear
from tgear.dynamics.setup import SimulationError, setup_dynamics
from tgear.dynamics.run import run_dynamics
from tgear.model.assembly import build_model
from tgear.runs.sweep import simulate, sweep

warnings.filterwarnings("ignore", message="tgear.io.results")


@pytest.fixture(scope="module")
def spur():
    return build_model(tgear.load_config("paper_spur"))


@pytest.fixture(scope="module")
def helical():
    return build_model(tgear.load_config("paper_helical"))


def fit(t, y, w):
    A = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    c, s, _ = np.linalg.lstsq(A, y, rcond=None)[0]
    return c - 1j * s  # y ≈ Re(X e^{iwt})


@pytest.mark.parametrize("cutoff_hz", [0, 24e3])
def test_linear_model_matches_frequency_domain_solution(cutoff_hz):
    """Constant mesh stiffness and linear bearings make the model linear and
    time-invariant; the pinion imbalance m e Ω² is then answered at Ω1 by
    (K − Ω²M + iΩC) X = F̂ of the full model. The bearing reactions
    (K_b + iΩ C_b) X from the time integration (after the transient) agree
    within 1 %, on the full model and on its Craig–Bampton reduction with the
    modes up to 24 kHz (solver.reduction_cutoff_kHz; n = 420 → < 210)."""
    cfg = tgear.load_config("paper_spur", overrides={"operating.imbalance_gear_mm": 0.0})
    model = build_model(cfg)
    speed = 1500.0
    kw = dict(bearing_model="linear", mesh_model="linear", steps_per_mesh=16)
    full = setup_dynamics(model, speed, **kw)
    s = setup_dynamics(model, speed, reduction_cutoff_hz=cutoff_hz, **kw)
    assert len(s.nl_dofs) == 0
    assert (s.reduction is not None and s.M.shape[0] < 0.5 * model.n_dof) == bool(cutoff_hz)
    traj = run_dynamics(s, record_revolutions=2, max_transient_revolutions=12,
                        steady_tolerance=1e-6)
    w = s.omega1
    (i, iy, amp, phase, _), = full.unbalance.rows
    F = np.zeros(model.n_dof, complex)
    F[i], F[iy] = amp * np.exp(1j * phase), -1j * amp * np.exp(1j * phase)
    X = np.linalg.solve(full.K - w ** 2 * full.M + 1j * w * full.C, F)
    for b, (site, bs) in enumerate(zip(model.bearings, s.static.bearings)):
        d = site.dofs[:2]
        expected = (bs.K + 1j * w * bs.C) @ X[d]          # reaction on the housing
        for k in range(2):
            got = fit(traj.time, -traj.bearing_force[:, b, k], w)
            assert abs(got - expected[k]) < 1e-2 * np.abs(expected).max()


def test_dynamic_coefficient_tends_to_one_at_low_speed_helical(helical):
    """Helical gears at 300 rpm: f_m = 130 Hz, far below the mesh modes (> 2 kHz);
    the contact lines enter progressively and R = 1 within 3 %. The journals run
    at high eccentricity (ε > 0.7) there."""
    ds = simulate(helical, 300.0, "nonlinear", imbalance=False, max_transient_revolutions=2,
                  record_revolutions=1, steps_per_mesh=32)   # converged at 32 (test below)
    R = float(ds.dynamic_coefficient)
    assert 1.0 <= R < 1.03
    eps = np.hypot(*ds.journal_position.values[0].T) / np.array(ds.attrs["clearance_m"])
    assert eps.min() > 0.7


def test_spur_entry_overshoot_converges_with_the_time_step():
    """Unmodified spur, the ISO law: a whole contact line enters at once, so the
    mesh stiffness jumps from k_s (one pair) to k_d (two pairs) while the approach
    Δ cannot change instantly: the mesh force overshoots towards k_d/k_s (= 1.75
    with ISO's square wave) even at low speed. With ``resolve_contact_events``
    the driver resolves the entry and exit instants (the step is split there and
    the acceleration restarts with the new contact set), so R does not depend on
    where the jump falls inside a step: R agrees within 2 % for 256, 512 and 1024
    steps per mesh period (without the event resolution it drifts at first order,
    1.93 → 2.02 → 2.07), and sits within 10 % of k_d/k_s (the ringing left by the previous pair's exit
    has not died out at the next entry: the single-pair zone lasts
    (2 − ε_α) T_m ≈ 1.9 ms at 300 rpm, the mesh mode's decay time ≈ 2.4 ms).
    """
    from tgear.dynamics.events import contact_event_phases
    spur = build_model(tgear.load_config("paper_spur", overrides={"mesh.stiffness_model": "iso"}))
    assert len(contact_event_phases(spur.mesh)) == 2           # entry and exit of a line
    Rs = []
    for n in (256, 512, 1024):
        s = setup_dynamics(spur, 300.0, imbalance=False, steps_per_mesh=n,
                           resolve_contact_events=True)
        traj = run_dynamics(s, record_revolutions=2.0 / 26, max_transient_revolutions=0.0)
        Rs.append(traj.mesh_force_peak / s.static.mesh_force)
    assert max(Rs) / min(Rs) - 1 < 2e-2, Rs
    k = spur.mesh.stiffness_curve(np.linspace(0, spur.mesh.mesh_angle, 400))
    assert k.max() / k.min() == pytest.approx(1.75, rel=1e-9)       # ISO: 2 × 0.875 c′ / c′
    assert Rs[-1] == pytest.approx(1.75, rel=1e-1)


def test_contact_events_never_make_near_zero_sub_steps():
    """Event offsets in the step grid (``event_offsets``): an event within
    EVENT_SNAP of a step boundary moves onto it, so no sub-step is shorter than
    EVENT_SNAP Δt; the exact instant still times the force evaluations."""
    from tgear.dynamics.events import EVENT_SNAP, event_offsets
    N = 32
    ev = event_offsets([0.0, 0.75781585, 5.0 / N + 2e-9 / N, 9.0 / N - 2e-9 / N], N)
    assert ev[N - 1] == [(1.0, 1.0, 1.0)]               # phase 0: the end of the last step
    (u, ub, ua), = ev[24]
    assert u == ub == ua == pytest.approx(0.75781585 * N - 24, abs=1e-12)
    assert ev[4] == [(1.0, pytest.approx(1.0 + 2e-9), pytest.approx(1.0 + 2e-9))]
    assert ev[8] == [(1.0, pytest.approx(1.0 - 2e-9), pytest.approx(1.0 - 2e-9))]
    for evs in ev.values():
        bounds = [0.0] + [e[0] for e in evs]
        assert min(np.diff(bounds)) >= EVENT_SNAP


def test_contact_event_a_hair_off_a_step_boundary_changes_nothing(spur):
    """The spur line's entry falls on a step boundary (phase 0). Compared with
    an accumulated time t += Δt, the closed-form instants (m + φ) T_m would drift
    by rounding to ~1e-9 Δt inside a step after ~8000 steps at 5013 rpm, and a
    sub-step of that length turns the Newton tolerance into a velocity error
    γ/(βh) δ of metres per second: the journal leaves its clearance (or Newton
    fails) after 8-22 revolutions. Moving the entry 2e-9 Δt off the boundary
    makes such a sub-step at once (without the snap the mesh force differs by
    6 kN within 3 mesh periods); the event snaps onto the boundary and both runs
    agree to 1e-6 of the static mesh force and 1e-12 m in the journal positions."""
    s = setup_dynamics(spur, 5013.0, steps_per_mesh=32, resolve_contact_events=True)
    N = s.steps_per_mesh
    exit_phase = s.event_phases[1]
    runs = []
    for entry in (0.0, 2e-9 / N):
        s.event_phases, s._events = np.array([entry, exit_phase]), None
        runs.append(run_dynamics(s, record_revolutions=3.0 / 26, max_transient_revolutions=0.0))
    a, b = runs
    F0 = s.static.mesh_force
    assert np.abs(a.mesh_force - b.mesh_force).max() < 1e-6 * F0
    assert abs(a.mesh_force_peak - b.mesh_force_peak) < 1e-6 * F0
    assert np.abs(a.journal_position - b.journal_position).max() < 1e-12


def test_linear_and_nonlinear_bearings_agree_for_small_excitation(helical):
    """Helical mesh, no imbalance: small dynamic journal motion, so the linearised
    bearings (P6) give the nonlinear (P4) dynamic (mean-removed) RMS reactions within
    2 % (measured 0.7 %)."""
    out = {}
    for bm in ("linear", "nonlinear"):
        ds = simulate(helical, 3000.0, bm, imbalance=False, steps_per_mesh=16,
                      max_transient_revolutions=3, record_revolutions=1)
        out[bm] = ds.bearing_reaction_rms_dynamic.values
    assert out["nonlinear"] == pytest.approx(out["linear"], rel=2e-2)


def test_sidebands_appear_with_imbalance_and_vanish_without(spur):
    """Bearing B1's spectrum over whole revolutions (linear bearings, so the
    sidebands come from the mesh coupling alone): with the pinion imbalance the
    lines f_m ± f_r carry more than 3e-5 of the f_m line (6.9e-5 with the Weber
    law, 4e-4 with the old constant-ISO one: the time-varying mesh stiffness
    modulates the imbalance response); without
    imbalance (and no pitch errors) the response is mesh-periodic and they stay
    below 1e-6.
    The start from the static state leaves a slow transient (a flat spectrum
    of ~0.2 % of the f_m line after 4 revolutions, ~1e-9 after 12), so 12
    transient revolutions are run."""
    cfg = tgear.load_config("paper_spur", overrides={"operating.imbalance_gear_mm": 0.0})
    model = build_model(cfg)
    side = {}
    for imb in (True, False):
        ds = simulate(model, 3000.0, "linear", imbalance=imb, steps_per_mesh=16,
                      max_transient_revolutions=12, record_revolutions=2, steady_tolerance=1e-9)
        sb = ds.sideband_amplitude.sel(bearing="B1", harmonic=1).values
        side[imb] = (sb[1] + sb[3]) / sb[2]
        assert ds.harmonic_amplitude.sel(bearing="B1", harmonic=1) > 1.0
    assert side[True] > 3e-5
    assert side[False] < 1e-6


def test_journal_at_clearance_raises_with_bearing_and_speed(spur):
    cfg = tgear.load_config("paper_spur", overrides={"operating.imbalance_pinion_mm": 500.0})
    model = build_model(cfg)
    with pytest.raises(SimulationError, match=r"rpm, t = .*B[12]"):
        simulate(model, 3000.0, "nonlinear", steps_per_mesh=16, max_transient_revolutions=2,
                 record_revolutions=1)


def test_sweep_records_failed_speed_and_goes_on():
    """0.5 m of pinion imbalance on the body's mass (an absurd value, to force a failure):
    carried at 1000 rpm (16 kN), beyond the film's capacity at 3000 rpm (150 kN): the
    second speed fails, with its message."""
    cfg = tgear.load_config("paper_spur", overrides={"operating.imbalance_pinion_mm": 500.0,
                                                     "operating.imbalance_mass": "body"})
    model = build_model(cfg)
    calls = []
    ds = sweep(model, [1000.0, 3000.0], "nonlinear", steps_per_mesh=16, max_transient_revolutions=1,
               record_revolutions=1, imbalance=True, progress=lambda d, n, s: calls.append((d, n, s)))
    assert list(ds.status.values) == ["ok", "failed"]
    assert "3000.0 rpm" in str(ds.message.values[1])
    assert np.isfinite(ds.dynamic_coefficient.values[0]) and np.isnan(ds.dynamic_coefficient.values[1])
    assert len(calls) == 2 and ds.sizes["speed_rpm"] == 2


@pytest.mark.slow
def test_dynamic_coefficient_peaks_at_the_tooth_critical_speed(helical):
    """Helical set (its excitation keeps the teeth in contact, so the response
    stays linear), linear bearings, no imbalance: over ±8 % around the predicted
    tooth critical speed Ω1 = ω_k/Z1 of the most mesh-loaded lightly damped mode
    in that range, the largest R lies within 3 % of the prediction. (For the
    unmodified spur set the teeth separate near resonance and the peak bends to
    lower speeds — the softening of contact loss.)"""
    from tgear.analysis.modal import modal
    res = modal(helical, 6300.0)
    crit = [r for r in res.critical_speeds if r[2] == 1 and 5000 <= r[0] <= 8000]
    assert crit, res.critical_speeds[:6]
    predicted = crit[0][0]
    speeds = predicted * np.linspace(0.92, 1.08, 11)
    ds = sweep(helical, speeds, "linear", imbalance=False, steps_per_mesh=24,
               max_transient_revolutions=6, record_revolutions=1)
    R = ds.dynamic_coefficient.values
    peak = float(ds.speed_rpm[int(np.argmax(R))])
    print("predicted", predicted, "peak", peak, R.round(3))
    assert peak == pytest.approx(predicted, rel=3e-2)
    assert R.max() > 1.1 * min(R[0], R[-1])
    assert float(ds.contact_loss_max.max()) == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("speed", [6371.0])
def test_results_converge_in_steps_per_mesh(helical, speed):
    """Helical set at the tooth critical speed (6371 rpm): R and the dynamic
    (mean-removed) RMS reactions change by less than 1 % from 64 steps per mesh
    period to 128 (measured from 32 to 64: R 0.15 %, dynamic RMS 2.4 %: second
    order). The total RMS, dominated by the static load, would hide the dynamic
    part's error. Low speeds need the config's Δt bound, not a count per mesh
    period (the spur test at 1000 rpm below)."""
    out = []
    for n in (64, 128):
        ds = simulate(helical, speed, "nonlinear", imbalance=False, steps_per_mesh=n,
                      max_transient_revolutions=4, record_revolutions=1)
        out.append((float(ds.dynamic_coefficient), ds.bearing_reaction_rms_dynamic.values))
    assert out[1][0] == pytest.approx(out[0][0], rel=1e-2)
    assert out[1][1] == pytest.approx(out[0][1], rel=1e-2)


@pytest.mark.slow
def test_spur_resonance_converges_in_steps_per_mesh(spur):
    """Unmodified spur at its contact-loss resonance (5500 rpm, the teeth separate
    over more than half of the zone), nonlinear bearings, the 0.2 mm imbalances,
    contact events resolved: R and the dynamic (mean-removed) RMS reactions change
    by less than 1 % from the default steps per mesh period to twice the default
    (measured with the Weber law: R 0.3 %, dynamic RMS ≤ 0.6 %). The two runs
    integrate the same initial-value problem (one revolution of transient, one
    recorded), so the comparison is of the time discretisation alone
    (docs/dynamics.md has the study over 32…256 steps)."""
    default = spur.config.solver.steps_per_mesh
    out = []
    for n in (default, 2 * default):
        ds = simulate(spur, 5500.0, "nonlinear", steps_per_mesh=n, max_transient_revolutions=1,
                      record_revolutions=1)
        out.append((float(ds.dynamic_coefficient), ds.bearing_reaction_rms_dynamic.values,
                    float(ds.contact_loss.max())))
    (R1, rms1, loss1), (R2, rms2, _) = out
    assert loss1 > 0.5                          # at the contact-loss resonance
    assert R2 == pytest.approx(R1, rel=1e-2), (R1, R2)
    assert rms2 == pytest.approx(rms1, rel=1e-2), (rms1, rms2)


@pytest.mark.slow
def test_spur_low_speed_converges_with_the_default_time_step(spur):
    """Unmodified spur at 1000 rpm: R is the peak of the tooth modes' ringing after
    each line entry, so the step must resolve the 4.8 kHz mode, not only the mesh
    period. The config's Δt ≤ 8 µs (``solver.max_time_step_us``) gives 289 steps
    per mesh period here; halving both the bound and steps_per_mesh (577 steps)
    changes R and the dynamic (mean-removed) RMS reactions by < 1 % (measured with
    the Weber law: R 0.95 %, dynamic RMS 0.6 %)."""
    from tgear.dynamics.setup import steps_per_mesh_at
    assert steps_per_mesh_at(spur, 1000.0) == 289
    half = build_model(spur.config.with_overrides({
        "solver.max_time_step_us": spur.config.solver.max_time_step * 1e6 / 2,
        "solver.steps_per_mesh": 2 * spur.config.solver.steps_per_mesh}))
    assert steps_per_mesh_at(half, 1000.0) == 577   # ⌈T_m / 4 µs⌉, T_m = 2.308 ms
    out = []
    for m in (spur, half):
        ds = simulate(m, 1000.0, "nonlinear", max_transient_revolutions=1, record_revolutions=1)
        assert int(ds.time_steps_per_mesh) == steps_per_mesh_at(m, 1000.0)
        out.append((float(ds.dynamic_coefficient), ds.bearing_reaction_rms_dynamic.values))
    (R1, rms1), (R2, rms2) = out
    assert R2 == pytest.approx(R1, rel=1e-2), (R1, R2)
    assert rms2 == pytest.approx(rms1, rel=1e-2), (rms1, rms2)


@pytest.mark.slow
def test_nonlinear_bearings_modulate_more_with_imbalance(spur):
    """With the 0.2 mm imbalances at Ω1 = 525 rad/s (the paper's Fig. 7 case) the
    nonlinear films modulate the mesh harmonics far more than the linearised ones
    (measured: m_1 0.0074 vs 0.0005, m_2 0.019 vs 0.0008) and add the 2 f_r line
    (0.09 N vs 0.02 N), the paper's qualitative finding; the RMS stays within 3 %.
    The sidebands are ~1e-3 of the harmonics, below what the default steady-state
    tolerance (0.5 % on R and RMS) guarantees: the slow, heavily damped driveline
    mode (5 Hz, decay 30 ms) leaves 0.1-level spurious indices after 12
    revolutions, so 20 are run (docs/dynamics.md)."""
    out = {}
    for bm in ("linear", "nonlinear"):
        ds = simulate(spur, 5013.38, bm, steps_per_mesh=16, max_transient_revolutions=20,
                      steady_tolerance=1e-5)
        b1 = ds.sel(bearing="B1")
        out[bm] = (b1.modulation_index.values[:2], float(b1.bearing_spectrum.values[4]),
                   float(b1.bearing_reaction_rms))
    (m_lin, r2_lin, rms_lin), (m_nl, r2_nl, rms_nl) = out["linear"], out["nonlinear"]
    assert np.all(m_nl > 5 * m_lin)
    assert r2_nl > 2 * r2_lin
    assert rms_nl == pytest.approx(rms_lin, rel=3e-2)
