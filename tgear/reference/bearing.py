"""NumPy twin of ``tgear.kernels.bearing``: short-bearing film forces and Jacobians.

Same signatures as the kernels, written independently and vectorised over states
and quadrature nodes; it is the oracle the kernels are tested against.

Arrays (SI; ``nb`` bearings, ``m`` states per bearing)
-------------------------------------------------------
params  (nb, 4)      [R, L, C, μ]: radius, length, radial clearance (m), viscosity (Pa·s)
states  (nb, m, 5)   [x, y, ẋ, ẏ, Ω] (aligned); journal centre relative to the bearing
                     centre (m), its velocity (m/s), journal speed (rad/s, > 0 from +x to +y)
out     (nb, m, 11)  [F_x, F_y, J (2×4 row-major, ∂F/∂(x, y, ẋ, ẏ)), status]
work    (nb, m, 20)  packed in-place layout [x, y, ẋ, ẏ, Ω, R, L, C, μ, F, J (8), status]
tilted states (nb, m, 9)  [x, y, θ_x, θ_y, ẋ, ẏ, θ̇_x, θ̇_y, Ω]
tilted out    (nb, m, 37) [F_x, F_y, M_x, M_y, J (4×8 row-major), status]

F is the film force ON THE JOURNAL; the housing gets −F. status: 0 ok, 1 the journal
touches or crosses the clearance circle (ε ≥ 1 somewhere), 2 a non-finite input;
rows with status ≠ 0 hold zeros.

Model (docs/architecture.md §5): h = C − x cos θ − y sin θ, G = A sin θ + B cos θ with
A = Ωx − 2ẏ, B = −Ωy − 2ẋ, F = (μ R L³/2) ∫_{G<0} (G/h³)(cos θ, sin θ) dθ, the
zone G < 0 being θ ∈ (π − ψ, 2π − ψ), ψ = atan2(B, A). The zone is integrated in
the Sommerfeld variable γ (1 − ε cos φ = (1 − ε²)/(1 + ε cos γ), φ = θ − θ_min),
in which the integrand G cos θ / h³ dθ is a trigonometric polynomial of degree 2
(degree 3 for the Jacobian): Gauss–Legendre in γ converges like an entire function.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["N_GAUSS", "force_many", "force_packed", "prepare_force_packed", "aligned_force", "force_tilted_many",
           "tilted_rules", "lagrange_integration_matrix"]

#: Gauss–Legendre points on the film zone (the kernel uses the same number).
N_GAUSS = 16
_CHUNK = 128  # states per vectorised block of the tilted twin


def _status(params, states):
    """0 ok / 2 non-finite, per state (nb, m)."""
    ok_p = np.isfinite(params).all(axis=-1)[:, None]
    ok_s = np.isfinite(states).all(axis=-1)
    return np.where(ok_p & ok_s, 0, 2)


def _unit_or_x(x, y):
    """Direction (cos θ_m, sin θ_m) of the journal displacement; +x when centred."""
    e = np.hypot(x, y)
    safe = np.where(e > 0, e, 1.0)
    return np.where(e > 0, x / safe, 1.0), np.where(e > 0, y / safe, 0.0), e


def _gamma_of_phi(cphi, sphi, eps):
    """Sommerfeld angle γ(φ): cos γ ∝ cos φ − ε, sin γ ∝ √(1 − ε²) sin φ."""
    return np.arctan2(np.sqrt((1 - eps) * (1 + eps)) * sphi, cphi - eps)


@functools.lru_cache(maxsize=None)
def gauss_legendre(n: int) -> tuple:
    """Gauss–Legendre nodes and weights on [−1, 1] (read-only, cached: NumPy's
    ``leggauss`` called each time would be a large share of a static bearing
    evaluation)."""
    s, w = np.polynomial.legendre.leggauss(int(n))
    s.flags.writeable = w.flags.writeable = False
    return s, w


def _zone_start(A, B):
    """(cos, sin) of the zone start θ_a = π − ψ, ψ = atan2(B, A); θ_a = π if A = B = 0."""
    r = np.hypot(A, B)
    safe = np.where(r > 0, r, 1.0)
    return np.where(r > 0, -A / safe, -1.0), np.where(r > 0, B / safe, 0.0)


def _half_turn_nodes(ca, sa, cm, sm, eps, n):
    """Nodes of the half turn starting at θ_a, mapped through γ; arrays [..., n].

    Returns cos θ, sin θ, 1/(1 + ε cos γ) and the weight w·dφ/dγ (dθ = dφ).
    """
    s, w = gauss_legendre(n)
    cphi_a, sphi_a = ca * cm + sa * sm, sa * cm - ca * sm  # φ_a = θ_a − θ_m
    g_a = _gamma_of_phi(cphi_a, sphi_a, eps)
    g_b = _gamma_of_phi(-cphi_a, -sphi_a, eps)  # φ_b = φ_a + π
    span = np.mod(g_b - g_a, 2 * np.pi)
    gam = g_a[..., None] + span[..., None] * (s + 1) / 2
    e = eps[..., None]
    q = 1.0 / (1 + e * np.cos(gam))
    root = np.sqrt((1 - e) * (1 + e))
    cphi, sphi = (np.cos(gam) + e) * q, root * np.sin(gam) * q
    cth = cm[..., None] * cphi - sm[..., None] * sphi
    sth = sm[..., None] * cphi + cm[..., None] * sphi
    wt = span[..., None] / 2 * w * root * q
    return cth, sth, q, wt


def aligned_force(params, states, n_gauss):
    """Aligned short bearing with ``n_gauss`` points on the zone: out (nb, m, 11)."""
    params = np.asarray(params, dtype=float)
    states = np.asarray(states, dtype=float)
    status = _status(params, states)
    st = np.where(status[..., None] == 0, states, 0.0)
    x, y, vx, vy, om = np.moveaxis(st, -1, 0)
    R, L, C, mu = (params[:, k][:, None] for k in range(4))
    cm, sm, e = _unit_or_x(x, y)
    eps = e / C
    status = np.where((status == 0) & (eps >= 1), 1, status)
    eps = np.where(status == 0, eps, 0.0)
    A, B = om * x - 2 * vy, -om * y - 2 * vx
    ca, sa = _zone_start(A, B)
    cth, sth, q, wt = _half_turn_nodes(ca, sa, cm, sm, eps, n_gauss)
    h = C[..., None] * ((1 - eps) * (1 + eps))[..., None] * q
    G = A[..., None] * sth + B[..., None] * cth
    dG = np.stack([om[..., None] * sth, -om[..., None] * cth, -2 * cth, -2 * sth])
    dh = np.stack([-cth, -sth, 0 * cth, 0 * cth])
    f = G / h**3
    df = dG / h**3 - 3 * G * dh / h**4
    k = (mu * R * L**3 / 2)
    out = np.zeros(states.shape[:-1] + (11,))
    out[..., 0] = k * np.sum(wt * f * cth, -1)
    out[..., 1] = k * np.sum(wt * f * sth, -1)
    out[..., 2:6] = k[..., None] * np.moveaxis(np.sum(wt * df * cth, -1), 0, -1)
    out[..., 6:10] = k[..., None] * np.moveaxis(np.sum(wt * df * sth, -1), 0, -1)
    out[status != 0] = 0.0
    out[..., 10] = status
    return out


def force_many(params, states, out=None):
    """Twin of ``tgear.kernels.bearing.force_many``: (nb, 4), (nb, m, 5) -> (nb, m, 11)."""
    res = aligned_force(params, states, N_GAUSS)
    if out is None:
        return res
    out[...] = res
    return out


def force_packed(work):
    """Twin of ``tgear.kernels.bearing.force_packed``: in place on (nb, m, 20)."""
    flat = work.reshape(-1, 20)  # every row carries its own bearing parameters
    res = aligned_force(flat[:, 5:9], flat[:, None, :5], N_GAUSS)
    work[..., 9:] = res.reshape(work.shape[:2] + (11,))
    return work


# ---------------------------------------------------------------- tilted journal

def lagrange_integration_matrix(nodes):
    """S_jk = ∫_{-1}^{s_j} ℓ_k(s) ds for the Lagrange basis ℓ_k on ``nodes`` in [−1, 1].

    Each integral is an n-point Gauss–Legendre sum on [−1, s_j] (exact: ℓ_k has
    degree n − 1), ℓ_k evaluated in barycentric form.
    """
    nodes = np.asarray(nodes, dtype=float)
    n = nodes.size
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    bw = 1.0 / np.prod(diff, axis=1)  # barycentric weights
    g, gw = gauss_legendre(n)
    S = np.empty((n, n))
    for j, sj in enumerate(nodes):
        t = -1 + (sj + 1) * (g + 1) / 2
        d = t[:, None] - nodes[None, :]
        lag = (bw / d) / np.sum(bw / d, axis=1, keepdims=True)
        S[j] = (sj + 1) / 2 * gw @ lag
    return S


def prepare_force_packed(work):
    """Twin of ``tgear.kernels.bearing.prepare_force_packed``: a callable doing
    :func:`force_packed` on ``work``."""
    return lambda: force_packed(work)


def tilted_rules(n_theta, n_z):
    """Unit rules: (θ nodes s, weights w) on [−1, 1] (n_theta) and (z nodes, weights, S)."""
    s, w = gauss_legendre(n_theta)
    zs, zw = gauss_legendre(n_z)
    return s, w, zs, zw, lagrange_integration_matrix(zs)


def _tilted_theta_nodes(x, y, vx, vy, om, eps, n_theta):
    """2·n_theta θ nodes: the mid-plane zone (as aligned) then the complementary half."""
    cm, sm, _ = _unit_or_x(x, y)
    ca, sa = _zone_start(om * x - 2 * vy, -om * y - 2 * vx)
    first = _half_turn_nodes(ca, sa, cm, sm, eps, n_theta)
    second = _half_turn_nodes(-ca, -sa, cm, sm, eps, n_theta)
    return [np.concatenate(pair, axis=-1) for pair in zip(first, second)]


def _end_eccentricity(x, y, tx, ty, L, C):
    """max over z = ±L/2 of |(x + θ_y z, y − θ_x z)| / C (the film is thinnest at an end)."""
    a = np.hypot(x + ty * L / 2, y - tx * L / 2)
    b = np.hypot(x - ty * L / 2, y + tx * L / 2)
    return np.maximum(a, b) / C


def _line_solution(h, zk, hl, S, zw):
    """Per θ-line weights of p: p_j = 6μ (G0 β_j + G1 γ_j / 2), and ∂β, ∂γ / ∂(h0, h1).

    On a θ-line p' = (c1 + 6μ(G0 z + G1 z²/2)) / h³ with p(±L/2) = 0 and
    h = h0 + h1 z. With M_jn = Σ_k S_jk z_k^n / h_k³ and E_n = Σ_k w_k z_k^n / h_k³
    (S, w the integration matrix and weights on [−L/2, L/2]):
    β_j = M_j1 − M_j0 E1/E0, γ_j = M_j2 − M_j0 E2/E0.
    h: [..., n_z]; zk: z nodes; hl = L/2; S, zw: the unit rule on [−1, 1].
    Returns β, ∂β/∂h0, ∂β/∂h1, γ, ∂γ/∂h0, ∂γ/∂h1.
    """
    def M(g):
        return hl * np.einsum("jk,...k->...j", S, g)

    def E(g):
        return hl * np.sum(zw * g, axis=-1, keepdims=True)

    u3, u4 = 1.0 / h**3, -3.0 / h**4  # ∂(z^n/h³)/∂h0 = −3 z^n/h⁴, ∂/∂h1 = −3 z^(n+1)/h⁴
    mom = [M(zk**n * u3) for n in range(3)]
    end = [E(zk**n * u3) for n in range(3)]
    dmom = [M(zk**n * u4) for n in range(4)]
    dend = [E(zk**n * u4) for n in range(4)]

    def combo(n, d):
        r = end[n] / end[0]
        if d is None:
            return mom[n] - mom[0] * r
        dr = (dend[n + d] * end[0] - end[n] * dend[d]) / end[0] ** 2
        return dmom[n + d] - dmom[d] * r - mom[0] * dr

    return [combo(n, d) for n in (1, 2) for d in (None, 0, 1)]


def _tilted_one(params, st, n_theta, n_z):
    """Tilted journal for one flattened batch: params (n, 4), st (n, 9) -> (n, 36)."""
    R, L, C, mu = (params[:, k, None, None] for k in range(4))
    x, y, tx, ty, vx, vy, vtx, vty, om = (st[:, k, None, None] for k in range(9))
    eps_mid = np.hypot(st[:, 0], st[:, 1]) / params[:, 2]
    nodes = _tilted_theta_nodes(st[:, 0], st[:, 1], st[:, 4], st[:, 5], st[:, 8],
                                eps_mid, n_theta)
    cth, sth, q, wt = (a[..., None] for a in nodes)  # (n, 2 n_theta, 1)
    _, _, zs, zw, S = tilted_rules(n_theta, n_z)
    zk = L / 2 * zs  # (n, 1, n_z)
    h0 = C * ((1 - eps_mid) * (1 + eps_mid))[:, None, None] * q
    h1 = tx * sth - ty * cth
    beta, b0, b1, gam, g0, g1 = _line_solution(h0 + h1 * zk, zk, L / 2, S, zw)
    G0 = om * (x * sth - y * cth) - 2 * (vx * cth + vy * sth)
    G1 = om * (tx * cth + ty * sth) - 2 * (vty * cth - vtx * sth)
    p = 6 * mu * (G0 * beta + G1 * gam / 2)
    zero = 0 * cth
    # ∂/∂(x, y, θx, θy, ẋ, ẏ, θ̇x, θ̇y) of G0, G1, h0, h1
    dG0 = [om * sth, -om * cth, zero, zero, -2 * cth, -2 * sth, zero, zero]
    dG1 = [zero, zero, om * cth, om * sth, zero, zero, 2 * sth, -2 * cth]
    dh0 = [-cth, -sth, zero, zero, zero, zero, zero, zero]
    dh1 = [zero, zero, sth, -cth, zero, zero, zero, zero]
    dp = np.stack([6 * mu * (dG0[i] * beta + dG1[i] * gam / 2
                             + G0 * (b0 * dh0[i] + b1 * dh1[i])
                             + G1 / 2 * (g0 * dh0[i] + g1 * dh1[i])) for i in range(8)])
    on = p > 0
    wgt = R * wt * (L / 2 * zw)  # dA weights (n, 2 n_theta, n_z)
    kern = np.stack([-cth + 0 * zk, -sth + 0 * zk, zk * sth, -zk * cth])  # F, M per unit p dA
    res = np.empty((st.shape[0], 36))
    res[:, :4] = np.sum(wgt * kern * np.where(on, p, 0.0), axis=(-2, -1)).T
    J = np.einsum("rnab,inab->nri", wgt * kern, np.where(on, dp, 0.0))
    res[:, 4:] = J.reshape(st.shape[0], 32)
    return res


def force_tilted_many(params, states, n_theta, n_z, out=None):
    """Twin of ``tgear.kernels.bearing.force_tilted_many``: (nb, 4), (nb, m, 9) -> (nb, m, 37).

    Short-bearing Reynolds equation with a z-dependent film, on each θ-line
    ∂/∂z(h³ ∂p/∂z) = 6μ G(θ, z), p(±L/2) = 0, with h = C − x(z) cos θ − y(z) sin θ,
    x(z) = x + θ_y z, y(z) = y − θ_x z, G = Ω ∂h/∂θ + 2 ∂h/∂t, solved exactly for
    the nodal values of p by spectral integration in z (``n_z`` Gauss points), then
    p ← max(p, 0) and F = −∫∫ p (cos θ, sin θ) R dθ dz,
    M = ∫∫ z ẑ × dF = (∫∫ z p sin θ R dθ dz, −∫∫ z p cos θ R dθ dz).
    θ: ``n_theta`` Gauss points on the mid-plane film zone and as many on the other
    half turn, both in the mid-plane Sommerfeld variable γ.
    """
    params = np.asarray(params, dtype=float)
    states = np.asarray(states, dtype=float)
    nb, m = states.shape[:2]
    status = _status(params, states)
    st = np.where(status[..., None] == 0, states, 0.0)
    pr = np.broadcast_to(params[:, None, :], (nb, m, 4)).reshape(-1, 4)
    st = st.reshape(-1, 9)
    eps_end = _end_eccentricity(st[:, 0], st[:, 1], st[:, 2], st[:, 3], pr[:, 1], pr[:, 2])
    status = status.reshape(-1)
    status = np.where((status == 0) & (eps_end >= 1), 1, status)
    st[status != 0] = 0.0
    res = np.zeros((nb * m, 37))
    for a in range(0, nb * m, _CHUNK):  # bounded memory: (chunk, 2 n_theta, n_z) arrays
        res[a:a + _CHUNK, :36] = _tilted_one(pr[a:a + _CHUNK], st[a:a + _CHUNK], n_theta, n_z)
    res[status != 0] = 0.0
    res[:, 36] = status
    res = res.reshape(nb, m, 37)
    if out is None:
        return res
    out[...] = res
    return out
