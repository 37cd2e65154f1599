"""Tests of the tooth-pair stiffness laws (tgear.elements.tooth_stiffness).

Tiers and tolerances (each stated at its assert):
* independent formulas: Tian's angle-form potential-energy integrals (1e-10);
  a constant-thickness cantilever for the root segment (1e-10); Weber's
  (Cornell 1981) bending/shear/compression integrals in a radius
  parametrisation of the involute (1e-9); McEwen's plane-strain subsurface
  field integrated to the tooth centreline for the contact law (1e-9), and
  its Weber–Banaschek logarithmic limit (within (b/h)²); the foundation
  lever u_f from a Cartesian intersection of the load line (1e-12);
* geometry: two derivations of the rack-generated root half angle θ_f (1e-12);
* transcription: Sainsot et al. (2004) Table 1 against the coefficients
  L*, M* quoted by an independent implementation (3 digits);
* model comparisons against ISO 6336-1 for the paper's gear (bands stated,
  measured values in the docstrings), labelled as such.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from tgear.config import load_config
from tgear.elements.geometry import GearPair, involute
from tgear.elements.mesh import build_mesh
from tgear.elements.tooth_stiffness import (ToothSection, k_len_table, pair_stiffness_per_width,
                                   rack_root_half_angle, sainsot_coefficients,
                                   tooth_compliances, weber_contact_compliance,
                                   weber_pair_stiffness_per_width, weber_tooth_compliances)

E, NU = 2.1e11, 0.3


@pytest.fixture(scope="module")
def paper_pair():
    return GearPair.from_config(load_config("paper_spur").gear)


def iso_comparison(model, **over):
    """(max single-pair stiffness per unit width, mean/(c_γα b), c′) for the paper spur gear."""
    cfg = load_config("paper_spur", overrides={"mesh.stiffness_model": model, **over})
    mesh = build_mesh(cfg)
    pair = mesh.pair
    iso = pair.iso_stiffness(cfg.mesh.iso_CM, cfg.mesh.iso_CR, cfg.mesh.iso_CB)
    xi = np.linspace(pair.xi_A, pair.xi_E, 401)
    k = mesh.k_len(xi) / math.cos(pair.base_helix_angle)
    assert pair.xi_E - pair.base_pitch <= xi[np.argmax(k)] <= pair.xi_A + pair.base_pitch
    return k.max(), mesh.mean_stiffness() / (iso.cgamma_alpha * pair.face_width), iso.cprime


# --------------------------------------------------------------------------- potential energy
def test_pem_integrals_against_tian_angle_form():
    """Bending, shear and axial compliances against Tian's (2004) angle-form integrals
    (root on the base circle), adaptive quadrature: 1e-10 relative."""
    E, nu, rb = 2.068e11, 0.3, 0.03
    a2 = math.pi / 38 + math.tan(math.radians(20)) - math.radians(20)
    tooth = ToothSection(rb, rb, a2, 0.01)
    for tac in (0.15, 0.35, 0.6):
        a1 = tac - a2
        c = tooth_compliances(tooth, tac, E, nu)
        h = lambda a: math.sin(a) + (a2 - a) * math.cos(a)            # noqa: E731
        kb = quad(lambda a: 3 * (1 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a))) ** 2
                  * (a2 - a) * math.cos(a) / (2 * E * h(a) ** 3), -a1, a2, epsrel=1e-13)[0]
        ks = quad(lambda a: 1.2 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(a1) ** 2
                  / (E * h(a)), -a1, a2, epsrel=1e-13)[0]
        ka = quad(lambda a: (a2 - a) * math.cos(a) * math.sin(a1) ** 2 / (2 * E * h(a)),
                  -a1, a2, epsrel=1e-13)[0]
        assert c["bending"][0] == pytest.approx(kb, rel=1e-10)
        assert c["shear"][0] == pytest.approx(ks, rel=1e-10)
        assert c["axial"][0] == pytest.approx(ka, rel=1e-10)


def test_pem_root_segment_is_a_constant_thickness_cantilever():
    """Root circle below the base circle: the extra compliance is that of a straight
    beam of half thickness R_b sin α2 (closed form, 1e-10 relative)."""
    E, nu, rb, a2 = 2.1e11, 0.3, 0.0489, 0.0753
    rf = 0.047
    low, base = ToothSection(rb, rf, a2, 0.015), ToothSection(rb, rb, a2, 0.015)
    tac = 0.4
    a1 = tac - a2
    hc, yc, _ = base.flank(a1)
    hb, yb = rb * math.sin(a2), rb * math.cos(a2)
    yf = math.sqrt(rf ** 2 - hb ** 2)
    c, s = math.cos(a1), math.sin(a1)
    # ∫ (c (yc − y) − hc s)² dy over [yf, yb], with u = c(yc − y) − hc s linear in y
    u0, u1 = c * (yc - yf) - hc * s, c * (yc - yb) - hc * s
    bend = (u0 ** 3 - u1 ** 3) / (3 * c) / (E * 2 * hb ** 3 / 3)
    G = E / (2 * (1 + nu))
    d_low, d_base = tooth_compliances(low, tac, E, nu), tooth_compliances(base, tac, E, nu)
    assert d_low["bending"][0] - d_base["bending"][0] == pytest.approx(bend, rel=1e-10)
    assert d_low["shear"][0] - d_base["shear"][0] == pytest.approx(
        1.2 * c ** 2 * (yb - yf) / (2 * hb) / G, rel=1e-10)


def test_pem_symmetric_pair_and_table():
    """Equal gears: k_pw(ξ) symmetric about the pitch point (1e-12); the kernels' 1025-point
    table interpolates the law to 2e-4 relative."""
    pair = GearPair(30, 30, 3e-3, 20.0, 0.02)
    xi = np.linspace(pair.xi_A, pair.xi_E, 51)
    k = pair_stiffness_per_width(pair, xi, 2.1e11, 0.3, 0.01, 0.01)
    np.testing.assert_allclose(k, k[::-1], rtol=1e-12)
    cfg = load_config("paper_spur", overrides={"mesh.stiffness_model": "potential_energy"})
    mesh = build_mesh(cfg)
    p = mesh.pair
    xi = np.linspace(p.xi_A, p.xi_E, 1001)
    exact = pair_stiffness_per_width(p, xi, 2.1e11, 0.3, 0.047, 0.0675, plane_strain=True)
    np.testing.assert_allclose(mesh.k_len(xi), exact, rtol=2e-4)


def test_pem_stiffness_against_iso_6336():
    """Paper gear (Z 26/157, m 4, 20°, b 40 mm, plane strain), PEM + Sainsot with the
    default r_int = the body sections of the shaft model (94 / 135 mm: h_f 1.0 → 1.4
    (clipped), 4.6): single-pair stiffness 12.9 N/(mm·µm) at most, mean 0.90 c_γα b
    (ISO c′ = 14.6). Asserted: the ISO band 12–18 N/(mm·µm), mean within ±25 % of
    c_γα b. With the shaft bores as r_int (30 mm: h_f 3.1 and 20.6 → 7) the wheel's
    Sainsot term would also hold the torsion of its disc inside the 135 mm hub
    (≈ 0.19 h_f² of P*), which the beam already carries: 9.2 and 0.66, asserted as
    0.5 c′ ≤ max ≤ 0.75 c′ and 0.5 ≤ mean ≤ 0.8 to show that r_int matters."""
    kmax, ratio, cprime = iso_comparison("potential_energy")
    assert 12e9 <= kmax <= 18e9
    assert 0.75 <= ratio <= 1.25
    kmax, ratio, _ = iso_comparison("potential_energy", **{
        "mesh.rim_bore_diameter_pinion_mm": 30.0, "mesh.rim_bore_diameter_gear_mm": 30.0})
    assert 0.5 * cprime <= kmax <= 0.75 * cprime
    assert 0.5 <= ratio <= 0.8


# --------------------------------------------------------------------------- shared geometry
def test_rack_root_half_angle_two_constructions():
    """θ_f from the tip-round centre (module) equals the construction from the round's
    tangent point on the flank at depth h_a*: [π/2 + 2 h_a* tan α + 2ρ* cos α]/z (1e-12);
    ISO 53 A gives ρ* = 0.38; the fillet makes the root wider than the beam's own section
    at r_f for both paper gears."""
    a = math.radians(20.0)
    for z, ha, hf in ((17, 1.0, 1.25), (26, 1.0, 1.25), (157, 1.0, 1.4), (40, 0.9, 1.2)):
        rho = (hf - ha) / (1 - math.sin(a))
        other = (math.pi / 2 + 2 * ha * math.tan(a) + 2 * rho * math.cos(a)) / z
        assert rack_root_half_angle(z, a, ha, hf) == pytest.approx(other, rel=1e-12)
    assert (1.25 - 1.0) / (1 - math.sin(a)) == pytest.approx(0.38, abs=5e-4)
    pair = GearPair.from_config(load_config("paper_spur").gear)
    for g in (1, 2):
        t = ToothSection.of_gear(pair, g, 0.015)
        beam_only = ToothSection(t.base_radius, t.root_radius, t.half_angle, t.bore_radius)
        assert t.root_half_angle > 1.2 * beam_only.root_half_angle


def test_sainsot_table_against_an_independent_transcription():
    """Sainsot et al. (2004) Table 1 evaluated at h_f = 1.4, θ_f = 0.12 and 0.18 against the
    values L* = 6.87, M* = 1.05 … 1.09 in the verification notes of an independent
    re-implementation, to their 3 digits."""
    L, M, _, _ = sainsot_coefficients(1.4, 0.12)
    assert L == pytest.approx(6.87, abs=0.01) and M == pytest.approx(1.05, abs=0.01)
    L, M, _, _ = sainsot_coefficients(1.4, 0.18)
    assert L == pytest.approx(6.87, abs=0.01) and M == pytest.approx(1.09, abs=0.01)


# --------------------------------------------------------------------------- Weber–Banaschek
def _radius_form(tooth, tac, Ep, G):
    """Cornell's (1981) Weber integrals written in the radius r of the flank point:
    half angle ψ = α2 − inv α_r, h = r sin ψ, y = r cos ψ, dy = d(r cos ψ)."""
    rb, a2 = tooth.base_radius, tooth.half_angle
    a1 = tac - a2
    rc = rb * math.hypot(1.0, tac)
    psi = lambda r: a2 - involute(math.acos(rb / r))                          # noqa: E731
    hc, yc = rc * math.sin(psi(rc)), rc * math.cos(psi(rc))

    def geo(r):
        p = psi(r)
        dpsi = -math.sqrt(r ** 2 - rb ** 2) / (rb * r)   # −d(inv α_r)/dr = −tan α_r / r
        return r * math.sin(p), r * math.cos(p), math.cos(p) - r * math.sin(p) * dpsi

    def bend(r):
        h, y, dy = geo(r)
        return (math.cos(a1) ** 2 * ((yc - y) ** 2 - hc * math.tan(a1) * (yc - y))
                * 12 / (Ep * (2 * h) ** 3) * dy)

    def area(r):
        h, _, dy = geo(r)
        return dy / (2 * h)

    r0 = tooth.root_radius
    ia = quad(area, r0, rc, epsrel=1e-13)[0]
    return {"bending": quad(bend, r0, rc, epsrel=1e-13)[0],
            "shear": 1.2 * math.cos(a1) ** 2 * ia / G, "axial": math.sin(a1) ** 2 * ia / Ep}


def test_weber_beam_against_radius_form(paper_pair):
    """Weber–Banaschek bending, shear and compression of the paper's wheel tooth (root above
    the base circle) against the same formulas integrated in the flank radius by adaptive
    quadrature: 1e-9 relative, plane stress and plane strain."""
    tooth = ToothSection.of_gear(paper_pair, 2, 1.0)
    for plane_strain in (False, True):
        Ep = E / (1 - NU ** 2) if plane_strain else E
        for tac in (0.34, 0.37, 0.40):   # inside the active flank (0.33 … 0.40)
            c = weber_tooth_compliances(tooth, tac, E, NU, plane_strain)
            ref = _radius_form(tooth, tac, Ep, E / (2 * (1 + NU)))
            for key in ("bending", "shear", "axial"):
                assert c[key][0] == pytest.approx(ref[key], rel=1e-9)


def test_weber_foundation_hand_evaluation(paper_pair):
    """Weber/O'Donnell foundation (Cornell 1981) at one contact of the pinion: u_f from a
    Cartesian intersection of the load line with the tooth centreline (1e-12), then the
    plane-stress and plane-strain formulas by hand (1e-12)."""
    tooth = ToothSection.of_gear(paper_pair, 1, 1.0)
    tac = 0.45
    a1 = tac - tooth.half_angle
    # contact point in the tooth frame (centreline = y axis), load direction (−cos α1, −sin α1)
    rb = tooth.base_radius
    r = rb * math.hypot(1, tac)
    psi = tooth.half_angle - involute(math.acos(rb / r))
    x0, y0 = r * math.sin(psi), r * math.cos(psi)
    y_cross = y0 - x0 * math.tan(a1)
    uf = y_cross - tooth.root_radius
    sf = 2 * tooth.root_radius * tooth.root_half_angle
    for plane_strain in (False, True):
        c = weber_tooth_compliances(tooth, tac, E, NU, plane_strain)["foundation"][0]
        x = uf / sf
        P = 1.534 * (1 + 0.4167 * math.tan(a1) ** 2 / (1 + NU))
        if plane_strain:
            ref = (1 - NU ** 2) * math.cos(a1) ** 2 / E * (
                16.67 / math.pi * x ** 2 + 2 * (1 - NU - 2 * NU ** 2) / (1 - NU ** 2) * x + P)
        else:
            ref = math.cos(a1) ** 2 / E * (16.67 / math.pi * x ** 2 + 2 * (1 - NU) * x + P)
        assert c == pytest.approx(ref, rel=1e-12)
    u_lib, _ = tooth.foundation_lever(np.array([a1]), np.array([x0]), np.array([y0]))
    assert u_lib[0] == pytest.approx(uf, rel=1e-12)


def test_weber_contact_against_mcewen_field():
    """Contact approach: the plane-strain strain ε_z on the load axis from McEwen's Hertz
    line-contact stresses (Johnson 1985, eq. 4.50: σ_z = −p0 b/√(b² + z²),
    σ_x = −(p0/b)[(b² + 2z²)/√(b² + z²) − 2z]) integrated from the surface to depth h_i in
    each body: 1e-9 relative; for h ≫ b Weber & Banaschek's
    (2q(1 − ν²)/(πE)) [ln(4 h1 h2/b²) − ν/(1 − ν)] within 2 (b/h)²."""
    q, r1, r2, h1, h2 = 1.5e5, 0.012, 0.09, 2.6e-3, 3.1e-3
    R = r1 * r2 / (r1 + r2)
    b = math.sqrt(8 * q * R * (1 - NU ** 2) / (math.pi * E))
    p0 = 2 * q / (math.pi * b)

    def approach(h):
        def strain(z):
            s = math.sqrt(b * b + z * z)
            sz, sx = -p0 * b / s, -p0 / b * ((b * b + 2 * z * z) / s - 2 * z)
            return -((1 - NU ** 2) * sz - NU * (1 + NU) * sx) / E
        return quad(strain, 0.0, h, epsrel=1e-13, limit=200)[0]

    c = weber_contact_compliance(q, np.array([r1]), np.array([r2]), np.array([h1]),
                                 np.array([h2]), E, NU)[0]
    assert c * q == pytest.approx(approach(h1) + approach(h2), rel=1e-9)
    wb = 2 * (1 - NU ** 2) / (math.pi * E) * (math.log(4 * h1 * h2 / b ** 2) - NU / (1 - NU))
    assert abs(c - wb) / wb <= 2 * (b / min(h1, h2)) ** 2


def test_weber_contact_is_a_secant_law_and_needs_a_load(paper_pair):
    """The secant compliance δ/q falls with the load (logarithmic law); a non-positive load or
    a missing one is refused with a clear error."""
    args = (np.array([0.015]), np.array([0.11]), np.array([2.5e-3]), np.array([2.5e-3]), E, NU)
    assert weber_contact_compliance(2e5, *args)[0] < weber_contact_compliance(1e5, *args)[0]
    with pytest.raises(ValueError, match="line_load"):
        weber_contact_compliance(0.0, *args)
    with pytest.raises(ValueError, match="line_load"):
        k_len_table(paper_pair, "weber", E=E, nu=NU)
    with pytest.raises(ValueError, match="allowed"):
        k_len_table(paper_pair, "hertz", E=E, nu=NU)


def test_weber_symmetric_pair_and_table():
    """Equal gears: the Weber k_pw(ξ) is symmetric about the pitch point (1e-12); the mesh
    table is the law at the nominal load C_m/(R_b1 b) (2e-4, table interpolation)."""
    pair = GearPair(30, 30, 3e-3, 20.0, 0.02)
    xi = np.linspace(pair.xi_A, pair.xi_E, 51)
    k = weber_pair_stiffness_per_width(pair, xi, E, NU, 1e5)
    np.testing.assert_allclose(k, k[::-1], rtol=1e-12)
    cfg = load_config("paper_spur", overrides={"mesh.stiffness_model": "weber"})
    mesh = build_mesh(cfg)
    p = mesh.pair
    load = cfg.operating.input_torque / (p.base_radius1 * p.face_width)
    xi = np.linspace(p.xi_A, p.xi_E, 1001)
    np.testing.assert_allclose(mesh.k_len(xi), weber_pair_stiffness_per_width(p, xi, E, NU, load),
                               rtol=2e-4)


def test_weber_stiffness_against_iso_6336():
    """Model comparison (the acceptance band). Paper gear, Weber–Banaschek tooth and
    foundation + Weber contact at F_bt/b = 130 N/mm, plane strain: the single-pair stiffness
    per unit face width is 15.5 N/(mm·µm) at most (ISO c′ = 14.6, c′_th = 18.2) and the mean
    mesh stiffness 1.06 c_γα b. Asserted: 12–18 N/(mm·µm), mean within ±25 % of c_γα b."""
    kmax, ratio, _ = iso_comparison("weber")
    assert 12e9 <= kmax <= 18e9
    assert 0.75 <= ratio <= 1.25
