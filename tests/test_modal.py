"""Modal analysis: assembly checks, closed forms, modal damping, critical speeds,
and the classic oil-film stability threshold of a rigid rotor on short bearings.
"""

import numpy as np
import pytest

import tgear
from tgear.elements.bearing import ShortBearing
from tgear.analysis.linearise import linear_system
from tgear.analysis.modal import (complex_modes, modal, modal_damping_matrix, tooth_critical_speeds,
                         undamped_modes)
from tgear.model.assembly import SHAFTS, build_model
from tgear.reference.bearing_closed_form import friswell_coefficients

SPEED = 5013.38


@pytest.fixture(scope="module")
def spur():
    return build_model(tgear.load_config("paper_spur"))


def test_uncoupled_frequencies_are_the_union_of_the_shafts(spur):
    """No mesh, isotropic 1e8 N/m bearings, no couplings: the coupled system's
    frequencies are the two shafts' frequencies together (1e-9)."""
    import scipy.sparse as sp
    k = 1e8
    K = sp.block_diag([spur.shafts[s].K(springs=False) for s in SHAFTS]).toarray()
    for d in spur.bearing_dofs.ravel():
        K[d, d] += k
    f, _ = undamped_modes(spur.M, K)
    union = np.sort(np.concatenate([spur.shaft_frequencies(s, k) for s in SHAFTS]))
    union[union < 1e-2] = 0.0
    assert f == pytest.approx(union, rel=1e-9, abs=1e-6)


def test_rigid_rotor_on_springs_closed_form():
    """Rigid pinion shaft (E × 1e4) on isotropic springs k at ±160 mm from its
    centre of mass: bounce √(2k/m) and rocking √(2k h²/I_d) (1e-4)."""
    m = build_model(tgear.load_config("paper_spur", overrides={"material.youngs_modulus_MPa": 2.1e9}))
    k = 1e7
    f = m.shaft_frequencies("pinion_shaft", bearing_stiffness=k)
    f = f[f > 1.0]  # axial and torsional rigid modes sit at round-off
    sh = m.shafts["pinion_shaft"]
    M = sh.M().toarray()
    mass = M[0::6, 0::6].sum()
    # diametral inertia about the centre (z = 0.32): translational mass · z² + rotary
    z = sh.z - 0.32
    Ux = np.zeros(sh.n_dof); Ux[0::6] = z; Ux[4::6] = 1.0   # rigid rotation θ_y about the centre
    Id = Ux @ M @ Ux
    bounce = np.sqrt(2 * k / mass) / (2 * np.pi)
    rock = np.sqrt(2 * k * 0.16 ** 2 / Id) / (2 * np.pi)
    # each once per plane (x-z and y-z)
    assert f[:4] == pytest.approx(np.sort([bounce, bounce, rock, rock]), rel=1e-4)


def test_modal_damping_reprojects_to_zeta():
    rng = np.random.default_rng(1)
    n = 8
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n)
    B = rng.normal(size=(n, n - 2))
    K = B @ B.T * 1e4                      # two rigid modes
    C = modal_damping_matrix(M, K, 0.03)
    f, phi = undamped_modes(M, K)
    w = 2 * np.pi * f
    proj = phi.T @ C @ phi
    assert np.allclose(np.diag(proj), np.where(f > 0, 0.06 * w, 0.0), rtol=1e-8, atol=1e-8)
    assert np.abs(proj - np.diag(np.diag(proj))).max() < 1e-8 * np.abs(proj).max()
    # and the complex modes of (M, C, K) carry ζ = 0.03 (light damping: exact for modal C)
    fd, zd, lam, _ = complex_modes(M, C, K)
    flex = fd > 1e-6
    assert zd[flex] == pytest.approx(0.03, rel=1e-8)


def test_tooth_critical_speeds_formula():
    rows = tooth_critical_speeds([0.0, 1000.0, 2600.0], [0.0, 0.05, 0.6], z1=26, threshold=0.1)
    assert [r[2] for r in rows] == [1, 2, 3]
    assert rows[0][0] == pytest.approx(60 * 2600 / 26)
    assert rows[1][0] == pytest.approx(60 * 2600 / 52)


def test_paper_model_modes(spur):
    """Structure of the paper model's modal result: one rigid mode (the free drive
    line's rotation), energy shares in [0, 1], critical speeds sorted by share;
    the tooth mode itself is checked against its closed form below."""
    res = modal(spur, SPEED)
    f = res.frequencies_hz
    assert np.sum(f == 0.0) == 1          # the free torsional rigid mode
    assert np.all(res.mesh_energy_share >= -1e-9) and np.all(res.mesh_energy_share <= 1 + 1e-9)
    assert len(res.critical_speeds_rpm) and np.all(np.diff([r[4] for r in res.critical_speeds]) <= 0)
    # mesh stiffness removed: no mesh energy anywhere
    lin = linear_system(spur, SPEED, mesh_scale=0.0, static=res_static(spur))
    assert np.abs(lin.K_mesh).max() == 0.0


_cache = {}


def res_static(model):
    from tgear.analysis.static import solve_static
    if "s" not in _cache:
        _cache["s"] = solve_static(model, SPEED, n_positions=4)
    return _cache["s"]


def lund_threshold(k, c, m):
    """Classic threshold of a rigid rotor (mass m per bearing) with bearing
    coefficients k (2×2), c (2×2): whirl ratio and onset speed (Lund 1966; e.g.
    Friswell et al. 2010 §5.5, San Andrés, lecture notes on fluid film bearings):
    K_eq = (k_xx c_yy + k_yy c_xx − k_xy c_yx − k_yx c_xy) / (c_xx + c_yy),
    ω_s² = [(K_eq − k_xx)(K_eq − k_yy) − k_xy k_yx] / (c_xx c_yy − c_xy c_yx),
    and the rotor loses stability when m ω_s² = K_eq."""
    keq = (k[0, 0] * c[1, 1] + k[1, 1] * c[0, 0] - k[0, 1] * c[1, 0] - k[1, 0] * c[0, 1]) / (c[0, 0] + c[1, 1])
    ws2 = ((keq - k[0, 0]) * (keq - k[1, 1]) - k[0, 1] * k[1, 0]) / (c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0])
    return keq, ws2


def test_rigid_rotor_short_bearing_stability_threshold():
    """Rigid rotor on two short bearings: the speed at which tgear's complex modes
    (coefficients from the kernel's equilibrium) cross to instability equals the
    closed-form Lund threshold computed with Friswell's closed-form coefficients
    (1 %). Above ε ≈ 0.76 the short-bearing rotor is stable at any speed."""
    b = ShortBearing(0.07, 0.035, 75e-6, 0.01, "B")
    W = 1500.0  # load per bearing (N)
    m = W / 9.81

    def unstable(omega):
        eq = b.equilibrium(np.array([0.0, -W]), omega)
        M, C, K = m * np.eye(2), eq.C, eq.K
        _, _, lam, _ = complex_modes(M, C, K)
        return np.any(lam.real > 0)

    def closed_form_margin(omega):
        eq = b.equilibrium(np.array([0.0, -W]), omega)
        a, bb = friswell_coefficients(eq.eccentricity_ratio)
        kk = W / b.clearance * np.asarray(a)
        cc = W / (b.clearance * omega) * np.asarray(bb)
        keq, ws2 = lund_threshold(kk, cc, m)
        return m * ws2 - keq  # > 0: unstable

    speeds = np.linspace(50, 3000, 60)
    flags = [unstable(w) for w in speeds]
    assert not flags[0] and flags[-1]
    i = int(np.argmax(flags))
    lo, hi = speeds[i - 1], speeds[i]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    ours = 0.5 * (lo + hi)
    lo, hi = speeds[i - 1] * 0.5, speeds[i] * 1.5
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if closed_form_margin(mid) > 0 else (mid, hi)
    assert ours == pytest.approx(0.5 * (lo + hi), rel=1e-2)


def test_negative_damping_ratio_is_refused():
    """ζ < 0 (or not finite) names the value: no NaN damping matrix."""
    import pytest
    from tgear.analysis.modal import modal_damping_matrix
    M, K = np.eye(3), np.diag([1.0, 4.0, 9.0])
    for bad in (-0.01, float("nan")):
        with pytest.raises(ValueError, match="zeta"):
            modal_damping_matrix(M, K, bad)
    C = modal_damping_matrix(M, K, 0.05)
    np.testing.assert_allclose(np.diag(C), 2 * 0.05 * np.array([1.0, 2.0, 3.0]), rtol=1e-12)


@pytest.mark.parametrize("name", ["paper_spur", "paper_helical"])
def test_tooth_mesh_mode_two_inertia_closed_form(name):
    """Stiff supports: shafts 1e4 × stiffer (E), journals and thrust held by 1e15 N/m, the ISO
    law (whose stiffness does not depend on E). The mode with the largest mesh
    energy is the two-inertia torsional mode ω² = k̄ cos²β_b (r_b1²/J1 + r_b2²/J2),
    J the rotors' polar inertias from the model's own mass matrix, k̄ the exact mean
    mesh stiffness along the normal (ISO: c_γα b): within 0.5 %."""
    import dataclasses
    cfg = tgear.load_config(name, overrides={"material.youngs_modulus_MPa": 2.1e9,
                                             "mesh.stiffness_model": "iso",
                                             "couplings.thrust_stiffness_N_m": 1e15})
    model = build_model(cfg)
    lin = linear_system(model, SPEED)
    Kb = lin.K_bearing.copy()
    for d in model.bearing_dofs.ravel():
        Kb[d, d] += 1e15
    held = dataclasses.replace(lin, K_bearing=Kb)
    f, phi = undamped_modes(held.M, held.K_conservative)
    from tgear.analysis.modal import mesh_energy_share
    share = mesh_energy_share(phi, held.K_mesh, held.K_conservative)
    share[f == 0.0] = 0.0
    pair = model.gear_pair
    J = []
    for sh in SHAFTS:
        r = np.zeros(model.n_dof)
        o, n = model.offsets[sh], model.shafts[sh].n_nodes
        r[o + 5: o + 6 * n: 6] = 1.0
        J.append(r @ (model.M @ r))
    k_bar = model.mesh.mean_stiffness()
    assert k_bar == pytest.approx(pair.iso_stiffness().cgamma_alpha * pair.face_width, rel=1e-9)
    cb = np.cos(pair.base_helix_angle)
    w2 = k_bar * cb ** 2 * (pair.base_radius1 ** 2 / J[0] + pair.base_radius2 ** 2 / J[1])
    assert f[np.argmax(share)] == pytest.approx(np.sqrt(w2) / (2 * np.pi), rel=5e-3)


def _short_bearing_onset(b, eps_target, omega=500.0):
    """Lund's threshold quantities (K_eq, ω_s²) of a rigid rotor on the short bearing
    ``b`` (its coefficients from the kernel's equilibrium) at eccentricity ratio
    ε = ``eps_target``: the load is found by bisection on ε(W)."""
    lo, hi = 1e-3, 1e7
    for _ in range(200):
        W = np.sqrt(lo * hi)
        eq = b.equilibrium(np.array([0.0, -W]), omega)
        lo, hi = (W, hi) if eq.eccentricity_ratio < eps_target else (lo, W)
    eq = b.equilibrium(np.array([0.0, -np.sqrt(lo * hi)]), omega)
    return lund_threshold(eq.K, eq.C, 1.0), eq


def test_short_bearing_rigid_rotor_published_threshold():
    """The rigid rotor on short (Ocvirk) bearings is stable at every speed above
    ε = 0.756, and its whirl ratio tends to 1/2 as ε → 0 (Lund, "The stability of
    an elastic rotor in journal bearings with flexible, damped supports", J. Appl.
    Mech. 32 (1965); Childs, *Turbomachinery Rotordynamics*, 1993, §3: the
    short-bearing onset curve ends at ε ≈ 0.756). With the film coefficients of
    tgear's kernel, ω_s² (the whirl frequency squared at onset) changes sign at
    ε = 0.756 ± 0.003, and ω_s/Ω at ε = 0.01 is 0.5 within 1 %."""
    b = ShortBearing(0.07, 0.035, 75e-6, 0.01, "B")

    def ws2(eps):
        (_, w2), _ = _short_bearing_onset(b, eps)
        return w2
    assert ws2(0.70) > 0 and ws2(0.80) < 0
    lo, hi = 0.70, 0.80
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ws2(mid) > 0 else (lo, mid)
    assert 0.5 * (lo + hi) == pytest.approx(0.756, abs=3e-3)
    (_, w2), eq = _short_bearing_onset(b, 0.01, omega=500.0)
    assert np.sqrt(w2) / 500.0 == pytest.approx(0.5, rel=1e-2)
