"""The condensed Newton's nonlinear forces in one launch (tgear.kernels.forces)
against its NumPy twin (tgear.reference.forces) and against the separate mesh and
bearing evaluations it replaces on the solver's hot path."""

import numpy as np
import pytest

from tgear.elements.bearing import BearingBatch, BearingError
from tgear.config import load_config
from tgear.dynamics.forces import SpeedForces, forces_workspace
from tgear.dynamics.setup import setup_dynamics
from tgear.kernels.forces import ForcesWorkspace as KernelWorkspace
from tgear.model.assembly import build_model
from tgear.reference.forces import ForcesWorkspace as TwinWorkspace

REL = 1e-12


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.fixture(scope="module", params=["paper_spur", "paper_helical"])
def case(request):
    model = build_model(load_config(request.param))
    s = setup_dynamics(model, model.config.operating.speed, steps_per_mesh=32)
    return model, s


def _states(s, m, seed=0):
    """m states about the static one: θ1 spread over mesh periods, small
    perturbations of x_S, journal velocities, speeds around the setup's."""
    rng = np.random.default_rng(seed)
    x0 = s.U0[s.nl_dofs]
    x = x0 + 2e-7 * rng.standard_normal((m, len(x0)))
    v = 2e-3 * rng.standard_normal((m, len(x0)))
    theta = rng.uniform(0.0, 3.0, m)
    omega = s.omega1 * rng.uniform(0.5, 1.5, m)
    return theta, omega, x, v


def _fill(ws, theta, omega, x, v):
    ws.theta[:], ws.omega[:], ws.x[:], ws.v[:] = theta, omega, x, v
    ws.launch()
    return ws


def test_kernel_matches_twin(case):
    """Every output of the launch (f_S, journal Jacobians, film forces, status,
    the mesh's slice sums, line forces, counts, F_mesh) agrees with the twin."""
    model, s = case
    sites = model.bearings
    args = (model.mesh, [b.bearing for b in sites], [b.spin for b in sites], 5)
    states = _states(s, 5)
    k = _fill(KernelWorkspace(*args), *states)
    t = _fill(TwinWorkspace(*args), *states)
    for name in ("f", "J", "film"):
        assert _rel(getattr(k, name), getattr(t, name)) < REL, name
    assert np.array_equal(k.status, t.status) and not k.status.any()
    for name in ("slice_sums", "line_force", "total_force"):
        assert _rel(getattr(k.mesh_ws, name), getattr(t.mesh_ws, name)) < REL, name
    assert np.array_equal(k.mesh_ws.counts, t.mesh_ws.counts)
    assert k._launch.__name__ == "prepared"      # the hot path's launch, not the fallback


def test_equals_the_separate_mesh_and_bearing_evaluations(case):
    """f_S = [Σ f V of the mesh (GearMesh.evaluate), −F of each journal
    (BearingBatch)], the Jacobians −∂F/∂(x, y, ẋ, ẏ), the counts those of the
    mesh state: a second evaluation path for each output."""
    model, s = case
    theta, omega, x, v = _states(s, 3, seed=1)
    ws = _fill(forces_workspace(model.mesh, model.bearings, "taichi", 3), theta, omega, x, v)
    nm, nb = model.mesh.n_dofs, len(model.bearings)
    bb = BearingBatch([b.bearing for b in model.bearings], 3)
    st = np.zeros((nb, 3, 5))
    st[:, :, 0:2] = x[:, nm:].reshape(3, nb, 2).transpose(1, 0, 2)
    st[:, :, 2:4] = v[:, nm:].reshape(3, nb, 2).transpose(1, 0, 2)
    st[:, :, 4] = np.outer([b.spin for b in model.bearings], omega)
    F, J = bb.evaluate(st)
    for j in range(3):
        U = s.U0.copy()
        U[s.nl_dofs] = x[j]
        ms = model.mesh.evaluate(U, theta[j], backend="numpy", need_K=False)
        assert _rel(ws.f[j, :nm], ms.gen_force) < REL
        assert abs(ws.mesh_ws.total_force[j] - ms.total_force) < REL * abs(ms.total_force)
        assert ws.mesh_ws.counts[j, 0] == np.count_nonzero(ms.stiffness > 0)
        assert ws.mesh_ws.counts[j, 1] == np.count_nonzero(ms.active)
        assert _rel(ws.mesh_ws.line_force[j], ms.force.sum(axis=-1)) < REL
        assert _rel(ws.f[j, nm:], -F[:, j].ravel()) < REL
        assert _rel(ws.J[j], -J[:, j]) < REL


@pytest.mark.parametrize("backend", ["taichi", "numpy"])
def test_linear_mesh_or_linear_bearings(case, backend):
    """Without a mesh block (linear mesh) or without journals (linear bearings) the
    launch computes the other part alone, as the full launch does."""
    model, s = case
    theta, omega, x, v = _states(s, 2, seed=2)
    nm = model.mesh.n_dofs
    full = _fill(forces_workspace(model.mesh, model.bearings, backend, 2), theta, omega, x, v)
    journals = _fill(forces_workspace(None, model.bearings, backend, 2), theta, omega,
                     x[:, nm:], v[:, nm:])
    mesh = _fill(forces_workspace(model.mesh, [], backend, 2), theta, omega, x[:, :nm], v[:, :nm])
    assert _rel(journals.f, full.f[:, nm:]) < REL and _rel(journals.J, full.J) < REL
    assert _rel(mesh.f, full.f[:, :nm]) < REL
    assert _rel(mesh.mesh_ws.slice_sums, full.mesh_ws.slice_sums) < REL


@pytest.mark.parametrize("backend", ["taichi", "numpy"])
def test_journal_on_the_clearance_circle_is_a_bearing_error(case, backend):
    """A journal at ε ≥ 1 sets the state's status, and the solver's forces raise
    the BearingError naming the bearing and ε, as BearingBatch words it."""
    import dataclasses
    model, s = case
    sd = dataclasses.replace(s, backend=backend)
    forces = SpeedForces(sd)
    xs = s.U0[s.nl_dofs].copy()
    j = len(s.mesh_pos) + 2           # the second journal's u_x
    name = model.bearings[1].name
    xs[j], xs[j + 1] = 1.01 * model.bearings[1].bearing.clearance, 0.0
    with pytest.raises(BearingError, match=rf"{name!r}.*ε = 1\.01"):
        forces(xs, np.zeros_like(xs), 0.0)
    assert forces.ws.status[0] == 1.0 and forces.ws.status_b[0, 1] == 1.0


def test_solver_forces_tangent_is_the_twins(case):
    """SpeedForces on either backend: the same f_S and reduced tangents."""
    import dataclasses
    model, s = case
    xs = s.U0[s.nl_dofs] * 1.001
    vs = np.full(len(xs), 1e-3)
    out = {}
    for backend in ("taichi", "numpy"):
        f, tangent = SpeedForces(dataclasses.replace(s, backend=backend))(xs, vs, 2.5e-4)
        dx, dv = tangent()
        out[backend] = (f.copy(), dx.copy(), dv.copy())
    for a, b in zip(out["taichi"], out["numpy"]):
        assert _rel(a, b) < REL


@pytest.mark.parametrize("backend", ["taichi", "numpy"])
def test_non_finite_or_overflowing_journal_is_a_bearing_error(case, backend):
    """A non-finite journal state, or a finite one whose film force overflows, is a
    BearingError naming the bearing on both backends (the kernel cannot test for
    NaN itself: the solver's forces test the journals' outputs)."""
    import dataclasses
    model, s = case
    forces = SpeedForces(dataclasses.replace(s, backend=backend))
    nm = len(s.mesh_pos)
    xs = s.U0[s.nl_dofs].copy()
    vs = np.zeros_like(xs)
    name = model.bearings[0].name
    xs[nm] = np.nan
    with pytest.raises(BearingError, match=rf"{name!r}.*non-finite input"):
        forces(xs, vs, 0.0)
    xs[nm] = s.U0[s.nl_dofs][nm]
    vs[nm] = 1e300
    with np.errstate(all="ignore"), pytest.raises(BearingError, match=rf"{name!r}.*overflowed"):
        forces(xs, vs, 0.0)
