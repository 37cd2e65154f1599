"""Involute spur/helical gear pair geometry and ISO 6336-1 stiffness estimates.

Units and conventions
---------------------
* SI everywhere: lengths in m, angles in rad. Degrees appear only in the
  constructor arguments whose names end in ``_deg``.
* Stiffnesses per unit face width are in N/m² (N per m of deflection per m of
  face width) on the SI attributes; ``1 N/(mm·µm) = 1e9 N/m²``
  (:data:`N_PER_MM_UM`). :meth:`GearPair.iso_stiffness_table` gives the
  N/(mm·µm) values that ISO 6336-1 prints.
* Gear 1 is the pinion (driver), gear 2 the wheel; external gears only.
* Frame (docs/architecture.md §2): O1 = (0, 0, 0), O2 = (a, 0, 0), x from O1 to O2, z along
  the shafts. Line of action d = (sin α_wt, cos α_wt, 0) with α_wt the operating
  transverse pressure angle; tangent points T1 = O1 + r_b1 (cos α_wt, −sin α_wt, 0)
  and T2 = O2 + r_b2 (−cos α_wt, sin α_wt, 0), |T1T2| = a sin α_wt. Positions ξ
  on the path of contact are measured from T1 along +d: the contact runs from
  ξ_A (gear tip) to ξ_E (pinion tip).
* No backlash is modelled: the default centre distance is the zero-backlash one
  from the profile shifts, and the tip diameters are d + 2 m_n (h_a* + x) with no
  tip shortening (k = 0).

Sources
-------
* Geometry: ISO 21771:2007 (helical relations, involute function, contact
  ratios); Niemann & Winter, *Maschinenelemente* Bd. II (2. Aufl. 1989), §21–22;
  G. M. Maitra, *Handbook of Gear Design* (2nd ed. 1994), ch. 1–2.
* Stiffness: ISO 6336-1:2019, clause 9 (tooth stiffness parameters c′ and c_γ),
  method B; worked example ISO/TR 6336-30:2017, Annex A, example 1. The
  equation numbers below (eq. 82–94, Table 11) are the 2019 edition's.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from tgear.config import ConfigError

__all__ = [
    "GearPair", "IsoStiffness", "GeometryWarning", "N_PER_MM_UM", "ISO_Q_COEFFS",
    "involute", "inverse_involute", "iso_cprime_th", "iso_gear_blank_factor",
    "iso_basic_rack_factor", "undercut_limit_shift",
]

N_PER_MM_UM = 1e9
"""1 N/(mm·µm) in SI (N/m²)."""

ISO_Q_COEFFS = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654,
                -0.00193, -0.24188, 0.00529, 0.00182)
"""C1…C9 of the q′ series, ISO 6336-1:2019 clause 9, Table 11 (mm·µm/N)."""

MAX_HELIX_DEG = 45.0
"""ISO 6336-1 method B is stated for β ≤ 45°; tgear uses the same bound."""


class GeometryWarning(UserWarning):
    """A gear pair that is valid but outside a recommended range (undercut, ISO)."""


# --------------------------------------------------------------------------- #
# Small pure functions
# --------------------------------------------------------------------------- #
def involute(alpha: float) -> float:
    """inv α = tan α − α (ISO 21771:2007, eq. for the involute function)."""
    return math.tan(alpha) - alpha


def inverse_involute(value: float, tol: float = 1e-15) -> float:
    """α with inv α = value, 0 ≤ value < ~1 (Newton on tan α − α; f′ = tan² α)."""
    if value < 0.0:
        raise ValueError(f"inverse_involute: value={value!r} must be >= 0")
    if value == 0.0:
        return 0.0
    alpha = min((3.0 * value) ** (1.0 / 3.0), 1.5)  # inv α ≈ α³/3 for small α
    for _ in range(60):
        step = (involute(alpha) - value) / math.tan(alpha) ** 2
        alpha -= step
        if abs(step) <= tol * max(alpha, 1.0):
            break
    return alpha


def iso_cprime_th(zn1: float, zn2: float, x1: float, x2: float) -> float:
    """Theoretical single stiffness c′_th = 1/q′ in **N/(mm·µm)**.

    ISO 6336-1:2019, clause 9, method B (eq. 83–84, Table 11):
    1/c′_th = q′ = C1 + C2/z_n1 + C3/z_n2 + C4 x1 + C5 x1/z_n1 + C6 x2
    + C7 x2/z_n2 + C8 x1² + C9 x2², with z_n the virtual tooth numbers.
    ISO states it for external steel gears, −0.5 ≤ x1 + x2 ≤ 2, β ≤ 45°.
    """
    c = ISO_Q_COEFFS
    q = (c[0] + c[1] / zn1 + c[2] / zn2 + c[3] * x1 + c[4] * x1 / zn1
         + c[5] * x2 + c[6] * x2 / zn2 + c[7] * x1 ** 2 + c[8] * x2 ** 2)
    return 1.0 / q


def iso_gear_blank_factor(web_ratio: float | None = None,
                          rim_ratio: float | None = None) -> float:
    """Gear blank factor C_R (ISO 6336-1:2019, clause 9, method B).

    ``web_ratio`` = b_s/b (web thickness / face width), ``rim_ratio`` = s_R/m_n
    (rim thickness / normal module). Solid disc gears (``web_ratio`` None): 1.
    Otherwise C_R = 1 + ln(b_s/b) / (5 exp(s_R/(5 m_n))), with b_s/b clamped to
    [0.2, 1.2] and s_R/m_n taken ≥ 1, as ISO prescribes.
    """
    if web_ratio is None:
        return 1.0
    if web_ratio <= 0.0 or rim_ratio is None or rim_ratio <= 0.0:
        raise ConfigError(f"iso_gear_blank_factor: web_ratio={web_ratio!r}, "
                          f"rim_ratio={rim_ratio!r}: both must be > 0 for a webbed blank")
    bs_b = min(max(web_ratio, 0.2), 1.2)
    sr_m = max(rim_ratio, 1.0)
    return 1.0 + math.log(bs_b) / (5.0 * math.exp(sr_m / 5.0))


def iso_basic_rack_factor(dedendum_coef: float | tuple[float, float],
                          pressure_angle_deg: float = 20.0) -> float:
    """Basic rack factor C_B (ISO 6336-1:2019, clause 9, eq. 88–89).

    C_B = [1 + 0.5 (1.2 − h_fP/m_n)] [1 − 0.02 (20° − α_Pn)], averaged over the
    pair when the two racks differ. C_B = 1 for the rack the q′ series was fitted
    to (h_fP = 1.2 m_n, α_Pn = 20°); ISO 53 profile A (h_fP = 1.25 m_n) gives
    0.975, profile D (h_fP = 1.4 m_n) 0.9.
    """
    pair = dedendum_coef if isinstance(dedendum_coef, tuple) else (dedendum_coef,) * 2
    angle = 1.0 - 0.02 * (20.0 - pressure_angle_deg)
    return sum((1.0 + 0.5 * (1.2 - h)) * angle for h in pair) / 2.0


def undercut_limit_shift(z: int, transverse_pressure_angle: float, helix_angle: float,
                         addendum_coef: float = 1.0) -> float:
    """Smallest profile shift free of undercut, x_min = h_a* − z sin²α_t / (2 cos β).

    Classic criterion for a rack cutter whose straight flank reaches h_a* m_n
    (Niemann/Winter Bd. II §21.2; Maitra §1.9): 17 teeth at α = 20°, x = 0.
    """
    return addendum_coef - z * math.sin(transverse_pressure_angle) ** 2 / (
        2.0 * math.cos(helix_angle))


def _check(ok: bool, name: str, value, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"gear pair: {name}={value!r} is not allowed; {allowed}")


# --------------------------------------------------------------------------- #
# ISO stiffness result
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class IsoStiffness:
    """ISO 6336-1 method-B stiffnesses per unit face width, SI (N/m²).

    cprime_th: theoretical single stiffness c′_th; cprime: single stiffness
    c′ = c′_th C_M C_R C_B cos β (times the low-load factor); cgamma_alpha:
    c_γα = c′ (0.75 ε_α + 0.25); cgamma_beta: c_γβ = 0.85 c_γα.
    """

    cprime_th: float
    cprime: float
    cgamma_alpha: float
    cgamma_beta: float
    CM: float
    CR: float
    CB: float
    load_factor: float = 1.0

    def table(self) -> dict[str, float]:
        """The four stiffnesses in N/(mm·µm), as printed by ISO 6336-1."""
        return {k: getattr(self, k) / N_PER_MM_UM
                for k in ("cprime_th", "cprime", "cgamma_alpha", "cgamma_beta")}


# --------------------------------------------------------------------------- #
# Gear pair
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class GearPair:
    """External involute spur/helical gear pair (pinion = 1, wheel = 2).

    Parameters (SI; angles in degrees only where the name ends in ``_deg``):
    z1, z2 tooth numbers; normal_module m_n; pressure_angle_deg α_n (normal);
    face_width b (common, effective width); helix_angle_deg β at the reference
    cylinder; base_helix_angle_deg β_b — when given it defines β through
    sin β = sin β_b / cos α_n (equivalent to tan β_b = tan β cos α_t, ISO 21771)
    and ``helix_angle_deg`` is ignored and overwritten by the derived β;
    addendum_coef h_a*, dedendum_coef h_f* (of the basic rack, × m_n); x1, x2
    profile shift coefficients; center_distance operating a (None: the
    zero-backlash distance from x1 + x2); face_width1/2 the gears' own widths
    (None: face_width).

    After construction ``center_distance``, ``face_width1`` and ``face_width2``
    hold the resolved numbers. Bad input raises :class:`tgear.config.ConfigError`.
    """

    z1: int
    z2: int
    normal_module: float
    pressure_angle_deg: float
    face_width: float
    helix_angle_deg: float = 0.0
    base_helix_angle_deg: float | None = None
    addendum_coef: float = 1.0
    dedendum_coef: float = 1.25
    x1: float = 0.0
    x2: float = 0.0
    center_distance: float | None = None
    face_width1: float | None = field(default=None, kw_only=True)
    face_width2: float | None = field(default=None, kw_only=True)

    # ----- construction and validation ----------------------------------- #
    def __post_init__(self):
        self._check_scalars()
        set_ = object.__setattr__
        if self.base_helix_angle_deg is not None:
            sin_b = math.sin(math.radians(self.base_helix_angle_deg))
            beta = math.asin(sin_b / math.cos(math.radians(self.pressure_angle_deg)))
            set_(self, "helix_angle_deg", math.degrees(beta))
        set_(self, "face_width1", self.face_width if self.face_width1 is None
             else self.face_width1)
        set_(self, "face_width2", self.face_width if self.face_width2 is None
             else self.face_width2)
        if self.center_distance is None:
            set_(self, "center_distance", self._zero_backlash_center_distance())
        self._check_widths()
        self._warn_undercut()
        self._check_mesh()

    def _check_scalars(self):
        for name in ("z1", "z2"):
            z = getattr(self, name)
            _check(isinstance(z, (int, np.integer)) and z >= 6, name, z,
                   "an integer tooth number >= 6 is required")
        _check(self.normal_module > 0, "normal_module", self.normal_module, "must be > 0 (m)")
        _check(self.face_width > 0, "face_width", self.face_width, "must be > 0 (m)")
        _check(10.0 <= self.pressure_angle_deg <= 35.0, "pressure_angle_deg",
               self.pressure_angle_deg, "allowed range is [10, 35] deg")
        if self.base_helix_angle_deg is None:
            _check(0.0 <= self.helix_angle_deg <= MAX_HELIX_DEG, "helix_angle_deg",
                   self.helix_angle_deg, f"allowed range is [0, {MAX_HELIX_DEG}] deg")
        else:
            _check(0.0 <= self.base_helix_angle_deg < MAX_HELIX_DEG, "base_helix_angle_deg",
                   self.base_helix_angle_deg, f"allowed range is [0, {MAX_HELIX_DEG}) deg")
        _check(self.addendum_coef > 0, "addendum_coef", self.addendum_coef, "must be > 0")
        _check(self.dedendum_coef > self.addendum_coef, "dedendum_coef", self.dedendum_coef,
               f"must exceed addendum_coef={self.addendum_coef} (tip clearance)")

    def _check_widths(self):
        _check(self.helix_angle <= math.radians(MAX_HELIX_DEG) + 1e-12, "base_helix_angle_deg",
               self.base_helix_angle_deg, f"gives beta > {MAX_HELIX_DEG} deg")
        for name in ("face_width1", "face_width2"):
            _check(getattr(self, name) >= self.face_width, name, getattr(self, name),
                   f"a gear cannot be narrower than the common face_width={self.face_width}")

    def _check_mesh(self):
        a = self.center_distance
        _check(a > self.base_radius1 + self.base_radius2, "center_distance", a,
               f"must exceed r_b1 + r_b2 = {self.base_radius1 + self.base_radius2!r} m")
        for i, j in ((1, 2), (2, 1)):
            clearance = a - getattr(self, f"tip_radius{i}") - getattr(self, f"root_radius{j}")
            _check(clearance >= 0.0, "center_distance", a,
                   f"tip circle of gear {i} cuts the root circle of gear {j} "
                   f"(clearance {clearance:.3e} m); increase a or shorten the tips")
        for i in (1, 2):
            ra, rb = getattr(self, f"tip_radius{i}"), getattr(self, f"base_radius{i}")
            _check(ra > rb, f"x{i}", getattr(self, f"x{i}"),
                   f"the tip circle of gear {i} (r_a = {ra:.6e} m) lies inside its base "
                   f"circle (r_b = {rb:.6e} m): no involute flank; raise x{i} or the "
                   "addendum")
        length = self.line_of_action_length
        _check(self.xi_A >= 0.0, "center_distance", a,
               f"gear tip reaches past T1 (xi_A={self.xi_A:.3e} m < 0): involute interference")
        _check(self.xi_E <= length, "center_distance", a,
               f"pinion tip reaches past T2 (xi_E={self.xi_E:.3e} m > |T1T2|={length:.3e} m)")
        _check(self.contact_ratio_profile >= 1.0, "center_distance", a,
               f"profile contact ratio eps_alpha={self.contact_ratio_profile:.4f} < 1")
        for i in (1, 2):
            _check(self.tip_thickness(i) > 0.0, f"x{i}", getattr(self, f"x{i}"),
                   f"gear {i} tooth is pointed (tip thickness {self.tip_thickness(i):.3e} m)")

    def _warn_undercut(self):
        for i in (1, 2):
            z, x = getattr(self, f"z{i}"), getattr(self, f"x{i}")
            x_min = undercut_limit_shift(z, self.transverse_pressure_angle,
                                         self.helix_angle, self.addendum_coef)
            if x < x_min:
                warnings.warn(f"gear pair: z{i}={z} with x{i}={x} is undercut "
                              f"(x_min={x_min:.3f}); the involute is assumed complete",
                              GeometryWarning, stacklevel=4)

    @classmethod
    def from_config(cls, gear) -> "GearPair":
        """Build from a config ``[gear]`` section (SI; angles in degrees).

        b = min(face_width_pinion, face_width_gear); the widths are kept as
        face_width1/2. ``helix_hand`` and ``arrangement`` are not geometry here.
        """
        b1, b2 = gear.face_width_pinion, gear.face_width_gear
        return cls(gear.teeth_pinion, gear.teeth_gear, gear.normal_module,
                   gear.normal_pressure_angle, min(b1, b2),
                   helix_angle_deg=gear.helix_angle,
                   base_helix_angle_deg=gear.base_helix_angle,
                   addendum_coef=gear.addendum_coef, dedendum_coef=gear.dedendum_coef,
                   x1=gear.profile_shift_pinion, x2=gear.profile_shift_gear,
                   center_distance=gear.center_distance, face_width1=b1, face_width2=b2)

    def operating(self, center_distance: float) -> "GearPair":
        """The same gears at another centre distance (e.g. after a rigid-body shift)."""
        return replace(self, center_distance=center_distance)

    # ----- helix and transverse section ---------------------------------- #
    @property
    def normal_pressure_angle(self) -> float:
        """α_n (rad)."""
        return math.radians(self.pressure_angle_deg)

    @property
    def helix_angle(self) -> float:
        """Reference helix angle β (rad)."""
        return math.radians(self.helix_angle_deg)

    @property
    def transverse_pressure_angle(self) -> float:
        """α_t = atan(tan α_n / cos β) (rad), ISO 21771."""
        return math.atan(math.tan(self.normal_pressure_angle) / math.cos(self.helix_angle))

    @property
    def base_helix_angle(self) -> float:
        """β_b = atan(tan β cos α_t) (rad), ISO 21771."""
        return math.atan(math.tan(self.helix_angle) * math.cos(self.transverse_pressure_angle))

    @property
    def transverse_module(self) -> float:
        """m_t = m_n / cos β (m)."""
        return self.normal_module / math.cos(self.helix_angle)

    @property
    def gear_ratio(self) -> float:
        """u = z2 / z1."""
        return self.z2 / self.z1

    # ----- radii ---------------------------------------------------------- #
    def _pitch(self, z):
        return 0.5 * z * self.transverse_module

    @property
    def pitch_radius1(self) -> float:
        """Reference radius r1 = z1 m_t / 2 (m)."""
        return self._pitch(self.z1)

    @property
    def pitch_radius2(self) -> float:
        """Reference radius r2 = z2 m_t / 2 (m)."""
        return self._pitch(self.z2)

    @property
    def base_radius1(self) -> float:
        """r_b1 = r1 cos α_t (m)."""
        return self.pitch_radius1 * math.cos(self.transverse_pressure_angle)

    @property
    def base_radius2(self) -> float:
        """r_b2 = r2 cos α_t (m)."""
        return self.pitch_radius2 * math.cos(self.transverse_pressure_angle)

    @property
    def tip_radius1(self) -> float:
        """r_a1 = r1 + m_n (h_a* + x1) (m), no tip shortening."""
        return self.pitch_radius1 + self.normal_module * (self.addendum_coef + self.x1)

    @property
    def tip_radius2(self) -> float:
        """r_a2 = r2 + m_n (h_a* + x2) (m), no tip shortening."""
        return self.pitch_radius2 + self.normal_module * (self.addendum_coef + self.x2)

    @property
    def root_radius1(self) -> float:
        """r_f1 = r1 − m_n (h_f* − x1) (m)."""
        return self.pitch_radius1 - self.normal_module * (self.dedendum_coef - self.x1)

    @property
    def root_radius2(self) -> float:
        """r_f2 = r2 − m_n (h_f* − x2) (m)."""
        return self.pitch_radius2 - self.normal_module * (self.dedendum_coef - self.x2)

    @property
    def operating_pitch_radius1(self) -> float:
        """r_w1 = r_b1 / cos α_wt (m)."""
        return self.base_radius1 / math.cos(self.operating_pressure_angle)

    @property
    def operating_pitch_radius2(self) -> float:
        """r_w2 = r_b2 / cos α_wt (m)."""
        return self.base_radius2 / math.cos(self.operating_pressure_angle)

    def tip_thickness(self, gear: int) -> float:
        """Transverse tooth thickness (arc) on the tip circle of gear 1 or 2 (m).

        s_at = 2 r_a [s_t/(2r) + inv α_t − inv α_at], s_t = m_t (π/2 + 2 x tan α_n),
        cos α_at = r_b / r_a (ISO 21771; Maitra §1.7).
        """
        r, rb, ra = (getattr(self, f"{n}{gear}")
                     for n in ("pitch_radius", "base_radius", "tip_radius"))
        x = getattr(self, f"x{gear}")
        tan_n = math.tan(self.normal_pressure_angle)
        s_t = self.transverse_module * (0.5 * math.pi + 2 * x * tan_n)
        half_angle = s_t / (2 * r) + involute(self.transverse_pressure_angle) - involute(
            math.acos(rb / ra))
        return 2 * ra * half_angle

    # ----- pitches and centre distance ------------------------------------ #
    @property
    def base_pitch(self) -> float:
        """Transverse base pitch p_bt = π m_t cos α_t (m)."""
        return math.pi * self.transverse_module * math.cos(self.transverse_pressure_angle)

    @property
    def normal_base_pitch(self) -> float:
        """Normal base pitch p_bn = π m_n cos α_n (= p_bt cos β_b) (m)."""
        return math.pi * self.normal_module * math.cos(self.normal_pressure_angle)

    @property
    def reference_center_distance(self) -> float:
        """a_d = r1 + r2 (m)."""
        return self.pitch_radius1 + self.pitch_radius2

    def _zero_backlash_center_distance(self) -> float:
        """a = (r_b1 + r_b2)/cos α_wt, inv α_wt = inv α_t + 2 tan α_n (x1+x2)/(z1+z2).

        ISO 21771:2007 (no-backlash meshing equation); Niemann/Winter Bd. II §21.
        """
        alpha_t = self.transverse_pressure_angle
        inv_wt = involute(alpha_t) + 2 * math.tan(self.normal_pressure_angle) * (
            self.x1 + self.x2) / (self.z1 + self.z2)
        _check(inv_wt > 0, "x1 + x2", self.x1 + self.x2, "gives no positive operating angle")
        return self.reference_center_distance * math.cos(alpha_t) / math.cos(
            inverse_involute(inv_wt))

    @property
    def operating_pressure_angle(self) -> float:
        """α_wt with cos α_wt = (r_b1 + r_b2)/a (rad)."""
        return math.acos((self.base_radius1 + self.base_radius2) / self.center_distance)

    # ----- line of action and path of contact ----------------------------- #
    @property
    def line_of_action(self) -> np.ndarray:
        """Unit vector d = (sin α_wt, cos α_wt, 0) (docs/architecture.md §2)."""
        a = self.operating_pressure_angle
        return np.array([math.sin(a), math.cos(a), 0.0])

    def T1(self, O1=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Pinion tangent point T1 = O1 + r_b1 (cos α_wt, −sin α_wt, 0) (m)."""
        a = self.operating_pressure_angle
        return np.asarray(O1, float) + self.base_radius1 * np.array(
            [math.cos(a), -math.sin(a), 0.0])

    def T2(self, O2=None) -> np.ndarray:
        """Wheel tangent point T2 = O2 + r_b2 (−cos α_wt, sin α_wt, 0); O2 = (a, 0, 0)."""
        a = self.operating_pressure_angle
        o2 = np.array([self.center_distance, 0.0, 0.0]) if O2 is None else np.asarray(O2, float)
        return o2 + self.base_radius2 * np.array([-math.cos(a), math.sin(a), 0.0])

    @property
    def line_of_action_length(self) -> float:
        """|T1T2| = a sin α_wt (m)."""
        return self.center_distance * math.sin(self.operating_pressure_angle)

    @property
    def xi_A(self) -> float:
        """Start of active contact from T1: ξ_A = a sin α_wt − √(r_a2² − r_b2²) (m)."""
        return self.line_of_action_length - math.sqrt(
            self.tip_radius2 ** 2 - self.base_radius2 ** 2)

    @property
    def xi_E(self) -> float:
        """End of active contact from T1: ξ_E = √(r_a1² − r_b1²) (m)."""
        return math.sqrt(self.tip_radius1 ** 2 - self.base_radius1 ** 2)

    @property
    def path_of_contact(self) -> float:
        """Length of the path of contact g_α = ξ_E − ξ_A (m)."""
        return self.xi_E - self.xi_A

    # ----- contact ratios and mesh timing --------------------------------- #
    @property
    def contact_ratio_profile(self) -> float:
        """Transverse contact ratio ε_α = g_α / p_bt (ISO 21771)."""
        return self.path_of_contact / self.base_pitch

    @property
    def contact_ratio_overlap(self) -> float:
        """Overlap ratio ε_β = b sin β / (π m_n) (ISO 21771), with the common b."""
        return self.face_width * math.sin(self.helix_angle) / (math.pi * self.normal_module)

    @property
    def contact_ratio_total(self) -> float:
        """ε_γ = ε_α + ε_β."""
        return self.contact_ratio_profile + self.contact_ratio_overlap

    def mesh_period(self, omega1: float) -> float:
        """T_m = 2π / (z1 Ω1) (s) for a pinion speed Ω1 (rad/s)."""
        return 2.0 * math.pi / (self.z1 * omega1)

    def mesh_frequency(self, omega1: float) -> float:
        """f_m = z1 Ω1 / 2π (Hz) for a pinion speed Ω1 (rad/s)."""
        return self.z1 * omega1 / (2.0 * math.pi)

    # ----- ISO 6336-1 stiffness -------------------------------------------- #
    @property
    def virtual_teeth(self) -> tuple[float, float]:
        """Virtual tooth numbers z_n = z / (cos²β_b cos β) (ISO 6336-1:2019, cl. 9)."""
        k = math.cos(self.base_helix_angle) ** 2 * math.cos(self.helix_angle)
        return self.z1 / k, self.z2 / k

    @property
    def iso_basic_rack_factor(self) -> float:
        """C_B of this pair's own rack (h_fP = dedendum_coef m_n, α_Pn = α_n)."""
        return iso_basic_rack_factor(self.dedendum_coef, self.pressure_angle_deg)

    def iso_stiffness(self, CM: float = 0.8, CR: float = 1.0, CB: float | None = None,
                      line_load: float | None = None) -> IsoStiffness:
        """ISO 6336-1:2019 method B stiffnesses (SI, N/m²), clause 9.

        c′ = c′_th C_M C_R C_B cos β (eq. 82); c_γα = c′ (0.75 ε_α + 0.25)
        (eq. 93); c_γβ = 0.85 c_γα (eq. 94); c′_th from the virtual tooth numbers.
        C_M = 0.8 is ISO's measured/theoretical correction, C_R the gear blank
        factor (:func:`iso_gear_blank_factor`, 1 for solid discs), C_B the basic
        rack factor (:func:`iso_basic_rack_factor`; None: the property
        :attr:`iso_basic_rack_factor`, this pair's own rack). ``line_load`` = F_t K_A / b in N/m: below
        1e5 N/m (100 N/mm) c′ is multiplied by (line_load/1e5)^0.25 as ISO
        prescribes; None means ≥ 100 N/mm. ISO also allows c_γα to be up to 10 %
        lower for spur gears with ε_α < 1.2; that is not applied here.
        """
        self._warn_iso_range()
        CB = self.iso_basic_rack_factor if CB is None else CB
        cth = iso_cprime_th(*self.virtual_teeth, self.x1, self.x2) * N_PER_MM_UM
        load = 1.0 if line_load is None or line_load >= 1e5 else (line_load / 1e5) ** 0.25
        cp = cth * CM * CR * CB * math.cos(self.helix_angle) * load
        cga = cp * (0.75 * self.contact_ratio_profile + 0.25)
        return IsoStiffness(cth, cp, cga, 0.85 * cga, CM, CR, CB, load)

    def _warn_iso_range(self):
        if not -0.5 <= self.x1 + self.x2 <= 2.0:
            warnings.warn(f"ISO 6336-1 q' series: x1 + x2 = {self.x1 + self.x2} outside "
                          "[-0.5, 2]", GeometryWarning, stacklevel=3)

    def iso_stiffness_table(self, CM: float = 0.8, CR: float = 1.0, CB: float | None = None,
                            line_load: float | None = None) -> dict[str, float]:
        """:meth:`iso_stiffness` in N/(mm·µm), plus ε_α and the factors used."""
        s = self.iso_stiffness(CM, CR, CB, line_load)
        return {**s.table(), "eps_alpha": self.contact_ratio_profile,
                "CM": CM, "CR": CR, "CB": s.CB, "load_factor": s.load_factor}

    @property
    def iso_cprime_th(self) -> float:
        """c′_th (N/m²)."""
        return iso_cprime_th(*self.virtual_teeth, self.x1, self.x2) * N_PER_MM_UM

    @property
    def iso_cprime(self) -> float:
        """c′ with C_M = 0.8, C_R = 1 and the pair's C_B (N/m²); see :meth:`iso_stiffness`."""
        return self.iso_stiffness().cprime

    @property
    def iso_cgamma_alpha(self) -> float:
        """c_γα with C_M = 0.8, C_R = 1 and the pair's C_B (N/m²); see :meth:`iso_stiffness`."""
        return self.iso_stiffness().cgamma_alpha

    @property
    def iso_cgamma_beta(self) -> float:
        """c_γβ = 0.85 c_γα with the default factors (N/m²)."""
        return self.iso_stiffness().cgamma_beta
