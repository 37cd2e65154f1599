"""Stiffness per unit contact length k_len(ξ) of the gear mesh (docs/architecture.md §4).

Three laws, selected by ``config.mesh.stiffness_model``:

``iso``
    ISO 6336-1:2019 clause 9 (method B; :meth:`tgear.elements.geometry.GearPair.iso_stiffness`):
    the single stiffness c′ = c′_th C_M C_R C_B cos β (eq. 82) is the stiffness
    of one tooth pair per unit face width, and the mesh stiffness
    c_γα = c′ (0.75 ε_α + 0.25) (eq. 93) is the mean over a mesh period of a
    square wave with c′ in single contact and 1.75 c′ in double contact:
    (2 − ε_α) c′ + 2 (ε_α − 1) · 0.875 c′ = c′ (0.75 ε_α + 0.25). So a pair
    carries k_len = c′ cos β_b on the single-contact band of the transverse path
    (ξ_E − p_bt ≤ ξ ≤ ξ_A + p_bt) and 0.875 c′ cos β_b on the two double-contact
    bands next to its ends; slice by slice (thin slices) this holds for helical
    gears too, and the mean of Σ k_kj over a mesh period is exactly c_γα b for
    any helix angle (:func:`iso_k_len_table`). ISO's c_γβ = 0.85 c_γα (eq. 94)
    is the same mesh's stiffness as ISO prescribes it for the face load factor
    K_Hβ, not a further stiffness in parallel: it is reported
    (:meth:`~tgear.elements.geometry.GearPair.iso_stiffness`), not added. C_B defaults to
    the pair's basic-rack factor (eq. 88–89; 0.975 for h_fP = 1.25 m_n).
    Outside 1 < ε_α < 2 (no single-contact band) the law is the constant
    c_γα cos β_b / ε_α, whose mean is also c_γα b.

``potential_energy``
    the stiffness of one tooth pair per unit face width, along the transverse
    line of action, k_pw(ξ) (N/m per m of face width = N/m²), from the
    potential-energy method applied to the transverse tooth section (a
    non-uniform cantilever from the root circle):

    * Yang & Lin, "Hertzian damping, tooth friction and bending elasticity in
      gear impact dynamics", J. Mech. Trans. Autom. Des. 109 (1987) 189–196:
      Hertzian compliance 1/k_h = 4 (1 − ν²) / (π E L);
    * Tian (2004, MSc thesis, U. Alberta) / Wu, Zuo & Parey, Mech. Mach.
      Theory 43 (2008) 1294–1307, eqs. (1)–(4): bending, shear and axial
      compliances 1/k_b = ∫ [(d − y) cos α1 − h sin α1]² / (E I_y) dy,
      1/k_s = ∫ 1.2 cos² α1 / (G A_y) dy, 1/k_a = ∫ sin² α1 / (E A_y) dy, with
      A_y = 2 h_y L, I_y = (2 h_y)³ L / 12, α1 = tan α_c − α2 the angle of the
      contact force to the normal of the tooth centreline, α2 = π/(2Z) +
      2 x tan α_n / Z + inv α_t the half tooth angle on the base circle;
    * Chen & Shao, "Analytical mesh stiffness calculation of a spur gear pair
      with tooth profile modification", Mech. Mach. Theory 46 (2011): where the
      root circle lies below the base circle (Z ≲ 42), the flank between them
      is a straight radial segment of constant half thickness R_b sin α2;
    * Sainsot, Velex & Duverger, "Contribution of gear body to tooth
      deflections — a new bidimensional analytical formula", J. Mech. Des. 126
      (2004) 748–752, eq. (8) and Table 1 (as used by Chaari, Fakhfakh &
      Haddar, Eur. J. Mech. A/Solids 28 (2009) eq. (3)): fillet-foundation
      compliance 1/k_f = cos² α1 / (E L) [L* (u_f/S_f)² + M* (u_f/S_f) +
      P* (1 + Q* tan² α1)], u_f the distance from the root circle to the
      intersection of the force line with the tooth centreline, S_f = 2 r_f θ_f
      the root arc thickness, X* = A/θ_f² + B h_f² + C h_f/θ_f + D/θ_f + E h_f + F
      with h_f = r_f/r_int (clipped to Sainsot's fitted range 1.4…7). θ_f is
      the half angle of the tooth at the fillet/root-circle junction of the
      rack-generated tooth (:func:`rack_root_half_angle`), as in Sainsot's
      figure and Chaari et al.'s eq. for θ_f — not the half angle of the
      involute extended down to the root circle, which is narrower.

    The pair compliance is 1/k = 1/k_h + Σ_gears (1/k_b + 1/k_s + 1/k_a + 1/k_f)
    (tooth pair in series).

``weber``
    the model of the paper (structural deflection after Weber, contact after a
    line-contact law): Weber, "Formänderung und Profilrücknahme bei gerad- und
    schrägverzahnten Rädern", Schriftenreihe Antriebstechnik 11 (1953), and
    Weber & Banaschek (1953), as written by Cornell, "Compliance and stress
    sensitivity of spur gear teeth", J. Mech. Des. 103 (1981) 447–459, eqs.
    for q_B, q_S, q_N and the foundation q_F:

    * the tooth is the same variable-section cantilever from the root circle,
      but the deflection is the displacement of the *centreline point at the
      height of the contact* projected on the load line (Weber), not the
      work-conjugate displacement of the potential-energy method. With the
      bending moment M = F cos α1 (x_I − x) (x_I the height where the load line
      crosses the centreline, x_L = x_I + h_c tan α1 the height of the contact):
      q_B = cos² α1 ∫ 12 [(x_L − x)² − h_c tan α1 (x_L − x)] / (E′ (2y)³) dx,
      q_S = cos² α1 ∫ 2.4 (1 + ν) / (E · 2y) dx (= 1.2/G),
      q_N = sin² α1 ∫ 1 / (E′ · 2y) dx;
    * the foundation (body) rotation and translation of Weber's elastic
      half-plane under the root, plane strain (Cornell's form of Weber's
      result, with O'Donnell's coefficients):
      q_F = (1 − ν²) cos² α1 / E · [(16.67/π)(u_f/S_f)² +
      2 (1 − ν − 2ν²)/(1 − ν²) (u_f/S_f) + 1.534 (1 + 0.4167 tan² α1/(1 + ν))],
      and in plane stress cos² α1 / E [(16.67/π)(u_f/S_f)² + 2 (1 − ν)(u_f/S_f) +
      1.534 (1 + 0.4167 tan² α1/(1 + ν))]; u_f, S_f as for Sainsot;
    * the contact: Weber's line-contact approach of two cylinders (radii ρ1 =
      ξ, ρ2 = |T1T2| − ξ), each body compressed down to its tooth centreline
      (depth h_i = h_ci / cos α1_i along the load line). The exact plane-strain
      integral of McEwen's subsurface field on the load axis (Johnson, *Contact
      Mechanics*, 1985, eq. 4.50) gives, per body,
      δ_i = (2 q (1 − ν²)/(π E)) [asinh(h_i/b) − ν/(1 − ν) · h_i/(√(h_i² + b²) + h_i)],
      b = √(8 q R (1 − ν²)/(π E)), R = ρ1ρ2/(ρ1 + ρ2); for h ≫ b the sum is
      Weber & Banaschek's (2q(1 − ν²)/(πE)) [ln(4 h1 h2/b²) − ν/(1 − ν)].
      The approach is logarithmic in the line load q: the table uses the
      secant compliance δ/q at a reference load per unit face width (the
      nominal single-pair load F_bt/b in :func:`tgear.elements.mesh.build_mesh`).

    The paper cites Lundberg for the contact compliance; Lundberg's
    finite-length line contact differs from the two-cylinder formula above
    by the choice of the reference depth only (both are logarithmic in b).

Thin slices (both position-dependent laws): a slice of width Δη is a spur
tooth pair of width Δη in the transverse section, so k_kj = k_pw(ξ_kj) Δη,
i.e. k_len = k_pw cos β_b with k_kj = k_len Δη / cos β_b (docs/architecture.md §4).
``plane_strain``: E′ = E/(1 − ν²) in the bending, compression and foundation
terms (wide faces; Cornell 1981); G is the same in both; Weber's contact term
is always plane strain.

Units: SI; k_len and k_pw in N/m² (1 N/(mm·µm) = 1e9 N/m²); compliances per
unit face width in m²/N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tgear.elements.geometry import GearPair, involute

__all__ = ["iso_stiffness_per_length", "iso_line_load", "iso_bands", "iso_k_len_table", "hat_averages", "ToothSection", "tooth_compliances", "hertz_compliance",
           "pair_stiffness_per_width", "k_len_table", "SAINSOT_COEFFS", "sainsot_coefficients",
           "HF_RANGE", "rack_root_half_angle", "weber_tooth_compliances",
           "weber_contact_compliance", "weber_pair_stiffness_per_width", "MODELS"]

MODELS = ("iso", "potential_energy", "weber")
"""The laws :func:`k_len_table` knows."""

SAINSOT_COEFFS = np.array([
    # A_i          B_i          C_i          D_i          E_i      F_i
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],    # L*
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],    # M*
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],     # P*
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],   # Q*
])
"""Sainsot, Velex & Duverger (2004) Table 1: rows L*, M*, P*, Q*; columns A…F."""

HF_RANGE = (1.4, 7.0)
"""Range of h_f = r_f / r_int over which Sainsot et al. fitted their coefficients."""

WEBER_FOUNDATION = (16.67 / math.pi, 1.534, 0.4167)
"""Weber / O'Donnell foundation constants (Cornell 1981): L = 16.67/π, P = 1.534, Q·(1+ν) = 0.4167."""

_GAUSS = np.polynomial.legendre.leggauss(32)


def iso_stiffness_per_length(pair: GearPair, CM: float = 0.8, CR: float = 1.0,
                             CB: float | None = None, line_load: float | None = None) -> float:
    """Mean k_len = c_γα cos β_b / ε_α (N/m²), ISO 6336-1:2019 clause 9 (method B).

    With k_kj = k_len Δη / cos β_b the mean mesh stiffness over a period is
    k_len ε_α b / cos β_b = c_γα b. ``CB`` None: the pair's basic-rack factor.
    """
    cga = pair.iso_stiffness(CM, CR, CB, line_load).cgamma_alpha
    return cga * math.cos(pair.base_helix_angle) / pair.contact_ratio_profile


def iso_line_load(torque: float, pair: GearPair) -> float:
    """ISO 6336-1's transmitted line load F_t/b = C_m/(r_1 b) (N/m) of the pinion
    torque C_m (N·m): the tangential force at the reference circle per unit common
    face width, the load of ISO's low-load factor on c′ and of K_v's B factors."""
    return torque / (pair.pitch_radius1 * pair.face_width)


def iso_bands(pair: GearPair, CM: float = 0.8, CR: float = 1.0, CB: float | None = None,
              line_load: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ISO law along the transverse path: (breaks (m), k_len per band (N/m²)).

    ξ_A … ξ_E − p_bt: 0.875 c′ cos β_b (double contact, the gear's tip end);
    ξ_E − p_bt … ξ_A + p_bt: c′ cos β_b (single contact); ξ_A + p_bt … ξ_E:
    0.875 c′ cos β_b (ISO 6336-1:2019 eq. 82 and 93, module docstring). For
    ε_α outside (1, 2) one band of c_γα cos β_b / ε_α.
    """
    s = pair.iso_stiffness(CM, CR, CB, line_load)
    cb, eps, p = math.cos(pair.base_helix_angle), pair.contact_ratio_profile, pair.base_pitch
    xa, xe = pair.xi_A, pair.xi_E
    if not 1.0 < eps < 2.0:
        return np.array([xa, xe]), np.array([s.cgamma_alpha * cb / eps])
    single, double = s.cprime * cb, 0.875 * s.cprime * cb
    return np.array([xa, xe - p, xa + p, xe]), np.array([double, single, double])


def hat_averages(breaks, values, grid) -> np.ndarray:
    """Node values v_i = ∫ f φ_i / ∫ φ_i of a piecewise-constant f on a uniform grid.

    f = values[m] on [breaks[m], breaks[m+1]]; φ_i the hat functions of
    ``grid`` (linear interpolation). Σ φ_i = 1, so the linear interpolant of
    these values has the same integral as f over the grid: the trapezoid rule
    on the table gives ∫ f exactly, and far from a break v_i = f.
    """
    x = np.asarray(grid, dtype=float)
    h = x[1] - x[0]
    num, den = np.zeros(len(x)), np.zeros(len(x))
    for side in (-1.0, 1.0):                # left and right halves of each hat
        anchor = x + side * h               # where φ_i vanishes on this side
        lo, hi = (np.maximum(anchor, x[0]), x) if side < 0 else (x, np.minimum(anchor, x[-1]))

        def integral(u0, u1):               # ∫ φ_i over [u0, u1] inside this half
            return np.where(u1 > u0, -side * 0.5 * (u1 - u0) * (u1 + u0 - 2 * anchor) / h, 0.0)
        den += integral(lo, hi)
        for a, b, v in zip(breaks[:-1], breaks[1:], values):
            num += v * integral(np.maximum(lo, a), np.minimum(hi, b))
    return num / den


def iso_k_len_table(pair: GearPair, n: int, CM: float = 0.8, CR: float = 1.0,
                    CB: float | None = None, line_load: float | None = None) -> np.ndarray:
    """The ISO law (:func:`iso_bands`) on n equidistant points from ξ_A to ξ_E (N/m²).

    The node values are the hat-function averages of the bands
    (:func:`hat_averages`), so the kernels' linear interpolation keeps the
    integral of the square wave: the mean mesh stiffness is c_γα b to rounding;
    each step is spread over two table intervals ((ξ_E − ξ_A)/(n − 1) each).
    """
    breaks, values = iso_bands(pair, CM, CR, CB, line_load)
    return hat_averages(breaks, values, np.linspace(pair.xi_A, pair.xi_E, n))


def sainsot_coefficients(h_f: float, theta_f: float) -> np.ndarray:
    """(L*, M*, P*, Q*) of Sainsot et al. (2004) eq. (9) for h_f, θ_f (rad)."""
    terms = np.array([1 / theta_f ** 2, h_f ** 2, h_f / theta_f, 1 / theta_f, h_f, 1.0])
    return SAINSOT_COEFFS @ terms


def rack_root_half_angle(z: int, normal_pressure_angle: float, addendum_coef: float = 1.0,
                         dedendum_coef: float = 1.25) -> float:
    """θ_f: half angle (rad) of a rack-generated tooth at the fillet/root-circle junction.

    The basic rack (normal section) has addendum h_fP* = ``dedendum_coef`` and a
    full tip radius ρ* = (h_fP* − h_aP*)/(1 − sin α_n) tangent to its flank at the
    depth h_aP* = ``addendum_coef`` (ISO 53 profile A: ρ_fP = 0.38 m_n). The
    centre of that radius lies at depth h_fP* − ρ* and ρ*/cos α_n inside the
    flank line, so the half space width of the gear at the root circle is
    x_c/r with x_c = m_n [π/4 − (h_fP* − ρ*) tan α_n − ρ*/cos α_n] and

        θ_f = [π/2 + 2 (h_fP* − ρ*) tan α_n + 2 ρ*/cos α_n] / z

    (Chaari, Fakhfakh & Haddar 2009, with the rack's addendum h_fP*). It is
    independent of the profile shift and, in the transverse section of a
    helical gear, of β (the normal-section space maps by 1/cos β onto a pitch
    radius larger by 1/cos β).
    """
    a = normal_pressure_angle
    rho = (dedendum_coef - addendum_coef) / (1.0 - math.sin(a))
    return (math.pi / 2 + 2 * (dedendum_coef - rho) * math.tan(a) + 2 * rho / math.cos(a)) / z


def hertz_compliance(E: float, nu: float) -> float:
    """Yang & Lin (1987) Hertzian compliance per unit width 4 (1 − ν²) / (π E) (m²/N)."""
    return 4.0 * (1.0 - nu ** 2) / (math.pi * E)


@dataclass(frozen=True)
class ToothSection:
    """Transverse section of one gear's tooth for the beam models.

    base_radius R_b, root_radius r_f, half_angle α2 (half tooth angle on the
    base circle, rad), bore_radius r_int of the body (Sainsot foundation),
    root_angle θ_f (half angle at the fillet/root junction, rad; None: the
    involute (or radial segment) extended to the root circle, see
    :attr:`root_half_angle`).
    """

    base_radius: float
    root_radius: float
    half_angle: float
    bore_radius: float
    root_angle: float | None = None

    @classmethod
    def of_gear(cls, pair: GearPair, gear: int, bore_radius: float) -> "ToothSection":
        """Section of gear 1 (pinion) or 2 of ``pair``; α2 = π/(2Z) + 2x tan α_n/Z + inv α_t,
        θ_f from :func:`rack_root_half_angle` with the pair's basic rack."""
        z, x = (pair.z1, pair.x1) if gear == 1 else (pair.z2, pair.x2)
        a2 = (math.pi / (2 * z) + 2 * x * math.tan(pair.normal_pressure_angle) / z
              + involute(pair.transverse_pressure_angle))
        rb = pair.base_radius1 if gear == 1 else pair.base_radius2
        rf = pair.root_radius1 if gear == 1 else pair.root_radius2
        thf = rack_root_half_angle(z, pair.normal_pressure_angle, pair.addendum_coef,
                                   pair.dedendum_coef)
        return cls(rb, rf, a2, bore_radius, thf)

    def flank(self, tau):
        """Half thickness h and centreline height y of the flank point of parameter τ.

        τ = tan α_r − α2 (α_r the pressure angle at that radius); Tian (2004):
        h = R_b[(τ + α2) cos τ − sin τ], y = R_b[(τ + α2) sin τ + cos τ],
        dy/dτ = R_b (τ + α2) cos τ.
        """
        rb, a2 = self.base_radius, self.half_angle
        h = rb * ((tau + a2) * np.cos(tau) - np.sin(tau))
        y = rb * ((tau + a2) * np.sin(tau) + np.cos(tau))
        dy = rb * (tau + a2) * np.cos(tau)
        return h, y, dy

    @property
    def root_parameter(self) -> float:
        """τ where the beam starts: the base circle (−α2) or the root circle if above it."""
        if self.root_radius <= self.base_radius:
            return -self.half_angle
        return math.sqrt((self.root_radius / self.base_radius) ** 2 - 1.0) - self.half_angle

    @property
    def root_half_angle(self) -> float:
        """θ_f (rad): ``root_angle`` when given, else the beam's own half angle at r_f."""
        if self.root_angle is not None:
            return self.root_angle
        rb, rf = self.base_radius, self.root_radius
        if rf <= rb:
            return math.asin(rb * math.sin(self.half_angle) / rf)
        return self.half_angle - involute(math.acos(rb / rf))

    def contact(self, tan_alpha_c):
        """(α1, h_c, y_c) of contact points with tan α_c = roll distance / R_b (arrays)."""
        tac = np.atleast_1d(np.asarray(tan_alpha_c, dtype=float))
        a1 = tac - self.half_angle
        hc, yc, _ = self.flank(a1)
        return a1, hc, yc

    def beam_nodes(self, a1):
        """Gauss nodes along the centreline from the root circle to each contact (α1 array).

        Returns (h, y, w): half thickness, centreline height and weight dy of
        each node, shape (n_contacts, n_nodes); the straight segment between
        r_f and R_b (Chen & Shao 2011) is included when r_f < R_b.
        """
        x, w = _GAUSS
        t0 = self.root_parameter
        tau = t0 + (a1[:, None] - t0) * 0.5 * (x + 1.0)
        h, y, dy = self.flank(tau)
        wt = 0.5 * (a1 - t0)[:, None] * w * dy
        if self.root_radius < self.base_radius:
            hb = self.base_radius * math.sin(self.half_angle)
            yb = self.base_radius * math.cos(self.half_angle)
            yf = math.sqrt(self.root_radius ** 2 - hb ** 2)
            ys = np.broadcast_to(yf + (yb - yf) * 0.5 * (x + 1.0), (a1.size, x.size))
            ws = np.broadcast_to(0.5 * (yb - yf) * w, (a1.size, x.size))
            h = np.concatenate([np.full_like(ys, hb), h], axis=1)
            y = np.concatenate([ys, y], axis=1)
            wt = np.concatenate([ws, wt], axis=1)
        return h, y, wt

    def foundation_lever(self, a1, hc, yc):
        """(u_f, S_f): load-line/centreline crossing above the root circle, root thickness 2 r_f θ_f."""
        return yc - hc * np.tan(a1) - self.root_radius, 2.0 * self.root_radius * self.root_half_angle


def _moduli(E: float, nu: float, plane_strain: bool):
    G = E / (2.0 * (1.0 + nu))
    return (E / (1.0 - nu ** 2) if plane_strain else E), G


def _beam(tooth: ToothSection, tan_alpha_c, E, nu, plane_strain, weber: bool):
    Ep, G = _moduli(E, nu, plane_strain)
    a1, hc, yc = tooth.contact(tan_alpha_c)
    ca, sa = np.cos(a1), np.sin(a1)
    h, y, w = tooth.beam_nodes(a1)
    lever = ca[:, None] * (yc[:, None] - y) - hc[:, None] * sa[:, None]   # M / F
    if weber:    # centreline displacement at the contact height, on the load line
        kernel = lever * ca[:, None] * (yc[:, None] - y)
    else:        # work-conjugate displacement (potential energy)
        kernel = lever ** 2
    bend = np.sum(w * kernel / (Ep * 2.0 * h ** 3 / 3.0), axis=1)
    inv_area = np.sum(w / (2.0 * h), axis=1)
    return {"bending": bend, "shear": 1.2 * ca ** 2 * inv_area / G,
            "axial": sa ** 2 * inv_area / Ep}, (a1, hc, yc, Ep)


def tooth_compliances(tooth: ToothSection, tan_alpha_c, E: float, nu: float,
                      plane_strain: bool = False) -> dict:
    """Potential-energy bending, shear, axial and Sainsot foundation compliances (m²/N).

    ``tan_alpha_c``: tan of the pressure angle at the contact point (= roll
    distance / R_b), array. ``plane_strain``: use E/(1 − ν²) in the bending,
    axial and foundation terms (wide faces; Cornell, "Compliance and stress
    sensitivity of spur gear teeth", J. Mech. Des. 103 (1981) 447–459); the
    shear modulus G = E/(2(1 + ν)) is the same in both. Returns a dict of
    arrays ``bending``, ``shear``, ``axial``, ``foundation`` (module docstring).
    """
    out, (a1, hc, yc, Ep) = _beam(tooth, tan_alpha_c, E, nu, plane_strain, weber=False)
    out["foundation"] = _sainsot(tooth, a1, hc, yc, Ep)
    return out


def weber_tooth_compliances(tooth: ToothSection, tan_alpha_c, E: float, nu: float,
                            plane_strain: bool = True) -> dict:
    """Weber–Banaschek bending, shear, compression and foundation compliances (m²/N).

    Cornell (1981) eqs. for q_B, q_S, q_N, q_F (module docstring); the same
    arguments and dict keys as :func:`tooth_compliances`.
    """
    out, (a1, hc, yc, _) = _beam(tooth, tan_alpha_c, E, nu, plane_strain, weber=True)
    out["foundation"] = _weber_foundation(tooth, a1, hc, yc, E, nu, plane_strain)
    return out


def _sainsot(tooth: ToothSection, a1, hc, yc, E):
    theta_f = tooth.root_half_angle
    h_f = float(np.clip(tooth.root_radius / tooth.bore_radius, *HF_RANGE))
    L, M, P, Q = sainsot_coefficients(h_f, theta_f)
    uf, sf = tooth.foundation_lever(a1, hc, yc)
    return np.cos(a1) ** 2 / E * (L * (uf / sf) ** 2 + M * (uf / sf) + P * (1 + Q * np.tan(a1) ** 2))


def _weber_foundation(tooth: ToothSection, a1, hc, yc, E, nu, plane_strain):
    L, P, Q = WEBER_FOUNDATION
    uf, sf = tooth.foundation_lever(a1, hc, yc)
    r = uf / sf
    tail = P * (1.0 + Q * np.tan(a1) ** 2 / (1.0 + nu))
    if plane_strain:
        return (1 - nu ** 2) * np.cos(a1) ** 2 / E * (
            L * r ** 2 + 2 * (1 - nu - 2 * nu ** 2) / (1 - nu ** 2) * r + tail)
    return np.cos(a1) ** 2 / E * (L * r ** 2 + 2 * (1 - nu) * r + tail)


def weber_contact_compliance(line_load: float, rho1, rho2, depth1, depth2, E: float,
                             nu: float):
    """Secant contact compliance δ/q per unit length (m²/N) of two steel cylinders (Weber).

    ``line_load`` q (N/m), curvature radii ρ1, ρ2 and depths h1, h2 to the tooth
    centrelines (m, arrays). Per body δ_i = (2q(1 − ν²)/(πE)) [asinh(h_i/b) −
    ν/(1 − ν) h_i/(√(h_i² + b²) + h_i)], the plane-strain integral of McEwen's
    field on the load axis; b = √(8 q R (1 − ν²)/(π E)).
    """
    if not line_load > 0.0:
        raise ValueError(f"weber contact: line_load must be > 0 (N/m), got {line_load!r}")
    R = rho1 * rho2 / (rho1 + rho2)
    b = np.sqrt(8.0 * line_load * R * (1.0 - nu ** 2) / (math.pi * E))
    total = 0.0
    for h in (depth1, depth2):
        total = total + np.arcsinh(h / b) - nu / (1.0 - nu) * h / (np.sqrt(h ** 2 + b ** 2) + h)
    return 2.0 * (1.0 - nu ** 2) / (math.pi * E) * total


def _sections(pair, xi, bore_radius1, bore_radius2):
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    t1 = ToothSection.of_gear(pair, 1, bore_radius1)
    t2 = ToothSection.of_gear(pair, 2, bore_radius2)
    return xi, t1, t2, xi / pair.base_radius1, (pair.line_of_action_length - xi) / pair.base_radius2


def pair_stiffness_per_width(pair: GearPair, xi, E: float, nu: float, bore_radius1: float,
                             bore_radius2: float, plane_strain: bool = False, parts: bool = False):
    """Potential-energy single tooth-pair stiffness per unit face width k_pw(ξ) (N/m²).

    ξ: contact positions from T1 along the line of action (m); the pinion
    contact has tan α_c1 = ξ/R_b1, the gear tan α_c2 = (|T1T2| − ξ)/R_b2.
    1/k_pw = 1/k_h + Σ_{gear 1,2} (1/k_b + 1/k_s + 1/k_a + 1/k_f); ``plane_strain``
    as in :func:`tooth_compliances`. ``parts=True`` also returns the dict of the compliances (m²/N).
    """
    xi, t1, t2, tan1, tan2 = _sections(pair, xi, bore_radius1, bore_radius2)
    c1 = tooth_compliances(t1, tan1, E, nu, plane_strain)
    c2 = tooth_compliances(t2, tan2, E, nu, plane_strain)
    hertz = hertz_compliance(E, nu)
    total = hertz + sum(c1.values()) + sum(c2.values())
    if parts:
        return 1.0 / total, {"hertz": hertz, "pinion": c1, "gear": c2}
    return 1.0 / total


def weber_pair_stiffness_per_width(pair: GearPair, xi, E: float, nu: float, line_load: float,
                                   plane_strain: bool = True, parts: bool = False):
    """Weber–Banaschek single tooth-pair stiffness per unit face width k_pw(ξ) (N/m²).

    1/k_pw = δ_H/q + Σ_{gear 1,2} (q_B + q_S + q_N + q_F) (module docstring),
    the contact term at the reference ``line_load`` q (N/m of face width).
    ``parts=True`` also returns the compliances (m²/N).
    """
    xi, t1, t2, tan1, tan2 = _sections(pair, xi, 1.0, 1.0)
    c1 = weber_tooth_compliances(t1, tan1, E, nu, plane_strain)
    c2 = weber_tooth_compliances(t2, tan2, E, nu, plane_strain)
    (a1, hc1, _), (a2, hc2, _) = t1.contact(tan1), t2.contact(tan2)
    hertz = weber_contact_compliance(line_load, xi, pair.line_of_action_length - xi,
                                     hc1 / np.cos(a1), hc2 / np.cos(a2), E, nu)
    total = hertz + sum(c1.values()) + sum(c2.values())
    if parts:
        return 1.0 / total, {"hertz": hertz, "pinion": c1, "gear": c2}
    return 1.0 / total


def k_len_table(pair: GearPair, model: str, *, CM=0.8, CR=1.0, CB=None, E=None, nu=None,
                bore_radius1=None, bore_radius2=None, plane_strain: bool = True,
                line_load=None, n: int = 1025) -> np.ndarray:
    """k_len on n equidistant points from ξ_A to ξ_E (N/m²), for the kernels' interpolation.

    ``model``: ``"iso"`` (:func:`iso_k_len_table`; ``line_load`` is then ISO's
    F_t/b, ``CB`` None the basic-rack factor), ``"potential_energy"`` or
    ``"weber"`` (k_len = k_pw cos β_b). ``weber`` needs ``line_load`` (N/m of
    face width), the reference load of its logarithmic contact law.
    """
    if model == "iso":
        return iso_k_len_table(pair, n, CM, CR, CB, line_load if line_load and line_load > 0 else None)
    xi = np.linspace(pair.xi_A, pair.xi_E, n)
    if model == "potential_energy":
        k = pair_stiffness_per_width(pair, xi, E, nu, bore_radius1, bore_radius2, plane_strain)
    elif model == "weber":
        if line_load is None:
            raise ValueError("stiffness_model 'weber' needs line_load (N/m): the reference "
                             "load per unit face width of the contact law")
        k = weber_pair_stiffness_per_width(pair, xi, E, nu, line_load, plane_strain)
    else:
        raise ValueError(f"stiffness_model {model!r}: allowed {', '.join(map(repr, MODELS))}")
    return k * math.cos(pair.base_helix_angle)
