"""Taichi kernel of the condensed Newton's nonlinear forces: the gear mesh (paper
eq. P1) and every short bearing (P4) of m states in one launch.

The time integration evaluates f_S(x_S, v_S, t) — the forces on the nonlinear
DOFs, the mesh block first, then (u_x, u_y) of each journal — one to three times
a step. Evaluated by the mesh kernel and the bearing kernel separately, a call
would be two launches and ~25 NumPy operations of gathering (the journal states
out of x_S, the bearing forces and Jacobians into f and the tangent, the sums over
the contact points for the tangent, the contact-loss counts): on the paper's
models, more Python than computation. Here one launch reads x_S, v_S
and θ1 of each state and writes f_S in the solver's order, the journals'
Jacobians, the film forces and a status, and leaves in the mesh work array the
slice sums, the force per line and the counts that the tangent and the
recording need (:class:`tgear.kernels.mesh.MeshWorkspace`).

The NumPy twin with the same class and layout is :mod:`tgear.reference.forces`.

Arrays (float64, C-contiguous; m states, s = n_m + 2 n_b nonlinear DOFs)
--------------------------------------------------------------------------
io (m, n_io), per state: inputs [θ1, ω1, x_S (s), v_S (s)], outputs [f_S (s),
    −∂F/∂(x, y, ẋ, ẏ) of each journal (8 n_b, row-major 2 × 4), the film force F
    on each journal (2 n_b), the status of each journal (n_b), the state's
    status (the largest: 0 ok, 1 a journal touches the clearance circle)];
bp (max(n_b, 1), 5): [R, L, C, μ, spin] of each bearing (its journal turns at
    spin · ω1; one row of zeros without bearings);
the mesh work array of a :class:`~tgear.kernels.mesh.MeshWorkspace` for m states
(without K_M).

A non-finite input gives non-finite outputs (Taichi's fast math does not promise
a NaN test inside the kernel): the callers test the sum of the journals' outputs
(``outputs``: J, film, status) in Python (:class:`tgear.dynamics.forces.SpeedForces`, the
batch's forces); a non-finite mesh block reaches the Newton residual.
"""

# no `from __future__ import annotations`: Taichi reads the annotations as objects

import numpy as np

from tgear.kernels.runtime import _import_taichi, lazy_build

ti = _import_taichi()  # import only: no ti.init here

__all__ = ["ForcesWorkspace", "io_layout", "io_views"]



def io_layout(s: int, n_b: int) -> dict:
    """Column offsets of a state's io row (module docstring)."""
    o = {"theta": 0, "omega": 1, "x": 2, "v": 2 + s, "f": 2 + 2 * s}
    o["J"] = o["f"] + s
    o["film"] = o["J"] + 8 * n_b
    o["status_b"] = o["film"] + 2 * n_b
    o["status"] = o["status_b"] + n_b
    o["size"] = o["status"] + 1
    return o


def io_views(ws) -> None:
    """Set the views of a workspace's ``io`` (m, n_io) rows (module docstring):
    theta, omega, x, v, f, J (m, n_b, 2, 4), film (m, n_b, 2), status_b, status."""
    io, lay, s, nb, m = ws.io, ws.lay, ws.s, ws.n_b, ws.m
    ws.theta, ws.omega = io[:, lay["theta"]], io[:, lay["omega"]]
    ws.x = io[:, lay["x"]:lay["x"] + s]
    ws.v = io[:, lay["v"]:lay["v"] + s]
    ws.f = io[:, lay["f"]:lay["f"] + s]
    ws.J = io[:, lay["J"]:lay["J"] + 8 * nb].reshape(m, nb, 2, 4)
    ws.film = io[:, lay["film"]:lay["film"] + 2 * nb].reshape(m, nb, 2)
    ws.status_b = io[:, lay["status_b"]:lay["status_b"] + nb]
    ws.status = io[:, lay["status"]]
    ws.outputs = io[:, lay["J"]:lay["status"]]      # the journals' J, film, status


class ForcesWorkspace:
    """The arrays and the launch of f_S for m states (the kernel's twin:
    :class:`tgear.reference.forces.ForcesWorkspace`).

    Parameters
    ----------
    mesh : GearMesh or None (a linear mesh: no mesh block)
    bearings : sequence of ShortBearing (empty: linear bearings)
    spins : the journal speed of each bearing per unit pinion speed
    m : number of states

    ``n_mesh`` is the length of the mesh block (mesh.n_dofs, or 0), ``s`` that of
    x_S; ``params``, ``spins`` are views of ``bp``.

    Write θ1, ω1, x_S and v_S into :attr:`theta`, :attr:`omega`, :attr:`x`,
    :attr:`v` (views of ``io``), call :meth:`launch`, read :attr:`f`,
    :attr:`J`, :attr:`film`, :attr:`status` and the mesh views of :attr:`mesh_ws`
    (``slice_sums``, ``line_force``, ``counts``, ``state``) — all overwritten by
    the next launch.
    """

    def __init__(self, mesh, bearings, spins, m: int = 1):
        from tgear.elements.bearing import pack_params
        self.m, self.n_b = int(m), len(bearings)
        self.n_mesh = mesh.n_dofs if mesh is not None else 0
        self.s = self.n_mesh + 2 * self.n_b
        self.lay = lay = io_layout(self.s, self.n_b)
        self.io = np.zeros((self.m, lay["size"]))
        bp = np.zeros((max(self.n_b, 1), 5))
        if self.n_b:
            bp[:, :4] = pack_params(bearings)
            bp[:, 4] = spins
        self.bp = bp
        self.params, self.spins = bp[:self.n_b, :4], bp[:self.n_b, 4]   # views
        self.mesh_ws = None
        if mesh is not None:
            self.mesh_ws = self._mesh_workspace(mesh)
        io_views(self)
        self._launch = None

    def _mesh_workspace(self, mesh):
        from .mesh import MeshWorkspace
        return MeshWorkspace(mesh, need_K=False, nb=self.m)

    def launch(self):
        """Evaluate the states in ``io`` (one launch, prepared once)."""
        if self._launch is None:
            from .runtime import prepared_launch
            from .bearing import SERIAL_BELOW_ALIGNED
            from .mesh import PARALLEL_POINTS
            k = _get_kernel()
            ws = self.mesh_ws
            wm = ws.work if ws is not None else np.zeros(1)
            npts = ws.mesh.n_points if ws is not None else 0
            serial = (self.m * npts < PARALLEL_POINTS and self.m * self.n_b < SERIAL_BELOW_ALIGNED)
            self._launch = prepared_launch(k.kernel, wm, self.io, self.bp, self.n_mesh,
                                           self.n_b, ws is not None, bool(serial), ordinary=k)
        self._launch()


def _build():
    """Define the kernel (after ti.init) from the mesh kernel's loop bodies and the
    bearing kernel's journal function."""
    from . import mesh as mesh_kernels
    from .bearing import _aligned_state
    from .runtime import check_finite, debug_enabled
    H = mesh_kernels._H
    body = mesh_kernels._get_kernel()
    chunk_points, assemble, out_row = body.chunk_points, body.assemble, body.out_row
    f64, i32 = ti.f64, ti.i32
    nd1 = ti.types.ndarray(dtype=f64, ndim=1)
    nd2 = ti.types.ndarray(dtype=f64, ndim=2)

    @ti.func
    def mesh_inputs(wm: ti.template(), io: ti.template(), m, b, nm):
        """Copy state b's θ1 and mesh block of x_S into the mesh work array."""
        o_X = ti.cast(wm[H["n_static"]], i32)
        wm[o_X + b * (1 + nm)] = io[b, 0]
        for i in range(nm):
            wm[o_X + b * (1 + nm) + 1 + i] = io[b, 2 + i]

    @ti.func
    def journal(io: ti.template(), bp: ti.template(), b, k, nm, nbear):
        """Journal k of state b: its f_S rows, −∂F/∂(x, y, ẋ, ẏ), film force, status."""
        s = nm + 2 * nbear
        o_f = 2 + 2 * s
        o_J = o_f + s
        o_film = o_J + 8 * nbear
        o = nm + 2 * k
        r = _aligned_state(bp[k, 0], bp[k, 1], bp[k, 2], bp[k, 3], io[b, 2 + o],
                           io[b, 3 + o], io[b, 2 + s + o], io[b, 3 + s + o],
                           bp[k, 4] * io[b, 1])
        io[b, o_f + o] = -r[0]
        io[b, o_f + o + 1] = -r[1]
        for c in ti.static(range(8)):
            io[b, o_J + 8 * k + c] = -r[2 + c]
        io[b, o_film + 2 * k] = r[0]
        io[b, o_film + 2 * k + 1] = r[1]
        io[b, o_film + 2 * nbear + k] = r[10]

    @ti.func
    def gather(wm: ti.template(), io: ti.template(), m, b, nm, nbear, has_mesh: ti.template()):
        """State b's mesh block of f_S from the mesh row, and its status (the
        largest journal status)."""
        s = nm + 2 * nbear
        o_f = 2 + 2 * s
        o_sb = o_f + s + 10 * nbear
        if ti.static(has_mesh):
            ob = out_row(wm, m, b, 0)
            for i in range(nm):
                io[b, o_f + i] = wm[ob + 1 + i]
        st = 0.0
        for k in range(nbear):
            st = ti.max(st, io[b, o_sb + k])
        io[b, o_sb + nbear] = st

    @ti.func
    def state_forces(wm: ti.template(), io: ti.template(), bp: ti.template(), m, b, nm,
                     nbear, has_mesh: ti.template()):
        """Everything of one launch for state b alone, serially (for kernels that
        evaluate the forces inside their own loop over states: :mod:`tgear.kernels.march`)."""
        if ti.static(has_mesh):
            mesh_inputs(wm, io, m, b, nm)
            n_c = ti.cast(wm[H["n_c"]], i32)
            for c in range(n_c):
                chunk_points(wm, m, b, c, 0)
            assemble(wm, m, b, 0)
        for k in range(nbear):
            journal(io, bp, b, k, nm, nbear)
        gather(wm, io, m, b, nm, nbear, has_mesh)

    @ti.kernel
    def forces(wm: nd1, io: nd2, bp: nd2, nm: i32, nbear: i32,
               has_mesh: ti.template(), serial: ti.template()):
        m = io.shape[0]
        if ti.static(has_mesh):
            n_c = ti.cast(wm[H["n_c"]], i32)
            ti.loop_config(serialize=True)
            for b in range(m):
                mesh_inputs(wm, io, m, b, nm)
            ti.loop_config(serialize=serial)
            for t_ in range(m * n_c):   # the (b, c) pairs, row-major
                b = t_ // n_c
                c = t_ % n_c
                chunk_points(wm, m, b, c, 0)
            ti.loop_config(serialize=serial)
            for b in range(m):
                assemble(wm, m, b, 0)
        ti.loop_config(serialize=serial)
        for t_ in range(m * nbear):   # the (b, k) pairs, row-major
            b = t_ // nbear
            k = t_ % nbear
            journal(io, bp, b, k, nm, nbear)
        ti.loop_config(serialize=True)
        for b in range(m):
            gather(wm, io, m, b, nm, nbear, has_mesh)

    debug = debug_enabled()

    def launch(wm, io, bp, nm, nbear, has_mesh, serial):
        forces(wm, io, bp, nm, nbear, bool(has_mesh), bool(serial))
        if debug:
            s = nm + 2 * nbear
            check_finite("nonlinear forces", io[:, 2 + 2 * s:], io[:, :2 + 2 * s])

    launch.kernel = forces
    launch.state_forces = state_forces   # for tgear.kernels.march
    return launch


_get_kernel = lazy_build(_build)
