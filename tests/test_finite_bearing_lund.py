"""Dynamic coefficients of the two-axial-groove finite bearing against Lund & Thomsen.

Published table: Lund, J. W. & Thomsen, K. K. (1978), "A calculation method and data
for the dynamic coefficients of oil-lubricated journal bearings", in *Topics in Fluid
Film Bearing and Rotor Bearing System Design and Optimization*, ASME, pp. 1–28: the
"two axial groove bearing" tables for L/D = 0.5 and 1 — isoviscous, Swift–Stieber
(free-boundary) cavitation, two 20° axial grooves at the horizontal split (two 160°
pads) at ambient pressure, load vertical between the grooves. The rows are quoted as
reproduced in ROSS's literature test (petrobras/ross,
``ross/tests/test_fluid_film_literature.py``, ``LT_TWO_AXIAL_GROOVE``), which maps
the frames explicitly (their engine loads −y).

Their groups: S = μ N L D (R/C)²/W (N in rev/s; = :meth:`raimondi_boyd_sommerfeld`),
K_ij = k_ij C/W, B_ij = c_ij C ω/W (= :class:`BearingEquilibrium`'s ``K_bar``,
``C_bar``), ε, and φ from the load line in the direction of rotation.

Frame mapping (derived, not copied): Lund & Thomsen put x along the load and y
perpendicular to it, the journal turning from x towards y; tgear's bearing frame
(docs/architecture.md §5, tgear/elements/bearing.py) has Ω > 0 turning from +x towards +y, θ from +x,
k_ij = −∂F_i/∂q_j, c_ij = −∂F_i/∂q̇_j. With the load along tgear's +x and Ω > 0 the two
frames coincide, so K_ij(L&T) = k_ij C/W for every ij, no sign changes, and the
grooves sit at θ = 90° and 270°. ROSS's map (Kxx = kyy, Kxy = −kyx, Kyx = −kxy,
Kyy = kxx) is the same rule for a frame rotated by 90° (load along −y, grooves at
0° and 180°, x_L = −y, y_L = x: a proper rotation, which keeps the rotation sense);
``test_frame_mapping_rotated_load`` checks that the rotated set-up gives the same
table through that map.

Tolerances (|ours − table| ≤ max(rtol·|table|, atol), per coefficient, grid
144 × 24, i.e. Δθ = 2.5° and Δz = L/48, groove edges on nodes):

* ε ± 0.0015 (the table's 3 decimals; observed ≤ 0.0006), φ ± 0.15° (observed
  ≤ 0.10°);
* K_xx, K_xy, K_yy, B_xx: rtol 2 % (the target's 2 %; observed ≤ 0.9 %, 0.7 %,
  1.7 %, 0.6 %);
* B_xy, B_yy: rtol 3.5 % (observed ≤ 2.7 % and 3.1 %);
* K_yx: atol 0.05 (observed ≤ 0.037): it runs from −2.2 to −0.13 and through zero
  just beyond the table's ε range, so a relative tolerance means nothing near its
  small end (0.04 of −0.13 is 30 %); 0.05 is 2 % of the typical magnitude ~2.5 of
  the large terms, and five units of the table's last printed digit.

So the 2 % target is reached on K_xx, K_xy, K_yy, B_xx and NOT on B_xy, B_yy (nor
on K_yx in relative terms), and the gap is not tgear's grid: it is systematic (tgear's
0.5–3.1 % higher on every row, the same sign on every grid) and stays there on
288 × 48 (B_xy, B_yy at most 2.5 %, 2.7 %) and 576 × 96 (2.2 %, 2.5 %), while the
grid moves these coefficients by ≤ 1.4 % (the free boundary's staircase: not
monotone, so no Richardson extrapolation; ``test_grid_independence``,
docs/finite_bearing.md). Plausibly the precision of Lund & Thomsen's 1978
finite-difference grid; ROSS accepts these rows at rtol 6 % + atol 0.06.

Also: kernel vs twin on grooved films (< 1e-9), the API of the groove option.
Direct solves only: a grooved film has no database.
"""

import math

import numpy as np
import pytest

from tgear.elements.bearing import BearingError
from tgear.elements.finite_bearing import FiniteBearing, FiniteBearingBatch, force_many
from tgear.kernels import finite_bearing as kfb
from tgear.reference import finite_bearing as rfb

# (S, ε, φ (deg), K_xx, K_xy, K_yx, K_yy, B_xx, B_xy, B_yy): Lund & Thomsen (1978),
# two axial grooves, as quoted by petrobras/ross (module docstring). B_yx = B_xy.
LUND_THOMSEN = {
    0.5: [(1.656, 0.244, 65.85, 1.69, 5.06, -2.20, 1.95, 9.93, 2.15, 4.80),
          (0.917, 0.372, 57.45, 2.12, 4.01, -1.30, 1.85, 7.70, 2.06, 3.23),
          (0.580, 0.477, 51.01, 2.67, 3.70, -0.78, 1.75, 6.96, 1.94, 2.40),
          (0.379, 0.570, 45.43, 3.33, 3.64, -0.43, 1.68, 6.76, 1.87, 1.89),
          (0.244, 0.655, 40.25, 4.21, 3.74, -0.13, 1.64, 6.87, 1.82, 1.54)],
    1.0: [(0.991, 0.150, 70.58, 1.56, 7.29, -2.16, 1.52, 14.66, 1.58, 4.49),
          (0.635, 0.224, 63.54, 1.62, 5.33, -1.57, 1.56, 10.80, 1.70, 3.41),
          (0.235, 0.460, 49.27, 2.19, 3.57, -0.80, 1.55, 7.36, 1.89, 2.19),
          (0.159, 0.559, 44.33, 2.73, 3.36, -0.48, 1.48, 6.94, 1.78, 1.74),
          (0.108, 0.650, 39.72, 3.45, 3.34, -0.23, 1.44, 6.89, 1.72, 1.43)],
}
ROWS = [(ld, row) for ld, rows in LUND_THOMSEN.items() for row in rows]
NAMES = ("Kxx", "Kxy", "Kyx", "Kyy", "Bxx", "Bxy", "Byy")
#: (rtol, atol) per coefficient (module docstring: why, and what is observed).
TOL = {"Kxx": (0.02, 0.0), "Kxy": (0.02, 0.0), "Kyx": (0.0, 0.05), "Kyy": (0.02, 0.0),
       "Bxx": (0.02, 0.0), "Bxy": (0.035, 0.0), "Byy": (0.035, 0.0)}
GROOVES = ((90.0, 20.0), (270.0, 20.0))     # load along +x: grooves at the horizontal split
GRID = dict(n_theta=144, n_z=24)
D, C, MU = 0.1, 100e-6, 0.02                # any values: only S matters
N_REV = 50.0                                # rev/s
OMEGA = 2 * math.pi * N_REV


def lund_bearing(ld, grooves=GROOVES, **grid):
    return FiniteBearing(D, ld * D, C, MU, name=f"LT L/D={ld}", grooves=grooves,
                         **(grid or GRID))


def load_for(b, S):
    """W that puts the bearing at Lund & Thomsen's S = μ N L D (R/C)²/W."""
    return MU * N_REV * b.length * b.diameter * (b.radius / b.clearance) ** 2 / S


def lund_row(b, S, backend="taichi"):
    """tgear's (ε, φ in degrees, K_xx … B_yy) at S, the load along +x (Lund's frame =
    tgear's)."""
    W = load_for(b, S)
    eq = b.equilibrium([W, 0.0], OMEGA, backend=backend)
    assert abs(b.raimondi_boyd_sommerfeld([W, 0.0], OMEGA) - S) < 1e-12 * S
    assert eq.residual <= 1e-9 * W
    K, B = eq.K_bar, eq.C_bar
    assert abs(B[1, 0] - B[0, 1]) < 1e-8 * np.abs(B).max()     # damping symmetric
    return (eq.eccentricity_ratio, math.degrees(eq.attitude_angle),
            dict(Kxx=K[0, 0], Kxy=K[0, 1], Kyx=K[1, 0], Kyy=K[1, 1], Bxx=B[0, 0],
                 Bxy=B[0, 1], Byy=B[1, 1]))


@pytest.mark.parametrize("ld, row", ROWS, ids=[f"LD{ld}-S{row[0]}" for ld, row in ROWS])
def test_lund_thomsen_two_axial_groove(ld, row):
    """One row of Lund & Thomsen's table (1978): ε, φ and the eight coefficients at
    their S, grid 144 × 24, tolerances of the module docstring."""
    S, eps, phi = row[:3]
    e, p, coef = lund_row(lund_bearing(ld), S)
    assert abs(e - eps) <= 0.0015, (e, eps)
    assert abs(p - phi) <= 0.15, (p, phi)
    for name, ref in zip(NAMES, row[3:]):
        rtol, atol = TOL[name]
        assert abs(coef[name] - ref) <= max(rtol * abs(ref), atol), (name, coef[name], ref)


def test_grid_independence():
    """The distance to the table is not tgear's discretisation error: from 144 × 24 to
    288 × 48 every coefficient moves by < 0.3 % of the row's largest one (observed
    ≤ 0.11 %), B_xy and B_yy each by < 0.6 % (observed ≤ 0.3 %), ε by < 2e-4 and φ
    by < 0.05° (two rows of the table, where B_yy is furthest from it); the B_yy gap
    to the table (2.7 %) is ≥ 5× the grid change (observed ≥ 10×). (576 × 96, in
    docs/finite_bearing.md, moves B_xy, B_yy by ≤ 1.1 % from 288 × 48: the free
    boundary's staircase; too slow for the suite.)"""
    for ld, k in ((0.5, 1), (1.0, 4)):
        S = LUND_THOMSEN[ld][k][0]
        e1, p1, c1 = lund_row(lund_bearing(ld), S)
        e2, p2, c2 = lund_row(lund_bearing(ld, n_theta=288, n_z=48), S)
        scale = max(abs(v) for v in c2.values())
        assert max(abs(c1[n] - c2[n]) for n in NAMES) < 3e-3 * scale
        assert all(abs(c1[n] / c2[n] - 1) < 6e-3 for n in ("Bxy", "Byy"))
        assert abs(e1 - e2) < 2e-4 and abs(p1 - p2) < 0.05
        gap = abs(c2["Byy"] / LUND_THOMSEN[ld][k][9] - 1)
        assert gap > 5 * abs(c1["Byy"] / c2["Byy"] - 1)


def test_frame_mapping_rotated_load():
    """The same bearing turned by −90°: load along −y, grooves at 0° and 180°
    (n_theta = 144 maps the grid onto itself). Lund's frame is then x_L = −y, y_L = x,
    so K_xx(L) = k_yy, K_xy(L) = −k_yx, K_yx(L) = −k_xy, K_yy(L) = k_xx (ROSS's map;
    same for damping): the coefficients agree with the +x set-up to 1e-8."""
    ld, row = ROWS[2]
    b = lund_bearing(ld)
    _, p0, c0 = lund_row(b, row[0])
    rot = lund_bearing(ld, grooves=((0.0, 20.0), (180.0, 20.0)))
    W = load_for(rot, row[0])
    eq = rot.equilibrium([0.0, -W], OMEGA)
    K, B = eq.K_bar, eq.C_bar
    mapped = dict(Kxx=K[1, 1], Kxy=-K[1, 0], Kyx=-K[0, 1], Kyy=K[0, 0], Bxx=B[1, 1],
                  Bxy=-B[1, 0], Byy=B[0, 0])
    assert max(abs(mapped[n] - c0[n]) for n in NAMES) < 1e-8
    assert abs(math.degrees(eq.attitude_angle) - p0) < 1e-8


def test_grooved_order_of_convergence():
    """Observed order of the grooved force (groove edges on nodes: n_theta = 72 k),
    L/D = 0.5, steady journal at ε = 0.45: successive grid differences (72 × 4 …
    576 × 32) give an order in [1.8, 2.2] (observed 1.99–2.02)."""
    X, Y = 0.45 * math.cos(0.9), 0.45 * math.sin(0.9)
    fs = []
    for k in (1, 2, 4, 8):
        nt, nz = 72 * k, 4 * k
        fs.append(rfb.solve_film(X, Y, X, -Y, nt, nz, 0.5,
                                 fixed=rfb.groove_mask(GROOVES, nt, nz)).f)
    d = np.linalg.norm(np.diff(fs, axis=0), axis=1)
    orders = np.log2(d[:-1] / d[1:])
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


@pytest.mark.parametrize("cavitation", ("swift_stieber", "gumbel"))
@pytest.mark.parametrize("film_start", rfb.FILM_START)
def test_grooved_kernel_matches_twin(cavitation, film_start):
    """PSOR kernel (tol 1e-13) vs the sparse twin on a grooved film (three grooves,
    one of them off-centre), moving journals of two bearings, Ω of both signs: F and J
    within 1e-9 of each state's largest entry; the groove nodes carry Π = 0."""
    nt, nz = 72, 6
    fixed = rfb.groove_mask(((90.0, 20.0), (270.0, 20.0), (15.0, 10.0)), nt, nz)
    params = np.array([[0.035, 0.050, 75e-6, 0.01], [0.045, 0.065, 55e-6, 0.01]])
    rng = np.random.default_rng(7)
    st = np.zeros((2, 5, 5))
    for k in range(2):
        c = params[k, 2]
        e = 0.85 * np.sqrt(rng.uniform(0, 1, 5))
        a = rng.uniform(0, 2 * np.pi, 5)
        om = rng.choice([-1.0, 1.0], 5) * rng.uniform(50.0, 600.0, 5)
        v = 0.3 * c * np.abs(om) * rng.normal(size=(2, 5))
        st[k] = np.stack([e * c * np.cos(a), e * c * np.sin(a), *v, om], -1)
    Pr, Pk = np.zeros((2, 5, nt, nz)), np.ones((2, 5, nt, nz))   # the kernel zeroes grooves
    ref = rfb.force_many(params, st, nt, nz, pressure=Pr, cavitation=cavitation,
                         film_start=film_start, fixed=fixed)
    out = kfb.force_many(params, st, nt, nz, pressure=Pk, tol=1e-13, cavitation=cavitation,
                         film_start=film_start, fixed=fixed)
    assert not out[..., 10].any()
    for cols in (slice(0, 2), slice(2, 10)):
        scale = np.abs(ref[..., cols]).max(axis=-1, keepdims=True)
        assert np.all(np.abs(out[..., cols] - ref[..., cols]) / scale < 1e-9)
    assert not Pr[..., fixed].any() and not Pk[..., fixed].any()
    plain = rfb.force_many(params, st, nt, nz, cavitation=cavitation, film_start=film_start)
    assert np.abs(plain[..., :2] - ref[..., :2]).max() > 0.1 * np.abs(ref[..., :2]).max()


def test_groove_api():
    """grooves: the mask (nodes within the width; the nearest node for a groove
    narrower than the grid), no database (BearingError) but the batch and the
    database backends solve grooved bearings directly, errors for bad grooves and
    for JFO; the plain bearing (grooves = ()) keeps its database key."""
    m = rfb.groove_mask(((90.0, 20.0), (270.0, 20.0)), 144, 4)
    assert m.sum(axis=0).tolist() == [18] * 4                 # 9 nodes each: 80° … 100°
    assert m[32:41].all() and not m[31].any() and not m[41].any()
    assert rfb.groove_mask(((91.0, 0.5),), 144, 2)[36].all()     # 91° → node at 90°
    b = lund_bearing(0.5, n_theta=72, n_z=6)
    assert b.grooves == GROOVES and b.fixed_nodes.shape == (72, 6)
    with pytest.raises(BearingError, match="no force database"):
        b.database
    st = np.array([[[0.3 * C, 0.2 * C, 0.01, -0.02, OMEGA], [-0.5 * C, 0.1 * C, 0.0, 0.0,
                                                             -OMEGA]]])
    direct = force_many([b], st, backend="taichi")
    for backend in ("database", "database-numpy", "numpy"):
        assert np.abs(force_many([b], st, backend=backend) - direct).max() \
            <= 1e-8 * np.abs(direct).max()
    F, _ = FiniteBearingBatch([b], m=2).evaluate(st)
    assert np.abs(F - direct[..., :2]).max() <= 1e-8 * np.abs(direct).max()
    plain = FiniteBearing(D, 0.5 * D, C, MU, n_theta=72, n_z=6)
    assert "grooves" not in plain.geometry_key and plain.fixed_nodes is None
    assert "grooves" in b.geometry_key
    for bad in (((90.0, 0.0),), ((90.0, 400.0),), ((0, 200), (180, 170)), (("a", 1),), (1,)):
        with pytest.raises(BearingError, match="groove"):
            FiniteBearing(D, 0.5 * D, C, MU, name="bad", grooves=bad)
    with pytest.raises(BearingError, match="jfo"):
        FiniteBearing(D, 0.5 * D, C, MU, cavitation="jfo", film_start="max_film",
                      grooves=GROOVES)
    for solver in (rfb.force_many, kfb.force_many):
        with pytest.raises(ValueError, match="jfo"):
            solver(b.params[None], st, 72, 6, cavitation="jfo", film_start="max_film",
                   fixed=b.fixed_nodes)
        with pytest.raises(ValueError, match="fixed"):
            solver(b.params[None], st, 72, 6, fixed=np.ones((72, 5), bool))
