"""NumPy twin of :mod:`tgear.kernels.forces`: the condensed Newton's nonlinear
forces (gear mesh and short bearings) of m states.

The kernel's :class:`tgear.kernels.forces.ForcesWorkspace` (constructor, views and
io layout inherited) with the launch computed by the twins of the parts:
:func:`tgear.reference.mesh.mesh_contact` for the mesh and
:func:`tgear.reference.bearing.aligned_force` for the journals, the slice sums,
line forces and counts by whole-array sums over the points.
"""

from __future__ import annotations

import numpy as np

from tgear.kernels import forces as kernel_forces
from tgear.reference.bearing import N_GAUSS, aligned_force
from tgear.reference.mesh import mesh_contact

__all__ = ["ForcesWorkspace"]


class _MeshViews:
    """The mesh outputs the kernel's MeshWorkspace exposes (here plain arrays)."""

    def __init__(self, mesh, m):
        self.mesh = mesh
        self.slice_sums = np.zeros((m, 3, mesh.n_slices))
        self.line_force = np.zeros((m, mesh.n_lines))
        self.counts = np.zeros((m, 2))
        self.total_force = np.zeros(m)
        self.state = None


class ForcesWorkspace(kernel_forces.ForcesWorkspace):
    """Twin of :class:`tgear.kernels.forces.ForcesWorkspace`: the same parameters,
    arrays and views (inherited), the launch computed with the NumPy twins."""

    def _mesh_workspace(self, mesh):
        return _MeshViews(mesh, self.m)

    def launch(self):
        nm, nb, m = self.n_mesh, self.n_b, self.m
        if self.mesh_ws is not None:
            mesh = self.mesh_ws.mesh
            st = mesh_contact(mesh, self.x[:, :nm], self.theta, need_K=False)
            self.f[:, :nm] = st.gen_force
            ka = np.where(st.active, st.stiffness, 0.0)
            xi = mesh.xi(self.theta)
            views = self.mesh_ws
            views.slice_sums[:] = np.stack([ka.sum(axis=1), (ka * xi).sum(axis=1),
                                            (ka * xi * xi).sum(axis=1)], axis=1)
            views.line_force[:] = st.force.sum(axis=-1)
            views.counts[:, 0] = (st.stiffness > 0).sum(axis=(1, 2))
            views.counts[:, 1] = st.active.sum(axis=(1, 2))
            views.total_force[:] = st.total_force
            views.state = st
        if nb:
            xb = self.x[:, nm:].reshape(m, nb, 2)
            vb = self.v[:, nm:].reshape(m, nb, 2)
            states = np.concatenate([xb, vb, (self.omega[:, None] * self.spins)[:, :, None]],
                                    axis=2).transpose(1, 0, 2)          # (nb, m, 5)
            out = aligned_force(self.params, states, N_GAUSS).transpose(1, 0, 2)  # (m, nb, 11)
            self.f[:, nm:] = -out[:, :, :2].reshape(m, -1)
            self.J[:] = -out[:, :, 2:10].reshape(m, nb, 2, 4)
            self.film[:] = out[:, :, :2]
            self.status_b[:] = out[:, :, 10]
            self.status[:] = out[:, :, 10].max(axis=1)
        else:
            self.status[:] = 0.0
