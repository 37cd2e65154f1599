"""Mass-conserving (JFO) cavitation of the finite bearing (``cavitation="jfo"``).

Tiers and tolerances (each stated where it is asserted):
* twins: the PSOR kernel (Elrod-type switch, Jacobian by central differences of
  the frozen-partition problem) against the NumPy/SciPy twin (active set + sparse
  LU, Jacobian by complex step): forces < 1e-9, Jacobians < 1e-7 (the kernel's
  central differences, step 1e-5, and its round-off floor);
* mass conservation: on every line of the film — pressurised or cavitated — the
  circumferential flux changes only by what leaves through the ends (and the
  squeeze sink), < 1e-10 of the flux; what enters through the supply line leaves
  through the ends;
* steady running: with the film supplied at the maximum film, there is no
  reformation inside the film, so the JFO film is exactly the Swift–Stieber film
  (< 1e-10); moving (squeezing) journals reform inside the film and the two differ
  (1–40 % here), the known effect of mass conservation (Elrod 1981; Giacopini et
  al. 2010; Lubricants 9 (2021) 111: negligible for steadily loaded bearings);
* API: JFO needs the supply line, has no database (direct solve in the batch),
  equilibrium = the Swift–Stieber equilibrium.
"""

import os

import numpy as np
import pytest

from tgear.elements import finite_bearing as fbm
from tgear.elements.bearing import BearingError
from tgear.elements.finite_bearing import FiniteBearing, FiniteBearingBatch
from tgear.kernels import finite_bearing as kfb
from tgear.reference import finite_bearing as rfb

GRID = (48, 6)
LD = 0.050 / 0.070          # L/D of PARAMS
C = 75e-6
PARAMS = np.array([[0.035, 0.050, C, 0.01]])
# steady; moving (squeeze + whirl); reversed rotation; large ε, steady
STATES = np.array([[[0.5 * C, 0.0, 0.0, 0.0, 525.0],
                    [0.3 * C, 0.4 * C, 0.01 * C * 525, -0.02 * C * 525, 525.0],
                    [-0.6 * C, 0.2 * C, -0.05 * C * 525, 0.03 * C * 525, -200.0],
                    [0.8 * C * np.cos(1.0), 0.8 * C * np.sin(1.0), 0.0, 0.0, 525.0]]])


@pytest.fixture(scope="module", autouse=True)
def tmp_cache(tmp_path_factory):
    old = os.environ.get("TGEAR_CACHE_DIR")
    os.environ["TGEAR_CACHE_DIR"] = str(tmp_path_factory.mktemp("tgear_cache_jfo"))
    yield
    if old is None:
        del os.environ["TGEAR_CACHE_DIR"]
    else:
        os.environ["TGEAR_CACHE_DIR"] = old


def test_kernel_matches_twin():
    ref = rfb.force_many(PARAMS, STATES, *GRID, cavitation="jfo", film_start="max_film")
    out = kfb.force_many(PARAMS, STATES, *GRID, tol=1e-13, cavitation="jfo",
                         film_start="max_film")
    assert (out[..., 10] == 0).all() and (ref[..., 10] == 0).all()
    for i in range(STATES.shape[1]):
        F, J = ref[0, i, :2], ref[0, i, 2:10]
        assert np.abs(out[0, i, :2] - F).max() < 1e-9 * np.abs(F).max()
        assert np.abs(out[0, i, 2:10] - J).max() < 1e-7 * np.abs(J).max()


def test_twin_jacobian_against_finite_differences():
    """Complex-step Jacobian of the twin vs central differences of full solves
    (partition kept: step 1e-6): < 1e-7."""
    X, Y, a, b = 0.4, 0.3, 0.45, -0.35
    sol = rfb.solve_film(X, Y, a, b, *GRID, LD, "jfo", "max_film")
    fd = np.zeros((2, 4))
    h = 1e-6
    for k in range(4):
        z = np.array([X, Y, a, b])
        z[k] += h
        fp = rfb.solve_film(*z, *GRID, LD, "jfo", "max_film", active=sol.active).f
        z[k] -= 2 * h
        fm = rfb.solve_film(*z, *GRID, LD, "jfo", "max_film", active=sol.active).f
        fd[:, k] = (fp - fm) / (2 * h)
    assert np.abs(sol.jac - fd).max() < 1e-7 * np.abs(fd).max()


@pytest.mark.parametrize("state", [(0.6, 0.0, 0.6, 0.0), (0.3, 0.4, 0.45, -0.35),
                                   (0.5, 0.0, 0.5, 0.8)])
def test_mass_conservation(state):
    """Discrete mass balance line by line, the cavitated lines included: the
    circumferential flux (Couette of the fill ϑH minus Poiseuille) changes from face
    to face only by the end leakage and the squeeze sink (< 1e-10 of the flux), and
    the supply-line inflow equals the total leakage. The fill stays in (0, 1] and
    drops along the cavitated zone (ϑH constant on a steady cavitated streamline)."""
    X, Y, a, b = state
    sol = rfb.solve_film(X, Y, a, b, *GRID, LD, "jfo", "max_film")
    q, leak, supply = rfb.jfo_fluxes(X, Y, a, b, *GRID, LD, sol.pressure, sol.void)
    i0 = rfb.max_film_index(X, Y, GRID[0])
    bal = q - np.roll(q, 1) + leak
    bal[i0] = 0.0
    assert np.abs(bal).max() < 1e-10 * np.abs(q).max()
    assert supply == pytest.approx(leak.sum(), rel=1e-10)
    assert supply > 0 and (sol.void > 0).any()
    fill = sol.fill(X, Y)
    assert fill.max() <= 1 + 1e-12 and fill.min() > 0.0
    # the kernel's fields (pressure, void) balance as well
    st = np.array([[[X * C, Y * C, 0.0, 0.0, 0.0]]])
    st[0, 0, 2], st[0, 0, 3] = -b * C / 2, -a * C / 2       # (a, b) from the velocities
    P, V = np.zeros((1, 1) + GRID), np.zeros((1, 1, 2) + GRID)
    kfb.force_many(PARAMS, st, *GRID, pressure=P, adjoint=V, tol=1e-13, cavitation="jfo",
                   film_start="max_film")
    qk, lk, _ = rfb.jfo_fluxes(X, Y, a, b, *GRID, LD, P[0, 0], V[0, 0, 0])
    bal = qk - np.roll(qk, 1) + lk
    bal[i0] = 0.0
    assert np.abs(bal).max() < 1e-9 * np.abs(qk).max()


def test_steady_jfo_equals_swift_stieber_and_moving_differs():
    """Steady running, film supplied at the maximum film: the rupture condition of JFO
    is the Reynolds condition and the cavitated zone only ends at the supply line, so
    no pressurised node sees a cavitated upstream neighbour: the pressure problem is
    the Swift–Stieber one exactly (< 1e-10, ε = 0.1 … 0.9, L/D = 1/4 … 1). A journal
    squeezing into the film (ε̇ > 0 here: b = −2ε̇/… < 0 means moving out) reforms
    the film inside the cavitated zone, which the Swift–Stieber model refills for
    free: the loads then differ by 1–40 % (observed 2.0 % at b = −0.8, 11 % at
    b = 0.8 for ε = 0.5)."""
    for ld in (0.25, 0.5, 1.0):
        for e in (0.1, 0.5, 0.9):
            j = rfb.solve_film(e, 0.0, e, 0.0, *GRID, ld, "jfo", "max_film").f
            s = rfb.solve_film(e, 0.0, e, 0.0, *GRID, ld, "swift_stieber", "max_film").f
            assert np.abs(j - s).max() < 1e-10 * np.abs(s).max()
    for b, lo, hi in ((0.8, 0.01, 0.4), (-0.8, 0.005, 0.4)):
        j = rfb.solve_film(0.5, 0.0, 0.5, b, *GRID, LD, "jfo", "max_film").f
        s = rfb.solve_film(0.5, 0.0, 0.5, b, *GRID, LD, "swift_stieber", "max_film").f
        assert lo < np.linalg.norm(j - s) / np.linalg.norm(s) < hi


def test_api_supply_database_and_equilibrium():
    with pytest.raises(BearingError, match="film_start"):
        FiniteBearing(0.070, 0.050, C, 0.01, name="B1", cavitation="jfo")
    b = FiniteBearing(0.070, 0.050, C, 0.01, name="B1", n_theta=48, n_z=6, cavitation="jfo",
                      film_start="max_film")
    with pytest.raises(BearingError, match="no force database"):
        _ = b.database
    # the hot path solves JFO bearings directly
    batch = FiniteBearingBatch([b], m=2)
    F, J = batch.evaluate(STATES[:, :2])
    ref = rfb.force_many(b.params[None], STATES[:, :2], *GRID, cavitation="jfo",
                         film_start="max_film")
    assert np.abs(F[0] - ref[0, :, :2]).max() < 1e-7 * np.abs(ref[0, :, :2]).max()
    out = fbm.force_many([b], STATES[:, :2], backend="database")
    assert np.abs(out[0, :, :2] - ref[0, :, :2]).max() < 1e-7 * np.abs(ref[0, :, :2]).max()
    # steady equilibrium: the Swift–Stieber (max_film) one, K and C included
    ss = FiniteBearing(0.070, 0.050, C, 0.01, name="B1", n_theta=48, n_z=6,
                       film_start="max_film")
    ej, es = b.equilibrium([0.0, -2500.0], 525.0), ss.equilibrium([0.0, -2500.0], 525.0)
    assert ej.eccentricity_ratio == pytest.approx(es.eccentricity_ratio, abs=1e-8)
    assert np.abs(ej.K - es.K).max() < 1e-6 * np.abs(es.K).max()
    assert np.abs(ej.C - es.C).max() < 1e-6 * np.abs(es.C).max()
