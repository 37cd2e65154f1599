"""Timoshenko shaft elements against closed-form beam results.

Tolerances: Euler-Bernoulli closed forms to 0.1 % (slender beam, 40 elements);
Timoshenko frequency equation of a thick simply supported beam to 0.05 %;
axial/torsional rods to 0.1 %; the element stiffness against the published
closed form (Friswell et al. eq. 5.55) to 1e-12 relative.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from tgear.elements.shaft import (Material, Section, Shaft, TimoshenkoElement,
                         cowper_shear_coefficient, mesh_nodes)

STEEL = Material(210e9, 0.3, 7800.0)


def uniform_shaft(length, section, n_el, shear=True, material=STEEL):
    z = np.linspace(0.0, length, n_el + 1)
    els = tuple(TimoshenkoElement(length / n_el, section, material, shear=shear)
                for _ in range(n_el))
    return Shaft("test", z, els)


def planar(shaft, plane="xz"):
    """(K, M) of one bending plane: DOFs (u_x, θ_y) or (u_y, θ_x) of every node."""
    K, M = shaft.K().toarray(), shaft.M().toarray()
    local = (0, 4) if plane == "xz" else (1, 3)
    idx = np.array([6 * n + d for n in range(shaft.n_nodes) for d in local])
    return K[np.ix_(idx, idx)], M[np.ix_(idx, idx)]


def freqs(K, M, fixed=()):
    keep = np.setdiff1d(np.arange(K.shape[0]), fixed)
    w2 = sla.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None))


def test_cowper_solid_and_thin_wall_limits():
    assert cowper_shear_coefficient(0.3, 0.0, 1.0) == pytest.approx(6 * 1.3 / (7 + 1.8), rel=1e-14)
    # thin-walled tube limit m -> 1: 2(1+ν)/(4+3ν) (Cowper 1966, Table 1)
    assert cowper_shear_coefficient(0.3, 0.9999999, 1.0) == pytest.approx(2.6 / 4.9, rel=1e-6)


def test_element_stiffness_matches_closed_form():
    sec = Section(0.07, 0.03)
    el = TimoshenkoElement(0.05, sec, STEEL)
    L, phi = el.length, el.phi
    EI = STEEL.youngs_modulus * sec.second_moment
    K4 = EI / ((1 + phi) * L ** 3) * np.array([
        [12, 6 * L, -12, 6 * L],
        [6 * L, (4 + phi) * L ** 2, -6 * L, (2 - phi) * L ** 2],
        [-12, -6 * L, 12, -6 * L],
        [6 * L, (2 - phi) * L ** 2, -6 * L, (4 + phi) * L ** 2]])
    Ke = el.K()
    S = np.diag([1, -1, 1, -1])
    assert np.abs(Ke[np.ix_([0, 4, 6, 10], [0, 4, 6, 10])] - K4).max() < 1e-12 * np.abs(K4).max()
    assert np.abs(Ke[np.ix_([1, 3, 7, 9], [1, 3, 7, 9])] - S @ K4 @ S).max() < 1e-12 * np.abs(K4).max()
    assert Ke[2, 2] == pytest.approx(STEEL.youngs_modulus * sec.area / L, rel=1e-12)
    assert Ke[5, 5] == pytest.approx(STEEL.shear_modulus * sec.polar_moment / L, rel=1e-12)


@pytest.mark.parametrize("shear", [True, False])
def test_element_matrices_structure(shear):
    el = TimoshenkoElement(0.04, Section(0.09, 0.03), STEEL, shear=shear)
    K, M, G = el.K(), el.M(), el.G()
    assert np.allclose(K, K.T, atol=1e-9 * abs(K).max())
    assert np.allclose(M, M.T, atol=1e-14)
    assert np.allclose(G, -G.T, atol=1e-14)
    ek = np.linalg.eigvalsh(K)
    assert np.sum(ek < 1e-9 * ek.max()) == 6  # six rigid-body modes, PSD
    assert ek.min() > -1e-9 * ek.max()
    assert np.linalg.eigvalsh(M).min() > 0
    # total translational mass
    sec = el.section
    assert M[0, 0] + M[0, 6] == pytest.approx(STEEL.density * sec.area * el.length / 2, rel=1e-12)


def test_rigid_body_modes_of_free_shaft():
    sh = uniform_shaft(0.64, Section(0.07, 0.03), 16)
    K = sh.K().toarray()
    z = sh.z
    n = sh.n_nodes
    modes = []
    for d in range(3):  # translations
        v = np.zeros(6 * n)
        v[d::6] = 1.0
        modes.append(v)
    v = np.zeros(6 * n); v[1::6] = -z; v[3::6] = 1.0; modes.append(v)  # rotation about x
    v = np.zeros(6 * n); v[0::6] = z; v[4::6] = 1.0; modes.append(v)   # rotation about y
    v = np.zeros(6 * n); v[5::6] = 1.0; modes.append(v)                # rotation about z
    for v in modes:
        assert np.abs(K @ v).max() < 1e-6 * np.abs(K).max() * np.abs(v).max()
    w = freqs(K, sh.M().toarray())
    assert np.sum(w < 1.0) == 6 and w[6] > 100  # ω (rad/s); rigid modes at round-off


EB_BETA_L = {
    "free-free": [4.730040745, 7.853204624, 10.995607838],
    "cantilever": [1.875104069, 4.694091133, 7.854757438],
}


@pytest.mark.parametrize("plane", ["xz", "yz"])
@pytest.mark.parametrize("bc", ["simply-supported", "free-free", "cantilever"])
def test_euler_bernoulli_frequencies(bc, plane):
    L, sec = 2.0, Section(0.02)
    sh = uniform_shaft(L, sec, 40, shear=False)
    K, M = planar(sh, plane)
    n = sh.n_nodes
    fixed = {"simply-supported": [0, 2 * (n - 1)], "free-free": [],
             "cantilever": [0, 1]}[bc]
    w = freqs(K, M, fixed)
    w = w[w > 1.0][:3]
    c = np.sqrt(STEEL.youngs_modulus * sec.second_moment / (STEEL.density * sec.area))
    if bc == "simply-supported":
        exact = np.array([(k * np.pi / L) ** 2 * c for k in (1, 2, 3)])
    else:
        exact = (np.array(EB_BETA_L[bc]) / L) ** 2 * c
    assert np.abs(w / exact - 1).max() < 1e-3


def timoshenko_ss_frequency(k, L, sec, mat):
    """Lowest root of the Timoshenko frequency equation of a simply supported beam
    (w = W sin(kπz/L), ψ = Ψ cos(kπz/L)):
    (ρAω² − κGA q²)(ρIω² − EIq² − κGA) + (κGA q)² = 0, q = kπ/L
    (Timoshenko 1921; Han, Benaroya, Wei, J. Sound Vib. 225 (1999) eq. 60)."""
    q = k * np.pi / L
    E, G, rho = mat.youngs_modulus, mat.shear_modulus, mat.density
    A, I = sec.area, sec.second_moment
    kga = cowper_shear_coefficient(mat.poisson_ratio, sec.inner_diameter, sec.outer_diameter) * G * A
    a = rho * A * rho * I
    b = -(rho * A * (E * I * q ** 2 + kga) + kga * q ** 2 * rho * I)
    c = kga * q ** 2 * (E * I * q ** 2 + kga) - (kga * q) ** 2
    w2 = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    return np.sqrt(w2)


def test_timoshenko_thick_beam_against_frequency_equation():
    L, sec = 0.5, Section(0.1, 0.04)   # L/d = 5: shear and rotary inertia matter
    sh = uniform_shaft(L, sec, 80)
    K, M = planar(sh, "xz")
    n = sh.n_nodes
    w = freqs(K, M, [0, 2 * (n - 1)])[:3]
    exact = np.array([timoshenko_ss_frequency(k, L, sec, STEEL) for k in (1, 2, 3)])
    assert np.abs(w / exact - 1).max() < 5e-4
    # and the Euler-Bernoulli value is clearly off (the effect is resolved)
    eb = (np.pi / L) ** 2 * np.sqrt(STEEL.youngs_modulus * sec.second_moment /
                                    (STEEL.density * sec.area))
    assert w[0] / eb < 0.97


def test_axial_and_torsional_rods():
    L, sec = 1.0, Section(0.05, 0.02)
    sh = uniform_shaft(L, sec, 80)  # linear axial/torsion: error ≈ (kπh)²/12
    K, M = sh.K().toarray(), sh.M().toarray()
    n = sh.n_nodes
    ax = np.arange(n) * 6 + 2
    w = freqs(K[np.ix_(ax, ax)], M[np.ix_(ax, ax)], [0])[:3]  # fixed-free rod
    c = np.sqrt(STEEL.youngs_modulus / STEEL.density)
    exact = np.array([(2 * k - 1) * np.pi / (2 * L) * c for k in (1, 2, 3)])
    assert np.abs(w / exact - 1).max() < 1e-3
    tor = np.arange(n) * 6 + 5
    w = freqs(K[np.ix_(tor, tor)], M[np.ix_(tor, tor)])
    w = w[w > 1.0][:3]  # free-free torsion (rigid mode at round-off)
    exact = np.array([k * np.pi / L * np.sqrt(STEEL.shear_modulus / STEEL.density) for k in (1, 2, 3)])
    assert np.abs(w / exact - 1).max() < 1e-3


def test_convergence_rate_with_element_count():
    """Consistent-mass cubic elements: the frequency error falls as h⁴ (observed
    slope 4 ± 0.3 on a log-log fit). The reference is the Rayleigh beam (bending
    with rotary inertia, no shear), which is what the element converges to with
    shear off: ω² = EI q⁴ / (ρA + ρI q²), q = kπ/L (simply supported)."""
    L, sec = 1.0, Section(0.02)
    q = 3 * np.pi / L  # third mode: in the asymptotic range for these meshes
    E, rho = STEEL.youngs_modulus, STEEL.density
    exact = np.sqrt(E * sec.second_moment * q ** 4 / (rho * sec.area + rho * sec.second_moment * q ** 2))
    errs, hs = [], []
    for n_el in (6, 8, 12, 16):
        sh = uniform_shaft(L, sec, n_el, shear=False)
        K, M = planar(sh)
        w = freqs(K, M, [0, 2 * n_el])[2]
        errs.append(abs(w / exact - 1))
        hs.append(L / n_el)
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert abs(slope - 4.0) < 0.3


def test_gyroscopic_splits_forward_and_backward_whirl():
    """A spinning free-free disk on a short stiff shaft: the two tilt modes split by
    Ω I_p (the rigid-disk whirl result ω_f ω_b = k/I_d, ω_f − ω_b = Ω I_p/I_d)."""
    sec = Section(0.05)
    sh = uniform_shaft(0.5, sec, 10)
    K, M, G = sh.K().toarray(), sh.M().toarray(), sh.G().toarray()
    # support the ends radially
    for node in (0, sh.n_nodes - 1):
        for d in (0, 1):
            K[6 * node + d, 6 * node + d] += 1e9
    keep = np.array([i for i in range(sh.n_dof) if i % 6 not in (2, 5)])
    K, M, G = K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], G[np.ix_(keep, keep)]
    n = K.shape[0]

    def whirl(omega):
        A = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(M, K), -np.linalg.solve(M, omega * G)]])
        ev = np.linalg.eigvals(A)
        return np.sort(np.abs(ev.imag))[::2]

    w0, w1 = whirl(0.0), whirl(3000.0)
    assert np.allclose(w0[:2], w0[0], rtol=1e-8)       # isotropic: a double mode at rest
    assert w1[1] - w1[0] > 1e-3 * w0[0]                  # split when spinning


def test_mesh_nodes_forced_points_and_target():
    z = mesh_nodes(0.64, [0.16, 0.48, 0.30, 0.34], 0.02)
    for p in (0.0, 0.16, 0.30, 0.34, 0.48, 0.64):
        assert np.min(np.abs(z - p)) < 1e-12
    assert np.diff(z).max() <= 0.02 + 1e-12 and np.all(np.diff(z) > 0)


def test_section_interpolation_reproduces_nodes_and_rigid_motion():
    el = TimoshenkoElement(0.05, Section(0.07, 0.03), STEEL)
    q = np.random.default_rng(0).normal(size=12)
    assert np.allclose(el.P(0.0) @ q, q[:6])
    assert np.allclose(el.P(1.0) @ q, q[6:])
    # rigid rotation about x by a: u_y = -a z, θ_x = a, sampled anywhere
    a, L = 1e-3, el.length
    v = np.zeros(12); v[[1, 7]] = [0.0, -a * L]; v[[3, 9]] = a
    sec = el.P(0.3) @ v
    assert sec[1] == pytest.approx(-a * 0.3 * L, rel=1e-12) and sec[3] == pytest.approx(a, rel=1e-12)
