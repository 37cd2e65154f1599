"""Geometric eccentricity (run-out) of the gear bodies: a once-per-revolution
separation on every contact point (Velex & Maatar 1996), against its closed form in
the quasi-static transmission error, between the kernels and their twins, and on
every time-stepping engine."""

import math

import numpy as np
import pytest

from tgear import build_model, load_config, simulate, solve_static
from tgear.model.loads import static_loads
from tgear.elements.mesh import quasi_static_te
from tgear.dynamics.periodic import forcing_period_meshes
from tgear.analysis.static import static_states, transmission_error

E1, PHASE1, E2 = 20e-6, 30.0, 5e-6


def _config(name="paper_spur", **over):
    return load_config(name, overrides={"gear.runout_pinion_um": E1 * 1e6,
                                        "gear.runout_phase_pinion_deg": PHASE1, **over})


def _first_harmonic(signal):
    X = np.fft.rfft(signal) / len(signal)
    return 2 * abs(X[1]), float(np.angle(X[1]))


@pytest.mark.parametrize("name", ["paper_spur", "paper_helical"])
def test_rigid_quasi_static_te_carries_e_once_per_revolution(name):
    """Sampled once per mesh period at one mesh phase, the TE of rigid bodies is a
    constant plus the run-out term TE = c − e sin(θ1 + φ1 + α_t): amplitude e along
    the transverse line of action (the normal separation is e cos β_b), 1e-9."""
    mesh = build_model(_config(name)).mesh
    alpha = mesh.pair.operating_pressure_angle
    theta = (0.3 + np.arange(mesh.z1)) * mesh.mesh_angle
    te = quasi_static_te(mesh, 255.0, theta).te
    amp, _ = _first_harmonic(te)
    assert amp == pytest.approx(E1, rel=1e-9)
    expected = -E1 * np.sin(theta + math.radians(PHASE1) + alpha)
    np.testing.assert_allclose(te - te.mean(), expected, atol=1e-9 * E1 + 1e-15)


def test_gear_runout_once_per_gear_revolution():
    """A gear eccentricity: amplitude e2 at the gear's rotation frequency, sampled
    once per mesh period over one gear revolution (Z2 mesh periods), 1e-9."""
    cfg = load_config("paper_spur", overrides={"gear.runout_gear_um": E2 * 1e6})
    mesh = build_model(cfg).mesh
    theta = (0.3 + np.arange(mesh.z2)) * mesh.mesh_angle
    amp, _ = _first_harmonic(quasi_static_te(mesh, 255.0, theta).te)
    assert amp == pytest.approx(E2, rel=1e-9)


def test_flexible_quasi_static_te_once_per_revolution():
    """The full model (shafts on their films) at one mesh phase of every mesh period
    of a pinion revolution: the once-per-revolution TE amplitude is e within 1 %."""
    model = build_model(_config())
    omega1 = 3000.0 * math.pi / 30
    st = solve_static(model, 3000.0)
    theta = (0.3 + np.arange(model.gear_pair.z1)) * model.mesh.mesh_angle
    U, _ = static_states(model, omega1, theta, st.displacement, static_loads(model))
    te = np.array([transmission_error(model, u) for u in U])
    amp, _ = _first_harmonic(te)
    assert amp == pytest.approx(E1, rel=0.01)


def test_kernel_and_twin_with_runout():
    """Taichi mesh kernel against its NumPy twin with both run-outs, 1e-12."""
    model = build_model(_config(**{"gear.runout_gear_um": E2 * 1e6}))
    mesh = model.mesh
    q = np.repeat(solve_static(model, 3000.0).displacement[mesh.dofs][None], 6, axis=0)
    theta = np.linspace(0.1, 17.0, 6)
    a = mesh.evaluate(q, theta, backend="numpy")
    b = mesh.evaluate(q, theta, backend="taichi")
    np.testing.assert_allclose(b.gen_force, a.gen_force, rtol=0, atol=1e-12 * np.abs(a.gen_force).max())
    np.testing.assert_allclose(b.K, a.K, rtol=0, atol=1e-12 * np.abs(a.K).max())
    np.testing.assert_allclose(b.delta, a.delta, rtol=0, atol=1e-12 * np.abs(a.delta).max())


def test_runout_sets_the_forcing_period_and_is_zero_mean():
    base = build_model(load_config("paper_spur")).mesh
    model = build_model(_config(**{"operating.imbalance_pinion_mm": 0.0,
                                   "operating.imbalance_gear_mm": 0.0}))
    assert forcing_period_meshes(model, imbalance=False) == model.gear_pair.z1
    theta = np.linspace(0.0, 2 * math.pi, 4001)[:-1]
    assert abs(model.mesh.runout_separation(theta).mean()) < 1e-18
    assert not base.has_runout and model.mesh.has_runout


FAST = {"solver.reduction_cutoff_kHz": 24.0, "solver.steps_per_mesh": 32,
        "solver.max_time_step_us": 1000.0, "solver.steady_state": "transient",
        "operating.imbalance_pinion_mm": 0.0, "operating.imbalance_gear_mm": 0.0}


def test_runout_on_every_engine():
    """The driver, the NumPy twins and the compiled steps give the same run with a
    pinion run-out (1e-9 of the mesh force); the mesh-force spectrum has its
    once-per-revolution line, which the error-free mesh does not."""
    cfg = _config(**FAST)
    model = build_model(cfg)
    kw = dict(record_revolutions=1.0, max_transient_revolutions=1.0)
    ds = {e: simulate(model, 4000.0, engine=e, **kw) for e in ("python", "compiled")}
    twin = simulate(model, 4000.0, engine="numpy", **kw)
    assert ds["compiled"].attrs["engine"] == "compiled"
    ref = ds["python"]["mesh_force"].values
    for other in (ds["compiled"], twin):
        np.testing.assert_allclose(other["mesh_force"].values, ref, rtol=0,
                                   atol=1e-9 * np.abs(ref).max())
    plain = simulate(build_model(load_config("paper_spur", overrides=FAST)), 4000.0,
                     engine="python", **kw)
    line = ds["python"]["mesh_force_spectrum"].sel(order=1.0, method="nearest")
    assert float(line) > 100 * float(plain["mesh_force_spectrum"].sel(order=1.0, method="nearest"))
