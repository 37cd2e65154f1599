"""Continuation between speeds: a speed may start from the final state of its
neighbour (``tgear.sweep(..., continuation=True)``) instead of the static state at
rest. The steady state does not depend on where the transient started: after the
same number of revolutions the two agree to the steady-state tolerance."""

from __future__ import annotations

import numpy as np
import pytest

import tgear
from tgear.dynamics.setup import continued_state, setup_dynamics

OPTS = dict(steps_per_mesh=16, max_transient_revolutions=3, record_revolutions=1)


@pytest.fixture(scope="module")
def model():
    return tgear.build_model(tgear.load_config("paper_spur"))


def test_continued_state_keeps_the_elastic_part_and_scales_velocities(model):
    s = setup_dynamics(model, 4000.0, steps_per_mesh=16)
    U_prev = s.static.displacement + 1e-6
    V_prev = np.full_like(U_prev, 2e-3)
    static_prev = s.static.displacement - 2e-6
    U, V = continued_state(s, (U_prev, V_prev, static_prev, 2000.0))
    np.testing.assert_allclose(U - s.static.displacement, 3e-6, rtol=1e-9)
    np.testing.assert_allclose(V, 4e-3, rtol=1e-12)


def test_continuation_reaches_the_same_steady_state(model):
    """From the final state of 3000 rpm (continued_state) the run at 3250 rpm ends in
    the steady state of a run from rest: R and the RMS bearing reactions within the
    steady-state tolerance, though the records start elsewhere."""
    from tgear.dynamics import run_dynamics
    run = dict(max_transient_revolutions=3, record_revolutions=1)
    s0 = setup_dynamics(model, 3000.0, steps_per_mesh=16)
    s1 = setup_dynamics(model, 3250.0, steps_per_mesh=16)
    U, V = run_dynamics(s0, **run).final_state
    fresh = run_dynamics(s1, **run)
    cont = run_dynamics(s1, initial=continued_state(s1, (U, V, s0.static.displacement, 3000.0)),
                        **run)
    tol = model.config.solver.steady_tolerance

    def summary(tr):
        return (tr.mesh_force_peak / s1.static.mesh_force,
                np.sqrt(np.mean(np.sum(tr.bearing_force ** 2, -1), 0)))
    (R0, rms0), (R1, rms1) = summary(fresh), summary(cont)
    assert R1 == pytest.approx(R0, rel=tol)
    np.testing.assert_allclose(rms1, rms0, rtol=tol)
    assert cont.transient_revolutions <= fresh.transient_revolutions
    # it did start elsewhere: the first recorded samples differ
    assert not np.array_equal(cont.mesh_force, fresh.mesh_force)


def test_sweep_with_continuation(model):
    speeds = [3000.0, 3250.0]
    a = tgear.sweep(model, speeds, "nonlinear", critical_speeds=False, **OPTS)
    b = tgear.sweep(model, speeds, "nonlinear", critical_speeds=False, continuation=True, **OPTS)
    tol = model.config.solver.steady_tolerance
    np.testing.assert_array_equal(a.dynamic_coefficient[0], b.dynamic_coefficient[0])
    np.testing.assert_allclose(b.dynamic_coefficient, a.dynamic_coefficient, rtol=tol)
    assert b.attrs["continuation"] and not a.attrs["continuation"]


def test_sweep_with_speed_dependent_steps_stacks_the_spectra():
    """With ``solver.max_time_step_us`` the low speeds get more steps per mesh period,
    hence longer spectra on the same order grid: the sweep cuts them to the shortest
    (the lowest Nyquist order) and keeps the steps used per speed."""
    cfg = tgear.load_config("paper_spur", overrides={
        "solver.steps_per_mesh": 8, "solver.max_time_step_us": 100.0})
    model = tgear.build_model(cfg)
    ds = tgear.sweep(model, [1000.0, 3000.0], "linear", critical_speeds=False,
                     max_transient_revolutions=0, record_revolutions=1)
    assert list(ds.time_steps_per_mesh.values) == [24.0, 8.0]
    n_short = 26 * 8 // 2 + 1                      # rfft bins of one revolution at 8 steps
    assert ds.sizes["order"] == n_short
    np.testing.assert_allclose(ds.order.values, np.arange(n_short), atol=1e-9)
    assert np.isfinite(ds.bearing_spectrum.values).all()
