"""The compiled steps (tgear.dynamics.march: the kernel tgear.kernels.march and its
NumPy twin tgear.reference.march) against the one-speed Python step
(tgear.dynamics.stepper, through tgear.dynamics.run.run_dynamics).

Both run the same scheme with the same schedule; the kernel groups its products
differently (A⁻¹(c0 M + c1 C) x̃ − A⁻¹C ṽ in one product, Woodbury on the
low-rank tangent with LU factors), so the trajectories agree to rounding
amplified by the dynamics; bound 1e-9 relative.
"""

import numpy as np
import pytest

from tgear.dynamics.run import run_batch, run_dynamics
from tgear.dynamics.setup import setup_dynamics
from tgear.dynamics.events import mesh_period_schedule
from tgear.dynamics.march import CompiledSteps

REL = 1e-9
SERIES = ("mesh_force", "bearing_force", "journal_position", "transmission_error",
          "line_force")


def _rel(a, b):
    """Largest difference relative to the largest value of a."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


@pytest.fixture(scope="module")
def spur(paper_spur_model):
    return paper_spur_model


@pytest.fixture(scope="module")
def helical(paper_helical_model):
    return paper_helical_model


@pytest.fixture(scope="module")
def spur_reduced():
    import tgear
    return tgear.build_model(tgear.load_config(
        "paper_spur", overrides={"solver.reduction_cutoff_kHz": 24}))


def _both(model, speeds, run, **setup_kw):
    """(one-speed runs, batch run) as run_batch returns them."""
    one = {i: run_dynamics(setup_dynamics(model, v, **setup_kw), **run)
           for i, v in enumerate(speeds)}
    setups = [setup_dynamics(model, v, **setup_kw) for v in speeds]
    return (one, {}), run_batch(setups, **run)


def _assert_same(py, co, rel=REL):
    (tp, fp), (tc, fc) = py, co
    assert fp == fc == {}
    assert sorted(tp) == sorted(tc)
    for i in tp:
        a, b = tp[i], tc[i]
        assert a.steps == b.steps
        np.testing.assert_array_equal(a.time, b.time)
        for name in SERIES:
            assert _rel(getattr(a, name), getattr(b, name)) < rel, (i, name)
        assert abs(b.mesh_force_peak / a.mesh_force_peak - 1) < rel
        np.testing.assert_array_equal(a.contact_loss, b.contact_loss)
        assert a.mesh_separated_steps == b.mesh_separated_steps


@pytest.fixture(scope="module")
def spur_weber():
    """Weber's tooth stiffness: the point stiffness varies along the path, so the
    forces depend on θ1 within a contact set and the sub-steps' time shift at
    the contact events matters (the iso law is blind to it)."""
    import tgear
    return tgear.build_model(tgear.load_config(
        "paper_spur", overrides={"solver.reduction_cutoff_kHz": 24,
                                 "mesh.stiffness_model": "weber"}))


@pytest.mark.parametrize("case", ["spur_reduced", "spur", "helical", "spur_weber"])
def test_compiled_steps_equal_the_one_speed_steps(case, request):
    """Two speeds (one near the contact-loss resonance, where contact events are
    resolved), a transient revolution and a recorded one at 32 steps per mesh
    period: every recorded series, the Newton evaluation counts and the contact
    loss agree (the imbalance is on, so the step's forcing columns are used)."""
    model = request.getfixturevalue(case)
    speeds = [3000.0, 5500.0] if case != "helical" else [4000.0]
    run = dict(max_transient_revolutions=1, record_revolutions=0.5)
    _assert_same(*_both(model, speeds, run, steps_per_mesh=32))


def test_compiled_linear_bearings_equal_the_one_speed_steps(spur_reduced):
    """Linear bearings: only the mesh is nonlinear (no journal rows in f_S); the
    film forces are the linearised ones from the kernel's journal states."""
    run = dict(max_transient_revolutions=0.5, record_revolutions=0.5)
    _assert_same(*_both(spur_reduced, [4000.0], run, steps_per_mesh=32,
                        bearing_model="linear"))


def test_kernel_and_numpy_twin_agree(spur_reduced):
    """The same chunk of steps by the kernel and by its NumPy twin, from the same
    packed arrays: the states, the step records and the Newton counts agree."""
    outs = []
    for backend in ("taichi", "numpy"):
        setups = [setup_dynamics(spur_reduced, v, steps_per_mesh=16, backend=backend)
                  for v in (3000.0, 5500.0)]
        cs = CompiledSteps(setups, 200)
        rows = cs.advance(np.array([0, 1]), 0, 200).copy()
        rows2 = cs.advance(np.array([1]), 200, 100).copy()   # one speed, a later chunk
        outs.append((rows, rows2, cs.uva.copy(), cs.ctrl.copy()))
    (r1, r2, st, ct), (n1, n2, nst, nct) = outs
    assert np.all(ct[:, 1] == 0) and np.all(nct[:, 1] == 0)
    np.testing.assert_array_equal(ct[:, 2:], nct[:, 2:])     # evaluations, keys, stores
    # U and V to rounding (1e-12, 5e-11 observed); the accelerations of the restarts
    # cancel K u and C v against the loads: 3e-9 observed, bound 1e-7
    assert _rel(st[:, 0], nst[:, 0]) < REL and _rel(st[:, 1], nst[:, 1]) < REL
    assert _rel(st[:, 2], nst[:, 2]) < 1e-7
    from tgear.dynamics.march import out_layout
    peak = out_layout(len(spur_reduced.bearings), spur_reduced.mesh.n_lines)["peak"]
    for a, b in ((r1, n1), (r2, n2)):
        assert _rel(a[..., :peak], b[..., :peak]) < REL       # every recorded quantity
        events = a[..., peak] > -1e299                         # the steps with events
        assert events.any()
        np.testing.assert_array_equal(events, b[..., peak] > -1e299)
        assert _rel(a[..., peak][events], b[..., peak][events]) < REL


def test_schedule_covers_each_step(spur):
    """The sub-steps of every step of the mesh period tile [0, 1] in order, their
    keys are their lengths, events restart inside and the last restarts at the
    step's end (tgear.dynamics.events.substeps, as a table)."""
    s = setup_dynamics(spur, 5000.0, steps_per_mesh=32)
    sched, keys = mesh_period_schedule(s)
    assert keys[0] == 1.0 and len(set(keys)) == len(keys)
    n_events = 0
    for p in range(s.steps_per_mesh):
        subs = sched[p, 1:1 + 6 * int(sched[p, 0])].reshape(-1, 6)
        assert subs[0, 1] == 0.0 and subs[-1, 2] == 1.0
        np.testing.assert_array_equal(subs[1:, 1], subs[:-1, 2])
        for key, u0, u, shift, roff, kind in subs:
            assert keys[int(key)] == round(u - u0, 9)
        n_events += int(np.sum(subs[:, 5] == 1))
        if len(subs) > 1:
            assert subs[-1, 5] in (1, 2)
    assert n_events == len(s.event_phases)


def test_a_speed_the_kernel_cannot_step_leaves_the_batch(spur_reduced):
    """A journal pushed out of its clearance (a large force added to the constant
    loads of one speed) stops that speed inside the kernel: it leaves the batch
    with the reason, to be rerun by the one-speed steps; the other speed finishes,
    and its trajectory equals the one-speed steps'."""
    def setups():
        out = [setup_dynamics(spur_reduced, v, steps_per_mesh=16) for v in (3000.0, 4000.0)]
        jx = out[1].bearing_dofs[0, 0]
        out[1].F_const[jx] += 5e6
        return out
    run = dict(max_transient_revolutions=0.5, record_revolutions=0.5)
    one = run_dynamics(setups()[0], **run)
    tc, fc = run_batch(setups(), **run)
    assert sorted(tc) == [0] and sorted(fc) == [1]
    assert fc[1][0] is True and "4000.0 rpm" in fc[1][1]     # rerun by the one-speed steps
    assert "clearance" in fc[1][1] or "Newton" in fc[1][1]
    for name in SERIES:
        assert _rel(getattr(one, name), getattr(tc[0], name)) < REL




def test_a_non_finite_state_stops_that_speed_in_the_kernel(spur_reduced):
    """A NaN put into one speed's state between two chunks: the kernel's Newton sees
    non-finite journal outputs (tested on the bits, not by Taichi's fast-math
    float tests), marks that speed failed in its first step of the chunk, and the
    other speed steps on with finite states."""
    setups = [setup_dynamics(spur_reduced, v, steps_per_mesh=16) for v in (3000.0, 4000.0)]
    cs = CompiledSteps(setups, 100)
    cs.advance(np.array([0, 1]), 0, 50)
    cs.uva[1, 0, 0] = np.nan
    before = cs.ctrl[1, 2]
    rows = cs.advance(np.array([0, 1]), 50, 50)
    assert cs.ctrl[1, 1] == 2 and not cs.alive[1] and "Newton" in cs.failed[1]
    assert cs.ctrl[1, 2] - before <= 2       # one evaluation per attempt, not max_iter
    assert cs.alive[0] and np.all(np.isfinite(rows[0])) and np.all(np.isfinite(cs.uva[0]))
