"""Taichi kernels of the short journal bearing (installed as ``tgear.kernels.bearing``).

One launch evaluates every bearing of the model (and any number of states per
bearing): the film force on the journal and its Jacobian. The NumPy twin with the
same signatures is :mod:`tgear.reference.bearing`; the physics, the sign
conventions and the sources are in :mod:`tgear.elements.bearing` and docs/architecture.md §5.

Arrays (float64, C-contiguous; ``nb`` bearings, ``m`` states per bearing)
-------------------------------------------------------------------------
params  (nb, 4)      [R, L, C, μ] (m, m, m, Pa·s)
states  (nb, m, 5)   [x, y, ẋ, ẏ, Ω]                      (m, m/s, rad/s)
out     (nb, m, 11)  [F_x, F_y, ∂F/∂(x, y, ẋ, ẏ) row-major, status]
work    (nb, m, 20)  [x, y, ẋ, ẏ, Ω, R, L, C, μ, F_x, F_y, J (8), status]: the packed
                     in-place layout of :func:`force_packed` (one array argument)
tilted states (nb, m, 9)  [x, y, θ_x, θ_y, ẋ, ẏ, θ̇_x, θ̇_y, Ω]
tilted out    (nb, m, 37) [F_x, F_y, M_x, M_y, ∂(F, M)/∂(state[:8]) row-major, status]

status: 0 ok, 1 ε ≥ 1 somewhere on the journal, 2 non-finite input (set here, in
Python, before the launch); rows with status ≠ 0 hold zeros. Taichi is initialised
lazily through :func:`tgear.kernels.runtime.ensure_taichi` at the first call.

Cost: a launch has a fixed part plus a part per array argument, and a parallel
top-level loop adds the thread pool's overhead, large next to the work of a few
bearing states, so small batches run a serial variant of each kernel
(``SERIAL_BELOW_*``; the timings: docs/benchmarks.md).
"""

# no `from __future__ import annotations`: Taichi reads the annotations as objects

import functools
import math

import numpy as np

from tgear.kernels.runtime import _import_taichi, ensure_taichi

ti = _import_taichi()  # import only: no ti.init here

__all__ = ["N_GAUSS", "NZ_MAX", "PACKED_WIDTH", "force_many", "force_packed", "prepare_force_packed",
           "force_tilted_many", "tilted_rule_table"]

#: Gauss–Legendre points on the film zone (the NumPy twin uses the same number).
N_GAUSS = 16
#: columns of the packed in-place array of :func:`force_packed`.
PACKED_WIDTH = 20
#: largest number of axial points of the tilted kernel (size of its local arrays).
NZ_MAX = 64
#: batches with fewer states run the serial kernels.
SERIAL_BELOW_ALIGNED = 1024
SERIAL_BELOW_TILTED = 64

_PI = math.pi

# Gauss–Legendre nodes and weights on [−1, 1], compile-time constants of the kernels
# (no Taichi field: a field is materialised on first use, which Taichi allows on
# the thread of ti.init only — a dashboard's worker thread would fail)
_GL_S, _GL_W = (tuple(float(v) for v in a) for a in np.polynomial.legendre.leggauss(N_GAUSS))

vec11 = ti.types.vector(11, ti.f64)
vec37 = ti.types.vector(37, ti.f64)
vec4 = ti.types.vector(4, ti.f64)


@ti.func
def _zone_map(cm, sm, ca, sa, eps, root):
    """γ at the start of the half turn θ_a (cos ca, sin sa) and the γ span of it."""
    cpa = ca * cm + sa * sm
    spa = sa * cm - ca * sm
    ga = ti.atan2(root * spa, cpa - eps)
    gb = ti.atan2(-root * spa, -cpa - eps)
    span = gb - ga
    if span < 0.0:
        span += 2.0 * _PI
    return ga, span


@ti.func
def _node(ga, span, s, w, cm, sm, eps, root):
    """cos θ, sin θ, q = 1/(1 + ε cos γ) and weight·dφ/dγ at the unit node s."""
    g = ga + span * (s + 1.0) * 0.5
    cg = ti.cos(g)
    sg = ti.sin(g)
    q = 1.0 / (1.0 + eps * cg)
    cphi = (cg + eps) * q
    sphi = root * sg * q
    return cm * cphi - sm * sphi, sm * cphi + cm * sphi, q, 0.5 * span * w * root * q


@ti.func
def _frame(x, y, vx, vy, om, C):
    """Displacement direction, ε, √(1−ε²), 1−ε² and the zone start (cos, sin)."""
    e = ti.sqrt(x * x + y * y)
    cm, sm = 1.0, 0.0
    if e > 0.0:
        cm, sm = x / e, y / e
    eps = e / C
    ome2 = (1.0 - eps) * (1.0 + eps)
    A = om * x - 2.0 * vy
    B = -om * y - 2.0 * vx
    r = ti.sqrt(A * A + B * B)
    ca, sa = -1.0, 0.0
    if r > 0.0:
        ca, sa = -A / r, B / r
    return cm, sm, eps, ti.sqrt(ome2), ome2, A, B, ca, sa


@ti.func
def _aligned_state(R, L, C, mu, x, y, vx, vy, om):
    """[F, ∂F/∂(x, y, ẋ, ẏ), status] of one aligned journal."""
    res = vec11(0.0)
    # test ε itself, as _frame computes it: x² + y² < C² can still round to ε = 1
    if ti.sqrt(x * x + y * y) / C >= 1.0:
        res[10] = 1.0
    else:
        cm, sm, eps, root, ome2, A, B, ca, sa = _frame(x, y, vx, vy, om, C)
        ga, span = _zone_map(cm, sm, ca, sa, eps, root)
        k = mu * R * L * L * L * 0.5
        for j in ti.static(range(N_GAUSS)):
            cth, sth, q, wt = _node(ga, span, _GL_S[j], _GL_W[j], cm, sm, eps, root)
            ih = 1.0 / (C * ome2 * q)
            ih3 = ih * ih * ih
            G = A * sth + B * cth
            wk = k * wt
            res[0] += wk * G * ih3 * cth
            res[1] += wk * G * ih3 * sth
            d = vec4(om * sth * ih3 + 3.0 * G * cth * ih3 * ih,
                     -om * cth * ih3 + 3.0 * G * sth * ih3 * ih,
                     -2.0 * cth * ih3, -2.0 * sth * ih3)
            for c in ti.static(range(4)):
                res[2 + c] += wk * d[c] * cth
                res[6 + c] += wk * d[c] * sth
    return res


@ti.kernel
def _aligned_serial(params: ti.types.ndarray(dtype=ti.f64, ndim=2),
                    states: ti.types.ndarray(dtype=ti.f64, ndim=3),
                    out: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    ti.loop_config(serialize=True)
    for t_ in range(states.shape[0] * states.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // states.shape[1]
        i = t_ % states.shape[1]
        r = _aligned_state(params[b, 0], params[b, 1], params[b, 2], params[b, 3],
                           states[b, i, 0], states[b, i, 1], states[b, i, 2],
                           states[b, i, 3], states[b, i, 4])
        for c in ti.static(range(11)):
            out[b, i, c] = r[c]


@ti.kernel
def _aligned_parallel(params: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      states: ti.types.ndarray(dtype=ti.f64, ndim=3),
                      out: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    for t_ in range(states.shape[0] * states.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // states.shape[1]
        i = t_ % states.shape[1]
        r = _aligned_state(params[b, 0], params[b, 1], params[b, 2], params[b, 3],
                           states[b, i, 0], states[b, i, 1], states[b, i, 2],
                           states[b, i, 3], states[b, i, 4])
        for c in ti.static(range(11)):
            out[b, i, c] = r[c]


def _prepare(params, states, width):
    """Contiguous float64 inputs, shape checks, and the mask of non-finite rows."""
    params = np.ascontiguousarray(params, dtype=np.float64)
    states = np.ascontiguousarray(states, dtype=np.float64)
    if params.ndim != 2 or params.shape[1] != 4:
        raise ValueError(f"params must be (nb, 4) [R, L, C, mu], got {params.shape}")
    if states.ndim != 3 or states.shape[0] != params.shape[0] or states.shape[2] != width:
        raise ValueError(f"states must be ({params.shape[0]}, m, {width}), got {states.shape}")
    if np.isfinite(states).all() and np.isfinite(params).all():
        return params, states, None
    bad = ~(np.isfinite(states).all(axis=2) & np.isfinite(params).all(axis=1)[:, None])
    return params, np.where(bad[..., None], 0.0, states), bad


def _output(out, shape):
    """A fresh output array, or ``out`` checked (float64, C-contiguous, right shape)."""
    if out is None:
        return np.empty(shape)
    if not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == shape
            and out.flags.c_contiguous):
        raise ValueError(f"out must be a C-contiguous float64 array of shape {shape}")
    return out


def _finish(out, bad):
    """Zero the rows with non-finite input and mark them status 2."""
    if bad is not None:
        out[bad] = 0.0
        out[bad, -1] = 2.0
    return out


def force_many(params, states, out=None):
    """Film forces and Jacobians of aligned journals, every bearing in one launch.

    params (nb, 4), states (nb, m, 5) -> out (nb, m, 11) (module docstring).
    ``out`` may be given (float64, C-contiguous, right shape) to avoid an allocation.
    """
    params, states, bad = _prepare(params, states, 5)
    out = _output(out, states.shape[:2] + (11,))
    ensure_taichi()
    n = states.shape[0] * states.shape[1]
    kernel = _aligned_serial if n < SERIAL_BELOW_ALIGNED else _aligned_parallel
    kernel(params, states, out)
    return _finish(out, bad)


@ti.kernel
def _packed_serial(work: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    ti.loop_config(serialize=True)
    for t_ in range(work.shape[0] * work.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // work.shape[1]
        i = t_ % work.shape[1]
        r = _aligned_state(work[b, i, 5], work[b, i, 6], work[b, i, 7], work[b, i, 8],
                           work[b, i, 0], work[b, i, 1], work[b, i, 2], work[b, i, 3],
                           work[b, i, 4])
        for c in ti.static(range(11)):
            work[b, i, 9 + c] = r[c]


@ti.kernel
def _packed_parallel(work: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    for t_ in range(work.shape[0] * work.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // work.shape[1]
        i = t_ % work.shape[1]
        r = _aligned_state(work[b, i, 5], work[b, i, 6], work[b, i, 7], work[b, i, 8],
                           work[b, i, 0], work[b, i, 1], work[b, i, 2], work[b, i, 3],
                           work[b, i, 4])
        for c in ti.static(range(11)):
            work[b, i, 9 + c] = r[c]


def force_packed(work):
    """In-place aligned evaluation of the packed array (nb, m, 20) (module docstring).

    Columns 0–8 are read (state, then the bearing's [R, L, C, μ]); columns 9–19
    are written ([F, J, status], as in :func:`force_many`). One array argument
    makes this the cheapest launch (cheaper than three arrays: docs/benchmarks.md):
    the solver keeps ``work`` and refreshes columns 0–4.
    """
    if not (isinstance(work, np.ndarray) and work.dtype == np.float64 and work.ndim == 3
            and work.shape[2] == PACKED_WIDTH and work.flags.c_contiguous):
        raise ValueError(f"work must be a C-contiguous float64 (nb, m, {PACKED_WIDTH}) array")
    ensure_taichi()
    n = work.shape[0] * work.shape[1]
    kernel = _packed_serial if n < SERIAL_BELOW_ALIGNED else _packed_parallel
    if np.isfinite(work[..., :9]).all():
        kernel(work)
        return work
    bad = ~np.isfinite(work[..., :9]).all(axis=2)
    saved = work[bad, :9].copy()
    work[bad, :9] = 0.0
    kernel(work)
    work[bad, :9] = saved
    work[bad, 9:] = 0.0
    work[bad, 19] = 2.0
    return work


def prepare_force_packed(work):
    """A zero-argument callable doing :func:`force_packed` on this ``work`` array,
    its launch context built once (:func:`tgear.kernels.runtime.prepared_launch`):
    the solver's hot path, which refreshes columns 0–4 of the same array before
    every call. Non-finite inputs take :func:`force_packed`'s guarded path."""
    from .runtime import prepared_launch
    force_packed(work)           # validates the array and compiles the kernel
    n = work.shape[0] * work.shape[1]
    launch = prepared_launch(_packed_serial if n < SERIAL_BELOW_ALIGNED else _packed_parallel,
                             work)
    inputs = work[..., :9]

    def call():
        if np.isfinite(inputs).all():
            launch()
        else:
            force_packed(work)
        return work
    call.prepared = launch.__name__ == "prepared"
    return call


# ---------------------------------------------------------------- tilted journal

def tilted_rule_table(n_theta, n_z):
    """1-D table [s_θ, w_θ (n_theta each), s_z, w_z (n_z each), S (n_z², row-major)].

    Unit Gauss–Legendre rules on [−1, 1]; S_jk = ∫_{−1}^{s_j} ℓ_k(s) ds, the
    integration matrix of the Lagrange basis on the s_z nodes, built from the
    Legendre expansion ℓ_k = Σ_m (m + ½) w_k P_m(s_k) P_m and
    ∫_{−1}^{t} P_m = (P_{m+1}(t) − P_{m−1}(t))/(2m + 1) (m ≥ 1), t + 1 (m = 0).
    A constant of the sizes: made once per (n_theta, n_z), read-only.
    """
    return _rule_table(int(n_theta), int(n_z))


@functools.lru_cache(maxsize=64)
def _rule_table(n_theta: int, n_z: int) -> np.ndarray:
    """:func:`tilted_rule_table` (a pure function of the sizes, remembered)."""
    key = (n_theta, n_z)
    if not (1 <= key[0] and 2 <= key[1] <= NZ_MAX):
        raise ValueError(f"need n_theta >= 1 and 2 <= n_z <= {NZ_MAX}, got {key}")
    leg = np.polynomial.legendre
    st, wt = leg.leggauss(key[0])
    sz, wz = leg.leggauss(key[1])
    n = key[1]
    P = np.stack([leg.legval(sz, np.eye(n + 1)[m]) for m in range(n + 1)])  # P_m(s_j)
    anti = np.empty((n, n))
    anti[0] = sz + 1
    for m in range(1, n):
        anti[m] = (P[m + 1] - P[m - 1]) / (2 * m + 1)
    coef = (np.arange(n)[:, None] + 0.5) * wz[None, :] * P[:n]  # (m, k)
    S = anti.T @ coef
    table = np.concatenate([st, wt, sz, wz, S.ravel()])
    table.setflags(write=False)
    return table


@ti.func
def _tilted_state(R, L, C, mu, s, rules: ti.template(), nt, nz):
    """[F, M, ∂(F, M)/∂(x, y, θx, θy, ẋ, ẏ, θ̇x, θ̇y), status] of one tilted journal."""
    res = vec37(0.0)
    hl = 0.5 * L
    x, y, tx, ty, vx, vy, vtx, vty, om = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8]
    ea = (x + ty * hl) ** 2 + (y - tx * hl) ** 2
    eb = (x - ty * hl) ** 2 + (y + tx * hl) ** 2
    if ti.sqrt(ti.max(ea, eb)) / C >= 1.0 or ti.sqrt(x * x + y * y) / C >= 1.0:
        res[36] = 1.0
    else:
        cm, sm, eps, root, ome2, A, B, ca, sa = _frame(x, y, vx, vy, om, C)
        u3 = ti.Vector.zero(ti.f64, NZ_MAX)
        u4 = ti.Vector.zero(ti.f64, NZ_MAX)
        zt = 2 * nt  # offset of the z rule in the table
        for half in range(2):
            sgn = 1.0 - 2.0 * half
            ga, span = _zone_map(cm, sm, sgn * ca, sgn * sa, eps, root)
            for i in range(nt):
                cth, sth, q, wt = _node(ga, span, rules[i], rules[nt + i], cm, sm, eps, root)
                h0 = C * ome2 * q
                h1 = tx * sth - ty * cth
                # E_n = Σ w z^n / h³, D_n = Σ w z^n (−3/h⁴)
                e0, e1, e2 = 0.0, 0.0, 0.0
                d0, d1, d2, d3 = 0.0, 0.0, 0.0, 0.0
                for k in range(nz):
                    z = hl * rules[zt + k]
                    ih = 1.0 / (h0 + h1 * z)
                    u3[k] = ih * ih * ih
                    u4[k] = -3.0 * u3[k] * ih
                    w = hl * rules[zt + nz + k]
                    e0 += w * u3[k]
                    e1 += w * z * u3[k]
                    e2 += w * z * z * u3[k]
                    d0 += w * u4[k]
                    d1 += w * z * u4[k]
                    d2 += w * z * z * u4[k]
                    d3 += w * z * z * z * u4[k]
                G0 = om * (x * sth - y * cth) - 2.0 * (vx * cth + vy * sth)
                G1 = om * (tx * cth + ty * sth) - 2.0 * (vty * cth - vtx * sth)
                r1, r2 = e1 / e0, e2 / e0
                dr1 = ti.Vector([(d1 * e0 - e1 * d0) / (e0 * e0), (d2 * e0 - e1 * d1) / (e0 * e0)])
                dr2 = ti.Vector([(d2 * e0 - e2 * d0) / (e0 * e0), (d3 * e0 - e2 * d1) / (e0 * e0)])
                for j in range(nz):
                    zj = hl * rules[zt + j]
                    m0, m1, m2 = 0.0, 0.0, 0.0
                    n0, n1, n2, n3 = 0.0, 0.0, 0.0, 0.0
                    for k in range(nz):
                        z = hl * rules[zt + k]
                        sk = hl * rules[zt + 2 * nz + j * nz + k]
                        m0 += sk * u3[k]
                        m1 += sk * z * u3[k]
                        m2 += sk * z * z * u3[k]
                        n0 += sk * u4[k]
                        n1 += sk * z * u4[k]
                        n2 += sk * z * z * u4[k]
                        n3 += sk * z * z * z * u4[k]
                    beta = m1 - m0 * r1
                    gam = m2 - m0 * r2
                    db = ti.Vector([n1 - n0 * r1 - m0 * dr1[0], n2 - n1 * r1 - m0 * dr1[1]])
                    dg = ti.Vector([n2 - n0 * r2 - m0 * dr2[0], n3 - n1 * r2 - m0 * dr2[1]])
                    p = 6.0 * mu * (G0 * beta + 0.5 * G1 * gam)
                    if p > 0.0:
                        ph0 = 6.0 * mu * (G0 * db[0] + 0.5 * G1 * dg[0])  # ∂p/∂h0
                        ph1 = 6.0 * mu * (G0 * db[1] + 0.5 * G1 * dg[1])  # ∂p/∂h1
                        b6 = 6.0 * mu * beta
                        g3 = 3.0 * mu * gam
                        dp = ti.Vector([b6 * om * sth - ph0 * cth, -b6 * om * cth - ph0 * sth,
                                        g3 * om * cth + ph1 * sth, g3 * om * sth - ph1 * cth,
                                        -2.0 * b6 * cth, -2.0 * b6 * sth,
                                        2.0 * g3 * sth, -2.0 * g3 * cth])
                        wa = R * wt * hl * rules[zt + nz + j]
                        kern = vec4(-cth, -sth, zj * sth, -zj * cth) * wa
                        for r in ti.static(range(4)):
                            res[r] += kern[r] * p
                            for c in ti.static(range(8)):
                                res[4 + 8 * r + c] += kern[r] * dp[c]
    return res


@ti.func
def _tilted_row(params: ti.template(), states: ti.template(), out: ti.template(),
                rules: ti.template(), nt, nz, b, i):
    s = ti.Vector([states[b, i, c] for c in ti.static(range(9))])
    r = _tilted_state(params[b, 0], params[b, 1], params[b, 2], params[b, 3], s, rules, nt, nz)
    for c in range(37):
        out[b, i, c] = r[c]


@ti.kernel
def _tilted_serial(params: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   states: ti.types.ndarray(dtype=ti.f64, ndim=3),
                   out: ti.types.ndarray(dtype=ti.f64, ndim=3),
                   rules: ti.types.ndarray(dtype=ti.f64, ndim=1), nt: ti.i32, nz: ti.i32):
    ti.loop_config(serialize=True)
    for t_ in range(states.shape[0] * states.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // states.shape[1]
        i = t_ % states.shape[1]
        _tilted_row(params, states, out, rules, nt, nz, b, i)


@ti.kernel
def _tilted_parallel(params: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     states: ti.types.ndarray(dtype=ti.f64, ndim=3),
                     out: ti.types.ndarray(dtype=ti.f64, ndim=3),
                     rules: ti.types.ndarray(dtype=ti.f64, ndim=1), nt: ti.i32, nz: ti.i32):
    ti.loop_config(block_dim=1)
    for t_ in range(states.shape[0] * states.shape[1]):   # the (b, i) pairs, row-major
        b = t_ // states.shape[1]
        i = t_ % states.shape[1]
        _tilted_row(params, states, out, rules, nt, nz, b, i)


def force_tilted_many(params, states, n_theta, n_z, out=None):
    """Forces, moments and 4×8 Jacobians of tilted journals, every bearing in one launch.

    params (nb, 4), states (nb, m, 9) -> out (nb, m, 37) (module docstring);
    ``n_theta`` Gauss points on each half turn, ``n_z`` (≤ NZ_MAX) along the axis.
    """
    table = tilted_rule_table(n_theta, n_z)
    params, states, bad = _prepare(params, states, 9)
    out = _output(out, states.shape[:2] + (37,))
    ensure_taichi()
    n = states.shape[0] * states.shape[1]
    kernel = _tilted_serial if n < SERIAL_BELOW_TILTED else _tilted_parallel
    kernel(params, states, out, table, int(n_theta), int(n_z))
    return _finish(out, bad)
