"""The ``iso`` stiffness law against hand calculations of ISO 6336-1:2019 (method B,
clause 9) for the paper's spur pair, and the exact mean mesh stiffness (K̄_M) used
by the linearised model against ε_α-weighted closed forms."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from tgear import build_model, load_config, solve_static
from tgear.elements.geometry import GearPair, iso_basic_rack_factor
from tgear.elements.mesh import build_mesh
from tgear.elements.tooth_stiffness import hat_averages, weber_pair_stiffness_per_width

# ISO 6336-1:2019 Table 11, q′ = C1 + C2/z_n1 + C3/z_n2 (x1 = x2 = 0), z_n = 26, 157
Q_PRIME = 0.04723 + 0.15551 / 26 + 0.25791 / 157
C_PRIME_TH = 1.0 / Q_PRIME                      # 18.230 N/(mm·µm)
C_B = (1 + 0.5 * (1.2 - 1.25)) * (1 - 0.02 * (20 - 20))   # eq. 88–89: 0.975
C_PRIME = C_PRIME_TH * 0.8 * 1.0 * C_B          # eq. 82, C_M = 0.8, C_R = 1, β = 0


def _iso(name="paper_spur", **over):
    return load_config(name, overrides={"mesh.stiffness_model": "iso", **over})


def test_iso_figures_of_the_paper_pair_by_hand():
    """c′_th, C_B, c′ and c_γα of the paper's spur pair (N/(mm·µm), printed digits)."""
    pair = GearPair.from_config(load_config("paper_spur").gear)
    eps = pair.contact_ratio_profile
    assert iso_basic_rack_factor(1.25, 20.0) == pytest.approx(0.975, abs=1e-15)
    assert pair.iso_basic_rack_factor == pytest.approx(0.975, abs=1e-15)
    s = pair.iso_stiffness()                      # C_B from the basic rack by default
    assert s.CB == pytest.approx(0.975, abs=1e-15)
    assert s.cprime_th / 1e9 == pytest.approx(C_PRIME_TH, rel=1e-12)
    assert s.cprime / 1e9 == pytest.approx(C_PRIME, rel=1e-12)
    assert round(s.cprime / 1e9, 2) == 14.22
    assert s.cgamma_alpha / 1e9 == pytest.approx(C_PRIME * (0.75 * eps + 0.25), rel=1e-12)
    assert round(pair.iso_stiffness(CB=1.0).cgamma_alpha / 1e9, 2) == 22.87
    assert round(s.cgamma_alpha / 1e9, 2) == 22.30


def test_config_default_basic_rack_factor_and_override():
    """iso_CB absent: the basic rack's 0.975; a config value wins."""
    assert load_config("paper_spur").mesh.iso_CB is None
    base = build_mesh(_iso()).mean_stiffness()
    one = build_mesh(_iso(**{"mesh.iso_CB": 1.0})).mean_stiffness()
    assert one / base == pytest.approx(1.0 / 0.975, rel=1e-12)


def test_iso_square_wave_single_and_double_contact():
    """Spur: Σ k = c′ b in single contact, 1.75 c′ b in double contact (away from the
    two table intervals that carry each step), 1e-12."""
    mesh = build_mesh(_iso())
    pair, b = mesh.pair, mesh.pair.face_width
    p, eps = pair.base_pitch, pair.contact_ratio_profile
    # fraction of the mesh period: double contact for frac < ε_α − 1, single after
    frac = np.array([0.2, 0.5, 0.7, 0.9])
    k = mesh.stiffness_curve(frac * mesh.mesh_angle)
    double = frac < eps - 1
    c = C_PRIME * 1e9 * b
    np.testing.assert_allclose(k[double], 1.75 * c, rtol=1e-12)
    np.testing.assert_allclose(k[~double], c, rtol=1e-12)
    assert pair.contact_ratio_profile == pytest.approx(1.7578, abs=1e-4)


@pytest.mark.parametrize("name", ["paper_spur", "paper_helical", "paper_double_helical"])
def test_iso_mean_is_c_gamma_alpha_b_closed_form(name):
    """Mean Σ k = c′ b [(2 − ε_α) + 1.75 (ε_α − 1)] = c_γα b for every helix angle (1e-12)."""
    cfg = _iso(name)
    mesh = build_mesh(cfg)
    pair = mesh.pair
    eps = pair.contact_ratio_profile
    b = min(cfg.gear.face_width_pinion, cfg.gear.face_width_gear)
    cp = pair.iso_stiffness().cprime
    assert mesh.mean_stiffness() == pytest.approx(cp * b * ((2 - eps) + 1.75 * (eps - 1)), rel=1e-12)


def test_hat_averages_keep_the_integral():
    """The table of a step function integrates (trapezoid) to the step's integral."""
    grid = np.linspace(0.0, 1.0, 17)
    v = hat_averages(np.array([0.0, 0.3141, 0.7, 1.0]), np.array([2.0, 1.0, 3.0]), grid)
    trap = np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(grid))
    assert trap == pytest.approx(2 * 0.3141 + (0.7 - 0.3141) + 3 * 0.3, rel=1e-14)
    assert v[0] == 2.0 and v[8] == 1.0 and v[-1] == 3.0


def _rotation(mesh):
    return mesh.pinion_rotation


@pytest.mark.parametrize("law", ["iso", "weber"])
def test_mean_tangent_against_closed_forms(law):
    """K̄_M along a rigid pinion rotation: rᵀ K̄_M r = R_b1² k̄ (spur, all points in
    contact at the static load), with k̄ the ε_α-weighted closed form (iso:
    c′ b [(2 − ε_α) + 1.75 (ε_α − 1)]) or (b/p_bt) ∫ k_pw dξ of the Weber law by
    adaptive quadrature of the law itself (not the kernels' table): 1e-6."""
    cfg = load_config("paper_spur", overrides={"mesh.stiffness_model": law})
    model = build_model(cfg)
    mesh, pair = model.mesh, model.gear_pair
    b, p, eps = pair.face_width, pair.base_pitch, pair.contact_ratio_profile
    if law == "iso":
        k_bar = pair.iso_stiffness().cprime * b * ((2 - eps) + 1.75 * (eps - 1))
    else:
        load = cfg.operating.input_torque / (pair.base_radius1 * b)
        E, nu = cfg.material.youngs_modulus, cfg.material.poisson_ratio

        def k_pw(x):
            return float(weber_pair_stiffness_per_width(pair, x, E, nu, load)[0])
        k_bar = quad(k_pw, pair.xi_A, pair.xi_E, epsabs=0, epsrel=1e-12, limit=200)[0] * b / p
    st = solve_static(model, 3000.0)
    K = mesh.mean_tangent(st.displacement[mesh.dofs])
    r = _rotation(mesh)
    assert r @ K @ r == pytest.approx(pair.base_radius1 ** 2 * k_bar, rel=1e-6)


def test_mean_tangent_against_a_fine_sampling_with_tip_relief():
    """With a tip relief that opens points near the tips at the static load, K̄_M
    equals the mean of the evaluated tangents over 40 000 positions of a period
    (sampling error ~1/40 000 of the jumps): 1e-4 of its largest entry."""
    cfg = load_config("paper_helical", overrides={
        "mesh.tip_relief_pinion_um": 15.0, "mesh.tip_relief_length_pinion_mm": 2.0,
        "mesh.tip_relief_gear_um": 15.0, "mesh.tip_relief_length_gear_mm": 2.0})
    model = build_model(cfg)
    mesh = model.mesh
    q = solve_static(model, 3000.0).displacement[mesh.dofs]
    theta = (np.arange(40_000) + 0.5) / 40_000 * mesh.mesh_angle
    st = mesh.evaluate(np.repeat(q[None], len(theta), 0), theta, need_K=False)
    S = mesh.slice_sums(st.stiffness, st.active, mesh.xi(theta)).mean(axis=0)
    exact = mesh.mean_slice_sums(q)
    assert not st.active[st.stiffness > 0].all()          # the relief opened points
    np.testing.assert_allclose(exact, S, rtol=0, atol=1e-4 * np.abs(S).max(axis=1, keepdims=True).max())
    K = mesh.mean_tangent(q)
    assert np.abs(K - K.T).max() <= 1e-12 * np.abs(K).max()


def test_linear_system_uses_the_exact_mean():
    """linear_system's K_mesh is the exact mean tangent (not a 24-position average)."""
    from tgear.analysis.linearise import linear_system
    model = build_model(load_config("paper_spur"))
    lin = linear_system(model, 3000.0)
    mesh = model.mesh
    K = mesh.mean_tangent(lin.static.displacement[mesh.dofs])
    np.testing.assert_allclose(lin.K_mesh[np.ix_(mesh.dofs, mesh.dofs)], K, rtol=0,
                               atol=1e-12 * np.abs(K).max())
    assert math.isclose(_rotation(mesh) @ K @ _rotation(mesh) / model.gear_pair.base_radius1 ** 2,
                        mesh.mean_stiffness(), rel_tol=1e-9)
