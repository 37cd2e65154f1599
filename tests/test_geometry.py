"""Tests of tgear.elements.geometry: hand calculations, published examples, invariants, errors.

Tiers and tolerances (each stated at the assert):
* closed forms typed in by hand for the paper's gear (Z = 26/157, m_n = 4 mm):
  1e-12 relative — the same formulas evaluated in a different order;
* published worked examples: ISO/TR 6336-30:2017 Annex A example 1 (stiffness) to
  the printed digits, 5e-4 relative; KHK Gear Technical Reference Table 4.4 /
  profile-shifted spur pair (z = 12/24, x = 0.6/0.36) to its printed digits;
* second, algebraically different formulas (tip pressure angles for ε_α,
  tan β_b/p_bt for ε_β, the involute equation for α_wt): 1e-12 relative;
* geometric invariants of the frame (docs/architecture.md §2): 1e-12 relative;
* every bad argument raises ConfigError naming the argument.
"""

import math
import warnings

import numpy as np
import pytest

from tgear.config import ConfigError, default_config_path, load_config
from tgear.elements.geometry import (
    GearPair, GeometryWarning, N_PER_MM_UM, involute, inverse_involute,
    iso_basic_rack_factor, iso_cprime_th, iso_gear_blank_factor,
)

MM = 1e-3
REL = 1e-12


def paper_spur():
    return GearPair(26, 157, 4 * MM, 20.0, 40 * MM, face_width1=50 * MM)


def paper_helical():
    return GearPair(26, 157, 4 * MM, 20.0, 40 * MM, base_helix_angle_deg=10.0,
                    face_width1=50 * MM)


def iso_example():
    """ISO/TR 6336-30:2017 Annex A ex. 1; basic rack ISO 53 D (h_fP = 1.4 m_n)."""
    return GearPair(17, 103, 8 * MM, 20.0, 100 * MM, helix_angle_deg=15.8, x1=0.145,
                    x2=0.0, dedendum_coef=1.4, center_distance=500 * MM)


def shifted_helical():
    return GearPair(23, 61, 3 * MM, 20.0, 30 * MM, helix_angle_deg=18.0, x1=0.35, x2=-0.1)


ALL_PAIRS = [paper_spur, paper_helical, iso_example, shifted_helical]


# --------------------------------------------------------------------------- #
# Hand calculations, the paper's gear
# --------------------------------------------------------------------------- #
def test_paper_spur_radii_pitch_and_center_distance_by_hand():
    """r = z m/2, r_b = r cos 20°, r_a = r + m, r_f = r − 1.25 m, p_bt = π m cos 20°."""
    g, c20 = paper_spur(), math.cos(math.radians(20.0))
    hand = {"pitch_radius1": 52.0, "pitch_radius2": 314.0,
            "base_radius1": 52.0 * c20, "base_radius2": 314.0 * c20,
            "tip_radius1": 56.0, "tip_radius2": 318.0,
            "root_radius1": 47.0, "root_radius2": 309.0,
            "base_pitch": 4.0 * math.pi * c20, "normal_base_pitch": 4.0 * math.pi * c20,
            "reference_center_distance": 366.0, "center_distance": 366.0,
            "transverse_module": 4.0}
    for name, value_mm in hand.items():
        assert getattr(g, name) == pytest.approx(value_mm * MM, rel=REL), name
    assert g.operating_pressure_angle == pytest.approx(math.radians(20.0), rel=REL)
    assert g.gear_ratio == 157 / 26
    assert g.contact_ratio_overlap == 0.0


def test_paper_spur_profile_contact_ratio_classic_formula():
    """ε_α = [√(r_a1² − r_b1²) + √(r_a2² − r_b2²) − a sin α] / (π m cos α)
    in mm; relative 1e-12."""
    c20, s20 = math.cos(math.radians(20.0)), math.sin(math.radians(20.0))
    rb1, rb2 = 52.0 * c20, 314.0 * c20
    eps = (math.sqrt(56.0**2 - rb1**2) + math.sqrt(318.0**2 - rb2**2) - 366.0 * s20) / (
        4.0 * math.pi * c20)
    assert paper_spur().contact_ratio_profile == pytest.approx(eps, rel=REL)
    assert eps == pytest.approx(1.7578, abs=1e-4)  # the number, for the record


def test_paper_helical_base_helix_angle_defines_beta():
    """β_b = 10° exactly; tan β_b = tan β cos α_t; sin β = sin β_b / cos α_n;
    p_bn = p_bt cos β_b. Relative 1e-12; β = 10.649036741° to 1e-9°."""
    g = paper_helical()
    assert g.base_helix_angle == pytest.approx(math.radians(10.0), rel=REL)
    assert math.tan(g.base_helix_angle) == pytest.approx(
        math.tan(g.helix_angle) * math.cos(g.transverse_pressure_angle), rel=REL)
    assert math.tan(g.transverse_pressure_angle) == pytest.approx(
        math.tan(math.radians(20.0)) / math.cos(g.helix_angle), rel=REL)
    assert g.helix_angle_deg == pytest.approx(10.649036741, abs=1e-9)
    assert g.normal_base_pitch == pytest.approx(g.base_pitch * math.cos(g.base_helix_angle),
                                                rel=REL)
    # the given helix_angle_deg is ignored when the base helix angle is given
    other = GearPair(26, 157, 4 * MM, 20.0, 40 * MM, helix_angle_deg=30.0,
                     base_helix_angle_deg=10.0)
    assert other.helix_angle == pytest.approx(g.helix_angle, rel=REL)


def test_from_config_reads_the_paper_configs():
    spur = GearPair.from_config(load_config(default_config_path("paper_spur")).gear)
    assert spur == paper_spur()
    assert (spur.face_width, spur.face_width1, spur.face_width2) == (0.04, 0.05, 0.04)
    helical = GearPair.from_config(load_config(default_config_path("paper_helical")).gear)
    assert helical.base_helix_angle == pytest.approx(math.radians(10.0), rel=REL)


def test_mesh_period_and_frequency():
    """Ω1 = 525 rad/s (the paper's Fig. 7): f_m = 26·525/2π Hz, T_m f_m = 1."""
    g = paper_spur()
    assert g.mesh_frequency(525.0) == pytest.approx(26 * 525.0 / (2 * math.pi), rel=REL)
    assert g.mesh_period(525.0) * g.mesh_frequency(525.0) == pytest.approx(1.0, rel=REL)


# --------------------------------------------------------------------------- #
# ISO/TR 6336-30 worked example
# --------------------------------------------------------------------------- #
ISO_PRINTED = {"cprime_th": 17.856, "cprime": 12.370, "cgamma_alpha": 17.465}


def test_iso_example_virtual_teeth_and_factors():
    """z_n = z/(cos²β_b cos β) = 18.905 / 114.543 (printed, 5e-5); C_B(rack D) = 0.9."""
    g = iso_example()
    assert g.virtual_teeth == pytest.approx((18.905, 114.543), rel=5e-5)
    assert g.iso_basic_rack_factor == pytest.approx(0.9, rel=REL)
    assert iso_gear_blank_factor() == 1.0  # solid blanks in the example


def test_iso_example_stiffness_to_printed_digits():
    """c′_th, c′, c_γα with C_M = 0.8, C_R = 1, C_B = 0.9: relative 5e-4 (printed digits).

    tgear's ε_α (1.54934, exact tip diameters) is 1.6e-4 above the example's 1.54909;
    the test below shows the example rounded d_a to 0.01 mm.
    """
    table = iso_example().iso_stiffness_table(CM=0.8, CR=1.0, CB=0.9)
    for key, printed in ISO_PRINTED.items():
        assert table[key] == pytest.approx(printed, rel=5e-4), key
    assert table["cgamma_beta"] == pytest.approx(0.85 * table["cgamma_alpha"], rel=REL)


def test_iso_example_contact_ratio_explained_by_rounded_tip_diameters():
    """With d_a = 159.66 / 872.35 mm (ours rounded to 0.01 mm) c_γα/c′ matches the
    example's ratio 17.46485/12.37047 to 1e-6; the unrounded d_a give 1.6e-4 more ε_α."""
    g = iso_example()
    assert 2 * g.tip_radius1 / MM == pytest.approx(159.66, abs=5e-3)
    assert 2 * g.tip_radius2 / MM == pytest.approx(872.35, abs=5e-3)
    rb1, rb2 = g.base_radius1 / MM, g.base_radius2 / MM
    eps = (math.sqrt((159.66 / 2) ** 2 - rb1**2)
           + math.sqrt((872.35 / 2) ** 2 - rb2**2)
           - g.line_of_action_length / MM) / (g.base_pitch / MM)
    assert 0.75 * eps + 0.25 == pytest.approx(17.46485 / 12.37047, rel=1e-6)
    assert g.contact_ratio_profile - eps == pytest.approx(2.52e-4, abs=1e-5)


def test_iso_si_attributes_and_default_factors():
    """SI = N/(mm·µm) × 1e9; properties use C_M = 0.8, C_R = 1 and the pair's basic-rack
    C_B (0.975 for h_fP = 1.25 m_n, α_n = 20°) (exactly)."""
    g = paper_spur()
    table = g.iso_stiffness_table()
    assert g.iso_cprime == pytest.approx(table["cprime"] * N_PER_MM_UM, rel=REL)
    assert g.iso_cgamma_alpha == pytest.approx(table["cgamma_alpha"] * N_PER_MM_UM, rel=REL)
    assert g.iso_cprime_th == pytest.approx(iso_cprime_th(*g.virtual_teeth, 0, 0) * 1e9, rel=REL)
    assert g.iso_cprime == pytest.approx(0.8 * 0.975 * g.iso_cprime_th, rel=REL)  # cos 0 = 1
    assert g.iso_cgamma_alpha == pytest.approx(
        g.iso_cprime * (0.75 * g.contact_ratio_profile + 0.25), rel=REL)
    low = g.iso_stiffness(line_load=5e4)  # 50 N/mm < 100 N/mm
    assert low.cprime == pytest.approx(g.iso_cprime * 0.5**0.25, rel=REL)


def test_iso_blank_and_rack_factors():
    """C_R = 1 + ln(b_s/b)/(5 e^{s_R/(5 m_n)}) with ISO's clamps; C_B(ISO 53 A) = 0.975."""
    assert iso_gear_blank_factor(0.5, 3.0) == pytest.approx(
        1 + math.log(0.5) / (5 * math.exp(0.6)), rel=REL)
    assert iso_gear_blank_factor(0.1, 0.5) == iso_gear_blank_factor(0.2, 1.0)
    assert iso_gear_blank_factor(2.0, 3.0) == iso_gear_blank_factor(1.2, 3.0)
    assert iso_basic_rack_factor(1.25) == pytest.approx(0.975, rel=REL)
    assert iso_basic_rack_factor(1.2) == pytest.approx(1.0, rel=REL)
    assert iso_basic_rack_factor((1.25, 1.4)) == pytest.approx(0.9375, rel=REL)
    with pytest.raises(ConfigError, match="rim_ratio"):
        iso_gear_blank_factor(0.5, None)


# --------------------------------------------------------------------------- #
# Second formulas, operating centre distance, frame invariants
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("make", [paper_helical, shifted_helical, iso_example])
def test_contact_ratios_against_tip_pressure_angle_formulas(make):
    """ε_α = [z1 (tan α_at1 − tan α_wt) + z2 (tan α_at2 − tan α_wt)]/2π (ISO 21771);
    ε_β = b tan β_b / p_bt. Relative 1e-12."""
    g = make()
    tan_w = math.tan(g.operating_pressure_angle)
    tan_a1 = math.tan(math.acos(g.base_radius1 / g.tip_radius1))
    tan_a2 = math.tan(math.acos(g.base_radius2 / g.tip_radius2))
    eps_a = (g.z1 * (tan_a1 - tan_w) + g.z2 * (tan_a2 - tan_w)) / (2 * math.pi)
    eps_b = g.face_width * math.tan(g.base_helix_angle) / g.base_pitch
    assert g.contact_ratio_profile == pytest.approx(eps_a, rel=REL)
    assert g.contact_ratio_overlap == pytest.approx(eps_b, rel=REL)
    assert g.contact_ratio_total == pytest.approx(eps_a + eps_b, rel=REL)


def test_operating_pressure_angle_from_profile_shift():
    """inv α_wt − inv α_t = 2 tan α_n (x1+x2)/(z1+z2) (absolute 1e-15 rad) and
    cos α_wt = (r_b1 + r_b2)/a (relative 1e-12)."""
    g = shifted_helical()
    lhs = involute(g.operating_pressure_angle) - involute(g.transverse_pressure_angle)
    rhs = 2 * math.tan(math.radians(20.0)) * (g.x1 + g.x2) / (g.z1 + g.z2)
    assert lhs == pytest.approx(rhs, abs=1e-15)
    assert math.cos(g.operating_pressure_angle) == pytest.approx(
        (g.base_radius1 + g.base_radius2) / g.center_distance, rel=REL)


def test_khk_profile_shifted_spur_example():
    """KHK Gear Technical Reference, profile-shifted spur pair m = 3, z = 12/24,
    x = 0.6/0.36: a = 56.4999 mm, α_w = 26.0886° (printed digits). At a = 56.500 with
    the tips shortened by k = y − Σx (h_a* = 1 + k): d_a = 44.840/79.400,
    d_f = 32.100/66.660, d_w1 = 37.667, ε_α = 1.202 (printed digits)."""
    g = GearPair(12, 24, 3 * MM, 20.0, 20 * MM, x1=0.6, x2=0.36)
    assert g.center_distance / MM == pytest.approx(56.4999, abs=1e-4)
    assert math.degrees(g.operating_pressure_angle) == pytest.approx(26.0886, abs=1e-4)
    k = (56.5 - 54.0) / 3.0 - 0.96
    s = GearPair(12, 24, 3 * MM, 20.0, 20 * MM, x1=0.6, x2=0.36, addendum_coef=1 + k,
                 center_distance=56.5 * MM)
    printed = {"tip_radius1": 44.840, "tip_radius2": 79.400, "root_radius1": 32.100,
               "root_radius2": 66.660, "operating_pitch_radius1": 37.667}
    for name, d_mm in printed.items():
        assert 2 * getattr(s, name) / MM == pytest.approx(d_mm, abs=5e-4), name
    assert s.contact_ratio_profile == pytest.approx(1.202, abs=5e-4)


def test_operating_round_trip():
    """operating(a) keeps the gears; operating(a') then operating(a) returns the same pair."""
    g = shifted_helical()
    assert g.operating(g.center_distance) == g
    moved = g.operating(g.center_distance + 50e-6)
    assert moved.operating_pressure_angle > g.operating_pressure_angle
    assert (moved.z1, moved.x1, moved.helix_angle) == (g.z1, g.x1, g.helix_angle)
    back = moved.operating(g.center_distance)
    assert back == g
    assert back.operating_pressure_angle == g.operating_pressure_angle


def test_inverse_involute_round_trip():
    """inverse_involute(inv α) = α to 1e-14 rad over 1°…60°."""
    for deg in np.linspace(1.0, 60.0, 60):
        alpha = math.radians(deg)
        assert inverse_involute(involute(alpha)) == pytest.approx(alpha, abs=1e-14)


@pytest.mark.parametrize("make", ALL_PAIRS)
def test_line_of_action_frame(make):
    """docs/architecture.md §2: |d| = 1, T2 − T1 = (a sin α_wt) d, T_i at r_b from O_i with O_iT_i ⊥ d;
    0 ≤ ξ_A < ξ_E ≤ |T1T2|. Relative 1e-12 (absolute 1e-15 m for zeros)."""
    g = make()
    d, t1, t2 = g.line_of_action, g.T1(), g.T2()
    o2 = np.array([g.center_distance, 0.0, 0.0])
    assert np.linalg.norm(d) == pytest.approx(1.0, rel=REL)
    assert g.line_of_action_length == pytest.approx(
        g.center_distance * math.sin(g.operating_pressure_angle), rel=REL)
    np.testing.assert_allclose(t2 - t1, g.line_of_action_length * d, rtol=REL, atol=1e-15)
    assert np.linalg.norm(t1) == pytest.approx(g.base_radius1, rel=REL)
    assert np.linalg.norm(t2 - o2) == pytest.approx(g.base_radius2, rel=REL)
    assert abs(np.dot(t1, d)) < 1e-15 and abs(np.dot(t2 - o2, d)) < 1e-15
    assert 0.0 <= g.xi_A < g.xi_E <= g.line_of_action_length
    assert g.path_of_contact == pytest.approx(g.xi_E - g.xi_A, rel=REL)
    np.testing.assert_allclose(g.T1(O1=(1.0, 2.0, 3.0)) - t1, [1.0, 2.0, 3.0], rtol=REL)


# --------------------------------------------------------------------------- #
# Bad input
# --------------------------------------------------------------------------- #
BASE = dict(z1=26, z2=157, normal_module=4 * MM, pressure_angle_deg=20.0, face_width=40 * MM)


@pytest.mark.parametrize("changes, name", [
    ({"z1": 5}, "z1"),
    ({"z2": 20.5}, "z2"),
    ({"normal_module": 0.0}, "normal_module"),
    ({"face_width": -1 * MM}, "face_width"),
    ({"pressure_angle_deg": 5.0}, "pressure_angle_deg"),
    ({"helix_angle_deg": -1.0}, "helix_angle_deg"),
    ({"helix_angle_deg": 50.0}, "helix_angle_deg"),
    ({"base_helix_angle_deg": 44.0}, "base_helix_angle_deg"),  # gives β = 47.7°
    ({"dedendum_coef": 0.9}, "dedendum_coef"),
    ({"face_width1": 30 * MM}, "face_width1"),
    ({"center_distance": 340 * MM}, "center_distance"),  # below r_b1 + r_b2 = 343.9 mm
    ({"center_distance": 365 * MM}, "center_distance"),  # tips cut the roots
    ({"center_distance": 372 * MM}, "center_distance"),  # ε_α < 1
    ({"z1": 8, "x1": 1.0}, "x1"),                        # pointed pinion tooth
])
def test_bad_input_raises_config_error_naming_the_argument(changes, name):
    with pytest.raises(ConfigError, match=rf"{name}=") as info:
        GearPair(**{**BASE, **changes})
    assert "allowed" in str(info.value)


def test_involute_interference_is_refused():
    """A large wheel tip reaching past T1 (ξ_A < 0): 12 teeth against 120, short a."""
    with pytest.raises(ConfigError, match="xi_A"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GeometryWarning)
            GearPair(12, 120, 4 * MM, 20.0, 40 * MM)


def test_undercut_warns():
    with pytest.warns(GeometryWarning, match="undercut"):
        GearPair(14, 20, 4 * MM, 20.0, 40 * MM)  # x_min = 0.18 > 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", GeometryWarning)
        paper_spur()  # 26 teeth: no undercut, no warning
