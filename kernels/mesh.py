"""Taichi kernel of the gear-mesh contact (paper eq. P1): Δ, f, F_mesh, Σ f V and K_M.

Signature and result as the NumPy twin :func:`tgear.reference.mesh.mesh_contact`:
``mesh_contact(mesh, q (B, n_m), theta1 (B,), need_K=True) -> MeshState``.
A batch of B states (e.g. several speeds of a sweep, or several mesh
positions) is one launch.

How it is fast (docs/architecture.md §7)
-----------------------------
* One ndarray argument (each ndarray argument adds a sizeable share to the cost
  of a launch: docs/benchmarks.md): the work array [packed static | X | out] of a
  :class:`MeshWorkspace`, with the packed static array of the mesh
  (:func:`pack_static`, copied in once per workspace), the inputs X = [θ1, q]
  (B, 1 + n_m) and the packed outputs (B, n_out); the per-point outputs are
  views. The caller owns the workspaces: a solver keeps one
  (:class:`tgear.kernels.forces.ForcesWorkspace` holds the dynamics'), or a
  :class:`MeshWorkspaces` for the batch sizes it evaluates, passed as
  ``workspace=`` to :func:`mesh_contact`; without one, a call makes a fresh
  workspace (a dearer call: the packed array and the prepared launch are made
  again).
  :func:`mesh_contact` copies the outputs. Nothing is kept on the mesh or in this
  module but the compiled kernel.
* Within a group of slices that share the pinion element, the gear element and
  the helix half, the structure vectors are exact cubics in the local slice
  coordinate t: A_j = Σ_p t_j^p α_p, B_j = Σ_p t_j^p β_p on 24 local DOFs. So
  a_j = A_j·q costs 8 dot products per group, and the generalised force and
  K_M follow from moments of the per-slice sums over the group,
  Σ_j S_j t_j^r (r ≤ 6): K_group = Cᵀ H C with C = [α; β] (8 × 24) and the
  8 × 8 moment matrix H. The assembly cost does not grow with n_slices, no
  atomics are needed and no n_m-long dense vectors are touched per slice.
* Ndarrays, not fields: fields index faster, but a kernel bound to per-mesh
  fields is recompiled for every mesh (template arguments), and at the model's
  size (a few hundred points) the call is launch-bound anyway (docs/benchmarks.md).
* Loops shaped for the first launch. Taichi 1.7 caches a kernel's LLVM IR, and
  every process runs LLVM's optimisation and code generation on it again at the
  kernel's first launch, which grows with the number of nested loops (not with
  their trip counts): the assembly below uses flat loops (the K_M triangle, W and
  the line sums). With these and ``default_ip=ti.i64`` (kernels/runtime.py) the
  first launch with a warm cache is much shorter (start-up: docs/benchmarks.md).
* Two top-level loops: (b, chunk) computes every point of a chunk of slices
  and the chunk's partial moments; then per b the partials are reduced per
  group and scattered into Σ f V and K_M. Small problems run both loops
  serialized (no thread-pool overhead, which every parallel loop pays at each
  launch); large ones (B·n_points ≥ ``PARALLEL_POINTS``) in parallel.

Packed static array (f64): a header of ``HEADER`` values (see ``_H``), then per
slice (t, shift, lead, weight), per group (α_0..α_3, β_0..β_3 on 24 local DOFs,
the 24 local DOF indices, first and end chunk), per chunk (first slice, end
slice, group), the k_len table, the pitch errors e1 (Z1), e2 (Z2); the header's
``n_static`` is its length, where X starts in the work array (out follows X).
The header also holds the run-out coefficients (a separation a1c cos θ1 + a1s sin θ1
+ a2c cos θ2 + a2s sin θ2 on every point, θ2 = θ1 Z1/Z2) and, for a banded law
(the ISO square wave), its bands: k_double for ξ ≤ ξ_1 or ξ ≥ ξ_2, k_single between.
Output row: [F_mesh, Σ f V (n_m), K_M (n_m² if need_K), Δ (n_p), f (n_p),
k (n_p), chunk partials (29 per chunk), scratch (192), slice sums S0, S1, S2
(n_s each: Σ_k k ξ^p over the active points of slice j), force per line (n_k),
the counts of zone and active points (2)], n_p = n_k n_s, point index
p = k_index · n_s + j. The slice sums, line forces and counts spare the
solver's hot path the NumPy reductions over the points
(:class:`MeshWorkspace`).
"""


import numpy as np

from tgear.elements.mesh_state import MeshState

__all__ = ["mesh_contact", "MeshWorkspace", "MeshWorkspaces", "pack_static", "PARALLEL_POINTS"]

PARALLEL_POINTS = 200_000
"""B · n_points from which the loops run on the thread pool, from the serial and
parallel timings of ``tgear bench --only mesh`` on a machine of few cores
(docs/benchmarks.md, docs/mesh.md): serial wins up to ~2e4 points and still for one
state of 1.3e5 points, parallel wins from ~3e5 (batches)."""

_H = {name: i for i, name in enumerate(
    ("n_s", "n_k", "n_m", "n_g", "n_c", "n_tab", "k_min", "z1", "z2", "xi_A", "xi_E", "p_bt",
     "r_b1", "dx", "c1", "l1", "c2", "l2", "ex", "o_slice", "o_group", "o_chunk", "o_tab",
     "o_e1", "o_e2", "n_static", "ro1c", "ro1s", "ro2c", "ro2s", "ratio", "banded", "kb1", "kb2",
     "kd", "ks"))}
HEADER = 40
SLICE, GROUP, CHUNK, PART, SCRATCH = 4, 218, 3, 29, 192

_kernel = None


def pack_static(mesh) -> np.ndarray:
    """The packed static array of ``mesh`` (module docstring): a pure function of
    the mesh, made for each :class:`MeshWorkspace`."""
    g = mesh.groups
    chunks = _chunks(mesh)
    ng, nc = len(g["start"]), len(chunks)
    slices = np.column_stack([g["t"], mesh.shift, mesh.lead, mesh.weight]).ravel()
    first = np.searchsorted(chunks[:, 2], np.arange(ng), side="left")
    end = np.searchsorted(chunks[:, 2], np.arange(ng), side="right")
    groups = np.column_stack([g["coef"].reshape(ng, -1), g["local"], first, end]).ravel()
    parts = [slices, groups, chunks.ravel(), mesh.k_table, mesh.e1, mesh.e2]
    offsets = HEADER + np.cumsum([0] + [len(p) for p in parts[:-1]])
    c1, l1, c2, l2, ex = mesh.relief
    head = np.zeros(HEADER)
    values = dict(n_s=mesh.n_slices, n_k=mesh.n_lines, n_m=mesh.n_dofs, n_g=ng, n_c=nc,
                  n_tab=len(mesh.k_table), k_min=mesh.lines[0], z1=mesh.z1, z2=mesh.z2,
                  xi_A=mesh.xi_A, xi_E=mesh.xi_E, p_bt=mesh.base_pitch, r_b1=mesh.base_radius1,
                  dx=(mesh.xi_E - mesh.xi_A) / (len(mesh.k_table) - 1), c1=c1, l1=l1, c2=c2,
                  l2=l2, ex=ex, ratio=mesh.z1 / mesh.z2)
    values.update(zip(("ro1c", "ro1s", "ro2c", "ro2s"), mesh.runout))
    if mesh.k_bands:
        values.update(banded=1.0, **dict(zip(("kb1", "kb2", "kd", "ks"), mesh.k_bands)))
    for name, off in zip(("o_slice", "o_group", "o_chunk", "o_tab", "o_e1", "o_e2"), offsets):
        values[name] = off
    for name, v in values.items():
        head[_H[name]] = v
    head[_H["n_static"]] = HEADER + sum(len(p) for p in parts)
    return np.ascontiguousarray(np.concatenate([head] + parts), dtype=np.float64)


def _chunks(mesh) -> np.ndarray:
    """(first slice, end slice, group) rows: each group cut into ~CHUNK_POINTS-point chunks."""
    from tgear.elements.mesh_state import CHUNK_POINTS
    per = max(1, CHUNK_POINTS // mesh.n_lines)
    rows = []
    for gi, (s, e) in enumerate(zip(mesh.groups["start"], mesh.groups["end"])):
        for a in range(s, e, per):
            rows.append((a, min(a + per, e), gi))
    return np.array(rows, dtype=np.float64)


def _out_layout(n_m: int, n_p: int, n_c: int, need_K: bool, n_s: int, n_k: int) -> dict:
    o = {"F": 0, "gen": 1, "K": 1 + n_m}
    o["delta"] = o["K"] + (n_m * n_m if need_K else 0)
    o["force"] = o["delta"] + n_p
    o["k"] = o["force"] + n_p
    o["part"] = o["k"] + n_p
    o["scratch"] = o["part"] + PART * n_c
    o["S"] = o["scratch"] + SCRATCH
    o["lines"] = o["S"] + 3 * n_s
    o["size"] = o["lines"] + n_k + 2
    return o


def mesh_contact(mesh, q, theta1, need_K: bool = True, workspace=None) -> MeshState:
    """Evaluate the mesh at q (B, n_m), θ1 (B,) with one Taichi launch (see module doc).

    ``workspace``: the caller's :class:`MeshWorkspaces` of this mesh, or a
    :class:`MeshWorkspace` for B states and this ``need_K``; None makes a fresh
    one for this call (for calls outside a loop)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    theta = np.atleast_1d(np.asarray(theta1, dtype=float))
    ws = _resolve(workspace, mesh, len(q), need_K)
    ws.X[:, 0] = theta
    ws.X[:, 1:] = q
    ws.launch()
    out = ws.out.copy()  # the caller's arrays outlive the next call
    return ws.views(out)


def _resolve(workspace, mesh, nb: int, need_K: bool) -> "MeshWorkspace":
    """The :class:`MeshWorkspace` a :func:`mesh_contact` call runs on."""
    if workspace is None:
        return MeshWorkspace(mesh, need_K, nb)
    if isinstance(workspace, MeshWorkspaces):
        workspace = workspace.get(nb, need_K)
    if workspace.mesh is not mesh or workspace.nb != nb or workspace.need_K != int(need_K):
        raise ValueError(f"mesh_contact: the workspace is for {workspace.nb} states "
                         f"(need_K={bool(workspace.need_K)}) of "
                         f"{'this' if workspace.mesh is mesh else 'another'} mesh; the call "
                         f"has {nb} states (need_K={bool(need_K)})")
    return workspace


class MeshWorkspaces:
    """The :class:`MeshWorkspace` s of one mesh that a caller keeps for its
    evaluations (a solver's Newton iterations), one per (batch size, need_K),
    each made at its first use; pass it as ``workspace=`` to :func:`mesh_contact`
    (or :meth:`tgear.elements.mesh.GearMesh.evaluate`). Its buffers are the
    caller's: they live as long as it keeps this object."""

    def __init__(self, mesh):
        self.mesh = mesh
        self._made: dict = {}

    def get(self, nb: int, need_K: bool = True) -> "MeshWorkspace":
        """The workspace for ``nb`` states (``need_K``: with K_M)."""
        key = (int(nb), bool(need_K))
        ws = self._made.get(key)
        if ws is None:
            ws = self._made[key] = MeshWorkspace(self.mesh, need_K, nb)
        return ws


class MeshWorkspace:
    """Repeated evaluations without allocation, one array argument per launch (the
    solver's forces kernel, :mod:`tgear.kernels.forces`, runs the same loop bodies
    on a workspace's array).

    Owns the single work array of the kernel, [packed static | X (nb, 1 + n_m) |
    out (nb, n_out)] (module docstring); ``X`` and ``out`` are views into it.
    :meth:`evaluate` writes one state (θ1, q), launches and returns a
    :class:`MeshState` without batch dimension whose arrays are views into
    ``out``, overwritten by the next call. :func:`mesh_contact` runs the same
    launch. ``serial``: run the kernel's loops serially (None: when
    nb · n_points < ``PARALLEL_POINTS``, read here).
    """

    def __init__(self, mesh, need_K: bool = True, nb: int = 1, serial: bool | None = None):
        self.mesh, self.need_K, self.nb = mesh, int(need_K), int(nb)
        static = pack_static(mesh)
        self.lay = lay = _out_layout(mesh.n_dofs, mesh.n_points, int(static[_H["n_c"]]),
                                     need_K, mesh.n_slices, mesh.n_lines)
        nx = 1 + mesh.n_dofs
        self.work = np.zeros(len(static) + nb * (nx + lay["size"]))
        self.work[:len(static)] = static
        self.X = self.work[len(static):len(static) + nb * nx].reshape(nb, nx)
        self.out = self.work[len(static) + nb * nx:].reshape(nb, lay["size"])
        self.serial = nb * mesh.n_points < PARALLEL_POINTS if serial is None else bool(serial)
        self._launch = None
        self.state = None
        ns, nk = mesh.n_slices, mesh.n_lines
        #: (nb, 3, n_s) S0, S1, S2 per slice (:meth:`GearMesh.reduced_tangent`'s sums)
        self.slice_sums = self.out[:, lay["S"]:lay["S"] + 3 * ns].reshape(nb, 3, ns)
        #: (nb, n_k) contact force per line (N)
        self.line_force = self.out[:, lay["lines"]:lay["lines"] + nk]
        #: (nb,) F_mesh = Σ f (N)
        self.total_force = self.out[:, 0]
        #: (nb, 2) points in the zone, points in contact
        self.counts = self.out[:, lay["lines"] + nk:lay["lines"] + nk + 2]
        if nb == 1:
            st = self.views(self.out)
            self.state = MeshState(st.delta[0], st.force[0], st.stiffness[0],
                                   self.out[0, 0:1].reshape(()), st.gen_force[0],
                                   None if st.K is None else st.K[0])

    def views(self, out) -> MeshState:
        """The MeshState (batch dimension first) of views into ``out`` (nb, n_out)."""
        mesh, lay = self.mesh, self.lay
        nb, nm, npts = len(out), mesh.n_dofs, mesh.n_points
        shape = (nb, mesh.n_lines, mesh.n_slices)

        def view(name):
            return out[:, lay[name]:lay[name] + npts].reshape(shape)

        K = out[:, lay["K"]:lay["K"] + nm * nm].reshape(nb, nm, nm) if self.need_K else None
        return MeshState(view("delta"), view("force"), view("k"), out[:, 0], out[:, 1:1 + nm], K)

    def launch(self):
        """Evaluate the states already in ``X`` (one launch, its context prepared
        once: :func:`tgear.kernels.runtime.prepared_launch`)."""
        if self._launch is None:
            from .runtime import prepared_launch
            k = _get_kernel()
            self._launch = prepared_launch(k.kernel, self.work, self.nb, self.need_K,
                                           bool(self.serial), ordinary=k)
        self._launch()

    def evaluate(self, q, theta1) -> MeshState:
        """The mesh at q (n_m,), θ1 (float) (nb = 1); the returned arrays are reused."""
        self.X[0, 0] = theta1
        self.X[0, 1:] = q
        self.launch()
        return self.state


def _get_kernel():
    global _kernel
    if _kernel is None:
        from .runtime import ensure_taichi
        _kernel = _build(ensure_taichi())
    return _kernel


def _build(ti):
    """Define the kernel (after ti.init; Taichi is never touched at import)."""
    H = _H
    f64, i32, i64 = ti.f64, ti.i32, ti.i64
    nd1 = ti.types.ndarray(dtype=f64, ndim=1)

    @ti.func
    def relief(xi, xi_A, xi_E, c1, l1, c2, l2, ex):
        """Tip relief: pinion near ξ_E, gear near ξ_A, C (u/L)^e (tgear.elements.modifications)."""
        s = 0.0
        if c1 > 0.0 and l1 > 0.0:
            u = (xi - (xi_E - l1)) / l1
            if u > 0.0:
                s += c1 * (u * u if ex > 1.5 else u)
        if c2 > 0.0 and l2 > 0.0:
            u = (xi_A + l2 - xi) / l2
            if u > 0.0:
                s += c2 * (u * u if ex > 1.5 else u)
        return s

    @ti.func
    def row_layout(w: ti.template(), need_K):
        """Offsets in a state's output row, as :func:`_out_layout`: [K_M, Δ, f, k,
        chunk partials, scratch, slice sums, line forces, the row's length]."""
        n_m = ti.cast(w[H["n_m"]], i32)
        n_s = ti.cast(w[H["n_s"]], i32)
        n_k = ti.cast(w[H["n_k"]], i32)
        n_p = n_k * n_s
        o = ti.Vector.zero(i32, 9)
        o[0] = ti.cast(1 + n_m, i32)
        o[1] = ti.cast(o[0] + need_K * n_m * n_m, i32)
        o[2] = ti.cast(o[1] + n_p, i32)
        o[3] = ti.cast(o[2] + n_p, i32)
        o[4] = ti.cast(o[3] + n_p, i32)
        o[5] = ti.cast(o[4] + PART * ti.cast(w[H["n_c"]], i32), i32)
        o[6] = ti.cast(o[5] + SCRATCH, i32)
        o[7] = ti.cast(o[6] + 3 * n_s, i32)
        o[8] = ti.cast(o[7] + n_k + 2, i32)
        return o

    @ti.func
    def out_row(w: ti.template(), nb, b, need_K):
        """Where state b's output row starts in the work array."""
        n_X = 1 + ti.cast(w[H["n_m"]], i32)
        return ti.cast(w[H["n_static"]], i32) + nb * n_X + b * row_layout(w, need_K)[8]

    @ti.func
    def chunk_points(w: ti.template(), nb, b, c, need_K):
        """Every point of chunk c of state b: Δ, f, k and the slice sums S0, S1,
        S2 per slice; the chunk's partial moments (first loop)."""
        n_s = ti.cast(w[H["n_s"]], i32)
        n_k = ti.cast(w[H["n_k"]], i32)
        n_tab = ti.cast(w[H["n_tab"]], i32)
        k_min = ti.cast(w[H["k_min"]], i64)
        z1 = ti.cast(w[H["z1"]], i64)
        z2 = ti.cast(w[H["z2"]], i64)
        xi_A, xi_E, p_bt = w[H["xi_A"]], w[H["xi_E"]], w[H["p_bt"]]
        r_b1, dx = w[H["r_b1"]], w[H["dx"]]
        c1, l1, c2, l2, ex = w[H["c1"]], w[H["l1"]], w[H["c2"]], w[H["l2"]], w[H["ex"]]
        banded = w[H["banded"]] > 0.5
        kb1, kb2, kd, ks = w[H["kb1"]], w[H["kb2"]], w[H["kd"]], w[H["ks"]]
        o_slice = ti.cast(w[H["o_slice"]], i32)
        o_group = ti.cast(w[H["o_group"]], i32)
        o_chunk = ti.cast(w[H["o_chunk"]], i32)
        o_tab = ti.cast(w[H["o_tab"]], i32)
        o_e1 = ti.cast(w[H["o_e1"]], i32)
        o_e2 = ti.cast(w[H["o_e2"]], i32)
        n_X = 1 + ti.cast(w[H["n_m"]], i32)
        o_X = ti.cast(w[H["n_static"]], i32)
        ob = out_row(w, nb, b, need_K)
        lay = row_layout(w, need_K)
        o_d, o_f, o_k = ob + lay[1], ob + lay[2], ob + lay[3]
        o_part, o_S = ob + lay[4], ob + lay[6]
        cb = o_chunk + CHUNK * c
        j0 = ti.cast(w[cb], i32)
        j1 = ti.cast(w[cb + 1], i32)
        base = o_group + GROUP * ti.cast(w[cb + 2], i32)
        ca = ti.Vector.zero(f64, 8)
        for i in range(24):
            qi = w[o_X + b * n_X + 1 + ti.cast(w[base + 192 + i], i32)]
            for p in ti.static(range(8)):
                ca[p] += w[base + 24 * p + i] * qi
        th = w[o_X + b * n_X + 0]
        th2 = th * w[H["ratio"]]
        run = (w[H["ro1c"]] * ti.cos(th) + w[H["ro1s"]] * ti.sin(th)
               + w[H["ro2c"]] * ti.cos(th2) + w[H["ro2s"]] * ti.sin(th2))
        s = r_b1 * th / p_bt
        fl = ti.floor(s)
        frac = s - fl
        n0 = ti.cast(fl, i64)
        mom = ti.Vector.zero(f64, PART)
        for j in range(j0, j1):
            sb = o_slice + SLICE * j
            t, shift, lead, wt = w[sb], w[sb + 1], w[sb + 2], w[sb + 3]
            a = ca[0] + t * (ca[1] + t * (ca[2] + t * ca[3]))
            bb = ca[4] + t * (ca[5] + t * (ca[6] + t * ca[7]))
            S0, S1, S2, F0, F1 = 0.0, 0.0, 0.0, 0.0, 0.0
            for kk in range(n_k):
                kl = k_min + kk
                xi = xi_A + p_bt * (frac + ti.cast(kl, f64)) - shift
                d, f, kj = 0.0, 0.0, 0.0
                if xi >= xi_A and xi <= xi_E:
                    if banded:
                        kj = wt * (kd if (xi <= kb1 or xi >= kb2) else ks)
                    else:
                        u = (xi - xi_A) / dx
                        it = ti.min(ti.cast(ti.floor(u), i32), n_tab - 2)
                        tt = u - ti.cast(it, f64)
                        kj = wt * (w[o_tab + it] * (1.0 - tt) + w[o_tab + it + 1] * tt)
                    tooth = n0 - kl
                    i1 = ti.cast(tooth % z1, i32)
                    i2 = ti.cast(tooth % z2, i32)
                    de = (relief(xi, xi_A, xi_E, c1, l1, c2, l2, ex) + lead
                          + (w[o_e1 + i1] + w[o_e2 + i2] + run))
                    d = a + xi * bb - de
                    if d > 0.0:
                        f = kj * d
                        S0 += kj
                        S1 += kj * xi
                        S2 += kj * xi * xi
                        F0 += f
                        F1 += f * xi
                pidx = kk * n_s + j
                w[o_d + pidx] = d
                w[o_f + pidx] = f
                w[o_k + pidx] = kj
            w[o_S + j] = S0
            w[o_S + n_s + j] = S1
            w[o_S + 2 * n_s + j] = S2
            tp = 1.0
            for r in ti.static(range(7)):
                mom[r] += S0 * tp
                mom[7 + r] += S1 * tp
                mom[14 + r] += S2 * tp
                if ti.static(r < 4):
                    mom[21 + r] += F0 * tp
                    mom[25 + r] += F1 * tp
                tp *= t
        for r in ti.static(range(PART)):
            w[o_part + PART * c + r] = mom[r]

    @ti.func
    def assemble(w: ti.template(), nb, b, need_K):
        """State b: F_mesh, Σ f V and K_M from the chunks' partial moments, the
        force per line and the counts of zone and active points (second loop)."""
        n_s = ti.cast(w[H["n_s"]], i32)
        n_k = ti.cast(w[H["n_k"]], i32)
        n_m = ti.cast(w[H["n_m"]], i32)
        n_g = ti.cast(w[H["n_g"]], i32)
        o_group = ti.cast(w[H["o_group"]], i32)
        n_p = n_k * n_s
        ob = out_row(w, nb, b, need_K)
        lay = row_layout(w, need_K)
        o_K, o_d, o_part = ob + lay[0], ob + lay[1], ob + lay[4]
        o_w, o_L = ob + lay[5], ob + lay[7]
        for i in range(n_m):
            w[ob + 1 + i] = 0.0
        if need_K:
            for i in range(n_m * n_m):
                w[o_K + i] = 0.0
        total = 0.0
        for g in range(n_g):
            base = o_group + GROUP * g
            c0 = ti.cast(w[base + 216], i32)
            c_end = ti.cast(w[base + 217], i32)
            mom = ti.Vector.zero(f64, PART)
            for c in range(c0, c_end):
                for r in ti.static(range(PART)):
                    mom[r] += w[o_part + PART * c + r]
            total += mom[21]
            for i in range(24):
                v = 0.0
                for p in ti.static(range(4)):
                    v += mom[21 + p] * w[base + 24 * p + i]
                    v += mom[25 + p] * w[base + 24 * (4 + p) + i]
                col = ob + 1 + ti.cast(w[base + 192 + i], i32)
                w[col] = w[col] + v
            if need_K:
                # W = H C (H the moment matrix): one loop over the DOFs, the 8 rows
                # unrolled (8 loops would lengthen the first launch)
                for i in range(24):
                    for p in ti.static(range(8)):
                        v = 0.0
                        for qq in ti.static(range(8)):
                            v += mom[ti.static(_moment_index(p, qq))] * w[base + 24 * qq + i]
                        w[o_w + 24 * p + i] = v
                # K_group = Cᵀ W (symmetric): the pairs m ≥ i of one flat loop, in the
                # order of the loop in a loop it replaces (a shorter first launch)
                for t_ in range(576):
                    i = t_ // 24
                    m = t_ % 24
                    if m < i:
                        continue
                    ci = ti.cast(w[base + 192 + i], i32)
                    v = 0.0
                    for p in ti.static(range(8)):
                        v += w[base + 24 * p + i] * w[o_w + 24 * p + m]
                    cm = ti.cast(w[base + 192 + m], i32)
                    idx = o_K + n_m * ci + cm
                    w[idx] = w[idx] + v
                    if m != i:
                        idx = o_K + n_m * cm + ci
                        w[idx] = w[idx] + v
        w[ob] = total
        n_zone, n_active = 0.0, 0.0
        for kk in range(n_k):
            w[o_L + kk] = 0.0
        # one flat loop over the points p = kk n_s + j, each line summed in the order
        # of j (a loop per line would add LLVM work at the first launch of this
        # kernel and of the forces kernel)
        for p in range(n_p):
            kk = p // n_s
            w[o_L + kk] = w[o_L + kk] + w[o_d + n_p + p]
            if w[o_d + 2 * n_p + p] > 0.0:
                n_zone += 1.0
                if w[o_d + p] > 0.0:
                    n_active += 1.0
        w[o_L + n_k] = n_zone
        w[o_L + n_k + 1] = n_active

    @ti.kernel
    def contact(w: nd1, nb: i32, need_K: i32, serial: ti.template()):
        n_c = ti.cast(w[H["n_c"]], i32)
        ti.loop_config(serialize=serial)
        for t_ in range(nb * n_c):   # the (b, c) pairs, row-major
            b = t_ // n_c
            c = t_ % n_c
            chunk_points(w, nb, b, c, need_K)
        ti.loop_config(serialize=serial)
        for b in range(nb):
            assemble(w, nb, b, need_K)

    from .runtime import check_finite, debug_enabled
    debug = debug_enabled()

    def launch(work, nb, need_K, serial):
        contact(work, nb, need_K, bool(serial))
        if debug:  # the work array is [static | X (nb, 1 + n_m) | out (nb, n_out)]
            n_s, nx = int(work[_H["n_static"]]), 1 + int(work[_H["n_m"]])
            X = work[n_s:n_s + nb * nx].reshape(nb, nx)
            out = work[n_s + nb * nx:].reshape(nb, -1)
            check_finite("mesh contact", out, X)

    launch.kernel = contact     # the Taichi kernel itself (prepared launches)
    # the loop bodies, for kernels that evaluate the mesh among other things
    # (tgear.kernels.forces)
    launch.chunk_points, launch.assemble, launch.out_row = chunk_points, assemble, out_row
    launch.row_layout = row_layout
    return launch


def _moment_index(p: int, q: int) -> int:
    """Index in the 29 partials of H[p][q]: Σ S0 t^{p+q}, Σ S1 t^{..}, Σ S2 t^{..} blocks."""
    if p < 4 and q < 4:
        return p + q
    if p >= 4 and q >= 4:
        return 14 + (p - 4) + (q - 4)
    return 7 + (p % 4) + (q % 4)
