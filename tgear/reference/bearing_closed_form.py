"""Closed forms of the short (Ocvirk) journal bearing, half-Sommerfeld (Gümbel) film.

A third, independent path next to the Taichi kernel (``tgear.kernels.bearing``) and
its NumPy twin (``tgear.reference.bearing``): nothing here integrates numerically.
Used only by the tests and the docs, never by the solver.

Frame and signs (docs/architecture.md §5): journal centre (x, y) relative to the bearing centre,
θ measured from +x, Ω > 0 turning from +x towards +y, film h = C − x cos θ − y sin θ.
Forces are the film force ON THE JOURNAL, in N.

Sources
-------
* Ocvirk, F. W. (1952), "Short-bearing approximation for full journal bearings",
  NACA TN 2808: load, attitude angle of the short bearing.
* Friswell, M. I., Penny, J. E. T., Garvey, S. D., Lees, A. W. (2010), *Dynamics of
  Rotating Machines*, Cambridge University Press, §5.5 (fluid bearings): the
  modified Sommerfeld number S_s = D Ω μ L³ / (8 f₀ C²), its relation to ε (the
  quartic in ε², written here by :func:`eccentricity_from_sommerfeld`) and the eight
  dimensionless short-bearing stiffness and damping coefficients a_ij, b_ij
  (:func:`friswell_coefficients`); their Example 5.5.1 gives the numbers the tests
  reproduce. In their frame the static load f₀ acts along −v ("down"), the journal
  turns from u to v; K = (f₀/C) a, C = f₀/(C Ω) b.
* Adiletta, G., Guido, A. R., Rossi, C. (1996), "Chaotic motions of a rigid rotor in
  short journal bearings", Nonlinear Dynamics 10, 251–269, eq. (4)–(5): the
  Cartesian π-film force (:func:`adiletta_force_dimensionless`), dimensionless with
  X = x/C, X' = dX/d(Ωt) and F = (μ Ω R L³ / (4 C²)) f.

Equation numbers inside the books are not quoted: the formulas are written out in
full in each docstring so that they can be checked against any edition.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ocvirk_load_factor", "ocvirk_force_components", "attitude_angle",
    "sommerfeld_from_eccentricity", "eccentricity_from_sommerfeld",
    "friswell_coefficients", "coefficients_in_frame", "adiletta_alpha_published",
    "adiletta_alpha", "adiletta_force_dimensionless", "closed_form_force",
]


def ocvirk_load_factor(eps):
    """Dimensionless steady load W / (μ Ω R L³ / C²) of the short bearing (Ocvirk 1952).

    W = (μ Ω R L³ / (4 C²)) · ε √(16 ε² + π² (1 − ε²)) / (1 − ε²)².
    """
    eps = np.asarray(eps, dtype=float)
    return eps * np.sqrt(16 * eps**2 + np.pi**2 * (1 - eps**2)) / (4 * (1 - eps**2) ** 2)


def ocvirk_force_components(eps):
    """Radial and tangential film force / (μ Ω R L³ / C²) (Ocvirk 1952).

    F_r = ε² / (1 − ε²)² (towards the bearing centre, along the line of centres),
    F_t = π ε / (4 (1 − ε²)^{3/2}) (perpendicular, in the direction of rotation).
    """
    eps = np.asarray(eps, dtype=float)
    return eps**2 / (1 - eps**2) ** 2, np.pi * eps / (4 * (1 - eps**2) ** 1.5)


def attitude_angle(eps):
    """Attitude angle φ of the short bearing: tan φ = π √(1 − ε²) / (4 ε) (Ocvirk 1952)."""
    eps = np.asarray(eps, dtype=float)
    return np.arctan2(np.pi * np.sqrt(1 - eps**2), 4 * eps)


def sommerfeld_from_eccentricity(eps):
    """Modified Sommerfeld number S_s = D Ω μ L³/(8 W C²) = (1−ε²)²/(ε √(16ε² + π²(1−ε²)))."""
    eps = np.asarray(eps, dtype=float)
    return (1 - eps**2) ** 2 / (eps * np.sqrt(16 * eps**2 + np.pi**2 * (1 - eps**2)))


def eccentricity_from_sommerfeld(s_s):
    """ε from S_s: the real root in (0, 1) of Friswell et al. (2010) §5.5's quartic in ε².

    ε⁸ − 4ε⁶ + (6 − S_s²(16 − π²)) ε⁴ − (4 + π² S_s²) ε² + 1 = 0
    (it is the squared Ocvirk load relation). The root is found with
    ``numpy.roots`` and polished by Newton steps on the same polynomial.
    """
    s2 = float(s_s) ** 2
    coeffs = [1.0, -4.0, 6.0 - s2 * (16 - np.pi**2), -(4 + np.pi**2 * s2), 1.0]
    roots = np.roots(coeffs)
    real = roots[(np.abs(roots.imag) < 1e-8) & (roots.real > 0) & (roots.real < 1)].real
    if real.size != 1:
        raise ValueError(f"no unique root in (0, 1) for S_s = {s_s}: {roots}")
    u = real[0]
    poly, dpoly = np.poly1d(coeffs), np.poly1d(coeffs).deriv()
    for _ in range(3):
        u -= poly(u) / dpoly(u)
    return float(np.sqrt(u))


def friswell_coefficients(eps):
    """The eight dimensionless short-bearing coefficients of Friswell et al. (2010) §5.5.

    With h₀ = 1 / (π²(1 − ε²) + 16 ε²)^{3/2}:

    a_uu = 4 h₀ (π²(2 − ε²) + 16 ε²)
    a_uv = h₀ π (π²(1 − ε²)² − 16 ε⁴) / (ε √(1 − ε²))
    a_vu = −h₀ π (π²(1 − ε²)(1 + 2ε²) + 32 ε²(1 + ε²)) / (ε √(1 − ε²))
    a_vv = 4 h₀ (π²(1 + 2ε²) + 32 ε²(1 + ε²)/(1 − ε²))
    b_uu = 2π h₀ √(1 − ε²) (π²(1 + 2ε²) − 16 ε²) / ε
    b_uv = b_vu = −8 h₀ (π²(1 + 2ε²) − 16 ε²)
    b_vv = 2π h₀ (π²(1 − ε²)² + 48 ε²) / (ε √(1 − ε²))

    Returns (a, b), each (..., 2, 2), in their (u, v) frame: load f₀ along −v,
    rotation from u to v. K = (f₀/C) a and C_b = (f₀/(C Ω)) b.
    """
    e = np.asarray(eps, dtype=float)
    pi2, e2, s = np.pi**2, e**2, np.sqrt(1 - e**2)
    h0 = 1.0 / (pi2 * (1 - e2) + 16 * e2) ** 1.5
    a = np.empty(e.shape + (2, 2))
    b = np.empty(e.shape + (2, 2))
    a[..., 0, 0] = 4 * h0 * (pi2 * (2 - e2) + 16 * e2)
    a[..., 0, 1] = h0 * np.pi * (pi2 * (1 - e2) ** 2 - 16 * e2**2) / (e * s)
    a[..., 1, 0] = -h0 * np.pi * (pi2 * (1 - e2) * (1 + 2 * e2) + 32 * e2 * (1 + e2)) / (e * s)
    a[..., 1, 1] = 4 * h0 * (pi2 * (1 + 2 * e2) + 32 * e2 * (1 + e2) / (1 - e2))
    b[..., 0, 0] = 2 * np.pi * h0 * s * (pi2 * (1 + 2 * e2) - 16 * e2) / e
    b[..., 0, 1] = b[..., 1, 0] = -8 * h0 * (pi2 * (1 + 2 * e2) - 16 * e2)
    b[..., 1, 1] = 2 * np.pi * h0 * (pi2 * (1 - e2) ** 2 + 48 * e2) / (e * s)
    return a, b


def coefficients_in_frame(coef, load_angle, omega_sign):
    """Rotate Friswell's (u, v) coefficients into the (x, y) frame of tgear.

    Friswell's −v is the load direction ŵ = (cos λ, sin λ) (λ = ``load_angle``), so
    v̂ = −ŵ and û = (−sin λ, cos λ) (right-handed, û × v̂ = ẑ). For Ω < 0 the whole
    problem is the mirror image across the load line: u → −u, which flips the sign of
    the off-diagonal terms (P = diag(−1, 1)). Returns Q P coef P Qᵀ, Q = [û v̂].
    """
    lam = float(load_angle)
    q = np.array([[-np.sin(lam), -np.cos(lam)], [np.cos(lam), -np.sin(lam)]])
    p = np.diag([-1.0, 1.0]) if omega_sign < 0 else np.eye(2)
    return q @ p @ np.asarray(coef) @ p @ q.T


def adiletta_alpha_published(X, Y, Xp, Yp):
    """The film-start angle α exactly as published by Adiletta et al. (1996).

    α = atan(t) − (π/2) sign(t) − (π/2) sign(Y + 2X'),  t = (Y + 2X')/(X − 2Y').

    Trap: with sign(0) = 0 this gives α = 0 when Y + 2X' = 0 and X − 2Y' > 0 (a
    journal at rest on the +x axis, for one), where the film is θ ∈ (π, 2π) and the
    limit from either side is α = ±π. Kept only to show the trap in the tests.
    """
    num, den = Y + 2 * Xp, X - 2 * Yp
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    return np.arctan(t) - np.pi / 2 * np.sign(t) - np.pi / 2 * np.sign(num)


def adiletta_alpha(X, Y, Xp, Yp):
    """Robust film-start angle: α = atan2(−(Y + 2X'), −(X − 2Y')) (equal mod 2π).

    It equals :func:`adiletta_alpha_published` (mod 2π) wherever that one is
    continuous, and gives the continuous value ±π in its sign(0) trap.
    """
    return np.arctan2(-(Y + 2 * Xp), -(X - 2 * Yp))


def _adiletta_bracket(X, Y, alpha):
    """The vector in braces of Adiletta et al. (1996) eq. (4): depends on X, Y, α only."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    d = 1 - X**2 - Y**2
    rd = np.sqrt(d)
    g = 2 / rd * (np.pi / 2 + np.arctan((Y * ca - X * sa) / rd))
    v = (2 + (Y * ca - X * sa) * g) / d
    u = X * ca + Y * sa
    s = u / (1 - u**2)
    return np.stack([3 * X * v - sa * g - 2 * ca * s, 3 * Y * v + ca * g - 2 * sa * s],
                    axis=-1) / d[..., None]


def adiletta_force_dimensionless(X, Y, Xp, Yp, alpha=None):
    """Adiletta et al. (1996) π-film short-bearing force, dimensionless.

    f = −√((X − 2Y')² + (Y + 2X')²) / (1 − X² − Y²) ·
        (3X V − sin α G − 2 cos α S,  3Y V + cos α G − 2 sin α S)
    G = 2/√(1 − X² − Y²) · (π/2 + atan((Y cos α − X sin α)/√(1 − X² − Y²)))
    V = (2 + (Y cos α − X sin α) G) / (1 − X² − Y²)
    S = (X cos α + Y sin α) / (1 − (X cos α + Y sin α)²)

    X = x/C, X' = dX/dτ with τ = Ω t (Ω > 0). Dimensional force on the journal:
    F = (μ Ω R L³ / (4 C²)) f (checked against Ocvirk's F_r, F_t in the tests).
    ``alpha`` defaults to :func:`adiletta_alpha`; pass
    :func:`adiletta_alpha_published` to see the sign(0) trap.
    """
    X, Y, Xp, Yp = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (X, Y, Xp, Yp)))
    if alpha is None:
        alpha = adiletta_alpha(X, Y, Xp, Yp)
    mag = np.sqrt((X - 2 * Yp) ** 2 + (Y + 2 * Xp) ** 2)
    return -mag[..., None] * _adiletta_bracket(X, Y, np.asarray(alpha, dtype=float))


def closed_form_force(radius, length, clearance, viscosity, x, y, vx, vy, omega):
    """Film force on the journal (N, [..., 2]) from Adiletta's closed form, any Ω.

    Adiletta's expression depends on the velocities only through the vector
    (X − 2Y', Y + 2X') = (A, −B)/(Ω C), with A = Ωx − 2ẏ, B = −Ωy − 2ẋ: its
    length times Ω C is √(A² + B²) and, for Ω > 0, its direction gives
    α = atan2(B, −A). Written with A and B the formula needs no division by Ω, so
    it holds for Ω < 0 and for pure squeeze (Ω = 0) as well:

    F = −(μ R L³ / (4 C³)) √(A² + B²) · {bracket of eq. (4)}(X, Y, α).
    """
    x, y, vx, vy, omega = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (x, y, vx, vy, omega)))
    A = omega * x - 2 * vy
    B = -omega * y - 2 * vx
    alpha = np.arctan2(B, -A)
    scale = viscosity * radius * length**3 / (4 * clearance**3)
    mag = np.hypot(A, B)
    return -scale * mag[..., None] * _adiletta_bracket(x / clearance, y / clearance, alpha)
