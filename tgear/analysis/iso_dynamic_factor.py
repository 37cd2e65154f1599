"""ISO 6336-1 method B dynamic factor K_v of a gear pair, beside tgear's R.

The dynamic factor K_v of ISO 6336-1 is the ratio of the maximum to the nominal
tooth load of a gear pair modelled as a single torsional mass-spring system
(the two gear bodies reduced to the line of action, the mesh stiffness c_γα).
tgear's dynamic coefficient R = max F_mesh / F_mesh,0 is the same ratio from the
full shaft–bearing–mesh model; this module gives ISO's estimate to compare with.

Sources
-------
ISO 6336-1:2019, *Calculation of load capacity of spur and helical gears —
Part 1: Basic principles, introduction and general influence factors*, clause 6,
method B (K_v-B). The formulae and the equation and table numbers below are
those of ISO 6336-1:2006, clause 6.5; the 2019 edition may number them
differently.

* resonance speed n_E1 = 30000/(π z1) √(c_γα/m_red) (eq. 6), m_red the reduced
  mass per unit face width (eq. 7–8; solid gears eq. 30);
* resonance ratio N = n1/n_E1 (eq. 9) and the lower limit N_S of the main
  resonance range (eq. 11–12);
* K_v in the subcritical range N ≤ N_S (eq. 13–14), the main resonance range
  N_S < N ≤ 1.15 (eq. 20), the supercritical range N ≥ 1.5 (eq. 21) and the
  intermediate range 1.15 < N < 1.5, interpolated linearly (eq. 22);
* B_p, B_f, B_k (eq. 15–17) and the factors C_v1 … C_v7 (Table 8).

Units
-----
SI on every argument and field (m, kg, N/m², N/m, kg/m), except the accuracy
inputs named ``*_um`` (µm, as ISO tabulates them) and speeds in rpm. ISO's own
units (m_red in kg/mm, c_γα in N/(mm·µm)) give the factor 30000 in eq. 6; in SI
the same equation reads n_E1 = 30/(π z1) √(c_γα/m_red) (c_γα in N/m², m_red in
kg/m, n_E1 in rpm).

Pure functions over a :class:`tgear.elements.geometry.GearPair` and numbers: no plotting.
Bad input raises :class:`tgear.config.ConfigError` (a ``ValueError``) naming the
field, the value and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tgear.config import ConfigError
from tgear.elements.geometry import GearPair
from tgear.elements.tooth_stiffness import iso_line_load

__all__ = ["IsoDynamicFactor", "DynamicFactorCoefficients", "reduced_mass",
           "resonance_speed", "main_resonance_lower_limit", "dynamic_factor_coefficients",
           "accuracy_factors", "dynamic_factor", "iso_dynamic_factor",
           "iso_dynamic_factor_for_config", "config_iso_factors", "speed_range_names",
           "MAIN_RESONANCE_UPPER", "SUPERCRITICAL_LOWER"]

MAIN_RESONANCE_UPPER = 1.15
"""Upper limit of ISO's main resonance range, N = 1.15 (ISO 6336-1, 6.5)."""

SUPERCRITICAL_LOWER = 1.5
"""Lower limit of ISO's supercritical range, N = 1.5 (ISO 6336-1, 6.5)."""

_REFERENCE_LINE_LOAD = 1e5
"""F_t K_A / b = 100 N/mm (1e5 N/m): above it N_S = 0.85 (ISO 6336-1, eq. 11–12)."""

speed_range_names = ("subcritical", "main resonance", "intermediate", "supercritical")
"""The four running speed ranges of ISO 6336-1 method B, in order of speed."""


# --------------------------------------------------------------------------- checks
def _number(name: str, value, unit: str, zero_allowed: bool) -> float:
    """``value`` as a finite float > 0 (≥ 0 with ``zero_allowed``), else a ConfigError."""
    bound = ">= 0" if zero_allowed else "> 0"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"ISO 6336-1 K_v: {name}={value!r} is not a number; "
                          f"it must be a finite number {bound} ({unit})") from None
    if not (math.isfinite(v) and (v >= 0.0 if zero_allowed else v > 0.0)):
        raise ConfigError(f"ISO 6336-1 K_v: {name}={value!r} is not allowed; "
                          f"it must be a finite number {bound} ({unit})")
    return v


def _positive(name: str, value, unit: str) -> float:
    return _number(name, value, unit, zero_allowed=False)


def _non_negative(name: str, value, unit: str) -> float:
    return _number(name, value, unit, zero_allowed=True)


def _speeds(speed_rpm) -> np.ndarray:
    try:
        n = np.asarray(speed_rpm, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"ISO 6336-1 K_v: speed_rpm={speed_rpm!r} is not a number; "
                          "it must be finite and > 0 (rpm)") from None
    bad = ~(np.isfinite(n) & (n > 0.0))
    if bad.any():
        if n.ndim == 0:
            where, value = "speed_rpm", float(n)
        else:
            i = tuple(int(k) for k in np.argwhere(bad)[0])
            where, value = f"speed_rpm[{', '.join(map(str, i))}]", float(n[i])
        raise ConfigError(f"ISO 6336-1 K_v: {where}={value!r} is not allowed; the pinion "
                          "speed must be finite and > 0 (rpm)")
    return n


# --------------------------------------------------------------------------- pieces
def reduced_mass(pair: GearPair, density: float, density_wheel: float | None = None) -> float:
    """Reduced mass per unit face width m_red of a pair of solid gears (kg/m).

    ISO 6336-1 (2006 numbering), 6.5.9, eq. 30:
    m_red = (π/8) (d_m1/d_b1)² d_m1² / (1/ρ1 + 1/(ρ2 u²)),
    with d_m1 = (d_a1 + d_f1)/2 the pinion's mean diameter, d_b1 its base
    diameter, u = z2/z1 and ρ1, ρ2 the densities (``density`` of the pinion,
    ``density_wheel`` of the wheel, default the same). It is eq. 7,
    m_red = m1* m2* / (m1* + m2*), with m* = J*/r_b² (eq. 8) the polar moment
    of inertia per unit face width of a solid disc of diameter d_m reduced to
    the base circle, and the wheel's d_m2/d_b2 taken equal to the pinion's.
    """
    rho1 = _positive("density", density, "kg/m³")
    rho2 = rho1 if density_wheel is None else _positive("density_wheel", density_wheel, "kg/m³")
    d_m1 = pair.tip_radius1 + pair.root_radius1
    d_b1 = 2.0 * pair.base_radius1
    u = pair.gear_ratio
    return (math.pi / 8.0) * (d_m1 / d_b1) ** 2 * d_m1 ** 2 / (1.0 / rho1 + 1.0 / (rho2 * u * u))


def resonance_speed(pair: GearPair, cgamma_alpha: float, reduced_mass_kg_m: float) -> float:
    """Pinion resonance speed n_E1 (rpm) of the pair.

    ISO 6336-1 (2006 numbering), eq. 6: n_E1 = 30000/(π z1) √(c_γα/m_red) with
    c_γα in N/(mm·µm) and m_red in kg/mm; here in SI,
    n_E1 = 30/(π z1) √(c_γα/m_red) with c_γα in N/m² and m_red in kg/m, i.e.
    the mesh frequency z1 n_E1/60 equals the natural frequency
    √(c_γα/m_red)/(2π) of the single-mass model.
    """
    c = _positive("cgamma_alpha", cgamma_alpha, "N/m²")
    m = _positive("reduced_mass", reduced_mass_kg_m, "kg/m")
    return 30.0 / (math.pi * pair.z1) * math.sqrt(c / m)


def main_resonance_lower_limit(line_load: float | None = None,
                               application_factor: float = 1.0) -> float:
    """Lower limit N_S of the main resonance range (ISO 6336-1, 2006 numbering, eq. 11–12).

    N_S = 0.5 + 0.35 √(F_t K_A/(100 b)) for F_t K_A / b < 100 N/mm (eq. 11),
    N_S = 0.85 otherwise (eq. 12). ``line_load`` = F_t/b in N/m (None: at least
    100 N/mm), ``application_factor`` = K_A.
    """
    ka = _positive("application_factor", application_factor, "K_A, dimensionless")
    if line_load is None:
        return 0.85
    w = _positive("line_load", line_load, "N/m, F_t/b") * ka
    if w >= _REFERENCE_LINE_LOAD:
        return 0.85
    return 0.5 + 0.35 * math.sqrt(w / _REFERENCE_LINE_LOAD)


@dataclass(frozen=True)
class DynamicFactorCoefficients:
    """C_v1 … C_v7 of ISO 6336-1 method B for one total contact ratio ε_γ (Table 8)."""

    Cv1: float
    Cv2: float
    Cv3: float
    Cv4: float
    Cv5: float
    Cv6: float
    Cv7: float


def dynamic_factor_coefficients(total_contact_ratio: float) -> DynamicFactorCoefficients:
    """C_v1 … C_v7 as functions of ε_γ (ISO 6336-1, 2006 numbering, Table 8).

    ==========  =============  =================================
    factor      1 < ε_γ ≤ 2    ε_γ > 2
    ==========  =============  =================================
    C_v1        0.32           0.32
    C_v2        0.34           0.57 / (ε_γ − 0.3)
    C_v3        0.23           0.096 / (ε_γ − 1.56)
    C_v4        0.90           (0.57 − 0.05 ε_γ) / (ε_γ − 1.44)
    C_v5        0.47           0.47
    C_v6        0.47           0.12 / (ε_γ − 1.74)
    ==========  =============  =================================

    C_v7 = 0.75 for 1 < ε_γ ≤ 1.5, 0.125 sin[π (ε_γ − 2)] + 0.875 for
    1.5 < ε_γ ≤ 2.5 and 1.0 for ε_γ > 2.5. ε_γ = 1 (the smallest a running
    pair has) takes the first column.
    """
    eps = float(total_contact_ratio)
    if not (math.isfinite(eps) and eps >= 1.0):
        raise ConfigError(f"ISO 6336-1 K_v: total_contact_ratio={total_contact_ratio!r} is "
                          "not allowed; ISO's Table 8 needs eps_gamma >= 1")
    if eps <= 2.0:
        cv2, cv3, cv4, cv6 = 0.34, 0.23, 0.90, 0.47
    else:
        cv2 = 0.57 / (eps - 0.3)
        cv3 = 0.096 / (eps - 1.56)
        cv4 = (0.57 - 0.05 * eps) / (eps - 1.44)
        cv6 = 0.12 / (eps - 1.74)
    if eps <= 1.5:
        cv7 = 0.75
    elif eps <= 2.5:
        cv7 = 0.125 * math.sin(math.pi * (eps - 2.0)) + 0.875
    else:
        cv7 = 1.0
    return DynamicFactorCoefficients(0.32, cv2, cv3, cv4, 0.47, cv6, cv7)


def accuracy_factors(cprime: float, line_load: float | None = None,
                     application_factor: float = 1.0,
                     effective_base_pitch_deviation_um: float = 0.0,
                     effective_profile_form_deviation_um: float = 0.0,
                     tip_relief_um: float = 0.0) -> tuple[float, float, float]:
    """(B_p, B_f, B_k) of ISO 6336-1 method B (2006 numbering, eq. 15–17).

    B_p = c′ f_pb,eff / (F_t K_A / b), B_f = c′ f_fα,eff / (F_t K_A / b),
    B_k = |1 − c′ C_a / (F_t K_A / b)|, with c′ the single stiffness (N/m²),
    ``line_load`` = F_t/b (N/m), f_pb,eff and f_fα,eff the effective base pitch
    and profile form deviations (after running-in, f − y; µm) and C_a the tip
    relief (µm). Error-free gears without tip relief give (0, 0, 1) for any
    load, and ``line_load`` may then be None; otherwise it is required.
    """
    fpb = _non_negative("effective_base_pitch_deviation_um", effective_base_pitch_deviation_um,
                        "µm")
    ffa = _non_negative("effective_profile_form_deviation_um",
                        effective_profile_form_deviation_um, "µm")
    ca = _non_negative("tip_relief_um", tip_relief_um, "µm")
    ka = _positive("application_factor", application_factor, "K_A, dimensionless")
    if fpb == 0.0 and ffa == 0.0 and ca == 0.0:
        return 0.0, 0.0, 1.0
    if line_load is None:
        raise ConfigError("ISO 6336-1 K_v: line_load=None is not allowed with deviations or "
                          "tip relief: B_p, B_f and B_k need the line load F_t/b (N/m, > 0)")
    w = _positive("line_load", line_load, "N/m, F_t/b") * ka
    cp = _positive("cprime", cprime, "N/m²")
    return cp * fpb * 1e-6 / w, cp * ffa * 1e-6 / w, abs(1.0 - cp * ca * 1e-6 / w)


def dynamic_factor(resonance_ratio, lower_limit: float, cv: DynamicFactorCoefficients,
                   Bp: float = 0.0, Bf: float = 0.0, Bk: float = 1.0):
    """K_v(N) of ISO 6336-1 method B and the index of each N's speed range.

    ISO 6336-1 (2006 numbering), with K = C_v1 B_p + C_v2 B_f + C_v3 B_k (eq. 13):

    * subcritical, N ≤ N_S: K_v = N K + 1 (eq. 14);
    * main resonance, N_S < N ≤ 1.15: K_v = C_v1 B_p + C_v2 B_f + C_v4 B_k + 1 (eq. 20);
    * supercritical, N ≥ 1.5: K_v = C_v5 B_p + C_v6 B_f + C_v7 (eq. 21);
    * intermediate, 1.15 < N < 1.5:
      K_v = K_v(N=1.5) + [K_v(N=1.15) − K_v(N=1.5)] (1.5 − N)/0.35 (eq. 22),
      K_v(N=1.15) from eq. 20 and K_v(N=1.5) from eq. 21.

    ISO's K_v is continuous at N = 1.15 and 1.5 (the interpolation) but jumps at
    N_S, where the subcritical line meets the constant main-resonance value.
    Returns (K_v, range index) as arrays shaped like ``resonance_ratio``; the
    index points into :data:`speed_range_names`.
    """
    N = np.asarray(resonance_ratio, dtype=float)
    if not np.all(np.isfinite(N) & (N > 0.0)):
        raise ConfigError(f"ISO 6336-1 K_v: resonance_ratio={resonance_ratio!r} is not "
                          "allowed; N = n1/n_E1 must be finite and > 0")
    K = cv.Cv1 * Bp + cv.Cv2 * Bf + cv.Cv3 * Bk
    main = cv.Cv1 * Bp + cv.Cv2 * Bf + cv.Cv4 * Bk + 1.0
    supercritical = cv.Cv5 * Bp + cv.Cv6 * Bf + cv.Cv7
    span = SUPERCRITICAL_LOWER - MAIN_RESONANCE_UPPER
    intermediate = supercritical + (main - supercritical) * (SUPERCRITICAL_LOWER - N) / span
    index = np.select([N <= lower_limit, N <= MAIN_RESONANCE_UPPER, N < SUPERCRITICAL_LOWER],
                      [0, 1, 2], 3)
    kv = np.choose(index, [N * K + 1.0, np.full_like(N, main), intermediate,
                           np.full_like(N, supercritical)])
    return kv, index


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class IsoDynamicFactor:
    """ISO 6336-1 method B dynamic factor of a gear pair at one or more pinion speeds.

    SI fields (ISO's units in the properties ending in the unit):
    speed_rpm n1 (rpm; a float or an array as given); reduced_mass m_red (kg/m);
    cgamma_alpha c_γα and cprime c′ (N/m²) used; resonance_speed_rpm n_E1;
    resonance_ratio N = n1/n_E1; main_resonance_lower_limit N_S;
    dynamic_factor K_v; speed_range the range name(s) (:data:`speed_range_names`);
    total_contact_ratio ε_γ; coefficients C_v1 … C_v7; Bp, Bf, Bk; line_load
    F_t/b (N/m, None: not given, taken ≥ 100 N/mm); application_factor K_A.
    """

    speed_rpm: float | np.ndarray
    reduced_mass: float
    cgamma_alpha: float
    cprime: float
    resonance_speed_rpm: float
    resonance_ratio: float | np.ndarray
    main_resonance_lower_limit: float
    dynamic_factor: float | np.ndarray
    speed_range: str | np.ndarray
    total_contact_ratio: float
    coefficients: DynamicFactorCoefficients
    Bp: float
    Bf: float
    Bk: float
    line_load: float | None
    application_factor: float

    @property
    def reduced_mass_g_mm(self) -> float:
        """m_red in g/mm (= kg/m)."""
        return self.reduced_mass

    @property
    def cgamma_alpha_N_mm_um(self) -> float:
        """c_γα in N/(mm·µm), ISO's unit."""
        return self.cgamma_alpha / 1e9

    @property
    def range_limits_rpm(self) -> tuple[float, float, float]:
        """Pinion speeds of the range limits N_S n_E1, 1.15 n_E1 and 1.5 n_E1 (rpm)."""
        n = self.resonance_speed_rpm
        return (self.main_resonance_lower_limit * n, MAIN_RESONANCE_UPPER * n,
                SUPERCRITICAL_LOWER * n)


def iso_dynamic_factor(pair: GearPair, speed_rpm, cgamma_alpha, density: float, *,
                       cprime: float | None = None, density_wheel: float | None = None,
                       line_load: float | None = None, application_factor: float = 1.0,
                       effective_base_pitch_deviation_um: float = 0.0,
                       effective_profile_form_deviation_um: float = 0.0,
                       tip_relief_um: float = 0.0) -> IsoDynamicFactor:
    """ISO 6336-1 method B dynamic factor K_v of ``pair`` at the pinion speed(s) ``speed_rpm``.

    ``cgamma_alpha``: the mean mesh stiffness c_γα in N/m² (e.g.
    ``pair.iso_stiffness(CM, CR, CB).cgamma_alpha``), or the
    :class:`~tgear.elements.geometry.IsoStiffness` itself (then its c′ is used too).
    ``cprime``: the single stiffness c′ (N/m²) for B_p, B_f, B_k; default
    c_γα/(0.75 ε_α + 0.25), the inverse of ISO 6336-1 eq. 93. ``density``
    (and ``density_wheel``) in kg/m³ for :func:`reduced_mass`. ``speed_rpm`` a
    number or an array (every field that depends on it then has its shape).

    Defaults: error-free gears without tip relief (f_pb,eff = f_fα,eff = 0,
    C_a = 0: B_p = B_f = 0, B_k = 1), K_A = 1 and F_t K_A/b ≥ 100 N/mm
    (N_S = 0.85). ``line_load`` = F_t/b (N/m) sets N_S (eq. 11) and, with the
    deviations and the tip relief (µm), B_p, B_f and B_k (eq. 15–17).
    """
    n1 = _speeds(speed_rpm)
    cga_in = getattr(cgamma_alpha, "cgamma_alpha", cgamma_alpha)
    cga = _positive("cgamma_alpha", cga_in, "N/m²")
    if cprime is None:
        cprime = getattr(cgamma_alpha, "cprime", None)
    if cprime is None:
        cprime = cga / (0.75 * pair.contact_ratio_profile + 0.25)
    cp = _positive("cprime", cprime, "N/m²")
    m_red = reduced_mass(pair, density, density_wheel)
    n_e1 = resonance_speed(pair, cga, m_red)
    n_s = main_resonance_lower_limit(line_load, application_factor)
    eps_g = pair.contact_ratio_total
    cv = dynamic_factor_coefficients(eps_g)
    Bp, Bf, Bk = accuracy_factors(cp, line_load, application_factor,
                                  effective_base_pitch_deviation_um,
                                  effective_profile_form_deviation_um, tip_relief_um)
    N = n1 / n_e1
    kv, index = dynamic_factor(N, n_s, cv, Bp, Bf, Bk)
    names = np.asarray(speed_range_names)[index]
    if n1.ndim == 0:
        speed, N, kv, names = float(n1), float(N), float(kv), str(names)
    else:
        speed = n1
    return IsoDynamicFactor(speed, m_red, cga, cp, n_e1, N, n_s, kv, names, eps_g, cv, Bp, Bf,
                            Bk, None if line_load is None else float(line_load),
                            float(application_factor))


def _get(section, name: str, default):
    """``section.name``, or ``default`` where the config has no such key."""
    try:
        return getattr(section, name)
    except AttributeError:
        return default


def config_iso_factors(config, pair: GearPair | None = None) -> tuple[float, float, float]:
    """(C_M, C_R, C_B) of a config's ``[mesh]``; C_B = ``pair.iso_basic_rack_factor``
    (ISO 6336-1 eq. 88–89, this pair's own rack) where ``mesh.iso_CB`` is None or absent."""
    pair = pair or GearPair.from_config(config.gear)
    cb = _get(config.mesh, "iso_CB", None)
    return (float(config.mesh.iso_CM), float(config.mesh.iso_CR),
            pair.iso_basic_rack_factor if cb is None else float(cb))


def iso_dynamic_factor_for_config(config, speed_rpm=None, **options) -> IsoDynamicFactor:
    """:func:`iso_dynamic_factor` of a :class:`~tgear.config.Config`'s gear pair.

    c_γα and c′ from ``GearPair.iso_stiffness`` with the config's ``mesh.iso_CM``,
    ``mesh.iso_CR`` and ``mesh.iso_CB`` — C_B from the basic rack
    (``pair.iso_basic_rack_factor``, ISO 6336-1 eq. 88–89) where ``iso_CB`` is
    None or absent — and ISO's low-load factor at the line load
    F_t/b = C_m/(r_1 b) of the configured input torque (the load tgear's ISO mesh
    law uses); ISO's c_γα whatever ``mesh.stiffness_model`` is. ρ from
    ``material.density_kg_m3`` (both gears). C_a = the larger of the configured
    pinion and gear tip reliefs; no pitch or profile deviations (the config's
    per-tooth position errors are not ISO's f_pb). ``speed_rpm``: default
    ``operating.speed_rpm``. ``options`` go to :func:`iso_dynamic_factor` and
    override these choices (e.g. ``effective_base_pitch_deviation_um=10``).
    """
    pair = GearPair.from_config(config.gear)
    mesh = config.mesh
    line_load = iso_line_load(config.operating.input_torque, pair)
    stiffness = pair.iso_stiffness(*config_iso_factors(config, pair), line_load)
    relief = max(_get(mesh, "tip_relief_pinion", 0.0), _get(mesh, "tip_relief_gear", 0.0))
    kwargs = dict(cprime=stiffness.cprime, line_load=line_load, tip_relief_um=relief * 1e6)
    kwargs.update(options)
    speed = config.operating.speed if speed_rpm is None else speed_rpm
    return iso_dynamic_factor(pair, speed, stiffness.cgamma_alpha, config.material.density,
                              **kwargs)
