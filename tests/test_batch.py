"""The lock-step batch of speeds (tgear.dynamics.batch) against the one-speed driver.

The batch runs the same Newmark–Newton step, with the products grouped
differently (A⁻¹(c0 M + c1 C) x̃ − A⁻¹C ṽ in one product instead of A⁻¹ applied
to the assembled right-hand side, and the Newton matrix by Woodbury on the
low-rank tangent): the two drivers are independent implementations of one
scheme and must agree to rounding, amplified by the dynamics. Observed: 3e-12
on the mesh force and 1.4e-11 on the film forces over two revolutions of the
paper's spur model; bound 1e-9 relative.
"""

import numpy as np
import pytest
import xarray as xr

from tgear.dynamics.batch import batch_key
from tgear.dynamics.run import run_batch
from tgear.dynamics.run import run_dynamics
from tgear.dynamics.setup import setup_dynamics
from tgear.runs.sweep import sweep

RUN = dict(max_transient_revolutions=2, record_revolutions=1)
REL = 1e-9


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


@pytest.fixture(scope="module")
def spur():
    import tgear
    return tgear.build_model(tgear.load_config("paper_spur"))


@pytest.fixture(scope="module")
def helical():
    import tgear
    return tgear.build_model(tgear.load_config("paper_helical"))


@pytest.mark.parametrize("bearing_model", ["nonlinear", "linear"])
def test_batch_equals_one_speed_driver(spur, bearing_model):
    """Three speeds around the contact-loss resonance (events resolved, contact
    lost near 5500 rpm), 32 steps per mesh period: every recorded series agrees."""
    speeds = [5000.0, 5500.0, 6000.0]
    setups = [setup_dynamics(spur, v, bearing_model=bearing_model, steps_per_mesh=32)
              for v in speeds]
    trajs, failures = run_batch(setups, **RUN)
    assert failures == {}
    for i, v in enumerate(speeds):
        one = run_dynamics(setup_dynamics(spur, v, bearing_model=bearing_model,
                                          steps_per_mesh=32), **RUN)
        b = trajs[i]
        assert b.steps == one.steps and b.transient_revolutions == one.transient_revolutions
        np.testing.assert_array_equal(b.time, one.time)
        for name in ("mesh_force", "bearing_force", "journal_position", "transmission_error",
                     "line_force"):
            assert _rel(getattr(one, name), getattr(b, name)) < REL, (v, name)
        assert abs(b.mesh_force_peak / one.mesh_force_peak - 1) < REL
        np.testing.assert_array_equal(b.contact_loss > 0, one.contact_loss > 0)


def test_batch_composition_changes_a_speed_by_rounding_only(spur):
    """A speed alone or with others: NumPy's stacked products take other BLAS paths
    for other stack sizes (observed 4e-13 relative), nothing more."""
    setups = [setup_dynamics(spur, v, steps_per_mesh=16) for v in (3000.0, 4000.0)]
    run = dict(max_transient_revolutions=1, record_revolutions=0.5)
    both, _ = run_batch(setups, **run)
    alone, _ = run_batch([setup_dynamics(spur, 4000.0, steps_per_mesh=16)], **run)
    assert _rel(alone[0].mesh_force, both[1].mesh_force) < 1e-10
    assert _rel(alone[0].bearing_force, both[1].bearing_force) < 1e-10


def test_mesh_tangent_low_rank(spur, helical):
    """K_M = Q D Qᵀ (GearMesh.tangent_basis, D from the forces kernel's slice sums:
    tangent_from_sums) equals the NumPy twin's assembled K_M, spur and helical
    (where the ξ-weighted sums S1, S2 enter)."""
    from tgear.dynamics.forces import BatchForces as _BatchForces
    for name, model in (("spur", spur), ("helical", helical)):
        s = setup_dynamics(model, 5013.0, steps_per_mesh=32)
        fo = _BatchForces([s])
        q = s.static.displacement[model.mesh.dofs] * 1.01
        xs = np.zeros((1, len(s.nl_dofs)))
        xs[0, :fo.nm] = q
        xs[0, fo.nm:] = s.static.displacement[s.nl_dofs[fo.nm:]]
        fo(np.array([0]), xs, np.zeros_like(xs), np.array([1.234e-4]))
        ref = model.mesh.evaluate(_full(s, q), s.omega1 * 1.234e-4, backend="numpy").K
        K = fo.Q @ fo.mesh_tangent(np.array([0]))[0] @ fo.Q.T
        assert np.max(np.abs(K - ref)) < 1e-12 * np.max(np.abs(ref))


def _full(s, q):
    U = s.static.displacement.copy()
    U[s.model.mesh.dofs] = q
    return U


def test_tangent_from_sums_table_and_direct_agree(spur, helical, monkeypatch):
    """The per-slice outer-product table and the direct products (the fallback for
    fine grids) give the same reduced tangent."""
    import tgear.elements.mesh as mesh_module
    rng = np.random.default_rng(3)
    for model in (spur, helical):
        S = rng.uniform(0.0, 1e8, (2, 3, model.mesh.n_slices))
        table = model.mesh.tangent_from_sums(S)
        monkeypatch.setattr(mesh_module, "SLICE_PRODUCTS_MAX", 0)
        direct = model.mesh.tangent_from_sums(S)
        monkeypatch.undo()
        assert np.max(np.abs(table - direct)) < 1e-12 * np.max(np.abs(direct))


def test_mesh_basis_helical(helical):
    """The helical mesh (B ≠ 0): the tangent basis spans [A; B] and reproduces K_M."""
    model = helical
    Q, At, Bt = model.mesh.tangent_basis()
    W = np.vstack([model.mesh.A, model.mesh.B])
    assert np.allclose(W @ Q @ Q.T, W, atol=1e-12 * np.abs(W).max())
    from tgear.dynamics.forces import BatchForces as _BatchForces
    s = setup_dynamics(model, 5013.0)
    fo = _BatchForces([s])
    xs = s.static.displacement[s.nl_dofs][None].copy()
    fo(np.array([0]), xs, np.zeros_like(xs), np.array([3e-4]))
    ref = model.mesh.evaluate(s.static.displacement, s.omega1 * 3e-4, backend="numpy").K
    K = fo.Q @ fo.mesh_tangent(np.array([0]))[0] @ fo.Q.T
    assert np.max(np.abs(K - ref)) < 1e-12 * np.max(np.abs(ref))


def test_batched_sweep_equals_serial_sweep(spur):
    """sweep(batch=3) over 4 speeds (a batch of 3, then 1) equals the serial sweep."""
    speeds = [2000.0, 3000.0, 4000.0, 5000.0]
    kw = dict(steps_per_mesh=16, max_transient_revolutions=1, record_revolutions=1,
              critical_speeds=False)
    seen = []
    a = sweep(spur, speeds, **kw)
    b = sweep(spur, speeds, batch=3, progress=lambda d, n, v: seen.append(d), **kw)
    assert list(b.status.values) == ["ok"] * 4 and b.attrs["batch"] == 3
    assert seen[-1] == 4
    for name in ("dynamic_coefficient", "bearing_reaction_rms", "harmonic_amplitude"):
        xr.testing.assert_allclose(a[name], b[name], rtol=REL)


def test_batch_groups_by_key_and_refuses_mixed(spur):
    s1 = setup_dynamics(spur, 3000.0, steps_per_mesh=16)
    s2 = setup_dynamics(spur, 3000.0, steps_per_mesh=32)
    assert batch_key(s1) != batch_key(s2)
    with pytest.raises(ValueError, match="batch_key"):
        run_batch([s1, s2])


def test_batch_and_continuation_refused(spur):
    from tgear.config import ConfigError
    with pytest.raises(ConfigError, match="continuation"):
        sweep(spur, [3000.0, 4000.0], batch=2, continuation=True, critical_speeds=False,
              steps_per_mesh=16, max_transient_revolutions=1, record_revolutions=0.5)


def test_cli_batch_validation(tmp_path):
    from tgear.app.cli import main
    code = main(["sweep", "--batch", "-2", "--speeds-rpm", "3000", "--out", str(tmp_path / "o"),
                 "--quiet"])
    assert code == 2 and not (tmp_path / "o" / "sweep.nc").exists()


def test_batch_speeds_share_a_step_count(spur):
    """At low speed the time-step bound gives every speed its own count
    (289, 236, 199, 172, 152, 136, then the config's 128): consecutive speeds
    within BATCH_STEP_SPREAD share a batch at the largest count."""
    from tgear.dynamics.setup import steps_per_mesh_at
    from tgear.runs.sweep import BATCH_STEP_SPREAD, batch_speeds
    speeds = list(np.linspace(1000, 8000, 32))
    counts = [steps_per_mesh_at(spur, v) for v in speeds]
    rest, groups = speeds, []
    while rest:
        chunk, n = batch_speeds(spur, rest, 16)
        own = counts[len(speeds) - len(rest):][:len(chunk)]
        assert n == max(own) and max(own) <= BATCH_STEP_SPREAD * min(own)
        groups.append((len(chunk), n))
        rest = rest[len(chunk):]
    assert groups[0] == (2, 289) and groups[-1][1] == 128
    assert max(g[0] for g in groups) == 16   # 1452 … 4387 rpm (152 … 128) at 152
    assert sum(g[0] for g in groups) == 32
    assert batch_speeds(spur, [3000.0, 4000.0], 16, steps_per_mesh=16) == ([3000.0, 4000.0], 16)




def test_speed_the_compiled_steps_drop_is_rerun_alone(spur, monkeypatch):
    """The same with the compiled steps: a speed dropped after a chunk is rerun by
    the one-speed driver (its row equals the serial sweep's exactly)."""
    import tgear.dynamics.march as tm
    kw = dict(steps_per_mesh=16, max_transient_revolutions=1, record_revolutions=1,
              critical_speeds=False)
    speeds = [3000.0, 4000.0]
    serial = sweep(spur, speeds, **kw)
    advance = tm.CompiledSteps.advance
    calls = {"n": 0}

    def failing(self, idx, n0, N):
        rows = advance(self, idx, n0, N)
        calls["n"] += 1
        if calls["n"] == 1:
            self.ls.drop(np.array([1]), "injected")
        return rows
    monkeypatch.setattr(tm.CompiledSteps, "advance", failing)
    batched = sweep(spur, speeds, batch=2, **kw)
    assert calls["n"] > 1 and list(batched.status.values) == ["ok", "ok"]
    a, b = serial.sel(speed_rpm=4000.0), batched.sel(speed_rpm=4000.0)
    assert float(a.dynamic_coefficient) == float(b.dynamic_coefficient)
    np.testing.assert_array_equal(a.bearing_reaction_rms, b.bearing_reaction_rms)
    assert abs(float(batched.dynamic_coefficient.sel(speed_rpm=3000.0))
               / float(serial.dynamic_coefficient.sel(speed_rpm=3000.0)) - 1) < REL
    # the rerun is the one-speed steps' even where the config prefers the compiled steps
    import tgear
    compiled = tgear.build_model(spur.config.with_overrides({"solver.engine": "compiled"}))
    calls["n"] = 0
    c = sweep(compiled, speeds, batch=2, **kw).sel(speed_rpm=4000.0)
    assert float(c.dynamic_coefficient) == float(a.dynamic_coefficient)


def test_cancel_keeps_the_finished_speeds(spur):
    """A cancel during a batch stops it; the speeds finished before are kept."""
    import threading
    cancel = threading.Event()
    got = []

    def on_result(speed, ds):
        got.append(speed)
        cancel.set()
    kw = dict(steps_per_mesh=16, max_transient_revolutions=1, record_revolutions=1,
              critical_speeds=False)
    # 2 speeds per batch: the first batch finishes both in the same step, then the
    # cancel stops the second batch before it starts
    out = sweep(spur, [3000.0, 3100.0, 3200.0, 3300.0], batch=2, cancel=cancel,
                on_result=on_result, **kw)
    assert 1 <= len(out.speed_rpm) < 4 and len(got) == len(out.speed_rpm)
    assert all(out.status.values == "ok")


def test_reduced_tangent_is_the_kernel_tangent_over_a_mesh_period(spur, helical):
    """GearMesh.reduced_tangent: Q D Qᵀ equals the NumPy twin's assembled K_M at 8
    positions over a mesh period, with partial contact (a pinion rotation that
    opens some points), spur and helical (1e-12 relative)."""
    for model in (spur, helical):
        mesh = model.mesh
        Q = mesh.tangent_basis()[0]
        U = np.zeros(model.n_dof)
        U[mesh.dofs] = 2e-6 * mesh.pinion_rotation / max(np.abs(mesh.pinion_rotation).max(), 1e-300)
        p = mesh.base_pitch / mesh.pair.base_radius1
        for th in np.linspace(0.0, p, 8, endpoint=False):
            st = mesh.evaluate(U, th, backend="numpy")
            active = (st.stiffness > 0) & (st.delta > 0)
            D = mesh.reduced_tangent(st.stiffness, active, mesh.xi(th))
            assert np.max(np.abs(Q @ D @ Q.T - st.K)) < 1e-12 * np.max(np.abs(st.K))


def test_finite_bearings_are_not_batched():
    """Finite-length bearings have no batched evaluation: run_batch refuses them and
    a batched sweep runs one speed at a time, with a warning (its rows equal the
    unbatched sweep's exactly)."""
    import tgear
    finite = tgear.build_model(tgear.load_config("paper_spur",
                                                 overrides={"bearing.model": "finite"}))
    with pytest.raises(ValueError, match="finite-length"):
        run_batch([setup_dynamics(finite, 5000.0, steps_per_mesh=16)])
    from tgear.config import ConfigError
    from tgear.runs.sweep import simulate
    with pytest.raises(ConfigError, match="engine = 'compiled' at 5000.0 rpm: the compiled "
                                          "steps do not apply \\(finite-length"):
        simulate(finite, 5000.0, engine="compiled", steps_per_mesh=16)
    # preferred by the config: the one-speed steps run, and say why
    prefer = tgear.build_model(finite.config.with_overrides({"solver.engine": "compiled"}))
    ds = simulate(prefer, 5000.0, steps_per_mesh=16, max_transient_revolutions=0,
                  record_revolutions=1, imbalance=False)
    assert ds.attrs["engine"] == ("python (the compiled steps do not apply: finite-length "
                                  "bearings are evaluated one speed at a time)")
    kw = dict(steps_per_mesh=16, max_transient_revolutions=0.5, record_revolutions=1,
              critical_speeds=False, imbalance=False)
    with pytest.warns(UserWarning, match="batch = 2 ignored: finite-length"):
        b = sweep(finite, [5000.0], batch=2, **kw)
    a = sweep(finite, [5000.0], **kw)
    assert float(a.dynamic_coefficient[0]) == float(b.dynamic_coefficient[0])


def test_numpy_twin_backend_in_a_batch(spur):
    """The kernels' NumPy twins (engine "numpy") run in a batch too and agree
    with the Taichi batch (the twins agree with the kernels to ~1e-13)."""
    kw = dict(steps_per_mesh=16)
    run = dict(max_transient_revolutions=0.5, record_revolutions=0.5)
    tt, _ = run_batch([setup_dynamics(spur, v, **kw) for v in (3000.0, 4000.0)], **run)
    nn, f = run_batch([setup_dynamics(spur, v, backend="numpy", **kw)
                       for v in (3000.0, 4000.0)], **run)
    assert f == {}
    for i in (0, 1):
        assert _rel(tt[i].mesh_force, nn[i].mesh_force) < 1e-9
        assert _rel(tt[i].bearing_force, nn[i].bearing_force) < 1e-9


def test_batch_with_nothing_to_integrate(spur):
    """No transient and a record that rounds to no step: the static state is the
    result, as in the one-speed driver."""
    s = setup_dynamics(spur, 3000.0, steps_per_mesh=16)
    trajs, f = run_batch([s], max_transient_revolutions=0, record_revolutions=1e-6)
    one = run_dynamics(setup_dynamics(spur, 3000.0, steps_per_mesh=16),
                       max_transient_revolutions=0, record_revolutions=1e-6)
    assert f == {} and trajs[0].steps == one.steps == 0 and len(trajs[0].time) == 0


def test_demo_batch_default_and_continuation(monkeypatch):
    """The demo runs one speed at a time by default (since the launches are
    prepared the full-size batch is slower); an explicit --batch is kept; a
    batching default never reaches a --continuation demo."""
    import tgear
    import tgear.app.cli as cli
    from tgear.app.cli import _sweep_options, build_parser
    cfg = tgear.load_config("paper_spur")
    p = build_parser()
    assert "batch" not in _sweep_options(p.parse_args(["demo"]), cfg)[1]
    assert _sweep_options(p.parse_args(["demo", "--batch", "8"]), cfg)[1]["batch"] == 8
    monkeypatch.setattr(cli, "DEMO_BATCH", 8)
    assert _sweep_options(p.parse_args(["demo"]), cfg)[1]["batch"] == 8
    opts = _sweep_options(p.parse_args(["demo", "--continuation"]), cfg)[1]
    assert opts.get("continuation") and "batch" not in opts
    assert "batch" not in _sweep_options(p.parse_args(["sweep"]), cfg)[1]
    assert _sweep_options(p.parse_args(["sweep", "--batch", "4"]), cfg)[1]["batch"] == 4


def test_engine_options_and_their_deprecated_aliases(spur):
    """One engine option: bad values and combinations are refused up front, naming
    the value and what is allowed; the old backend and batch_engine strings still
    work with a DeprecationWarning (both "numpy" and "python" mean engine
    "numpy"), and a numpy batch equals the batch of the engine spelled out."""
    from tgear.config import ConfigError
    from tgear.runs.options import RunOptions
    with pytest.raises(ConfigError, match=r"batch_engine = 'numba': allowed 'auto'"):
        sweep(spur, [3000.0], batch=2, batch_engine="numba")
    with pytest.raises(ConfigError, match=r"engine = 'python' with batch = 2"):
        sweep(spur, [3000.0], batch=2, engine="python")
    with pytest.raises(ConfigError, match=r"run options \['stepz_per_mesh'\]: unknown"):
        sweep(spur, [3000.0], stepz_per_mesh=16)
    with pytest.raises(ConfigError, match=r"steps_per_mesh = 4: allowed an integer >= 8"):
        RunOptions(steps_per_mesh=4)
    with pytest.raises(ConfigError, match="batch and continuation cannot be combined"):
        RunOptions(batch=2, continuation=True)
    for old, value in (("backend", "numpy"), ("batch_engine", "python")):
        with pytest.warns(DeprecationWarning, match=f"{old} = '{value}' is deprecated"):
            assert RunOptions.of(**{old: value}).engine == "numpy"
    with pytest.warns(DeprecationWarning, match="leave it out"):
        assert RunOptions.of(batch_engine="auto").engine is None
    kw = dict(steps_per_mesh=16, max_transient_revolutions=0.5, record_revolutions=1,
              critical_speeds=False, batch=2)
    with pytest.warns(DeprecationWarning):
        old = sweep(spur, [3000.0, 4000.0], batch_engine="python", **kw)
    new = sweep(spur, [3000.0, 4000.0], engine="numpy", **kw)
    np.testing.assert_array_equal(old.dynamic_coefficient, new.dynamic_coefficient)


def test_simulate_with_the_compiled_engine_equals_the_python_driver(spur):
    """simulate(engine="compiled") runs the compiled steps for one speed: the same
    series as the one-speed driver (to rounding, REL), the same progress calls,
    and the Dataset says which engine gave it."""
    from tgear.runs.sweep import simulate
    kw = dict(steps_per_mesh=32, max_transient_revolutions=2, record_revolutions=1)
    seen = {"python": [], "compiled": []}
    a = simulate(spur, 5500.0, progress=seen["python"].append, **kw)
    b = simulate(spur, 5500.0, engine="compiled", progress=seen["compiled"].append, **kw)
    assert (a.attrs["engine"], b.attrs["engine"]) == ("python", "compiled")
    assert seen["compiled"] == seen["python"] and seen["python"]
    np.testing.assert_array_equal(a.time.values, b.time.values)
    for name in ("mesh_force", "bearing_reaction", "journal_position", "transmission_error"):
        assert _rel(a[name].values, b[name].values) < REL, name
    assert abs(float(b.dynamic_coefficient) / float(a.dynamic_coefficient) - 1) < REL


def test_simulate_engine_is_validated_and_says_where_it_does_not_apply(spur):
    import tgear
    from tgear.config import ConfigError
    from tgear.runs.sweep import simulate
    with pytest.raises(ConfigError, match="engine = 'fast': allowed 'python'"):
        simulate(spur, 3000.0, engine="fast")
    # no imbalance: mesh-periodic, so "auto" shoots the periodic state, compiled too
    periodic = tgear.build_model(spur.config.with_overrides(
        {"operating.imbalance_pinion_mm": 0.0, "operating.imbalance_gear_mm": 0.0}))
    ds = simulate(periodic, 3000.0, engine="compiled", steps_per_mesh=16, record_revolutions=1)
    assert ds.attrs["engine"] == "compiled"
    assert ds.attrs["steady_state"] in ("periodic", "transient after shooting")


def test_compiled_engine_reruns_a_speed_it_cannot_step(spur, monkeypatch):
    """A speed the compiled steps stop (Newton) is rerun by the one-speed driver, as
    in a batched sweep; a diverging one is an error with the batch's message."""
    import tgear.dynamics.run
    from tgear.dynamics.setup import SimulationError
    from tgear.runs.sweep import simulate
    kw = dict(steps_per_mesh=16, max_transient_revolutions=0, record_revolutions=1)
    ref = simulate(spur, 4000.0, **kw)
    monkeypatch.setattr(tgear.dynamics.run, "run_batch",
                        lambda *a, **k: ({}, {0: (True, "at 4000.0 rpm: Newton failed")}))
    b = simulate(spur, 4000.0, engine="compiled", **kw)
    assert b.attrs["engine"] == "python (the compiled steps stopped at 4000.0 rpm: Newton failed)"
    np.testing.assert_array_equal(ref.mesh_force.values, b.mesh_force.values)
    monkeypatch.setattr(tgear.dynamics.run, "run_batch",
                        lambda *a, **k: ({}, {0: (False, "diverging response at 4000 rpm")}))
    with pytest.raises(SimulationError, match="diverging response at 4000 rpm"):
        simulate(spur, 4000.0, engine="compiled", **kw)


def test_solver_engine_of_the_config_is_the_default_and_falls_back_where_it_cannot(spur):
    """solver.engine = "compiled" makes the compiled steps the default of simulate
    (and of a sweep without a batch); where they do not apply the config's
    preference gives the driver, with the reason in the engine attribute, while an
    explicit engine="compiled" is an error (test above)."""
    import tgear
    from tgear.runs.sweep import simulate
    kw = dict(steps_per_mesh=16, max_transient_revolutions=1, record_revolutions=1)
    compiled = tgear.build_model(spur.config.with_overrides({"solver.engine": "compiled"}))
    a = simulate(compiled, 4000.0, **kw)
    b = simulate(compiled, 4000.0, engine="python", **kw)
    assert (a.attrs["engine"], b.attrs["engine"]) == ("compiled", "python")
    assert _rel(a.mesh_force.values, b.mesh_force.values) < REL
    sw = sweep(compiled, [4000.0], critical_speeds=False, **kw)
    assert float(sw.dynamic_coefficient[0]) == float(a.dynamic_coefficient)
    periodic = tgear.build_model(compiled.config.with_overrides(
        {"operating.imbalance_pinion_mm": 0.0, "operating.imbalance_gear_mm": 0.0}))
    c = simulate(periodic, 4000.0, **kw)         # the shooting runs compiled too
    assert c.attrs["engine"] == "compiled"
