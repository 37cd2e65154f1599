"""The result of a mesh evaluation, shared by :mod:`tgear.elements.mesh`, its Taichi kernel
(:mod:`tgear.kernels.mesh`) and its NumPy twin (:mod:`tgear.reference.mesh`), which
import it from here rather than from :mod:`tgear.elements.mesh` (no import cycle)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MeshState", "CHUNK_POINTS"]

CHUNK_POINTS = 256
"""Target number of points per kernel work chunk (one chunk = slices of one group)."""


@dataclass(frozen=True)
class MeshState:
    """Result of one mesh evaluation (batched: leading dimension B).

    delta (B, n_k, n_s): normal approach Δ (m), 0 outside the active zone;
    force (B, n_k, n_s): f = k max(Δ, 0) (N); stiffness (B, n_k, n_s): k_kj in
    the zone, 0 outside (N/m); total_force (B,): F_mesh = Σ f (N); gen_force
    (B, n_m): Σ f V (N, N·m); K (B, n_m, n_m) over the active points, or None.
    """

    delta: np.ndarray
    force: np.ndarray
    stiffness: np.ndarray
    total_force: np.ndarray
    gen_force: np.ndarray
    K: np.ndarray | None

    @property
    def active(self) -> np.ndarray:
        """Points in contact: in the zone with Δ > 0."""
        return (self.stiffness > 0.0) & (self.delta > 0.0)

    @property
    def mesh_stiffness(self) -> np.ndarray:
        """Tangent mesh stiffness Σ_active k_kj (B,) (N/m)."""
        return np.where(self.active, self.stiffness, 0.0).sum(axis=(-2, -1))

    def squeeze(self) -> "MeshState":
        """Drop the batch dimension of a single evaluation."""
        return MeshState(*(None if a is None else a[0] for a in (
            self.delta, self.force, self.stiffness, self.total_force, self.gen_force, self.K)))
