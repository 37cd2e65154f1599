"""Initial separations δe of the gear mesh: tooth modifications and errors (docs/architecture.md §4).

Every function returns a separation along the tooth normal n, in m, **positive
= material removed / gap** (the teeth must approach by δe before touching),
so that the normal approach of a point is Δ = Vᵀq − δe (paper eq. P1).

Coordinates (docs/architecture.md §2): ξ along the line of action from T1 (m), the active
path ξ_A ≤ ξ ≤ ξ_E (ξ_A: gear tip, ξ_E: pinion tip); η across the face from
the (half-)mesh centre plane (m).

* profile (tip relief) — Velex & Maatar, "A mathematical model for analyzing
  the influence of shape deviations and mounting errors on gear dynamic
  behaviour", J. Sound Vib. 191 (1996) 629–660, §2 (δe as discrete normal
  separations); the linear/parabolic relief of ISO 21771 / Niemann–Winter Bd. II;
* lead: crowning C_c (2η/b)², helix slope deviation f_Hβ η/b (ISO 1328-1
  definition of f_Hβ over the face width);
* pitch errors: one flank position deviation per tooth of each gear,
  δe = e1[i1] + e2[i2] for the tooth pair (i1, i2) in contact on a line;
* mounting errors: the separation caused by a rigid-body displacement X_R is
  δe_R = −Vᵀ X_R (the paper's "misalignments treated as mounting errors"); it
  is applied as an offset of the displacement (Δ = Vᵀ(q + X_R) − δe) by
  :meth:`tgear.elements.mesh.GearMesh.evaluate`, not here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["tip_relief", "lead_modification", "pitch_error_arrays", "SHAPE_EXPONENT"]

SHAPE_EXPONENT = {"linear": 1.0, "parabolic": 2.0}
"""Exponent e of the relief law C (u/L)^e for each ``tip_relief_shape``."""


def tip_relief(xi, xi_A: float, xi_E: float, amount_pinion: float, length_pinion: float,
               amount_gear: float, length_gear: float, exponent: float = 1.0) -> np.ndarray:
    """Tip-relief separation at positions ξ on the line of action (m).

    Pinion tip relief (near ξ_E): C1 ((ξ − ξ_E + L1)/L1)^e for ξ > ξ_E − L1;
    gear tip relief (near ξ_A): C2 ((ξ_A + L2 − ξ)/L2)^e for ξ < ξ_A + L2;
    e = 1 linear, 2 parabolic. A zero length or amount means no relief.
    """
    xi = np.asarray(xi, dtype=float)
    out = np.zeros_like(xi)
    if amount_pinion > 0.0 and length_pinion > 0.0:
        u = (xi - (xi_E - length_pinion)) / length_pinion
        out += np.where(u > 0.0, amount_pinion * np.abs(u) ** exponent, 0.0)
    if amount_gear > 0.0 and length_gear > 0.0:
        u = (xi_A + length_gear - xi) / length_gear
        out += np.where(u > 0.0, amount_gear * np.abs(u) ** exponent, 0.0)
    return out


def lead_modification(eta, width: float, crowning: float, slope: float) -> np.ndarray:
    """Lead separation C_c (2η/b)² + f_Hβ η/b at η across a face of width b (m)."""
    eta = np.asarray(eta, dtype=float)
    return crowning * (2.0 * eta / width) ** 2 + slope * eta / width


def pitch_error_arrays(z1: int, z2: int, pinion=(), gear=(), sigma: float = 0.0,
                       seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Per-tooth flank position deviations e1 (Z1,), e2 (Z2,) in m.

    ``pinion``/``gear``: given deviations (empty: zeros; otherwise exactly Z
    values). ``sigma`` > 0 adds independent normal deviations N(0, σ²) drawn
    with ``numpy.random.default_rng(seed)`` (pinion teeth first, then gear).
    """
    e1 = _given(pinion, z1, "pitch_error_pinion_um")
    e2 = _given(gear, z2, "pitch_error_gear_um")
    if sigma > 0.0:
        rng = np.random.default_rng(seed)
        e1 = e1 + rng.normal(0.0, sigma, z1)
        e2 = e2 + rng.normal(0.0, sigma, z2)
    return e1, e2


def _given(values, z: int, name: str) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return np.zeros(z)
    if values.size != z:
        from tgear.config import ConfigError
        raise ConfigError(f"mesh.{name}: {values.size} values given, the gear has {z} teeth "
                          f"(give exactly {z}, or none)")
    return values.copy()
