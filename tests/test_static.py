"""Static solution of the coupled model: balances, symmetry, bearing consistency,
transmission error against mesh-only and beam hand calculations.

Tolerances are stated per test; the static Newton converges to ~1e-12 of the
clearance, so balances hold to 1e-9 relative.
"""

import numpy as np
import pytest

import tgear
from tgear.model.loads import brake_dof, static_loads
from tgear.model.assembly import build_model
from tgear.analysis.static import bearing_terms, solve_static

SPEED = 5013.38
NO_GRAVITY_NO_COUPLINGS = {"operating.gravity_m_s2": [0.0, 0.0, 0.0],
                           "couplings.motor_radial_stiffness_N_m": 0.0,
                           "couplings.brake_radial_stiffness_N_m": 0.0}


@pytest.fixture(scope="module")
def spur():
    m = build_model(tgear.load_config("paper_spur"))
    return m, solve_static(m, SPEED, n_positions=8)


@pytest.fixture(scope="module")
def helical():
    m = build_model(tgear.load_config("paper_helical"))
    return m, solve_static(m, SPEED, n_positions=8)


def reactions(model, res):
    """Forces and moments (about O, global frame) of supports on the structure."""
    U = res.displacement
    F_spring = -(model.K_dense @ U - _elastic(model) @ U)  # springs to ground only
    F, _ = bearing_terms(model, U, None, SPEED * 2 * np.pi / 60)
    R = F_spring.copy()
    for i, d in enumerate(model.bearing_dofs):
        R[d] += F[i]
    return R


def _elastic(model):
    import scipy.sparse as sp
    from tgear.model.assembly import SHAFTS
    return sp.block_diag([model.shafts[s].K(springs=False) for s in SHAFTS]).toarray()


def resultant(model, f):
    """Net force (3,) and moment about the origin (3,) of a nodal load vector."""
    F = np.zeros(3)
    Mo = np.zeros(3)
    for name in ("pinion_shaft", "gear_shaft"):
        sh, o = model.shafts[name], model.offsets[name]
        xyz = model.node_coordinates(name)
        for n in range(sh.n_nodes):
            fn = f[o + 6 * n: o + 6 * n + 3]
            F += fn
            Mo += np.cross(xyz[n], fn) + f[o + 6 * n + 3: o + 6 * n + 6]
    return F, Mo


@pytest.mark.parametrize("case", ["spur", "helical"])
def test_force_and_moment_balance(case, request):
    model, res = request.getfixturevalue(case)
    F_ext = static_loads(model)
    R = reactions(model, res)
    Fa, Ma = resultant(model, F_ext + R)
    scale = np.abs(F_ext).max()
    assert np.abs(Fa).max() < 1e-9 * scale
    # moments about x and y balance; about z the brake holds C_m Z2/Z1
    assert np.abs(Ma[:2]).max() < 1e-9 * scale
    # about z the held brake closes the balance; its reaction is the output torque
    brake = brake_dof(model)
    brake_reaction = (model.K_dense @ res.displacement)[brake]
    assert abs(Ma[2] + brake_reaction) < 1e-9 * scale
    pair = model.gear_pair
    assert brake_reaction == pytest.approx(255.0 * pair.base_radius2 / pair.base_radius1, rel=1e-3)


@pytest.mark.parametrize("case", ["spur", "helical"])
def test_static_mesh_force_is_torque_over_base_radius(case, request):
    model, res = request.getfixturevalue(case)
    pair = model.gear_pair
    expected = 255.0 / (pair.base_radius1 * np.cos(pair.base_helix_angle))
    assert res.mesh_force == pytest.approx(expected, rel=1e-3)
    assert res.nominal_mesh_force == pytest.approx(expected, rel=1e-12)


def test_spur_symmetric_without_gravity_and_couplings():
    """Spur, centred gears, no gravity, no couplings: B1 and B2 carry equal loads
    once the gear bodies are torsionally stiff. With the real bodies the torque,
    entering from the motor side (z = 0), twists the pinion body across its
    face. The gear body's twist dominates (C_m Z2/Z1 · R_b2 / GJ_2 is about 9×
    the pinion's C_m R_b1 / GJ_1): it relieves the teeth far from the brake, so
    the load moves to the brake side (z = 345 mm) and B2 carries ~2 % more than
    B1 (the wide-faced model's torsional effect)."""
    stiff = {**NO_GRAVITY_NO_COUPLINGS, "pinion_shaft.body_outer_diameter_mm": 400.0,
             "gear_shaft.body_outer_diameter_mm": 400.0}
    m = build_model(tgear.load_config("paper_spur", overrides=stiff))
    b1, b2, b3, b4 = solve_static(m, SPEED, n_positions=4).bearings
    assert b1.load == pytest.approx(b2.load, rel=1e-3)
    assert b3.load == pytest.approx(b4.load, rel=1e-3)
    assert b1.eccentricity_ratio == pytest.approx(b2.eccentricity_ratio, rel=1e-3)
    m = build_model(tgear.load_config("paper_spur", overrides=NO_GRAVITY_NO_COUPLINGS))
    b1, b2 = solve_static(m, SPEED, n_positions=4).bearings[:2]
    assert 1.005 < np.hypot(*b2.load) / np.hypot(*b1.load) < 1.05


def test_helical_asymmetry_follows_the_mesh_moment():
    """Helical: B1 and B2 differ by the couple of the mesh force about the body
    centre, computed by hand from the contact forces f_kj (each −f n at
    M = T1 + ξ d + η ẑ on the pinion): the axial component F_a = F_n sin β_b
    acting at the contact radius, and the transverse force whose centroid sits
    off the mid-plane on the oblique contact lines. The pinion between its two
    bearings is statically determinate, so the balance is exact (1e-6);
    torsionally stiff bodies and no couplings or gravity keep other effects out."""
    m = build_model(tgear.load_config("paper_helical", overrides={
        **NO_GRAVITY_NO_COUPLINGS, "pinion_shaft.body_outer_diameter_mm": 400.0,
        "gear_shaft.body_outer_diameter_mm": 400.0}))
    res = solve_static(m, SPEED, n_positions=4)
    b1, b2 = res.bearings[:2]
    pair = m.gear_pair
    f = res.mesh_state.force                           # (n_k, n_s)
    xi = m.mesh.xi(0.0)
    eta = np.broadcast_to(m.mesh.eta, xi.shape)
    bb = pair.base_helix_angle
    n = np.cos(bb) * pair.line_of_action + np.array([0, 0, np.sin(bb)])  # right hand
    r = pair.T1()[None, None, :] + xi[..., None] * pair.line_of_action + eta[..., None] * [0, 0, 1]
    moment = np.cross(r, -f[..., None] * n).sum(axis=(0, 1))   # about the body centre
    axial_part = np.cross(r, -f[..., None] * n * [0, 0, 1]).sum(axis=(0, 1))
    span = 0.32
    # film forces F_i = −load_i at z_i − z_c = ∓span/2 balance the couple:
    # load2 − load1 = 2 (M_y, −M_x) / span
    expected = 2 * np.array([moment[1], -moment[0]]) / span
    diff = b2.load - b1.load
    assert diff == pytest.approx(expected, rel=1e-6, abs=1e-6 * np.hypot(*b1.load))
    assert np.hypot(*diff) > 0.05 * np.hypot(*b1.load)               # clearly asymmetric
    assert abs(axial_part[1]) > 0.5 * abs(moment[1])                 # mostly the axial force


def test_eccentricities_match_short_bearing_equilibrium(spur):
    model, res = spur
    for site, st in zip(model.bearings, res.bearings):
        eq = site.bearing.equilibrium(st.load, st.speed)
        assert eq.eccentricity_ratio == pytest.approx(st.eccentricity_ratio, rel=1e-6)
        assert eq.position == pytest.approx(st.position, rel=1e-6, abs=1e-12)
        assert eq.K == pytest.approx(st.K, rel=1e-6)
        assert eq.attitude_angle == pytest.approx(st.attitude_angle, rel=1e-6)


def test_rigid_te_reduces_to_mesh_only_and_flexible_adds_beam_deflection():
    """Rigid shafts (E ×1e4) on very stiff films (μ ×1e5): TE equals the mesh-only
    quasi-static TE (1 %). Flexible shafts on the same films: the mean TE grows by
    the two shafts' deflections along the line of action, from a hand beam
    calculation (unit-load integrals with bending and shear, simply supported
    at the bearings, central load), within 5 %."""
    from tgear.elements.mesh import quasi_static_te
    from tgear.elements.shaft import Material, Section, cowper_shear_coefficient

    # the ISO law: its stiffness does not scale with E (Weber's would)
    stiff_film = {**NO_GRAVITY_NO_COUPLINGS, "bearing.viscosity_Pa_s": 1000.0,
                  "mesh.stiffness_model": "iso"}
    rigid = build_model(tgear.load_config("paper_spur", overrides={
        **stiff_film, "material.youngs_modulus_MPa": 2.1e9}))
    flex = build_model(tgear.load_config("paper_spur", overrides=stiff_film))
    r_rigid = solve_static(rigid, SPEED, n_positions=6)
    r_flex = solve_static(flex, SPEED, n_positions=6)
    te_mesh = quasi_static_te(rigid.mesh, 255.0, r_rigid.theta1).te
    assert r_rigid.transmission_error == pytest.approx(np.asarray(te_mesh), rel=1e-2)

    E, nu = 210e9, 0.3
    G = E / (2 * (1 + nu))
    F = r_flex.mesh_force
    L = 0.32

    def deflection(d_shaft, d_body, width):
        def parts(d):
            s = Section(d, 0.03)
            k = cowper_shear_coefficient(nu, 0.03, d)
            return E * s.second_moment, k * G * s.area
        (EIs, GAs), (EIb, GAb) = parts(d_shaft), parts(d_body)
        a = L / 2 - width / 2  # from the bearing to the body edge
        # δ = 2 ∫_0^{L/2} [ (F z/2)² / (F EI) + (F/2)² / (F κGA) ] dz
        bend = 2 * F / 4 * (a ** 3 / 3 / EIs + ((L / 2) ** 3 - a ** 3) / 3 / EIb)
        shear = 2 * F / 4 * (a / GAs + (L / 2 - a) / GAb)
        return bend + shear

    extra = deflection(0.07, 0.094, 0.05) + deflection(0.09, 0.135, 0.04)
    grown = r_flex.mean_transmission_error - r_rigid.mean_transmission_error
    assert grown == pytest.approx(extra, rel=5e-2)


def test_operating_centre_distance_and_tilts(spur):
    model, res = spur
    pair = model.gear_pair
    assert abs(res.center_distance - pair.center_distance) < 1e-4   # tens of µm shifts
    assert res.center_distance != pair.center_distance
    assert np.cos(res.operating_pressure_angle) == pytest.approx(
        (pair.base_radius1 + pair.base_radius2) / res.center_distance, rel=1e-12)
    assert set(res.shaft_tilts) == {"pinion_shaft", "gear_shaft"}


def test_quasi_static_te_is_mesh_periodic():
    """Unmodified spur, the ISO law, no pitch errors or run-out: the static state one
    mesh period later is the same (TE equal to 1e-9 of its peak-to-peak), and the
    loaded mesh stiffness alternates between ISO's single- and double-contact levels,
    ratio 1.75 (1e-9)."""
    from tgear.model.loads import static_loads
    from tgear.analysis.static import static_states, transmission_error
    model = build_model(tgear.load_config("paper_spur", overrides={"mesh.stiffness_model": "iso"}))
    res = solve_static(model, SPEED, n_positions=8)
    k = res.mesh_stiffness_curve
    assert k.max() / k.min() == pytest.approx(1.75, rel=1e-9)
    theta = np.array([0.3, 1.3]) * model.mesh.mesh_angle
    U, _ = static_states(model, SPEED * np.pi / 30, theta, res.displacement, static_loads(model))
    te = [transmission_error(model, u) for u in U]
    assert abs(te[1] - te[0]) <= 1e-9 * res.transmission_error_ptp


def test_woodbury_positions_equal_dense_newton(spur, monkeypatch):
    """The positions along the mesh period solved by Woodbury about the first
    converged tangent (static._NewtonMatrix) give the transmission error, mesh
    force and stiffness curves of dense Newton solves at every iteration."""
    import tgear.analysis.static as static
    model, fast = spur
    fast.transmission_error     # solved (lazily) with the Woodbury base, before the patch
    monkeypatch.setattr(static._NewtonMatrix, "set_base", lambda self, T_nl: None)
    dense = solve_static(model, fast.speed_rpm, n_positions=len(fast.theta1))
    te = np.ptp(dense.transmission_error)
    assert np.max(np.abs(fast.transmission_error - dense.transmission_error)) < 1e-9 * te
    for name in ("mesh_force_curve", "mesh_stiffness_curve", "displacement"):
        a, b = getattr(fast, name), getattr(dense, name)
        assert np.max(np.abs(a - b)) < 1e-9 * np.max(np.abs(b)), name


def test_static_curves_are_solved_once_when_first_read(spur, monkeypatch):
    """solve_static leaves the positions along the mesh period unsolved (a
    dynamic set-up reads none of them); the first read of a curve solves them
    all, once, and gives the curves the fixture solved."""
    import tgear.analysis.static as static
    model, ref = spur
    ref.transmission_error      # the fixture's curves solved before the count starts
    calls = []
    solve = static.static_states
    monkeypatch.setattr(static, "static_states", lambda *a, **k: calls.append(1) or solve(*a, **k))
    res = solve_static(model, ref.speed_rpm, n_positions=len(ref.theta1))
    assert calls == []
    assert np.array_equal(res.transmission_error, ref.transmission_error)
    for name in ("mesh_force_curve", "mesh_stiffness_curve"):
        assert np.array_equal(getattr(res, name), getattr(ref, name)), name
    assert calls == [1]


def test_static_result_pickles_with_its_curves(spur):
    """A StaticResult pickles (a sweep's options travel to worker processes): the
    curves go solved, the closure that solves them stays behind."""
    import pickle
    model, ref = spur
    res = solve_static(model, ref.speed_rpm, n_positions=len(ref.theta1))
    back = pickle.loads(pickle.dumps(res))
    assert back.solve_curves is None
    assert np.array_equal(back.transmission_error, ref.transmission_error)
    assert np.array_equal(back.displacement, res.displacement)


def test_newton_matrix_woodbury_solve_equals_the_dense_solve(spur):
    """_NewtonMatrix.solve about a base tangent, for a tangent whose nonlinear block
    differs (mesh stiffness and journal blocks changed), equals the dense solve
    (the identity itself, not only the converged Newton state)."""
    import tgear.analysis.static as static
    model, res = spur
    free = np.setdiff1d(np.arange(model.n_dof), [brake_dof(model)])
    r, T_nl, *_ = static._assemble(model, res.displacement, 0.0, res.speed_rpm * np.pi / 30,
                                   static_loads(model), "numpy")
    nm = static._NewtonMatrix(model, free)

    def dense(T_nl):     # K on the free DOFs with the nonlinear block of T_nl
        T = model.K_dense[np.ix_(free, free)]
        T[np.ix_(nm.nl, nm.nl)] = nm._block(T_nl)
        return T

    dense_first = nm.solve(T_nl, -r[free])          # no base yet: the sparse LU solve
    ref = np.linalg.solve(dense(T_nl), -r[free])
    assert np.max(np.abs(dense_first - ref)) < 1e-10 * np.max(np.abs(ref))
    nm.set_base(T_nl)
    rng = np.random.default_rng(5)
    E = rng.standard_normal(T_nl.shape)
    T1 = T_nl + 0.05 * np.abs(T_nl).max() * (E + E.T) / 2
    rhs = rng.standard_normal(len(free))
    ref = np.linalg.solve(dense(T1), rhs)
    assert np.max(np.abs(nm.solve(T1, rhs) - ref)) < 1e-8 * np.max(np.abs(ref))
    assert np.max(np.abs(nm.solve(T_nl, -r[free]) - dense_first)) < 1e-8 * np.max(np.abs(dense_first))


@pytest.mark.parametrize("override", [{"couplings.brake_position_mm": 320.0},
                                      {"bearing.0.position_mm": 320.0}])
def test_brake_or_bearing_on_a_gear_body_node(override, monkeypatch):
    """The brake DOF or a journal among the gear-body nodes (config-valid layouts):
    the nonlinear block counts each DOF once and leaves the held brake out; the
    Woodbury positions equal dense Newton solves."""
    import tgear.analysis.static as static
    model = build_model(tgear.load_config("paper_spur", overrides=override))
    fast = solve_static(model, SPEED, n_positions=4)
    fast.transmission_error     # solved (lazily) with the Woodbury base, before the patch
    monkeypatch.setattr(static._NewtonMatrix, "set_base", lambda self, T_nl: None)
    dense = solve_static(model, SPEED, n_positions=4)
    # the scale: the TE itself (with the brake on the gear body the TE is constant)
    te = np.max(np.abs(dense.transmission_error))
    assert np.max(np.abs(fast.transmission_error - dense.transmission_error)) < 1e-9 * te


def test_positions_not_converged_name_their_own_residual(spur):
    """static_states stopped after one iteration: the error names an unconverged
    angle with that angle's residual and increment (not another row's)."""
    import tgear.analysis.static as static
    model, res = spur
    omega1 = res.speed_rpm * 2 * np.pi / 60
    F = static_loads(model)
    fixed = brake_dof(model)
    newton = static._NewtonMatrix(model, np.setdiff1d(np.arange(model.n_dof), [fixed]))
    static.static_state(model, omega1, 0.0, res.displacement, F, newton=newton)
    theta = np.arange(8) * model.mesh.mesh_angle / 8
    with pytest.raises(static.StaticError, match=r"did not converge at θ1 = ") as err:
        static.static_states(model, omega1, theta, res.displacement, F, newton=newton,
                             max_iter=1)
    residual = float(str(err.value).split("residual ")[1].split(" N")[0])
    assert residual > 1e-9 * np.abs(F).max()


def test_newton_from_teeth_apart_reseats_the_pinion():
    """The journals' rigid-body position moves the centres apart: from X_R plus
    the pinion rotation seated with the bodies centred, the teeth are apart (no
    active contact, the pinion's rotation without stiffness, cond(T) ~ 1e17).
    Newton rotates the pinion rigidly back into contact and converges in a few
    iterations to solve_static's state (unseated, the singular tangent sent it to
    1e9 m increments and no convergence in 60 iterations)."""
    import tgear.analysis.static as static
    stiff = {**NO_GRAVITY_NO_COUPLINGS, "pinion_shaft.body_outer_diameter_mm": 400.0,
             "gear_shaft.body_outer_diameter_mm": 400.0}
    model = build_model(tgear.load_config("paper_spur", overrides=stiff))
    omega1, F = SPEED * np.pi / 30, static_loads(model)
    f_mesh, rot = static._rigid_mesh_load(model, 0.0, "numpy")
    X_R, _ = static._rigid_body_position(model, omega1, F, f_mesh, "numpy")
    assert not model.mesh.evaluate(X_R + rot, 0.0).active.any()
    U, st, _, _, it = static.static_state(model, omega1, 0.0, X_R + rot, F)
    ref = solve_static(model, SPEED, n_positions=1).displacement
    assert it <= 10
    assert st.active.any()
    assert np.max(np.abs(U - ref)) < 1e-8 * np.max(np.abs(ref))


def test_pinion_that_cannot_reach_contact_is_a_static_error(spur, monkeypatch):
    """A mesh whose teeth never touch (every evaluation made at the pinion turned
    back by 1 rad): the seating raises a StaticError that says so instead of
    returning the rotation its doubling overflowed to."""
    import tgear.analysis.static as static
    model, _ = spur
    apart = -static._pinion_rotation(model)[model.mesh.dofs]
    cls = type(model.mesh)
    orig = cls.evaluate
    monkeypatch.setattr(cls, "evaluate", lambda self, q, th, **kw: orig(self, apart, th, **kw))
    with pytest.raises(static.StaticError, match="could not be turned into mesh contact"):
        static._rigid_mesh_load(model, 0.0, "numpy")


def test_rigid_body_position_solves_each_shafts_equations(spur):
    """X_R (both shafts' Newton in lock step) satisfies each shaft's rigid-body
    equations R_sᵀ (F_ext − f_M − K X_R + F_b(X_R)) = 0 to 1e-9 of R_sᵀ F_ext
    (f_M: the mesh load of the pinion's rigid rotation), with the journals
    inside their clearances."""
    from tgear.model.loads import rigid_modes
    from tgear.analysis.static import _rigid_mesh_load
    model, res = spur
    X = res.rigid_displacement
    F_ext = static_loads(model)
    f_mesh, _ = _rigid_mesh_load(model, 0.0, "numpy")
    F, _ = bearing_terms(model, X, None, SPEED * 2 * np.pi / 60)
    Fb = np.zeros(model.n_dof)
    for i, d in enumerate(model.bearing_dofs):
        Fb[d] += F[i]
        assert np.hypot(*X[d]) < model.bearings[i].bearing.clearance
    for shaft in ("pinion_shaft", "gear_shaft"):
        R = rigid_modes(model, shaft)
        g = R.T @ (F_ext - f_mesh - model.K_dense @ X + Fb)
        assert np.abs(g).max() < 1e-9 * np.abs(R.T @ (F_ext - f_mesh)).max(), shaft


def test_static_converges_on_a_model_ten_thousand_times_stiffer():
    """E × 1e4 (shafts and, with the Weber law, the teeth 1e4 × stiffer): the residual
    of the static Newton cannot fall below its round-off floor 16 ε |K| |U|, which the
    convergence test accepts; the solution balances the torque: the mesh force is
    C_m / (R_b1 cos β_b) within 1e-6 (the body's rigid rotation carries the torque)."""
    import math
    model = build_model(tgear.load_config("paper_spur", overrides={"material.youngs_modulus_MPa": 2.1e9}))
    st = solve_static(model, SPEED, n_positions=4)
    pair = model.gear_pair
    nominal = 255.0 / (pair.base_radius1 * math.cos(pair.base_helix_angle))
    assert st.mesh_force == pytest.approx(nominal, rel=1e-6)
