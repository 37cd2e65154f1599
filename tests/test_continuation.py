"""Continuation between speeds: a speed may start from the final state of its
neighbour (``tgear.sweep(..., continuation=True)``) instead of the static state at
rest. The steady state does not depend on where the transient started: after the
same number of revolutions the two agree to the steady-state tolerance."""

from __future__ import annotations

import numpy as np
import pytest

import tgear
from tgear.dynamics.setup import continued_state, setup_dynamics
from tgear.runs.options import RunOptions
from tgear.runs.sweep import _simulate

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
    opts = RunOptions(**OPTS)
    _, state = _simulate(model, 3000.0, "nonlinear", opts)
    fresh, _ = _simulate(model, 3250.0, "nonlinear", opts)
    cont, _ = _simulate(model, 3250.0, "nonlinear", opts, previous=state)
    assert cont.attrs["continued_from_rpm"] == 3000.0
    assert np.isnan(fresh.attrs["continued_from_rpm"])
    tol = model.config.solver.steady_tolerance
    assert float(cont.dynamic_coefficient) == pytest.approx(float(fresh.dynamic_coefficient),
                                                             rel=tol)
    np.testing.assert_allclose(cont.bearing_reaction_rms, fresh.bearing_reaction_rms, rtol=tol)
    # it did start elsewhere: the first recorded samples differ
    assert not np.array_equal(cont.mesh_force.values, fresh.mesh_force.values)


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
