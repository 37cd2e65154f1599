"""Time integration on the Craig–Bampton reduced structure (solver.reduction_cutoff_kHz)
against the full model: R and RMS at the spur contact-loss resonance converging
with the cutoff, the batch engine, the state mapping. (The linear closed-form
response of the reduced model is in test_dynamics.py.)
"""

import numpy as np
import pytest

import tgear
from tgear.dynamics.run import run_batch
from tgear.dynamics.setup import continued_state, setup_dynamics
from tgear.dynamics.run import run_dynamics
from tgear.model.assembly import build_model

RUN = dict(max_transient_revolutions=3, record_revolutions=1)


@pytest.fixture(scope="module")
def spur():
    return build_model(tgear.load_config("paper_spur"))


def _rms(traj, n):
    """RMS of the dynamic (mean-removed) bearing reactions over the last n steps."""
    f = traj.bearing_force[-n:]
    return np.sqrt(np.mean(np.sum((f - f.mean(axis=0)) ** 2, -1), 0))


def test_reduced_R_and_rms_converge_to_full_model(spur):
    """At the contact-loss resonance (5500 rpm, nonlinear films and mesh), R and
    the RMS reactions of the reduced model approach the full model's as the
    cutoff rises. Measured at 24 kHz: R +0.23 %, RMS 0.11 % (+0.24 %, 0.12 % with
    the full model's damping projected instead); at 50 kHz +0.02 % / 0.013 %
    (with the projected damping); bounds 0.5 % at 24 kHz (the config
    documentation's claim) and 0.1 % at 50."""
    speed, n = 5500.0, 64
    full = run_dynamics(setup_dynamics(spur, speed, steps_per_mesh=n), **RUN)
    errs = []
    for cut, bound in ((24e3, 5e-3), (50e3, 1e-3)):
        traj = run_dynamics(setup_dynamics(spur, speed, steps_per_mesh=n,
                                           reduction_cutoff_hz=cut), **RUN)
        eR = abs(traj.mesh_force_peak / full.mesh_force_peak - 1)
        eS = float(np.max(np.abs(_rms(traj, 5 * n) / _rms(full, 5 * n) - 1)))
        print("reduced", cut, eR, eS)
        assert eR < bound and eS < bound, (cut, eR, eS)
        errs.append(max(eR, eS))
    assert errs[1] < errs[0]


def test_reduced_batch_equals_reduced_one_speed(spur):
    """The batch engine runs the reduced coordinates too (same scheme, 1e-9)."""
    kw = dict(steps_per_mesh=16, reduction_cutoff_hz=24e3)
    run = dict(max_transient_revolutions=1, record_revolutions=0.5)
    setups = [setup_dynamics(spur, v, **kw) for v in (4000.0, 6000.0)]
    trajs, failures = run_batch(setups, **run)
    assert failures == {}
    one = run_dynamics(setup_dynamics(spur, 6000.0, **kw), **run)
    b = trajs[1]
    for name in ("mesh_force", "bearing_force", "journal_position", "transmission_error"):
        a, c = getattr(one, name), getattr(b, name)
        assert np.max(np.abs(a - c)) < 1e-9 * np.max(np.abs(a)), name
    U, V = b.final_state
    assert U.shape == (spur.n_dof,)  # final states are physical DOFs (continuation)


def test_reduced_state_round_trip_and_continuation(spur):
    s = setup_dynamics(spur, 5000.0, steps_per_mesh=16, reduction_cutoff_hz=24e3)
    U0 = s.static.displacement
    assert np.allclose(s.full(s.U0), U0, rtol=0, atol=1e-8 * np.abs(U0).max())
    assert np.array_equal(s.bearing_dofs, s.index(spur.bearing_dofs))
    # a physical state carried to another speed lands in that speed's coordinates
    s2 = setup_dynamics(spur, 5200.0, steps_per_mesh=16, reduction_cutoff_hz=24e3)
    U, V = continued_state(s2, (U0, np.zeros_like(U0), U0, 5000.0))
    assert U.shape == s2.U0.shape and np.allclose(U, s2.U0, atol=1e-8 * np.abs(U0).max())


def test_reduction_cutoff_validation(spur):
    from tgear.config import ConfigError
    with pytest.raises(ConfigError, match="reduction_cutoff_kHz"):
        tgear.load_config("paper_spur", overrides={"solver.reduction_cutoff_kHz": -3})
    cfg = tgear.load_config("paper_spur", overrides={"solver.reduction_cutoff_kHz": 24})
    s = setup_dynamics(build_model(cfg), 5000.0, steps_per_mesh=16)
    assert s.reduction is not None and abs(s.reduction.frequencies_hz.max()) < 24e3
    s0 = setup_dynamics(build_model(cfg), 5000.0, steps_per_mesh=16, reduction_cutoff_hz=0)
    assert s0.reduction is None


def test_reduction_basis_is_reused_across_speeds_only_when_the_structure_is():
    """Nonlinear mesh and bearings: the structure (M, K, the loads' interior part)
    is the same at every speed, so the second speed reuses the first's basis;
    linear bearings put the speed's film stiffness into K: a new key, a basis
    built again (equal here: the films act on the journals, retained DOFs)."""
    import tgear
    from tgear.dynamics.setup import setup_dynamics
    model = tgear.build_model(tgear.load_config(
        "paper_spur", overrides={"solver.reduction_cutoff_kHz": 24}))
    a, b = (setup_dynamics(model, v, steps_per_mesh=16) for v in (3000.0, 5000.0))
    assert a.reduction is b.reduction and len(model.reductions) == 1
    c, d = (setup_dynamics(model, v, bearing_model="linear", steps_per_mesh=16)
            for v in (3000.0, 5000.0))
    assert c.reduction is not d.reduction and len(model.reductions) == 3
    assert np.allclose(c.reduction.basis, d.reduction.basis, atol=1e-9)


@pytest.mark.parametrize("bearing_model, mesh_model", [("linear", "nonlinear"),
                                                      ("nonlinear", "linear")])
def test_reduced_damping_with_linear_films_or_mesh(spur, bearing_model, mesh_model):
    """Linear films (K_b, C_b in the structure, a basis per speed) or the linear
    mesh (K̄_M in it): the reduced C is the modal damping of (M_r, Tᵀ K_conservative T)
    plus Tᵀ (Ω1 G + C_b) T, every product taken here by the projection
    (Reduction.matrix) — 1e-9 of its largest entry."""
    from tgear.analysis.modal import modal_damping_matrix
    s = setup_dynamics(spur, 5013.38, backend="numpy", reduction_cutoff_hz=24e3,
                       bearing_model=bearing_model, mesh_model=mesh_model)
    lin, red = s.linear, s.reduction
    other = lin.G + (lin.C_bearing if bearing_model == "linear" else 0.0)
    ref = (modal_damping_matrix(red.matrix(lin.M), red.matrix(lin.K_conservative), lin.zeta)
           + red.matrix(other))
    assert np.abs(s.C - ref).max() < 1e-9 * np.abs(ref).max()


def test_reduced_setup_damps_each_reduced_mode_by_zeta(spur):
    """With a cutoff the modal damping is that of the reduced model, ζ on each of
    its flexible modes: Φ_rᵀ (C − Ω1 G_r) Φ_r = diag(2 ζ ω_r) for the modes of
    (M_r, K_r + K̄_M + sym K_b) (1e-10 of the largest entry). Its damped modes in
    [1 Hz, 10 kHz) stay those of the full model (C_modal of all 420 DOFs): the
    63 frequencies within 0.5 % (measured 0.44 %; projecting the full model's
    damping, Tᵀ C T, gives 0.41 %), the damping ratios within 0.003 (0.0020;
    projected 0.0016), at 5013 rpm."""
    import scipy.linalg as sla
    from tgear.analysis.modal import complex_modes
    s = setup_dynamics(spur, 5013.38, backend="numpy", reduction_cutoff_hz=24e3)
    lin, red = s.linear, s.reduction
    w2, phi = sla.eigh(red.matrix(lin.K_conservative), s.M)
    w = np.sqrt(np.clip(w2, 0.0, None))
    d = np.where(w > 2 * np.pi * 1e-2, 2 * lin.zeta * w, 0.0)
    D = phi.T @ (s.C - red.matrix(lin.G)) @ phi
    assert np.abs(D - np.diag(d)).max() < 1e-10 * d.max()
    f, z, lam, _ = complex_modes(lin.M, lin.C_total, lin.K_total)
    fr, zr, lam_r, _ = complex_modes(s.M, s.C + red.matrix_on_retained(lin.C_bearing),
                                     s.K + red.matrix_on_retained(lin.K_mesh + lin.K_bearing))
    band = (f >= 1.0) & (f < 10e3)
    j = np.argmin(np.abs(lam_r[None, :] - lam[band, None]), axis=1)
    assert band.sum() == 63
    assert np.max(np.abs(fr[j] - f[band]) / f[band]) < 5e-3
    assert np.max(np.abs(zr[j] - z[band])) < 3e-3
