"""Taichi kernel of the compiled steps: every step of a chunk of steps, Newton
iterations, contact-event sub-steps and restarts included, for B speeds in one
launch — one speed per thread, its matrices in that core's cache.

The algorithm is the one-speed step's (:class:`tgear.dynamics.integrator.
CondensedNewmark` over :func:`tgear.dynamics.events.substeps`): Newmark's average
acceleration with the linear structure condensed onto the nonlinear DOFs,

    x = x_lin − Z f_S(x_S, v_S),   g(x_S) = x_S − x_S,lin + Y f_S = 0,

Newton on g with the tangents J = U D Uᵀ and the Woodbury solve
N⁻¹ v = v − Y U D (I + G D)⁻¹ Uᵀ v (G = Uᵀ Y U), the first iterate from the
step linearised at the speed's last solution. Bathe, *Finite Element
Procedures*, §9.2.4 (Newmark) and §9.5 (Newton on the incremental equations);
Woodbury, *Inverting modified matrices* (1950). The one-speed steps and this
kernel give the same trajectories to rounding (tests/test_march.py); the
kernel's NumPy twin is :mod:`tgear.reference.march`.

Why one kernel: stepped from Python, each step of each speed is a chain of
small NumPy calls, and a batch's step matrices stream from memory (they exceed
the cache for a batch of reduced speeds). Here each thread keeps its speed's
matrices in its core's cache across the chunk, and Python is called once a
revolution (docs/benchmarks.md).

Arrays (float64 unless said; B speeds, K step lengths, n coordinates, s
nonlinear DOFs, r the tangent basis, m_r the mesh's part of it, n_b journals,
n_r imbalance rows, n_k contact lines)
--------------------------------------------------------------------------
stepm (B, K, n, 2n + 1 + 2 n_r + s): per step length [P Q | A⁻¹ F | the
    imbalance columns of A⁻¹ (×amplitude) | Z = A⁻¹ P] row by row
    (:class:`tgear.dynamics.batch._Stacked`); Y = Z[nl].
YU (B, K, s, r), G (B, K, r, r): the low-rank Newton matrices.
coef (B, K, 4): [h, c0 = 1/(β h²), c1 = γ/(β h), the step length in Δt].
sysm (B, n, 3n + 1): [M⁻¹ | C | K | F_const] (the restarts' accelerations).
unb (B, max(n_r, 1), 5): [i_x, i_y, m e Ω², phase, Ω] of each imbalance row.
spd (B, 2): [ω1, Δt].
Qm (max(n_m, 1), max(m_r, 1)): the mesh's tangent basis;
Wt (max(m_r², 1), max(P, 1)): the per-slice outer products
    (:meth:`tgear.elements.mesh.GearMesh._slice_products`), transposed: a column per
    slice sum.
ix (i32, s + 2 n_j + 2): [nl | journal (u_x, u_y) coordinates | pinion θ_z,
    gear θ_z coordinates].
sched (spm, 1 + 6 E): per step of the mesh period [sub-steps, (key, u0, u,
    time shift, restart offset, restart kind (0 none, 1 event, 2 step end)) × E]
    in units of Δt (:meth:`tgear.dynamics.setup.DynamicSetup.step_events`).
state (B, 3, n): U, V, A.
Lv (B, K, 3, s): per step length, x_S, v_S, f_S of the last solution;
Lm (B, K, 3, r, r): its D, the LU factors of I + G D and, in the first row
    of the third, their row interchanges (LAPACK getrf's convention);
    Lj (B, K, max(n_b, 1), 4): J_v.
ctrl (i32, B, 4 + K): [active, status, Newton evaluations, previous step
    length's key, has a linearisation (K)]. Status: 0 stepping, 1 a journal on
    the clearance circle at a restart, 2 Newton did not converge (or a journal
    on the circle in every iterate).
scr (B, L): scratch (:func:`scratch_size`).
wm, io, bp: the forces kernel's arrays for B states (:mod:`tgear.kernels.forces`).
out (B, N_max, n_out): per step [t, F_mesh, transmission error, film forces
    (2 n_j; zero for linear bearings), journal positions (2 n_j), journal
    velocities (2 n_j), contact
    loss, force per line (n_k), the largest F_mesh at the step's events (or
    −1e300)] (:func:`tgear.dynamics.march.out_layout`).
pi (i32): [n0, N, spm, max_iter, n, s, r, m_r, n_m, n_b, n_r, K, n_k, P, E, n_out,
    n_j (the journals: n_b, or the model's bearings when they are linear)];
pf: [β, γ, tol, clearance, R_b1, R_b2].

A non-finite state is not tested here (Taichi's fast math): the caller tests
the states after each launch.
"""

# no `from __future__ import annotations`: Taichi reads the annotations as objects

from dataclasses import dataclass, fields

import numpy as np

from tgear.kernels.runtime import _import_taichi, lazy_build

ti = _import_taichi()  # import only: no ti.init here

__all__ = ["march", "MarchArrays", "step_columns", "scratch_size", "PI", "PF"]

PI = {name: i for i, name in enumerate(
    ("n0", "N", "spm", "max_iter", "n", "s", "r", "rm", "nm", "nb", "nr", "K", "nk", "P",
     "E", "n_out", "nj"))}
PF = {name: i for i, name in enumerate(("beta", "gamma", "tol", "scale", "rb1", "rb2"))}


#: iterations of the outer loop per speed (see the kernel)
TASK = 512


def scratch_size(n: int, s: int, r: int, nb: int) -> int:
    """Length of a speed's scratch row: 5 n + 12 s + 4 r + 4 r² + 8 n_b."""
    return 5 * n + 12 * s + 4 * r + 4 * r * r + 8 * nb


@dataclass
class MarchArrays:
    """The kernel's inputs, state and outputs by name, in the kernel's argument
    order (the module docstring describes each); ``has_mesh``: the batch has a
    nonlinear mesh. Its NumPy twin takes the same object."""

    stepm: np.ndarray
    YU: np.ndarray
    G: np.ndarray
    coef: np.ndarray
    sysm: np.ndarray
    unb: np.ndarray
    spd: np.ndarray
    Qm: np.ndarray
    Wt: np.ndarray
    ix: np.ndarray
    sched: np.ndarray
    state: np.ndarray
    Lv: np.ndarray
    Lm: np.ndarray
    Lj: np.ndarray
    ctrl: np.ndarray
    scr: np.ndarray
    wm: np.ndarray
    io: np.ndarray
    bp: np.ndarray
    out: np.ndarray
    pi: np.ndarray
    pf: np.ndarray
    has_mesh: bool

    def args(self) -> tuple:
        """The fields in the kernel's argument order."""
        return tuple(getattr(self, f.name) for f in fields(self))


def step_columns(n: int, nr: int, s: int) -> dict:
    """The column blocks of a row of ``stepm`` (module docstring): P Q (2n), A⁻¹F
    (1), the imbalance columns (2 n_r), Z (s), as slices; the kernel reads them at
    these offsets."""
    o = {"PQ": slice(0, 2 * n), "AF": slice(2 * n, 2 * n + 1),
         "H": slice(2 * n + 1, 2 * n + 1 + 2 * nr), "Z": slice(2 * n + 1 + 2 * nr, 2 * n + 1 + 2 * nr + s)}
    o["width"] = 2 * n + 1 + 2 * nr + s
    return o


def march(a: MarchArrays):
    """Run the chunk of steps ``a.pi[0]`` … ``a.pi[0] + a.pi[1] − 1`` (module docstring)."""
    _get_kernel()(*a.args())


def _build():
    from . import forces as forces_kernels
    from . import mesh as mesh_kernels
    f64, i32 = ti.f64, ti.i32
    body = mesh_kernels._get_kernel()
    row_layout, out_row = body.row_layout, body.out_row
    state_forces = forces_kernels._get_kernel().state_forces
    nd1 = ti.types.ndarray(dtype=f64, ndim=1)
    nd2 = ti.types.ndarray(dtype=f64, ndim=2)
    nd3 = ti.types.ndarray(dtype=f64, ndim=3)
    nd4 = ti.types.ndarray(dtype=f64, ndim=4)
    nd5 = ti.types.ndarray(dtype=f64, ndim=5)
    ni1 = ti.types.ndarray(dtype=i32, ndim=1)
    ni2 = ti.types.ndarray(dtype=i32, ndim=2)

    @ti.kernel
    def kernel(stepm: nd4, YU: nd4, G: nd4, coef: nd3, sysm: nd3, unb: nd3, spd: nd2,
               Qm: nd2, Wt: nd2, ix: ni1, sched: nd2, state: nd3, Lv: nd4, Lm: nd5,
               Lj: nd4, ctrl: ni2, scr: nd2, wm: nd1, io: nd2, bp: nd2, out: nd3,
               pi: ni1, pf: nd1, has_mesh: ti.template()):
        B = state.shape[0]
        n0, N, spm, max_iter = pi[0], pi[1], pi[2], pi[3]
        n, s, r, rm, nm, nb, nr = pi[4], pi[5], pi[6], pi[7], pi[8], pi[9], pi[10]
        nk, P, n_out, nj = pi[12], pi[13], pi[15], pi[16]
        beta, gamma, tol, scale, rb1, rb2 = pf[0], pf[1], pf[2], pf[3], pf[4], pf[5]
        # scratch offsets (scratch_size)
        o_xt, o_vt, o_xl, o_xn, o_F = 0, n, 2 * n, 3 * n, 4 * n
        o_sl = 5 * n                      # x_S,lin
        o_ts, o_vs, o_x, o_v = o_sl + s, o_sl + 2 * s, o_sl + 3 * s, o_sl + 4 * s
        o_res, o_fs, o_bx, o_bf = o_sl + 5 * s, o_sl + 6 * s, o_sl + 7 * s, o_sl + 8 * s
        o_rv, o_tmp, o_st = o_sl + 9 * s, o_sl + 10 * s, o_sl + 11 * s
        o_w1 = o_sl + 12 * s
        o_w2 = o_w1 + r
        # io layout (tgear.kernels.forces.io_layout)
        io_x, io_v, io_f = 2, 2 + s, 2 + 2 * s
        io_J = io_f + s
        io_film = io_J + 8 * nb
        io_st = io_film + 2 * nb + nb
        c_Z = 2 * n + 1 + 2 * nr          # column of Z in stepm rows
        # one speed per task of the thread pool: Taichi 1.7's CPU range-for hands
        # its threads tasks of 512 iterations (loop_config(block_dim) is not
        # applied there; measured: 2 heavy iterations ran on one thread)
        for t_ in range(B * TASK):
            b = t_ // TASK
            if t_ % TASK == 0 and ctrl[b, 0] != 0 and ctrl[b, 1] == 0:
                om, dt = spd[b, 0], spd[b, 1]
                for q in range(N):
                    if ctrl[b, 1] == 0:
                        nn = n0 + q
                        p_ = nn % spm
                        nsub = ti.cast(sched[p_, 0], i32)
                        t0 = nn * dt
                        peak = -1e300
                        for e in range(nsub):
                            if ctrl[b, 1] == 0:
                                so = 1 + 6 * e
                                k = ti.cast(sched[p_, so], i32)
                                u0, u1 = sched[p_, so + 1], sched[p_, so + 2]
                                shift, roff = sched[p_, so + 3], sched[p_, so + 4]
                                kind = ti.cast(sched[p_, so + 5], i32)
                                h = (u1 - u0) * dt
                                t_new = t0 + u0 * dt + h
                                # phase 0: the step; phase 1: the restart after it. One
                                # call of newton (the force evaluation inlined once:
                                # each inlined copy adds much to the compilation)
                                for phase in range(2):
                                    go = 0
                                    t_eval = t_new + shift * dt
                                    if phase == 0:
                                        go = 1
                                        # ---- predictor and the linear part of the step
                                        for i in range(n):
                                            U, V, A = state[b, 0, i], state[b, 1, i], state[b, 2, i]
                                            scr[b, o_xt + i] = U + h * V + (0.5 - beta) * h * h * A
                                            scr[b, o_vt + i] = V + (1.0 - gamma) * h * A
                                        for rr in range(nr):   # the imbalance at t_new (o_F: free here)
                                            ang = unb[b, rr, 3] + unb[b, rr, 4] * t_new
                                            scr[b, o_F + 2 * rr] = ti.cos(ang)
                                            scr[b, o_F + 2 * rr + 1] = ti.sin(ang)
                                        # four rows at a time: four independent sums sharing
                                        # each load of x̃_j, ṽ_j (LLVM vectorises the sums its
                                        # own way: results change at rounding level)
                                        for i4 in range(n // 4):
                                            i = 4 * i4
                                            a0 = stepm[b, k, i, 2 * n]
                                            a1 = stepm[b, k, i + 1, 2 * n]
                                            a2 = stepm[b, k, i + 2, 2 * n]
                                            a3 = stepm[b, k, i + 3, 2 * n]
                                            for j in range(n):
                                                x = scr[b, o_xt + j]
                                                a0 += stepm[b, k, i, j] * x
                                                a1 += stepm[b, k, i + 1, j] * x
                                                a2 += stepm[b, k, i + 2, j] * x
                                                a3 += stepm[b, k, i + 3, j] * x
                                            for j in range(n):
                                                x = scr[b, o_vt + j]
                                                a0 += stepm[b, k, i, n + j] * x
                                                a1 += stepm[b, k, i + 1, n + j] * x
                                                a2 += stepm[b, k, i + 2, n + j] * x
                                                a3 += stepm[b, k, i + 3, n + j] * x
                                            for j in range(2 * nr):
                                                x = scr[b, o_F + j]
                                                a0 += stepm[b, k, i, 2 * n + 1 + j] * x
                                                a1 += stepm[b, k, i + 1, 2 * n + 1 + j] * x
                                                a2 += stepm[b, k, i + 2, 2 * n + 1 + j] * x
                                                a3 += stepm[b, k, i + 3, 2 * n + 1 + j] * x
                                            scr[b, o_xl + i] = a0
                                            scr[b, o_xl + i + 1] = a1
                                            scr[b, o_xl + i + 2] = a2
                                            scr[b, o_xl + i + 3] = a3
                                        for i in range(4 * (n // 4), n):
                                            acc = stepm[b, k, i, 2 * n]
                                            for j in range(n):
                                                acc += stepm[b, k, i, j] * scr[b, o_xt + j]
                                            for j in range(n):
                                                acc += stepm[b, k, i, n + j] * scr[b, o_vt + j]
                                            for j in range(2 * nr):
                                                acc += stepm[b, k, i, 2 * n + 1 + j] * scr[b, o_F + j]
                                            scr[b, o_xl + i] = acc
                                    elif kind > 0 and ctrl[b, 1] == 0:
                                        go = 1
                                        t_eval = t0 + roff * dt
                                        if kind == 2:
                                            t_eval = (nn + 1) * dt
                                        for i in range(s):
                                            scr[b, o_x + i] = state[b, 0, ix[i]]
                                            scr[b, o_v + i] = state[b, 1, ix[i]]
                                    if go == 1 and s > 0:
                                        newton(stepm, YU, G, coef, Qm, Wt, ix, Lv, Lm, Lj, ctrl,
                                               scr, wm, io, bp, b, k, t_eval, om,
                                               max_iter, n, s, r, rm, nm, nb, P, tol, scale,
                                               c_Z, phase, has_mesh)
                                        if phase == 1 and journals_bad(io, b, io_J, nb):
                                            ctrl[b, 1] = ti.i32(1)
                                    if go == 1 and phase == 0:
                                        # ---- back-substitution and the Newmark update
                                        c0 = coef[b, k, 1]
                                        for i in range(n):
                                            xn = scr[b, o_xl + i]
                                            for j in range(s):
                                                xn -= stepm[b, k, i, c_Z + j] * scr[b, o_fs + j]
                                            scr[b, o_xn + i] = xn
                                        for i in range(s):
                                            scr[b, o_xn + ix[i]] = scr[b, o_x + i]
                                        for i in range(n):
                                            an = c0 * (scr[b, o_xn + i] - scr[b, o_xt + i])
                                            state[b, 0, i] = scr[b, o_xn + i]
                                            state[b, 1, i] = scr[b, o_vt + i] + gamma * h * an
                                            state[b, 2, i] = an
                                    if go == 1 and phase == 1:
                                        # ---- restart: the acceleration from the equation of motion
                                        for i in range(n):
                                            F = sysm[b, i, 3 * n]
                                            for j in range(n):
                                                F -= (sysm[b, i, n + j] * state[b, 1, j]
                                                      + sysm[b, i, 2 * n + j] * state[b, 0, j])
                                            scr[b, o_F + i] = F
                                        for rr in range(nr):
                                            ang = unb[b, rr, 3] + unb[b, rr, 4] * t_eval
                                            i_x = ti.cast(unb[b, rr, 0], i32)
                                            i_y = ti.cast(unb[b, rr, 1], i32)
                                            scr[b, o_F + i_x] += unb[b, rr, 2] * ti.cos(ang)
                                            scr[b, o_F + i_y] += unb[b, rr, 2] * ti.sin(ang)
                                        for i in range(s):
                                            scr[b, o_F + ix[i]] -= io[b, io_f + i]
                                        for i in range(n):
                                            a = 0.0
                                            for j in range(n):
                                                a += sysm[b, i, j] * scr[b, o_F + j]
                                            state[b, 2, i] = a
                                        if kind == 1 and ti.static(has_mesh):
                                            peak = ti.max(peak, wm[out_row(wm, B, b, 0)])
                        # ---- the step's record
                        o = 3
                        out[b, q, 0] = (nn + 1) * dt
                        fm, loss = 0.0, 0.0
                        if ti.static(has_mesh):
                            ob = out_row(wm, B, b, 0)
                            lay = row_layout(wm, 0)
                            fm = wm[ob]
                            for kk in range(nk):
                                out[b, q, o + 6 * nj + 1 + kk] = wm[ob + lay[7] + kk]
                            zone = wm[ob + lay[7] + nk]
                            loss = (zone - wm[ob + lay[7] + nk + 1]) / ti.max(zone, 1.0)
                        out[b, q, 1] = fm
                        p_t, g_t = ix[s + 2 * nj], ix[s + 2 * nj + 1]
                        out[b, q, 2] = rb1 * state[b, 0, p_t] + rb2 * state[b, 0, g_t]
                        for c in range(2 * nj):
                            out[b, q, o + c] = io[b, io_film + c] if nb > 0 else 0.0
                            out[b, q, o + 2 * nj + c] = state[b, 0, ix[s + c]]
                            out[b, q, o + 4 * nj + c] = state[b, 1, ix[s + c]]
                        out[b, q, o + 6 * nj] = loss
                        out[b, q, n_out - 1] = peak

    @ti.func
    def evaluate(wm: ti.template(), io: ti.template(), bp: ti.template(), scr: ti.template(),
                 b, t, om, s, nm, nb, o_x, o_v, has_mesh: ti.template()):
        """f_S of speed b at the x_S, v_S of its scratch (offsets o_x, o_v), time t."""
        io[b, 0] = om * t
        io[b, 1] = om
        for i in range(s):
            io[b, 2 + i] = scr[b, o_x + i]
            io[b, 2 + s + i] = scr[b, o_v + i]
        state_forces(wm, io, bp, io.shape[0], b, nm, nb, has_mesh)

    @ti.func
    def newton(stepm: ti.template(), YU: ti.template(), G: ti.template(), coef: ti.template(),
               Qm: ti.template(), Wt: ti.template(), ix: ti.template(), Lv: ti.template(),
               Lm: ti.template(), Lj: ti.template(), ctrl: ti.template(), scr: ti.template(),
               wm: ti.template(), io: ti.template(), bp: ti.template(), b, k, t, om,
               max_iter, n, s, r, rm, nm, nb, P, tol, scale, c_Z, restart,
               has_mesh: ti.template()):
        """Newton of speed b's step (length key k) to time t (the one-speed
        step's :meth:`CondensedNewmark._newton`): leaves x_S at o_x, f_S at o_fs. With
        ``restart`` = 1, only the forces at the x_S, v_S already at o_x, o_v."""
        B = io.shape[0]
        K = coef.shape[1]
        o_xt, o_vt, o_xl = 0, n, 2 * n
        o_sl = 5 * n
        o_ts, o_vs, o_x, o_v = o_sl + s, o_sl + 2 * s, o_sl + 3 * s, o_sl + 4 * s
        o_res, o_fs, o_bx, o_bf = o_sl + 5 * s, o_sl + 6 * s, o_sl + 7 * s, o_sl + 8 * s
        o_rv, o_tmp, o_st = o_sl + 9 * s, o_sl + 10 * s, o_sl + 11 * s
        o_w1 = o_sl + 12 * s
        o_w2 = o_w1 + r
        o_D = o_w2 + r
        o_LU = o_D + r * r                # the LU factors of I + G D
        o_lD = o_LU + r * r
        o_lLU = o_lD + r * r
        o_pv = o_lLU + r * r              # LU row interchanges (as floats)
        o_lpv = o_pv + r
        o_jv = o_lpv + r
        o_ljv = o_jv + 4 * nb
        io_f = 2 + 2 * s
        io_J = io_f + s
        io_film = io_J + 8 * nb
        io_st = io_film + 3 * nb
        c1 = coef[b, k, 2]
        frac = coef[b, k, 3]
        bound = tol * ti.min(1.0, frac) * scale
        for i in range(s if restart == 0 else 0):
            scr[b, o_sl + i] = scr[b, o_xl + ix[i]]
            scr[b, o_ts + i] = scr[b, o_xt + ix[i]]
            scr[b, o_vs + i] = scr[b, o_vt + ix[i]]
            scr[b, o_st + i] = scr[b, o_ts + i]
        pred = restart == 0 and ctrl[b, 4 + k] != 0 and ctrl[b, 3] == k
        if pred:
            # r = f − U D Uᵀ x (+ J_v z on the journals); start = N⁻¹ (x_lin − Y r)
            for i in range(s):
                scr[b, o_tmp + i] = Lv[b, k, 0, i]
            basis(Qm, scr, b, o_tmp, o_w1, s, rm, nm, True)
            for i in range(r):
                acc = 0.0
                for j in range(r):
                    acc += Lm[b, k, 0, i, j] * scr[b, o_w1 + j]
                scr[b, o_w2 + i] = acc
            basis(Qm, scr, b, o_w2, o_rv, s, rm, nm, False)
            for i in range(s):
                scr[b, o_rv + i] = Lv[b, k, 2, i] - scr[b, o_rv + i]
            for jn in range(nb):
                for a in ti.static(range(2)):
                    acc = 0.0
                    for c in ti.static(range(2)):
                        ii = nm + 2 * jn + c
                        z = (scr[b, o_vs + ii] - Lv[b, k, 1, ii]
                             + c1 * (Lv[b, k, 0, ii] - scr[b, o_ts + ii]))
                        acc += Lj[b, k, jn, 2 * a + c] * z
                    scr[b, o_rv + nm + 2 * jn + a] += acc
            for i in range(s):
                acc = scr[b, o_sl + i]
                for j in range(s):
                    acc -= stepm[b, k, ix[i], c_Z + j] * scr[b, o_rv + j]
                scr[b, o_tmp + i] = acc
            for i in range(r):
                for j in range(r):
                    scr[b, o_D + r * i + j] = Lm[b, k, 0, i, j]
                    scr[b, o_LU + r * i + j] = Lm[b, k, 1, i, j]
            for i in range(r):
                scr[b, o_pv + i] = Lm[b, k, 2, 0, i]
            woodbury(YU, scr, b, k, o_tmp, o_st, s, r, o_D, o_LU, o_pv, o_w1, o_w2, Qm, rm, nm)
        ok = 0
        factorised = 0
        attempt = 0
        while attempt < 2:
            # one Newton from o_st (the prediction), then, failed, from x̃_S
            ok = 0
            factorised = 0
            broken = 0
            best = 1e300
            for i in range(s if restart == 0 else 0):
                scr[b, o_x + i] = scr[b, o_st + i]
            it = 0
            while it < max_iter:
                for i in range(s if restart == 0 else 0):
                    scr[b, o_v + i] = scr[b, o_vs + i] + c1 * (scr[b, o_x + i] - scr[b, o_ts + i])
                evaluate(wm, io, bp, scr, b, t, om, s, nm, nb, o_x, o_v, has_mesh)
                if restart == 1:
                    ok = 1
                    break
                err = 0.0
                bad_res = 0
                for i in range(s):
                    acc = scr[b, o_x + i] - scr[b, o_sl + i]
                    for j in range(s):
                        acc += stepm[b, k, ix[i], c_Z + j] * io[b, io_f + j]
                    scr[b, o_res + i] = acc
                    bad_res |= nonfinite(acc)
                    err = ti.max(err, ti.abs(acc))
                    scr[b, o_fs + i] = io[b, io_f + i]
                if journals_bad(io, b, io_J, nb):
                    broken = 1
                    err = 1e300
                if bad_res != 0:
                    err = 1e300
                ctrl[b, 2] += ti.i32(1)
                it += 1
                if err < bound:
                    ok = 1
                    break
                if err < best:
                    best = err
                    for i in range(s):
                        scr[b, o_bx + i] = scr[b, o_x + i]
                        scr[b, o_bf + i] = scr[b, o_fs + i]
                if err >= 1e300:
                    break
                # the tangent D (mesh block from the slice sums, journal blocks)
                for i in range(r * r):
                    scr[b, o_D + i] = 0.0
                if ti.static(has_mesh):
                    ob = out_row(wm, B, b, 0)
                    o_S = ob + row_layout(wm, 0)[6]
                    for i in range(rm):
                        for j in range(i, rm):
                            acc = 0.0
                            for p in range(P):
                                acc += wm[o_S + p] * Wt[rm * i + j, p]
                            scr[b, o_D + r * i + j] = acc
                            scr[b, o_D + r * j + i] = acc
                for jn in range(nb):
                    o = rm + 2 * jn
                    for a in ti.static(range(2)):
                        for c in ti.static(range(2)):
                            scr[b, o_D + r * (o + a) + o + c] = (
                                io[b, io_J + 8 * jn + 4 * a + c]
                                + c1 * io[b, io_J + 8 * jn + 4 * a + 2 + c])
                            scr[b, o_jv + 4 * jn + 2 * a + c] = io[b, io_J + 8 * jn + 4 * a + 2 + c]
                # I + G D (D block diagonal: the mesh block, then 2 × 2 per journal)
                for i in range(r):
                    for j in range(rm):          # the mesh block is symmetric
                        acc = 1.0 if i == j else 0.0
                        for l in range(rm):
                            acc += G[b, k, i, l] * scr[b, o_D + r * j + l]
                        scr[b, o_LU + r * i + j] = acc
                    for j in range(rm, r):
                        l0 = rm + 2 * ((j - rm) // 2)
                        acc = 1.0 if i == j else 0.0
                        for l in range(l0, l0 + 2):
                            acc += G[b, k, i, l] * scr[b, o_D + r * l + j]
                        scr[b, o_LU + r * i + j] = acc
                if lu_factor(scr, b, o_LU, o_pv, r) == 0:
                    # as a NaN inverse would: it makes the next
                    # iterate non-finite: one evaluation more, broken with journals
                    ctrl[b, 2] += ti.i32(1)
                    if nb > 0:
                        broken = 1
                    break
                for i in range(r * r):
                    scr[b, o_lD + i] = scr[b, o_D + i]
                    scr[b, o_lLU + i] = scr[b, o_LU + i]
                for i in range(r):
                    scr[b, o_lpv + i] = scr[b, o_pv + i]
                for i in range(4 * nb):
                    scr[b, o_ljv + i] = scr[b, o_jv + i]
                factorised = 1
                # x ← x − N⁻¹ res
                woodbury(YU, scr, b, k, o_res, o_tmp, s, r, o_D, o_LU, o_pv, o_w1, o_w2, Qm, rm, nm)
                for i in range(s):
                    scr[b, o_x + i] -= scr[b, o_tmp + i]
            if ok == 0 and broken == 0 and best < 1e3 * bound:
                ok = 1
                for i in range(s):
                    scr[b, o_x + i] = scr[b, o_bx + i]
                    scr[b, o_fs + i] = scr[b, o_bf + i]
            attempt += 1
            if ok == 1 or not pred or restart == 1:
                attempt = 2
            else:
                for i in range(s):
                    scr[b, o_st + i] = scr[b, o_ts + i]
        if restart == 0:
            if ok == 0:
                ctrl[b, 1] = ti.i32(2)
            else:
                # the linearisation the next step of this length starts from
                if factorised == 1 or ctrl[b, 4 + k] != 0:
                    for i in range(s):
                        Lv[b, k, 0, i] = scr[b, o_x + i]
                        Lv[b, k, 1, i] = scr[b, o_vs + i] + c1 * (scr[b, o_x + i] - scr[b, o_ts + i])
                        Lv[b, k, 2, i] = scr[b, o_fs + i]
                if factorised == 1:
                    for i in range(r):
                        for j in range(r):
                            Lm[b, k, 0, i, j] = scr[b, o_lD + r * i + j]
                            Lm[b, k, 1, i, j] = scr[b, o_lLU + r * i + j]
                    for i in range(r):
                        Lm[b, k, 2, 0, i] = scr[b, o_lpv + i]
                    for jn in range(nb):
                        for c in ti.static(range(4)):
                            Lj[b, k, jn, c] = scr[b, o_ljv + 4 * jn + c]
                    ctrl[b, 4 + k] = ti.i32(1)
            ctrl[b, 3] = k

    @ti.func
    def basis(Qm: ti.template(), scr: ti.template(), b, src, dst, s, rm, nm,
              transpose: ti.template()):
        """U = diag(Q, I): w = Uᵀ v (transpose) or v = U w, from src to dst."""
        n_in, n_out = nm, rm
        if ti.static(not transpose):
            n_in, n_out = rm, nm
        for i in range(n_out):
            acc = 0.0
            for j in range(n_in):
                q = Qm[j, i] if ti.static(transpose) else Qm[i, j]
                acc += q * scr[b, src + j]
            scr[b, dst + i] = acc
        for j in range(s - nm):
            scr[b, dst + n_out + j] = scr[b, src + n_in + j]

    @ti.func
    def woodbury(YU: ti.template(), scr: ti.template(), b, k, src, dst, s, r, o_D, o_LU, o_pv,
                 o_w1, o_w2, Qm: ti.template(), rm, nm):
        """dst = v − Y U D (I + G D)⁻¹ Uᵀ v for v at src ,
        with the LU factors of I + G D at o_LU, o_pv (:func:`lu_factor`)."""
        basis(Qm, scr, b, src, o_w1, s, rm, nm, True)
        lu_solve(scr, b, o_LU, o_pv, o_w1, r)
        for i in range(r):
            acc = 0.0
            for j in range(r):
                acc += scr[b, o_D + r * i + j] * scr[b, o_w1 + j]
            scr[b, o_w2 + i] = acc
        for i in range(s):
            acc = scr[b, src + i]
            for j in range(r):
                acc -= YU[b, k, i, j] * scr[b, o_w2 + j]
            scr[b, dst + i] = acc

    @ti.func
    def nonfinite(x):
        """1 for NaN or ±Inf, from the exponent bits (Taichi's fast math may fold
        floating-point tests for NaN)."""
        bits = ti.bit_cast(x, ti.i64)
        return ti.cast(((bits >> 52) & 0x7FF) == 0x7FF, i32)

    @ti.func
    def journals_bad(io: ti.template(), b, io_J, nb):
        """State b's journals: one on the clearance circle, or a non-finite output
        (J, film force, status), as the one-speed steps' forces test them."""
        bad = 0
        for c in range(11 * nb):
            bad |= nonfinite(io[b, io_J + c])
        if io[b, io_J + 11 * nb] > 0.0:
            bad = 1
        return bad

    @ti.func
    def lu_factor(scr: ti.template(), b, o_a, o_pv, r):
        """LU factors with partial pivoting of the r × r matrix at o_a, in place
        (unit lower L below the diagonal, U on and above), the row interchanges
        at o_pv (row j was swapped with row pv[j] at step j; LAPACK getrf's
        convention). Crout's ordering, every entry one dot product (Press et al.,
        *Numerical Recipes*, §2.3, ludcmp). Returns 0 for a singular matrix."""
        ok = 1
        for j in range(r):
            for i in range(j):
                acc = scr[b, o_a + r * i + j]
                for l in range(i):
                    acc -= scr[b, o_a + r * i + l] * scr[b, o_a + r * l + j]
                scr[b, o_a + r * i + j] = acc
            big, imax = -1.0, j
            for i in range(j, r):
                acc = scr[b, o_a + r * i + j]
                for l in range(j):
                    acc -= scr[b, o_a + r * i + l] * scr[b, o_a + r * l + j]
                scr[b, o_a + r * i + j] = acc
                if ti.abs(acc) > big:
                    big, imax = ti.abs(acc), i
            if imax != j:
                for l in range(r):
                    tmp = scr[b, o_a + r * imax + l]
                    scr[b, o_a + r * imax + l] = scr[b, o_a + r * j + l]
                    scr[b, o_a + r * j + l] = tmp
            scr[b, o_pv + j] = ti.cast(imax, f64)
            d = scr[b, o_a + r * j + j]
            if d == 0.0:
                ok = 0
            else:
                inv = 1.0 / d
                for i in range(j + 1, r):
                    scr[b, o_a + r * i + j] *= inv
        return ok

    @ti.func
    def lu_solve(scr: ti.template(), b, o_a, o_pv, o_x, r):
        """x ← A⁻¹ x in place from :func:`lu_factor`'s factors (Numerical Recipes
        §2.3, lubksb)."""
        for i in range(r):
            ip = ti.cast(scr[b, o_pv + i], i32)
            acc = scr[b, o_x + ip]
            scr[b, o_x + ip] = scr[b, o_x + i]
            for j in range(i):
                acc -= scr[b, o_a + r * i + j] * scr[b, o_x + j]
            scr[b, o_x + i] = acc
        for ii in range(r):
            i = r - 1 - ii
            acc = scr[b, o_x + i]
            for j in range(i + 1, r):
                acc -= scr[b, o_a + r * i + j] * scr[b, o_x + j]
            scr[b, o_x + i] = acc / scr[b, o_a + r * i + i]

    def launch(*args):
        kernel(*args)

    launch.kernel = kernel
    return launch


_get_kernel = lazy_build(_build)
