"""Tests of the gear mesh (tgear.elements.mesh, its Taichi kernel and NumPy twin).

Tiers and tolerances (each stated at its assert):
* closed forms: ISO mean stiffness c_γα b (1e-9 relative, exact integration);
  helical contact length, Fourier series of Velex & Maatar (1996), within the
  slice resolution (one slice per contact line crossing the zone); share of
  double contact ε_α − 1 within one θ step; partial-contact load distribution
  under a helix slope deviation (ISO 6336-1 K_Hβ closed form) within one
  slice; spur TE steps F/(k b) and F/(2 k b) (1e-9);
* the tooth-pair laws themselves (potential energy, Weber) are tested in
  tests/test_tooth_stiffness.py;
* invariants: rigid-body motions (1e-12 of the displacement scale), pinion
  rotation Δ = R_b1 cos β_b δθ (1e-12), K_M = ∂(Σ f V)/∂q by finite
  differences (1e-6), force balances (1e-9), axial force cancellation of the
  double-helical mesh (1e-9 of F_mesh);
* twin equivalence: Taichi kernel vs NumPy twin, 1e-12 of each output's scale,
  serial and parallel kernel paths, with modifications, errors, double helical;
"""

import math

import numpy as np
import pytest

from tgear.config import load_config
from tgear.elements.mesh import GearMesh, build_mesh, quasi_static_te, solve_contact
from tgear.model.assembly import build_model

MODS = {"mesh.tip_relief_pinion_um": 12.0, "mesh.tip_relief_length_pinion_mm": 3.0,
        "mesh.tip_relief_gear_um": 9.0, "mesh.tip_relief_length_gear_mm": 2.5,
        "mesh.tip_relief_shape": "parabolic", "mesh.crowning_um": 6.0,
        "mesh.helix_slope_deviation_um": -4.0, "mesh.random_pitch_error_um": 3.0,
        "mesh.random_seed": 7}


def model_of(name, **over):
    return build_model(load_config(name, overrides=over or None))


def mesh_of(model, **kw) -> GearMesh:
    return build_mesh(model.config, model.gear_pair, model.shafts, model.offsets, **kw)


@pytest.fixture(scope="module")
def spur_model():
    return build_model(load_config("paper_spur"))


@pytest.fixture(scope="module")
def helical_model():
    return build_model(load_config("paper_helical"))


@pytest.fixture(scope="module")
def double_model():
    return build_model(load_config("paper_double_helical"))


def period_angles(mesh, n, offset=0.5):
    """n pinion angles uniformly over one mesh period (midpoints)."""
    return (np.arange(n) + offset) / n * mesh.mesh_angle


# --------------------------------------------------------------------------- grid, stiffness
@pytest.mark.parametrize("model_name", ["iso", "potential_energy", "weber"])
def test_spur_stiffness_is_periodic_with_the_base_pitch(model_name):
    """k(θ1 + 2π/Z1) = k(θ1) (1e-12 relative); not periodic with half the pitch."""
    mesh = build_mesh(load_config("paper_spur", overrides={"mesh.stiffness_model": model_name}))
    theta = np.random.default_rng(0).uniform(0.0, 2 * np.pi, 200)
    k = mesh.stiffness_curve(theta)
    np.testing.assert_allclose(mesh.stiffness_curve(theta + mesh.mesh_angle), k, rtol=1e-12)
    np.testing.assert_allclose(mesh.stiffness_curve(theta + 3 * mesh.mesh_angle), k, rtol=1e-12)
    assert np.max(np.abs(mesh.stiffness_curve(theta + 0.5 * mesh.mesh_angle) - k)) > 0.1 * k.max()


def test_spur_share_of_double_contact_is_eps_alpha_minus_one(spur_model):
    """Fraction of a mesh period with 2 pairs = ε_α − 1 within one step 1/N."""
    mesh = mesh_of(spur_model)
    n = 2000
    pairs = mesh.pairs_in_contact(period_angles(mesh, n))
    assert set(np.unique(pairs)) == {1, 2}
    eps = spur_model.gear_pair.contact_ratio_profile
    assert abs(np.mean(pairs == 2) - (eps - 1.0)) <= 1.0 / n


@pytest.mark.parametrize("name", ["paper_spur", "paper_helical", "paper_double_helical"])
def test_iso_mean_mesh_stiffness_equals_c_gamma_alpha_b(name):
    """Mean over a period of Σ k_kj = c_γα b, ISO 6336-1 (1e-9 relative; exact integration),
    with b the total common toothed width (both halves of a double-helical gear)."""
    cfg = load_config(name, overrides={"mesh.stiffness_model": "iso"})
    mesh = build_mesh(cfg)
    m = cfg.mesh
    b = min(cfg.gear.face_width_pinion, cfg.gear.face_width_gear)
    cga = mesh.pair.iso_stiffness(m.iso_CM, m.iso_CR, m.iso_CB).cgamma_alpha
    assert mesh.mean_stiffness() == pytest.approx(cga * b, rel=1e-9)


def test_mean_stiffness_integrator_against_sampling():
    """The exact piecewise integration agrees with a 40 000-point midpoint mean (PEM law)
    to 1e-4 relative (midpoint error of a curve with ~2 n_s jumps of ≤ 1 % each)."""
    mesh = build_mesh(load_config("paper_helical",
                                  overrides={"mesh.stiffness_model": "potential_energy"}))
    sampled = mesh.stiffness_curve(period_angles(mesh, 40000)).mean()
    assert mesh.mean_stiffness() == pytest.approx(sampled, rel=1e-4)


def velex_maatar_length(phase, eps_a, eps_b, width, beta_b, terms=20000):
    """Total contact length of helical gears, Fourier series (Velex & Maatar 1996):
    L = (b ε_α / cos β_b)[1 + 2 Σ_n sinc(n ε_α) sinc(n ε_β) cos(2πn(φ − ε_α/2))],
    sinc(x) = sin(πx)/(πx), φ the phase of a contact line at the centre plane."""
    n = np.arange(1, terms + 1)
    series = 2 * np.sum(np.sinc(n * eps_a) * np.sinc(n * eps_b)
                        * np.cos(2 * np.pi * n * (np.asarray(phase)[:, None] - eps_a / 2)), axis=1)
    return width * eps_a / math.cos(beta_b) * (1.0 + series)


def test_helical_contact_length_against_closed_form(helical_model):
    """L(θ1) within (number of lines crossing the zone) × Δη/cos β_b of the closed form,
    and the error falls at least 5× from 40 to 400 slices."""
    pair = helical_model.gear_pair
    errors = []
    for ns in (40, 400):
        mesh = mesh_of(helical_model, n_slices=ns)
        theta = period_angles(mesh, 97)
        _, phase = mesh.phase(theta)
        exact = velex_maatar_length(phase, pair.contact_ratio_profile,
                                    pair.contact_ratio_overlap, pair.face_width,
                                    pair.base_helix_angle)
        err = np.max(np.abs(mesh.contact_length(theta) - exact))
        lines = math.ceil(pair.contact_ratio_total) + 1
        assert err <= lines * mesh.weight[0]
        errors.append(err)
    assert errors[1] <= errors[0] / 5


def test_helical_fluctuation_smaller_than_spur_and_constant_for_integer_overlap():
    """Relative ptp of L: helical (ε_β = 0.56) below 0.6 × spur (measured 0.29 vs 0.57);
    ε_β = 1 gives L constant within two slices (one point entering while another leaves),
    against more than ten slices for ε_β = 0.56."""
    def rel_ptp(mesh):
        L = mesh.contact_length(period_angles(mesh, 1000))
        return np.ptp(L) / L.mean(), np.ptp(L)

    spur = build_mesh(load_config("paper_spur"))
    helical = build_mesh(load_config("paper_helical"))
    assert rel_ptp(helical)[0] < 0.6 * rel_ptp(spur)[0]
    # ε_β = b sin β_b / (π m_n cos α_n) = 1
    sin_bb = math.pi * 4e-3 * math.cos(math.radians(20.0)) / 0.040
    cfg = load_config("paper_spur", overrides={
        "gear.base_helix_angle_deg": math.degrees(math.asin(sin_bb))})
    integer = build_mesh(cfg)
    assert integer.pair.contact_ratio_overlap == pytest.approx(1.0, rel=1e-12)
    assert rel_ptp(integer)[1] <= 2 * integer.weight[0] + 1e-15
    assert rel_ptp(helical)[1] > 5 * 2 * helical.weight[0]


# --------------------------------------------------------------------------- structure vectors
def rigid_motion(mesh, model, u0, omega):
    """Mesh-DOF vector of a global rigid motion u = u0 + ω × X, θ = ω of both bodies."""
    q = np.zeros(mesh.n_dofs)
    for i, dof in enumerate(mesh.dofs):
        name = "pinion_shaft" if dof < model.offsets["gear_shaft"] else "gear_shaft"
        sh, off = model.shafts[name], model.offsets[name]
        node, comp = divmod(dof - off, 6)
        X = np.array([sh.axis[0], sh.axis[1],
                      sh.z[node] - model.config.shaft(name).body_center])
        q[i] = (u0 + np.cross(omega, X))[comp] if comp < 3 else omega[comp - 3]
    return q


@pytest.mark.parametrize("name", ["paper_spur", "paper_helical", "paper_double_helical"])
def test_rigid_motion_of_both_bodies_leaves_the_approach_unchanged(name):
    """Global translation + rotation: Δ = −δe at every point of the zone (1e-12 of |u|)."""
    model = model_of(name, **MODS)
    mesh = mesh_of(model)
    rng = np.random.default_rng(3)
    u0, omega = rng.normal(0, 1e-5, 3), rng.normal(0, 1e-4, 3)
    q = rigid_motion(mesh, model, u0, omega)
    theta = rng.uniform(0, 2 * np.pi, 5)
    st = mesh.evaluate(np.tile(q, (5, 1)), theta, x_R=None)
    zone = mesh.in_zone(theta)
    scale = 1e-5 + 0.3 * 1e-4
    err = np.abs(st.delta + mesh.separation(theta))[zone]
    assert err.max() <= 1e-12 * scale


@pytest.mark.parametrize("name", ["paper_spur", "paper_helical", "paper_double_helical",
                                  "left_helical"])
@pytest.mark.parametrize("rigid", [False, True])
def test_pinion_and_gear_rotation_give_the_base_radius_times_cos_beta(name, rigid):
    """θ_z of the pinion body: Δ = R_b1 cos β_b δθ; of the gear body (about +z):
    Δ = R_b2 cos β_b δθ; pinion translation along d: Δ = cos β_b δ (1e-12 relative)."""
    model = (model_of("paper_helical", **{"gear.helix_hand": "left"}) if name == "left_helical"
             else model_of(name))
    mesh = build_mesh(model.config) if rigid else mesh_of(model)
    pair, cb = mesh.pair, math.cos(mesh.base_helix_angle)
    theta = np.array([0.1, 0.37, 1.3])
    zone = mesh.in_zone(theta)
    dth = 1e-5
    gear_dof0 = 6 if rigid else model.offsets["gear_shaft"]
    cases = [(mesh.pinion_rotation * dth, pair.base_radius1 * cb * dth)]
    rel = mesh.dofs - gear_dof0
    cases.append((((rel >= 0) & (rel % 6 == 5)) * dth, pair.base_radius2 * cb * dth))
    d = pair.line_of_action
    pin = mesh.dofs < gear_dof0
    trans = np.where(pin & (mesh.dofs % 6 == 0), d[0], 0) + np.where(pin & (mesh.dofs % 6 == 1),
                                                                      d[1], 0)
    cases.append((trans * 1e-6, cb * 1e-6))
    for q, expected in cases:
        st = mesh.evaluate(np.tile(q, (3, 1)), theta)
        np.testing.assert_allclose(st.delta[zone], expected, rtol=1e-12)


def test_mounting_error_offset_is_minus_v_transpose_x_r(helical_model):
    """x_R enters as δe_R = −Vᵀ X_R: evaluating at q with x_R equals evaluating at q + x_R,
    and a global x_R vector is accepted (exact)."""
    mesh = mesh_of(helical_model)
    rng = np.random.default_rng(5)
    q = mesh.pinion_rotation * 3e-4 + rng.normal(0, 1e-7, mesh.n_dofs)
    xg = rng.normal(0, 1e-6, helical_model.n_dof)
    a = mesh.evaluate(q, 0.2, x_R=xg)
    b = mesh.evaluate(q + xg[mesh.dofs], 0.2)
    np.testing.assert_array_equal(a.delta, b.delta)


# --------------------------------------------------------------------------- kernel vs twin
def random_states(mesh, batch, seed):
    rng = np.random.default_rng(seed)
    q = np.outer(rng.uniform(0.5, 1.5, batch), mesh.pinion_rotation) * 2e-5 / mesh.base_radius1
    rot = (mesh.dofs % 6) >= 3
    q += rng.normal(0, 2e-6, q.shape) * np.where(rot, 1 / 0.05, 1.0)
    return q, rng.uniform(-10.0, 10.0, batch)


@pytest.mark.parametrize("case", ["spur", "helical_mods", "double_mods", "rigid_helical_pem",
                                  "spur_batch_parallel"])
def test_taichi_kernel_matches_numpy_twin(case, monkeypatch):
    """Every output of the kernel within 1e-12 of the twin's (relative to each output's max);
    'spur_batch_parallel' forces the kernel's parallel path (PARALLEL_POINTS = 0)."""
    name, over, rigid, batch = {
        "spur": ("paper_spur", {}, False, 4),
        "helical_mods": ("paper_helical", MODS, False, 6),
        "double_mods": ("paper_double_helical", MODS, False, 6),
        "rigid_helical_pem": ("paper_helical", {**MODS, "mesh.stiffness_model": "potential_energy"},
                              True, 3),
        "spur_batch_parallel": ("paper_spur", MODS, False, 64),
    }[case]
    model = model_of(name, **over)
    mesh = build_mesh(model.config) if rigid else mesh_of(model)
    if case == "spur_batch_parallel":
        monkeypatch.setattr("tgear.kernels.mesh.PARALLEL_POINTS", 0)
    q, theta = random_states(mesh, batch, seed=11)
    t = mesh.evaluate(q, theta, backend="taichi")
    n = mesh.evaluate(q, theta, backend="numpy")
    assert n.active.sum() > 0 and (~n.active & (n.stiffness > 0)).sum() > 0
    for field in ("delta", "force", "stiffness", "total_force", "gen_force", "K"):
        a, b = getattr(t, field), getattr(n, field)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), field
    np.testing.assert_array_equal(t.active, n.active)


@pytest.mark.parametrize("name", ["paper_spur", "paper_helical"])
def test_mesh_workspace_matches_its_twin_and_mesh_contact(name):
    """The solver's hot path (one-array launch, reused views) gives the twin's
    outputs (1e-12) and the same numbers as mesh_contact; its views are refreshed,
    not reallocated, by the next call."""
    from tgear.kernels.mesh import MeshWorkspace
    from tgear.reference.mesh import MeshWorkspace as TwinWorkspace
    mesh = mesh_of(model_of(name, **MODS))
    ws, twin = MeshWorkspace(mesh), TwinWorkspace(mesh)
    q, theta = random_states(mesh, 3, seed=5)
    first = None
    for qi, ti in zip(q, theta):
        a = ws.evaluate(qi, ti)
        first = a.force if first is None else first
        b = twin.evaluate(qi, ti)
        c = mesh.evaluate(qi, ti, backend="taichi")
        for field in ("delta", "force", "stiffness", "total_force", "gen_force", "K"):
            x, y, z = (np.asarray(getattr(o, field)) for o in (a, b, c))
            assert np.max(np.abs(x - y)) <= 1e-12 * max(np.max(np.abs(y)), 1e-300), field
            np.testing.assert_array_equal(x, z, err_msg=field)
    assert a.force is first  # the same buffer, overwritten


def test_mesh_holds_no_mutable_state(helical_model):
    """A mesh's attributes are the same objects before and after evaluations on
    both backends, a contact solution, the tangent and the mean stiffness: nothing
    is written onto the immutable mesh. Its derived tangent data is read-only,
    and ``dataclasses.replace`` computes it again for the new fields."""
    import dataclasses
    mesh = mesh_of(helical_model)
    before = dict(vars(mesh))
    q, theta = random_states(mesh, 2, seed=3)
    for backend in ("numpy", "taichi"):
        mesh.evaluate(q, theta, backend)
        mesh.evaluate(q[0], theta[0], backend, need_K=False)
    quasi_static_te(mesh, 500.0, [0.1, 0.2], backend="taichi")      # solve_contact inside
    mesh.tangent_from_sums(np.ones((3, mesh.n_slices)))
    mesh.mean_stiffness()
    after = vars(mesh)
    assert after.keys() == before.keys()
    assert all(after[k] is v for k, v in before.items())
    assert not any(isinstance(v, dict) for k, v in after.items() if k != "groups")
    Q, At, Bt = mesh.tangent_basis()
    for a in (Q, At, Bt, mesh._slice_products()):
        assert not a.flags.writeable
    assert mesh.tangent_basis() is mesh.tangent_basis()
    other = mesh.tangent_basis(rtol=1e-8)          # another tolerance: computed, not kept
    np.testing.assert_array_equal(other[0], Q)
    spur = dataclasses.replace(mesh, B=np.zeros_like(mesh.B))
    assert spur.spur and not mesh.spur
    assert spur.tangent_basis()[0].shape[1] < Q.shape[1]
    assert spur._slice_products().shape[0] == mesh.n_slices < mesh._slice_products().shape[0]


def test_caller_owned_workspaces_give_the_fresh_results(helical_model):
    """``mesh_workspaces`` keeps one kernel workspace per (batch size, need_K) for
    its owner; evaluations on it equal those on a fresh workspace per call, bit for
    bit; a workspace of another size or mesh is refused; the twin needs none."""
    from tgear.elements.mesh import mesh_workspaces
    from tgear.kernels.mesh import MeshWorkspace, MeshWorkspaces, mesh_contact
    mesh = mesh_of(helical_model)
    pool = mesh_workspaces(mesh, "taichi")
    assert isinstance(pool, MeshWorkspaces) and mesh_workspaces(mesh, "numpy") is None
    with pytest.raises(ValueError, match="backend"):
        mesh_workspaces(mesh, "cuda")
    q, theta = random_states(mesh, 3, seed=4)
    for rows in (slice(0, 1), slice(0, 3)):
        for need_K in (True, False):
            kept = mesh.evaluate(q[rows], theta[rows], "taichi", need_K=need_K, workspace=pool)
            again = mesh.evaluate(q[rows], theta[rows], "taichi", need_K=need_K, workspace=pool)
            fresh = mesh.evaluate(q[rows], theta[rows], "taichi", need_K=need_K)
            for field in ("delta", "force", "total_force", "gen_force", "K"):
                for other in (again, fresh):
                    np.testing.assert_array_equal(getattr(kept, field), getattr(other, field))
    assert pool.get(3, True) is pool.get(3, True) and pool.get(3, True) is not pool.get(1, True)
    with pytest.raises(ValueError, match="workspace is for 1 states"):
        mesh_contact(mesh, q, theta, workspace=MeshWorkspace(mesh, nb=1))
    with pytest.raises(ValueError, match="another mesh"):
        mesh_contact(mesh, q[:1], theta[:1], workspace=MeshWorkspace(mesh_of(helical_model)))


def test_batch_equals_single_evaluations(helical_model):
    """A batch of (q, θ1) rows gives the single evaluations (1e-14 relative)."""
    mesh = mesh_of(helical_model)
    q, theta = random_states(mesh, 3, seed=2)
    for backend, tol in (("numpy", 1e-14), ("taichi", 1e-14)):
        batch = mesh.evaluate(q, theta, backend)
        for i in range(3):
            one = mesh.evaluate(q[i], theta[i], backend)
            assert np.max(np.abs(one.K - batch.K[i])) <= tol * np.abs(batch.K).max()
            assert np.max(np.abs(one.force - batch.force[i])) <= tol * batch.force.max()


# --------------------------------------------------------------------------- forces, tangent
def test_tangent_is_the_derivative_of_the_generalised_force(helical_model):
    """K_M v = d(Σ f V)/dq · v and Σ f V · v = dU/dq · v, U = ½ Σ k max(Δ,0)², by central
    differences with the active set fixed (1e-6 relative)."""
    mesh = build_mesh(load_config("paper_helical", overrides=MODS))
    q, theta = random_states(mesh, 1, seed=4)
    q, th = q[0], theta[0]
    v = np.random.default_rng(9).normal(size=mesh.n_dofs) * 1e-12
    st = mesh.evaluate(q, th)
    plus, minus = mesh.evaluate(q + v, th), mesh.evaluate(q - v, th)
    assert np.array_equal(plus.active, st.active) and np.array_equal(minus.active, st.active)
    fd = (plus.gen_force - minus.gen_force) / 2
    np.testing.assert_allclose(fd, st.K @ v, rtol=1e-6, atol=1e-6 * np.abs(st.K @ v).max())

    def energy(s):
        return 0.5 * np.sum(s.force * np.where(s.active, s.delta, 0.0))
    assert (energy(plus) - energy(minus)) / 2 == pytest.approx(st.gen_force @ v, rel=1e-6)


def test_axial_forces_single_and_double_helical():
    """Rigid quasi-static mesh: the pinion's axial force Σ f h sin β_b = ±F sin β_b for a
    right/left hand (1e-9 of F) and 0 for the double-helical mesh; the torque balance
    Σ f R_b1 cos β_b = C_m holds (1e-9)."""
    cases = (("paper_helical", "right", 1.0), ("paper_helical", "left", -1.0),
             ("paper_double_helical", "right", 0.0))
    for name, hand, factor in cases:
        mesh = build_mesh(load_config(name, overrides={"gear.helix_hand": hand}))
        theta = period_angles(mesh, 16)
        res = quasi_static_te(mesh, 255.0, theta)
        y = res.te / mesh.base_radius1
        st = mesh.evaluate(np.outer(y, mesh.pinion_rotation), theta)
        axial = st.gen_force[:, 2]                       # rigid pinion body: u_z is mesh DOF 2
        expected = factor * st.total_force * math.sin(mesh.base_helix_angle)
        assert np.max(np.abs(axial - expected)) <= 1e-9 * st.total_force.max()
        torque = st.gen_force[:, 5]
        np.testing.assert_allclose(torque, 255.0, rtol=1e-9)


# --------------------------------------------------------------------------- modifications
def test_pitch_error_bookkeeping():
    """A deviation on pinion tooth 3 separates exactly the line that carries tooth 3; one
    base pitch later the same tooth is on the next line; seeded random errors repeat."""
    e1 = [0.0] * 26
    e1[3] = 10.0
    mesh = build_mesh(load_config("paper_spur", overrides={"mesh.pitch_error_pinion_um": e1}))
    theta = np.random.default_rng(1).uniform(0, 2 * np.pi, 300)
    sep = mesh.separation(theta)[..., 0]                     # (n, n_k)
    t1, _ = mesh.teeth(theta)
    np.testing.assert_allclose(sep, np.where(t1 == 3, 10e-6, 0.0), atol=1e-18)
    t_next, _ = mesh.teeth(theta + mesh.mesh_angle)
    np.testing.assert_array_equal(t_next[:, 1:], t1[:, :-1])
    a = build_mesh(load_config("paper_spur", overrides={"mesh.random_pitch_error_um": 2.0,
                                                        "mesh.random_seed": 4}))
    b = build_mesh(load_config("paper_spur", overrides={"mesh.random_pitch_error_um": 2.0,
                                                        "mesh.random_seed": 4}))
    np.testing.assert_array_equal(a.e1, b.e1)
    assert 0.5e-6 < a.e2.std() < 4e-6


def spur_single_contact_angle(mesh):
    """θ1 in the middle of the single-contact zone (one line in the zone)."""
    eps = mesh.pair.contact_ratio_profile
    return 0.5 * eps * mesh.mesh_angle


@pytest.mark.parametrize("regime", ["partial", "full"])
def test_load_distribution_under_helix_slope_deviation(regime):
    """Spur, constant k_len (Winkler foundation), rigid bodies, one pair, separation f η/b.
    Closed form (ISO 6336-1 K_Hβ): partial contact l = √(2 F b/(k f)), w_max = √(2 F k f/b);
    full contact w_max = F/b + k f/2. Loaded length within Δη, w_max within k f Δη/b,
    Σ f = F (1e-9), points with Δ ≤ 0 carry nothing."""
    f_hb = 20e-6
    cfg = load_config("paper_spur", overrides={"mesh.helix_slope_deviation_um": 20.0,
                                               "mesh.stiffness_model": "iso"})
    mesh = _constant_law(build_mesh(cfg))
    b, k = mesh.pair.face_width, mesh.k_table[0]
    F = k * f_hb * (0.5 * b) ** 2 / (2 * b) if regime == "partial" else k * b * f_hb
    theta = spur_single_contact_angle(mesh)
    assert mesh.pairs_in_contact(theta) == 1
    res = quasi_static_te(mesh, F * mesh.base_radius1, [theta])
    w = res.load_per_length[0]
    d_eta = mesh.width[0]
    if regime == "partial":
        length, w_max = math.sqrt(2 * F * b / (k * f_hb)), math.sqrt(2 * F * k * f_hb / b)
        assert length == pytest.approx(0.5 * b, rel=1e-12)
    else:
        length, w_max = b, F / b + k * f_hb / 2
    st = mesh.evaluate(np.outer(res.te / mesh.base_radius1, mesh.pinion_rotation), [theta])
    loaded = st.active[0].any(axis=0).sum() * d_eta
    assert abs(loaded - length) <= d_eta
    assert abs(w.max() - w_max) <= k * f_hb * d_eta / b
    assert res.total_force[0] == pytest.approx(F, rel=1e-9)
    lost = (st.stiffness[0] > 0) & (st.delta[0] <= 0)
    assert (lost.sum() > 0) == (regime == "partial")
    assert np.all(st.force[0][lost] == 0.0)


def _constant_law(mesh):
    """``mesh`` with a constant k_len (the mean of its table): a Winkler foundation, for
    the closed forms of constant stiffness."""
    import dataclasses
    return dataclasses.replace(mesh, k_table=np.full_like(mesh.k_table, mesh.k_table.mean()),
                               k_bands=())


def long_relief_config(model_name, load_torque, amount=None, constant=False):
    """Spur with the classic long linear tip relief on both gears: extent (ε_α − 1) p_bt
    from each tip, amount = the single-pair deflection at the design load (computed).
    ``constant``: both meshes with a constant k_len (:func:`_constant_law`)."""
    base = load_config("paper_spur", overrides={"mesh.stiffness_model": model_name})
    law = _constant_law if constant else (lambda m: m)
    mesh = law(build_mesh(base))
    theta = period_angles(mesh, 96)
    res = quasi_static_te(mesh, load_torque, theta)
    if amount is None:
        amount = res.approach[res.pairs == 1].mean()
    extent = (mesh.pair.contact_ratio_profile - 1) * mesh.pair.base_pitch
    over = {"mesh.stiffness_model": model_name, "mesh.tip_relief_pinion_um": amount * 1e6,
            "mesh.tip_relief_gear_um": amount * 1e6,
            "mesh.tip_relief_length_pinion_mm": extent * 1e3,
            "mesh.tip_relief_length_gear_mm": extent * 1e3}
    return law(build_mesh(load_config("paper_spur", overrides=over))), mesh, theta


def test_tip_relief_iso_spur_cancels_te_at_design_load():
    """Constant k_len: unmodified ptp TE = F/(2 k b) (closed form, 1e-9); with the long
    linear relief designed for 255 N·m the TE is flat at that load (< 1e-6 of the
    unmodified ptp) and not at 0.5× or 1.5× (≥ 0.4 of the unmodified ptp, measured 0.5)."""
    relieved, plain, theta = long_relief_config("iso", 255.0, constant=True)
    F = 255.0 / plain.base_radius1
    ptp0 = quasi_static_te(plain, 255.0, theta).peak_to_peak
    assert ptp0 == pytest.approx(F / (2 * plain.k_table[0] * plain.pair.face_width), rel=1e-9)
    assert quasi_static_te(relieved, 255.0, theta).peak_to_peak < 1e-6 * ptp0
    for lam in (0.5, 1.5):
        assert quasi_static_te(relieved, 255.0 * lam, theta).peak_to_peak >= 0.4 * ptp0


def test_tip_relief_pem_minimum_near_design_load():
    """Position-dependent stiffness, same design: over loads 0.25…2 × 255 N·m the ptp TE
    is smallest at 1.0–1.1 × (measured 0.67 µm at 1.0×, 7.0 µm unmodified) and below
    0.15 of the unmodified ptp there; without relief the ptp grows with the load."""
    relieved, plain, theta = long_relief_config("potential_energy", 255.0)
    lams = np.array([0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0])
    with_relief = np.array([quasi_static_te(relieved, 255 * x, theta).peak_to_peak for x in lams])
    without = np.array([quasi_static_te(plain, 255 * x, theta).peak_to_peak for x in lams])
    assert lams[np.argmin(with_relief)] in (1.0, 1.1)
    assert with_relief.min() < 0.15 * without[lams == 1.0][0]
    assert np.all(np.diff(without) > 0)


# --------------------------------------------------------------------------- quasi-static, contact
def test_quasi_static_te_unmodified_helical_is_force_over_stiffness(helical_model):
    """No separations: all points of the zone carry load, so TE cos β_b = F / k(θ1) and
    F = C_m/(R_b1 cos β_b) (1e-12)."""
    mesh = mesh_of(helical_model)
    theta = period_angles(mesh, 24)
    res = quasi_static_te(mesh, 255.0, theta)
    F = 255.0 / (mesh.base_radius1 * math.cos(mesh.base_helix_angle))
    np.testing.assert_allclose(res.total_force, F, rtol=1e-12)
    np.testing.assert_allclose(res.approach, F / mesh.stiffness_curve(theta), rtol=1e-12)
    np.testing.assert_allclose(res.stiffness, mesh.stiffness_curve(theta), rtol=1e-12)
    for backend in ("taichi",):
        other = quasi_static_te(mesh, 255.0, theta, backend=backend)
        np.testing.assert_allclose(other.te, res.te, rtol=1e-12)


def condensed_stiffness(model, mesh):
    """The model's K with radial springs (5e8 N/m) at the bearings and the brake rotation
    held (1e9 N·m/rad), condensed onto the mesh DOFs (Schur complement)."""
    K = model.K.toarray()
    for b in model.config.bearings:
        name = b.shaft + "_shaft"
        for comp in (0, 1):
            i = model.dof(name, b.position, ("u_x", "u_y")[comp])
            K[i, i] += 5e8
    c = model.config.couplings
    i = model.dof("gear_shaft", c.brake_position, "theta_z")
    K[i, i] += 1e9
    m = mesh.dofs
    o = np.setdiff1d(np.arange(model.n_dof), m)
    Kmo = K[np.ix_(m, o)]
    return K[np.ix_(m, m)] - Kmo @ np.linalg.solve(K[np.ix_(o, o)], Kmo.T)


@pytest.mark.parametrize("name", ["paper_helical", "paper_double_helical"])
def test_contact_algorithm_on_the_flexible_model(name):
    """Active-set solution on the condensed shafts with crowning and errors: the equations
    hold (residual 1e-9 of the load scale), Δ > 0 exactly where f > 0, the pinion torque
    balance e·Σ f V = C_m (1e-9), both backends agree (1e-10)."""
    model = model_of(name, **MODS)
    mesh = mesh_of(model)
    K = condensed_stiffness(model, mesh)
    load = np.zeros(mesh.n_dofs)
    load[np.flatnonzero(mesh.pinion_rotation)[0]] = 255.0
    theta = period_angles(mesh, 4)
    y0 = np.outer(np.ones(4), mesh.pinion_rotation * 3e-4)
    sols = [solve_contact(mesh, theta, K, load, y0, backend=bk) for bk in ("numpy", "taichi")]
    for sol in sols:
        assert np.all(sol.converged)
        st = sol.state
        res = sol.q @ K.T + st.gen_force - load
        assert np.max(np.abs(res)) <= 1e-9 * np.abs(st.gen_force).max()
        np.testing.assert_array_equal(st.force > 0, st.active)
        np.testing.assert_allclose(st.gen_force @ mesh.pinion_rotation, 255.0, rtol=1e-9)
        assert 0 < st.active.sum() < (st.stiffness > 0).sum()
    np.testing.assert_allclose(sols[1].q, sols[0].q, rtol=1e-10,
                               atol=1e-10 * np.abs(sols[0].q).max())


def test_mesh_dofs_are_the_body_element_nodes(spur_model):
    """60 mesh DOFs: the 6 DOFs of the 5 body nodes of each shaft, sorted."""
    mesh = mesh_of(spur_model)
    expect = [spur_model.offsets[n] + 6 * node + c for n in ("pinion_shaft", "gear_shaft")
              for node in spur_model.shafts[n].body_nodes for c in range(6)]
    np.testing.assert_array_equal(mesh.dofs, np.sort(expect))
    assert mesh.n_points == mesh.n_lines * mesh.n_slices == 80


def test_bad_backend_and_shapes(spur_model):
    mesh = mesh_of(spur_model)
    with pytest.raises(ValueError, match="backend"):
        mesh.evaluate(np.zeros(mesh.n_dofs), 0.0, backend="cuda")
    with pytest.raises(ValueError, match="mesh DOFs"):
        mesh.evaluate(np.zeros(7), 0.0)
