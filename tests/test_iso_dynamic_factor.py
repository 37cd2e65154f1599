"""ISO 6336-1 method B dynamic factor K_v (tgear.analysis.iso_dynamic_factor) against hand
evaluations of the standard's formulae for the paper pair (configs/paper_spur: z 26/157,
m_n 4 mm, α_n 20°, β 0, b 40 mm, x = 0, h_aP 1.0, h_fP 1.25, steel ρ = 7800 kg/m³).

Hand values in ISO's units: d_a1 = 112 mm, d_f1 = 94 mm, d_m1 = 103 mm,
d_b1 = 104 cos 20° mm, u = 157/26, m_red = (π/8)(d_m1/d_b1)² d_m1² / (1/ρ + 1/(ρ u²))
= 35.13 g/mm, c_γα = 22.87 N/(mm·µm) with C_M 0.8, C_R 1, C_B 1 (22.30 with C_B 0.975),
n_E1 = 30000/(π z1) √(c_γα/m_red) = 9371 rpm (9254 rpm with C_B 0.975).
"""

import dataclasses
import math

import numpy as np
import pytest

from tgear.config import ConfigError, Section, load_config
from tgear.elements.geometry import GearPair
from tgear.analysis.iso_dynamic_factor import (
    accuracy_factors, dynamic_factor, dynamic_factor_coefficients, iso_dynamic_factor,
    iso_dynamic_factor_for_config, main_resonance_lower_limit, reduced_mass, resonance_speed)

RHO = 7800.0          # kg/m³
RHO_MM = 7.8e-6       # kg/mm³
Z1, Z2 = 26, 157


@pytest.fixture(scope="module")
def pair():
    return GearPair(Z1, Z2, 0.004, 20.0, 0.040, addendum_coef=1.0, dedendum_coef=1.25)


@pytest.fixture(scope="module")
def config():
    return load_config("paper_spur")


def hand_reduced_mass_kg_mm():
    d_m1, d_b1, u = 103.0, 104.0 * math.cos(math.radians(20.0)), Z2 / Z1
    return math.pi / 8 * (d_m1 / d_b1) ** 2 * d_m1 ** 2 / (1 / RHO_MM + 1 / (RHO_MM * u * u))


def hand_resonance_speed(cga_N_mm_um):
    return 30000.0 / (math.pi * Z1) * math.sqrt(cga_N_mm_um / hand_reduced_mass_kg_mm())


def cga(pair, CB=1.0):
    """c_γα of the pair in N/(mm·µm)."""
    return pair.iso_stiffness(0.8, 1.0, CB).cgamma_alpha / 1e9


# --------------------------------------------------------------------------- the paper pair
def test_reduced_mass_of_the_paper_pair(pair):
    assert round(hand_reduced_mass_kg_mm() * 1e3, 2) == 35.13          # g/mm
    m = reduced_mass(pair, RHO)                                         # kg/m = g/mm
    assert round(m, 2) == 35.13
    assert m == pytest.approx(hand_reduced_mass_kg_mm() * 1e3, rel=1e-12)
    # a lighter wheel lowers m_red as 1/(1/ρ1 + 1/(ρ2 u²))
    u = Z2 / Z1
    assert reduced_mass(pair, RHO, density_wheel=RHO / 2) == pytest.approx(
        m * (1 + 1 / u ** 2) / (1 + 2 / u ** 2), rel=1e-12)


def test_stiffness_and_resonance_speed_of_the_paper_pair(pair):
    assert round(cga(pair, 1.0), 2) == 22.87
    assert round(cga(pair, 0.975), 2) == 22.30
    assert round(hand_resonance_speed(cga(pair, 1.0))) == 9371
    assert round(hand_resonance_speed(cga(pair, 0.975))) == 9254
    m = reduced_mass(pair, RHO)
    n1 = resonance_speed(pair, pair.iso_stiffness(0.8, 1.0, 1.0).cgamma_alpha, m)
    assert round(n1) == 9371
    assert n1 == pytest.approx(hand_resonance_speed(cga(pair, 1.0)), rel=1e-12)
    n2 = resonance_speed(pair, pair.iso_stiffness(0.8, 1.0, 0.975).cgamma_alpha, m)
    assert round(n2) == 9254


def test_config_uses_its_basic_rack_factor(config):
    r1 = iso_dynamic_factor_for_config(config.with_overrides({"mesh.iso_CB": 1.0}))
    assert round(r1.resonance_speed_rpm) == 9371
    assert round(r1.cgamma_alpha_N_mm_um, 2) == 22.87
    assert round(r1.reduced_mass_g_mm, 2) == 35.13
    r2 = iso_dynamic_factor_for_config(config.with_overrides({"mesh.iso_CB": 0.975}))
    assert round(r2.resonance_speed_rpm) == 9254
    # iso_CB None or absent: C_B of the pair's own rack, h_fP = 1.25 m_n -> 0.975
    mesh = dict(config.mesh)
    none = dataclasses.replace(config, mesh=Section("mesh", mesh | {"iso_CB": None}))
    absent = dataclasses.replace(config, mesh=Section(
        "mesh", {k: v for k, v in mesh.items() if k != "iso_CB"}))
    for c in (none, absent):
        assert iso_dynamic_factor_for_config(c).resonance_speed_rpm == pytest.approx(
            r2.resonance_speed_rpm, rel=1e-12)
    # the config's speed and density
    assert r1.speed_rpm == pytest.approx(config.operating.speed)
    heavy = iso_dynamic_factor_for_config(config.with_overrides(
        {"mesh.iso_CB": 1.0, "material.density_kg_m3": 2 * RHO}))
    assert heavy.reduced_mass == pytest.approx(2 * r1.reduced_mass, rel=1e-12)
    assert heavy.resonance_speed_rpm == pytest.approx(r1.resonance_speed_rpm / math.sqrt(2))


def test_config_tip_relief_enters_Bk(config):
    base = config.with_overrides({"mesh.iso_CB": 1.0})
    r0 = iso_dynamic_factor_for_config(base)
    assert (r0.Bp, r0.Bf, r0.Bk) == (0.0, 0.0, 1.0)
    r = iso_dynamic_factor_for_config(base.with_overrides({"mesh.tip_relief_gear_um": 5.0,
                                                          "mesh.tip_relief_length_gear_mm": 2.0}))
    w = config.operating.input_torque / (0.052 * 0.040)          # F_t/b = T1/(r1 b), N/m
    cprime = 14.584197412939522e9                                # c′, C_B 1 (N/m²)
    assert r.line_load == pytest.approx(w)
    assert r.Bk == pytest.approx(abs(1 - cprime * 5e-6 / w), rel=1e-9)


# --------------------------------------------------------------------------- the ranges
def test_Kv_in_each_range_by_hand(pair):
    """Error-free, no tip relief, K_A = 1, N_S = 0.85: B_p = B_f = 0, B_k = 1."""
    c = pair.iso_stiffness(0.8, 1.0, 1.0)
    nE = hand_resonance_speed(c.cgamma_alpha / 1e9)
    eps = pair.contact_ratio_total
    assert 1.5 < eps < 2.0
    cv7 = 0.125 * math.sin(math.pi * (eps - 2.0)) + 0.875
    speeds = [3250.0, 8500.0, 10000.0, 12000.0, 15000.0]
    r = iso_dynamic_factor(pair, speeds, c, RHO)
    N = np.array(speeds) / nE
    kv115, kv15 = 1.0 + 0.90, cv7
    hand = [1.0 + 0.23 * N[0],                                    # subcritical, eq. 14
            1.90, 1.90,                                           # main resonance, eq. 20
            kv15 + (kv115 - kv15) * (1.5 - N[3]) / 0.35,          # intermediate, eq. 22
            cv7]                                                  # supercritical, eq. 21
    assert list(r.speed_range) == ["subcritical", "main resonance", "main resonance",
                                   "intermediate", "supercritical"]
    np.testing.assert_allclose(r.resonance_ratio, N, rtol=1e-12)
    np.testing.assert_allclose(r.dynamic_factor, hand, rtol=1e-12)
    assert r.main_resonance_lower_limit == 0.85
    # the numbers printed for the paper pair (C_B 1)
    paper = iso_dynamic_factor(pair, [1000.0, 3250.0, 5013.0, 8000.0], c, RHO)
    assert [round(k, 3) for k in paper.dynamic_factor] == [1.025, 1.080, 1.123, 1.900]


def test_Kv_with_deviations_tip_relief_and_light_load(pair):
    c = pair.iso_stiffness(0.8, 1.0, 1.0)
    cp = c.cprime / 1e9                                           # N/(mm·µm)
    w = 60.0                                                      # F_t/b, N/mm
    KA = 1.25                                                     # K_A F_t/b = 75 N/mm
    fpb, ffa, Ca = 10.0, 8.0, 5.0                                 # µm
    Bp, Bf, Bk = cp * fpb / (KA * w), cp * ffa / (KA * w), abs(1 - cp * Ca / (KA * w))
    NS = 0.5 + 0.35 * math.sqrt(KA * w / 100.0)                   # eq. 11
    assert main_resonance_lower_limit(w * 1e3, KA) == pytest.approx(NS, rel=1e-12)
    got = accuracy_factors(c.cprime, w * 1e3, KA, fpb, ffa, Ca)
    np.testing.assert_allclose(got, (Bp, Bf, Bk), rtol=1e-12)
    nE = hand_resonance_speed(c.cgamma_alpha / 1e9)
    eps = pair.contact_ratio_total
    cv7 = 0.125 * math.sin(math.pi * (eps - 2.0)) + 0.875
    N = np.array([0.5, 0.9, 1.3, 1.7])
    r = iso_dynamic_factor(pair, N * nE, c, RHO, line_load=w * 1e3, application_factor=KA,
                           effective_base_pitch_deviation_um=fpb,
                           effective_profile_form_deviation_um=ffa, tip_relief_um=Ca)
    main = 0.32 * Bp + 0.34 * Bf + 0.90 * Bk + 1
    sup = 0.47 * Bp + 0.47 * Bf + cv7
    hand = [N[0] * (0.32 * Bp + 0.34 * Bf + 0.23 * Bk) + 1, main,
            sup + (main - sup) * (1.5 - N[2]) / 0.35, sup]
    np.testing.assert_allclose(r.dynamic_factor, hand, rtol=1e-12)
    assert list(r.speed_range) == ["subcritical", "main resonance", "intermediate",
                                   "supercritical"]
    assert r.main_resonance_lower_limit == pytest.approx(NS)
    # c′ defaults to c_γα / (0.75 ε_α + 0.25) (ISO 6336-1 eq. 93 inverted)
    r2 = iso_dynamic_factor(pair, N * nE, c.cgamma_alpha, RHO, line_load=w * 1e3,
                            application_factor=KA, effective_base_pitch_deviation_um=fpb)
    assert r2.cprime == pytest.approx(c.cprime, rel=1e-12)
    assert r2.Bp == pytest.approx(Bp, rel=1e-12)


def test_Kv_is_continuous_where_ISO_interpolates(pair):
    c = pair.iso_stiffness(0.8, 1.0, 1.0)
    cv = dynamic_factor_coefficients(pair.contact_ratio_total)
    for B in ((0.0, 0.0, 1.0), (1.2, 0.7, 0.3)):
        for limit in (1.15, 1.5):
            below, _ = dynamic_factor(limit * (1 - 1e-10), 0.85, cv, *B)
            above, _ = dynamic_factor(limit * (1 + 1e-10), 0.85, cv, *B)
            assert float(below) == pytest.approx(float(above), abs=1e-8)
        # ISO's main-resonance value is a constant: K_v jumps at N_S (the standard's own
        # discontinuity, not interpolated)
        at, i_at = dynamic_factor(0.85, 0.85, cv, *B)
        past, i_past = dynamic_factor(0.85 * (1 + 1e-10), 0.85, cv, *B)
        assert (int(i_at), int(i_past)) == (0, 1)
        K = cv.Cv1 * B[0] + cv.Cv2 * B[1] + cv.Cv3 * B[2]
        main = cv.Cv1 * B[0] + cv.Cv2 * B[1] + cv.Cv4 * B[2] + 1
        assert float(past) - float(at) == pytest.approx(main - (0.85 * K + 1), abs=1e-8)
    # a fine grid: no step larger than the slope allows except at N_S
    r = iso_dynamic_factor(pair, np.linspace(500, 16000, 3001), c, RHO)
    steps = np.abs(np.diff(r.dynamic_factor))
    jump = np.flatnonzero(steps > 0.01)
    assert len(jump) == 1 and r.speed_range[jump[0]] == "subcritical"


def test_coefficients_table():
    low = dynamic_factor_coefficients(1.4)
    assert (low.Cv1, low.Cv2, low.Cv3, low.Cv4, low.Cv5, low.Cv6, low.Cv7) == (
        0.32, 0.34, 0.23, 0.90, 0.47, 0.47, 0.75)
    high = dynamic_factor_coefficients(2.2)
    np.testing.assert_allclose(
        (high.Cv1, high.Cv2, high.Cv3, high.Cv4, high.Cv5, high.Cv6, high.Cv7),
        (0.32, 0.57 / 1.9, 0.096 / 0.64, (0.57 - 0.11) / 0.76, 0.47, 0.12 / 0.46,
         0.125 * math.sin(0.2 * math.pi) + 0.875), rtol=1e-12)
    assert dynamic_factor_coefficients(2.7).Cv7 == 1.0
    assert dynamic_factor_coefficients(1.5).Cv7 == 0.75
    assert dynamic_factor_coefficients(2.5).Cv7 == pytest.approx(1.0)


def test_helical_pair_takes_the_high_contact_ratio_column():
    config = load_config("paper_helical")
    r = iso_dynamic_factor_for_config(config, [2000.0, 20000.0])
    eps = r.total_contact_ratio
    assert eps == pytest.approx(GearPair.from_config(config.gear).contact_ratio_total)
    assert 2.0 < eps < 2.5          # β_b = 10°, b = 40 mm: ε_β = 0.54
    assert r.coefficients.Cv3 == pytest.approx(0.096 / (eps - 1.56), rel=1e-12)
    assert r.coefficients.Cv7 == pytest.approx(0.125 * math.sin(math.pi * (eps - 2)) + 0.875)
    assert r.dynamic_factor[0] == pytest.approx(1 + r.coefficients.Cv3 * r.resonance_ratio[0])


def test_scalar_and_array_speeds(pair):
    c = pair.iso_stiffness(0.8, 1.0, 1.0)
    one = iso_dynamic_factor(pair, 5013.0, c, RHO)
    assert isinstance(one.dynamic_factor, float) and isinstance(one.speed_range, str)
    grid = iso_dynamic_factor(pair, np.full((2, 3), 5013.0), c, RHO)
    assert grid.dynamic_factor.shape == (2, 3) and grid.speed_range.shape == (2, 3)
    assert grid.dynamic_factor[1, 2] == one.dynamic_factor
    lo, mid, hi = one.range_limits_rpm
    assert (lo, mid, hi) == pytest.approx((0.85 * one.resonance_speed_rpm,
                                           1.15 * one.resonance_speed_rpm,
                                           1.5 * one.resonance_speed_rpm))


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("speed,text", [
    (0.0, "speed_rpm=0.0"), (-100.0, "speed_rpm=-100.0"), (float("nan"), "speed_rpm=nan"),
    (float("inf"), "speed_rpm=inf"), ([1000.0, 2000.0, float("nan")], "speed_rpm[2]=nan"),
    ("fast", "speed_rpm='fast'"),
])
def test_bad_speed_is_named(pair, speed, text):
    with pytest.raises(ValueError, match="> 0") as err:
        iso_dynamic_factor(pair, speed, 2.2e10, RHO)
    assert text in str(err.value)


@pytest.mark.parametrize("kwargs,text", [
    (dict(cgamma_alpha=0.0), "cgamma_alpha=0.0"),
    (dict(cgamma_alpha=float("nan")), "cgamma_alpha=nan"),
    (dict(density=-1.0), "density=-1.0"),
    (dict(density_wheel=0.0), "density_wheel=0.0"),
    (dict(line_load=-5.0), "line_load=-5.0"),
    (dict(application_factor=0.0), "application_factor=0.0"),
    (dict(effective_base_pitch_deviation_um=-1.0), "effective_base_pitch_deviation_um=-1.0"),
    (dict(tip_relief_um=float("nan")), "tip_relief_um=nan"),
    (dict(effective_profile_form_deviation_um=3.0), "line_load=None"),
])
def test_bad_inputs_are_named(pair, kwargs, text):
    args = dict(cgamma_alpha=2.2e10, density=RHO) | kwargs
    cg, rho = args.pop("cgamma_alpha"), args.pop("density")
    with pytest.raises(ConfigError) as err:
        iso_dynamic_factor(pair, 5000.0, cg, rho, **args)
    assert text in str(err.value)


def test_bad_contact_ratio_is_named():
    with pytest.raises(ConfigError, match="total_contact_ratio=0.9"):
        dynamic_factor_coefficients(0.9)
