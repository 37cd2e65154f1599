"""Craig–Bampton reduction (tgear.analysis.reduction): closed-form chain eigenvalues,
static exactness against full solves, the unit rows on the retained DOFs, the
block structure of the reduced matrices, the paper's spur model (damped modes
and the static state) and the argument checks.
"""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from tgear.analysis.reduction import craig_bampton


def chain(n, k=1.0e6, m=2.0):
    """Free–free chain of n masses m and n − 1 springs k (K singular: one rigid mode)."""
    K = sp.diags([-k * np.ones(n - 1), np.r_[k, 2 * k * np.ones(n - 2), k], -k * np.ones(n - 1)],
                 [-1, 0, 1]).toarray()
    return m * np.eye(n), K


def chain_eigenvalues(n, k=1.0e6, m=2.0):
    """ω_j² = (4k/m) sin²(jπ/2n), j = 0 … n − 1 (free–free lumped chain)."""
    return 4 * k / m * np.sin(np.arange(n) * np.pi / (2 * n)) ** 2


def spd_system(n=40, n_b=6, seed=3):
    """A random, well-conditioned SPD pair (M, K) and random retained DOFs."""
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, n))
    K = A @ A.T + n * np.eye(n)
    M = B @ B.T / n + np.eye(n)
    retained = rng.choice(n, n_b, replace=False)
    return M, K, retained, rng


def reduced_static(r, K, F):
    """Expand the solution of Tᵀ K T q = Tᵀ F."""
    return r.expand(np.linalg.solve(r.matrix(K), r.vector(F)))


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


# --------------------------------------------------------------------------- closed form

def test_chain_eigenvalues_converge_and_are_exact_with_all_modes():
    """Free–free chain (30 masses, K singular, retained [17, 0]): the reduced
    eigenvalues are Rayleigh–Ritz upper bounds of ω_j² = (4k/m) sin²(jπ/2n), do not
    increase as fixed-interface modes are added (nested bases, 1e-12 slack): mode 5
    is 29 % high with 4 modes, 0.1 % with 16 (asserted > 10 %, < 0.2 %); with all
    28 interior modes kept the eigenvalues are exact (1e-10 relative, the rigid
    mode below 1e-12 of the largest)."""
    n = 30
    M, K = chain(n)
    exact = chain_eigenvalues(n)
    # the reference itself: the closed form against a dense solve of the full chain
    assert sla.eigvalsh(K, M)[1:] == pytest.approx(exact[1:], rel=1e-10)
    low = slice(1, 6)
    errors = []
    for n_modes in (4, 6, 8, 12, 16):
        r = craig_bampton(M, K, [17, 0], n_modes=n_modes)
        lam = sla.eigvalsh(r.matrix(K), r.matrix(M))
        assert r.n_reduced == 2 + n_modes
        assert np.all(lam[low] >= exact[low] * (1 - 1e-12))      # upper bounds
        errors.append(lam[low] / exact[low] - 1)
    errors = np.array(errors)
    assert np.all(np.diff(errors, axis=0) <= 1e-12)
    assert errors[0, -1] > 0.1
    assert errors[-1].max() < 2e-3

    r = craig_bampton(M, K, [17, 0], n_modes=n - 2)
    lam = sla.eigvalsh(r.matrix(K), r.matrix(M))
    assert abs(lam[0]) < 1e-12 * exact[-1]
    assert lam[1:] == pytest.approx(exact[1:], rel=1e-10)
    # the same basis by cutoff: all interior modes lie below 1 MHz
    assert craig_bampton(M, K, [17, 0], cutoff_hz=1e6).n_reduced == n


def test_fixed_interface_frequencies_and_cutoff():
    """Chain held at both ends (retained 0 and n − 1): the fixed-interface problem
    is the fixed–fixed chain of n − 2 masses, ω_j² = (4k/m) sin²(jπ/2(n−1)),
    j = 1 … n − 2 (1e-10); ``cutoff_hz`` keeps exactly the modes below it."""
    n, k, m = 20, 1.0e6, 2.0
    M, K = chain(n, k, m)
    w2 = 4 * k / m * np.sin(np.arange(1, n - 1) * np.pi / (2 * (n - 1))) ** 2
    f = np.sqrt(w2) / (2 * np.pi)
    r = craig_bampton(M, K, [0, n - 1], n_modes=n - 2)
    assert r.frequencies_hz == pytest.approx(f, rel=1e-10)
    cut = 0.5 * (f[6] + f[7])
    rc = craig_bampton(M, K, [0, n - 1], cutoff_hz=cut)
    assert rc.frequencies_hz == pytest.approx(f[:7], rel=1e-10)
    assert rc.n_reduced == 2 + 7


# --------------------------------------------------------------------------- statics

def test_static_response_is_exact_for_retained_and_given_loads():
    """Random SPD (M, K), n = 40, 6 retained DOFs, 3 modes. Loads on retained DOFs
    only: the reduced static solution expands to the full one (1e-10 relative).
    An interior load: exact with ``load_vectors`` (1e-10), off by > 1 % without."""
    M, K, b, rng = spd_system()
    interior = np.setdiff1d(np.arange(40), b)
    F_b = np.zeros(40)
    F_b[b] = rng.normal(size=len(b))
    F_i = np.zeros(40)
    F_i[interior] = rng.normal(size=len(interior))

    plain = craig_bampton(M, K, b, n_modes=3)
    assert rel(reduced_static(plain, K, F_b), np.linalg.solve(K, F_b)) < 1e-10
    assert rel(reduced_static(plain, K, F_i), np.linalg.solve(K, F_i)) > 1e-2

    loaded = craig_bampton(M, K, b, n_modes=3, load_vectors=F_i)
    assert loaded.n_load_vectors == 1
    F = 0.7 * F_b - 3.0 * F_i
    assert rel(reduced_static(loaded, K, F), np.linalg.solve(K, F)) < 1e-10


def test_load_vectors_are_m_orthonormal_and_dependent_ones_dropped():
    """Of [F_i, 2 F_i, F_b, F_i'] (F_b on retained DOFs only: no interior part) two
    load vectors remain; [load | modes] is M-orthonormal (1e-12). With every
    interior mode kept, the load vectors lie in span Φ and are all dropped."""
    M, K, b, rng = spd_system()
    interior = np.setdiff1d(np.arange(40), b)
    F = np.zeros((40, 4))
    F[interior, 0] = rng.normal(size=len(interior))
    F[:, 1] = 2 * F[:, 0]
    F[b, 2] = 1.0
    F[interior, 3] = rng.normal(size=len(interior))
    r = craig_bampton(M, K, b, n_modes=5, load_vectors=F)
    assert r.n_load_vectors == 2
    rest = r.basis[:, len(b):]
    assert rest.T @ M @ rest == pytest.approx(np.eye(rest.shape[1]), abs=1e-12)
    assert craig_bampton(M, K, b, n_modes=len(interior), load_vectors=F).n_load_vectors == 0


# --------------------------------------------------------------------------- structure

def test_unit_rows_and_block_structure():
    """T[retained] == [I | 0 | 0] bit for bit (load vectors and modes included);
    Tᵀ K T is block diagonal (constraint / load / modes, 1e-9 of its largest entry)
    with Ω² on the modes (1e-10) and the Guyan boundary stiffness
    K_bb − K_bi K_ii⁻¹ K_ib on the constraint block (1e-10)."""
    M, K, b, rng = spd_system()
    i = np.setdiff1d(np.arange(40), b)
    F = rng.normal(size=40)
    r = craig_bampton(sp.csr_matrix(M), sp.csr_matrix(K), b, n_modes=4, load_vectors=F)
    nb, nl = len(b), r.n_load_vectors
    assert nl == 1
    assert np.array_equal(r.basis[b], np.hstack([np.eye(nb), np.zeros((nb, r.n_reduced - nb))]))
    assert np.array_equal(r.retained, b)

    Kr = r.matrix(sp.csr_matrix(K))
    assert np.allclose(Kr, r.matrix(K), rtol=0, atol=1e-12 * np.abs(Kr).max())
    blocks = [slice(0, nb), slice(nb, nb + nl), slice(nb + nl, r.n_reduced)]
    off = Kr.copy()
    for s in blocks:
        off[s, s] = 0.0
    assert np.abs(off).max() < 1e-9 * np.abs(Kr).max()
    w2 = (2 * np.pi * r.frequencies_hz) ** 2
    assert np.diag(Kr)[blocks[2]] == pytest.approx(w2, rel=1e-10)
    guyan = K[np.ix_(b, b)] - K[np.ix_(b, i)] @ np.linalg.solve(K[np.ix_(i, i)], K[np.ix_(i, b)])
    assert Kr[blocks[0], blocks[0]] == pytest.approx(guyan, rel=1e-10)


def test_matrix_on_retained_equals_the_projection_and_refuses_other_entries():
    """An A nonzero on the retained rows and columns only (a film, a mean mesh
    stiffness): matrix_on_retained(A) equals Tᵀ A T (1e-12 of its largest entry);
    one entry outside them is refused, naming it."""
    M, K, b, rng = spd_system()
    r = craig_bampton(M, K, b, n_modes=4)
    A = np.zeros((40, 40))
    A[np.ix_(b, b)] = rng.normal(size=(len(b), len(b)))
    ref = r.matrix(A)
    assert np.abs(r.matrix_on_retained(A) - ref).max() < 1e-12 * np.abs(ref).max()
    i = int(np.setdiff1d(np.arange(40), b)[0])
    A[i, b[0]] = 1.0
    with pytest.raises(ValueError, match=rf"A\[{i}, {b[0]}\] = 1.000e\+00: nonzero outside"):
        r.matrix_on_retained(A)
    with pytest.raises(ValueError, match="shape"):
        r.matrix_on_retained(np.zeros((3, 3)))


def test_coordinates_expand_vector_and_index():
    """coordinates inverts expand on span T (1e-12) and keeps the retained values
    exactly for any U; vector/expand act on columns; index maps retained DOFs
    to their constraint-mode columns."""
    M, K, b, rng = spd_system()
    r = craig_bampton(M, K, b, n_modes=4, load_vectors=rng.normal(size=40))
    Q = rng.normal(size=(r.n_reduced, 3))
    U = r.expand(Q)
    assert U.shape == (40, 3)
    assert r.coordinates(U) == pytest.approx(Q, abs=1e-12 * np.abs(Q).max())
    assert r.coordinates(U[:, 0]) == pytest.approx(Q[:, 0], abs=1e-12)
    V = rng.normal(size=40)                      # not in span T
    assert np.array_equal(r.coordinates(V)[:len(b)], V[b])
    assert r.vector(U).shape == (r.n_reduced, 3)
    assert r.vector(U[:, 1]) == pytest.approx(r.basis.T @ U[:, 1])
    assert np.array_equal(r.index(b[::-1]), np.arange(len(b))[::-1])
    assert int(r.index(b[2])) == 2
    missing = int(np.setdiff1d(np.arange(40), b)[0])
    with pytest.raises(ValueError, match=rf"\[{missing}\] are not retained"):
        r.index([b[0], missing])
    with pytest.raises(ValueError, match="q has shape"):
        r.expand(Q.T)


# --------------------------------------------------------------------------- the paper's spur model

SPEED = 5013.0
F_MAX = 10e3          # Hz: the band whose damped modes are checked
# cutoff (Hz) -> measured max frequency error below 10 kHz (n_r in the test docstring)
CONVERGENCE = {5e3: 0.154, 10e3: 0.0333, 20e3: 0.00625, 24e3: 0.00411}


@pytest.fixture(scope="module")
def spur():
    from tgear.bench.suite import _model
    from tgear.dynamics.setup import setup_dynamics
    from tgear.model.loads import brake_dof, motor_dof
    from tgear.analysis.modal import complex_modes

    model = _model("paper_spur")
    s = setup_dynamics(model, SPEED, backend="numpy")
    extra = [d for d in (brake_dof(model), motor_dof(model)) if d not in s.nl_dofs]
    retained = np.r_[s.nl_dofs, extra].astype(int)
    lin = s.linear           # = tgear.analysis.linearise.linear_system(model, SPEED, static=s.static)
    full = complex_modes(lin.M, lin.C_total, lin.K_total)
    return s, retained, lin, full


def _max_frequency_error(r, lin, full):
    """max over the full model's damped modes with 1 Hz ≤ f < F_MAX of |f_r − f|/f,
    f_r the frequency of the reduced eigenvalue nearest (in the complex plane)."""
    from tgear.analysis.modal import complex_modes

    f_r, _, lam_r, _ = complex_modes(r.matrix(lin.M), r.matrix(lin.C_total), r.matrix(lin.K_total))
    f, _, lam, _ = full
    band = (f >= 1.0) & (f < F_MAX)
    j = np.argmin(np.abs(lam_r[None, :] - lam[band, None]), axis=1)
    return np.max(np.abs(f_r[j] - f[band]) / f[band])


def test_spur_damped_modes_converge_with_the_cutoff(spur):
    """Paper spur model at 5013 rpm, retained = the 68 mesh/journal DOFs + brake and
    motor θ_z (70), basis from (M, K_S + K_C), load vector F_const; the reduced
    (M, C_modal + C_b + Ω G, K_S + K_C + K̄_M + K_b) is projected by Tᵀ(·)T. The max
    error of the 63 damped frequencies in [1 Hz, 10 kHz) falls as the cutoff rises:

    ======  ====  =========
    cutoff  n_r   max error
    ======  ====  =========
    5 kHz    85   15 %
    10 kHz  105   3.3 %
    20 kHz  133   0.62 %
    24 kHz  151   0.41 %   (≤ 0.5 % needs ≈ 24 kHz, 2.4 × the band)
    all     420   < 1e-7
    ======  ====  =========

    (measured; asserted: non-increasing, each within a factor 1.5 of the table,
    ≤ 0.5 % at 24 kHz, < 1e-7 with every mode kept)."""
    s, retained, lin, full = spur
    errors = []
    for cutoff, expected in CONVERGENCE.items():
        r = craig_bampton(s.M, s.K, retained, cutoff_hz=cutoff, load_vectors=s.F_const)
        errors.append(_max_frequency_error(r, lin, full))
        assert expected / 1.5 < errors[-1] < expected * 1.5, (cutoff, errors[-1])
    assert np.all(np.diff(errors) <= 0)
    assert errors[-1] <= 5e-3
    assert r.n_reduced == 151
    every = craig_bampton(s.M, s.K, retained, cutoff_hz=np.inf, load_vectors=s.F_const)
    assert every.n_reduced == 420 and every.n_load_vectors == 0
    assert _max_frequency_error(every, lin, full) < 1e-7


def test_spur_static_state_lies_in_the_basis(spur):
    """The nonlinear static state U0 (its nonlinear forces act on retained DOFs only;
    the interior rows satisfy K_ii U_i + K_ib U_b = F_i) is reproduced by
    T coordinates(U0) to 1e-8 relative with F_const as load vector (measured ~1e-16
    at 24 kHz). Without it, the motor and brake torques (and the weight) on interior
    DOFs are missed: retaining only the 68 mesh/journal DOFs leaves a 1e-3 error
    (asserted > 1e-4); retaining brake and motor too leaves the weight's ~7e-8."""
    s, retained, _, _ = spur
    U0 = s.static.displacement
    interior = np.setdiff1d(np.arange(len(U0)), retained)
    # the premise: U0 is in static equilibrium on the interior DOFs
    assert np.abs((s.K @ U0 - s.F_const)[interior]).max() < 1e-9 * np.abs(s.F_const).max()

    def error(dofs, loads):
        r = craig_bampton(s.M, s.K, dofs, cutoff_hz=24e3, load_vectors=loads)
        return rel(r.expand(r.coordinates(U0)), U0)

    assert error(retained, s.F_const) < 1e-8
    assert error(s.nl_dofs, s.F_const) < 1e-8
    assert error(s.nl_dofs, ()) > 1e-4


# --------------------------------------------------------------------------- argument checks

@pytest.mark.parametrize("kwargs, match", [
    (dict(cutoff_hz=-5.0), r"cutoff_hz = -5.0: allowed a frequency > 0"),
    (dict(cutoff_hz=0.0), r"cutoff_hz = 0.0: allowed a frequency > 0"),
    (dict(cutoff_hz=float("nan")), r"cutoff_hz = nan"),
    (dict(cutoff_hz=100.0, n_modes=3), r"allowed exactly one of them"),
    (dict(), r"cutoff_hz = None, n_modes = None: allowed exactly one"),
    (dict(n_modes=-1), r"n_modes = -1: allowed an integer 0 ≤ n_modes ≤ 8"),
    (dict(n_modes=9), r"n_modes = 9: allowed an integer 0 ≤ n_modes ≤ 8"),
    (dict(n_modes=2.5), r"n_modes = 2.5"),
    (dict(n_modes=2, load_vectors=np.ones(7)), r"load_vectors has shape \(7,\): allowed \(10,\)"),
])
def test_bad_mode_arguments(kwargs, match):
    M, K = chain(10)
    with pytest.raises(ValueError, match=match):
        craig_bampton(M, K, [0, 5], **kwargs)


@pytest.mark.parametrize("retained, match", [
    ([0, 3, 3], r"retained DOF\(s\) \[3\] given more than once"),
    ([0, 10], r"retained DOF\(s\) \[10\] out of range: allowed 0 ≤ DOF < 10"),
    ([-1, 2], r"retained DOF\(s\) \[-1\] out of range"),
    ([], r"retained has shape \(0,\): allowed a non-empty"),
    ([0.5, 2.0], r"retained has dtype float64: allowed integer"),
])
def test_bad_retained(retained, match):
    M, K = chain(10)
    with pytest.raises(ValueError, match=match):
        craig_bampton(M, K, retained, n_modes=2)


def test_mechanism_and_bad_matrices_are_refused():
    """Two disconnected chains with a DOF retained on one only: the other floats
    once the boundary is fixed, K_ii is singular. Non-symmetric K and mismatched
    shapes are refused too."""
    M1, K1 = chain(6)
    M, K = sla.block_diag(M1, M1), sla.block_diag(K1, K1)
    with pytest.raises(ValueError, match=r"K_ii \(the stiffness with the retained DOFs fixed\) "
                                         r"is (singular|not positive definite)"):
        craig_bampton(M, K, [0], n_modes=2)
    assert craig_bampton(M, K, [0, 6], n_modes=2).n_reduced == 4
    Kn = K.copy()
    Kn[0, 1] *= 1.01
    with pytest.raises(ValueError, match="K is not symmetric"):
        craig_bampton(M, Kn, [0, 6], n_modes=2)
    with pytest.raises(ValueError, match=r"M has shape \(12, 12\) and K \(6, 6\)"):
        craig_bampton(M, K1, [0], n_modes=2)
