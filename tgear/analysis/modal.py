"""Modal analysis of the linearised transmission (docs/architecture.md §6, the paper's §3).

The pure eigen-solutions (:func:`undamped_modes`, :func:`modal_damping_matrix`,
:func:`complex_modes`, :func:`mesh_energy_share`, :func:`tooth_critical_speeds`)
live in :mod:`tgear.analysis.eigen` and are re-exported here.

The model-level entry point :func:`modal` linearises the model at its static
solution for a speed (mean mesh stiffness, bearing K_b, C_b, gyroscopic terms).
It and :func:`campbell`, :func:`stability_threshold` run BLAS on one thread
(:mod:`tgear.blas`: on more threads the dense eigen-problems are many times
slower).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tgear.blas import one_blas_thread
from tgear.analysis.eigen import (_dense, check_damping_ratio, complex_modes, mesh_energy_share,  # noqa: F401
                    modal_damping_matrix, tooth_critical_speeds, undamped_modes)

__all__ = ["undamped_modes", "modal_damping_matrix", "complex_modes", "mesh_energy_share",
           "tooth_critical_speeds", "ModalResult", "modal", "campbell", "stability_threshold"]


@dataclass(frozen=True)
class ModalResult:
    """Modes of the model linearised at its static solution for one speed.

    ``frequencies_hz`` / ``mesh_energy_share``: undamped modes of the
    conservative system (M, K_S + K_C + mean K_M + sym K_b), rigid modes at 0 Hz;
    ``damped_frequencies_hz`` / ``damping_ratios`` / ``damped_mesh_energy_share``:
    complex modes with the bearings (K_b, C_b), gyroscopics and the modal damping;
    ``critical_speeds_rpm``: tooth critical speeds sorted by mesh share, from the
    lightly damped complex modes (ζ < 0.3). The film's damping C_b ω exceeds K_b
    many times at kHz frequencies, so it stiffens the journals of the mesh modes:
    the paper spur set's 2180 Hz undamped mesh mode sits at 2814 Hz with it.
    ``stability_threshold_rpm``: the oil-film stability threshold (or None).
    """

    speed_rpm: float
    frequencies_hz: np.ndarray
    shapes: np.ndarray
    mesh_energy_share: np.ndarray
    damped_frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    eigenvalues: np.ndarray
    damped_mesh_energy_share: np.ndarray
    critical_speeds: list
    stability_threshold_rpm: float | None

    @property
    def critical_speeds_rpm(self) -> np.ndarray:
        return np.array([r[0] for r in self.critical_speeds])


@one_blas_thread()
def modal(model, speed_rpm: float, *, zeta=None, share_threshold: float = 0.1,
          stability_range_rpm=None, static=None) -> ModalResult:
    """Modal analysis of ``model`` linearised at its static solution at ``speed_rpm``."""
    from tgear.analysis.linearise import linear_system

    lin = linear_system(model, speed_rpm, static=static, zeta=zeta)
    f, phi = undamped_modes(lin.M, lin.K_conservative)
    share = mesh_energy_share(phi, lin.K_mesh, lin.K_conservative)
    share[f == 0.0] = 0.0  # rigid modes carry no strain energy (the ratio is round-off)
    fd, zd, lam, vec = complex_modes(lin.M, lin.C_total, lin.K_total)
    dshare = mesh_energy_share(vec, lin.K_mesh, lin.K_conservative)
    light = (zd < 0.3) & (fd > 1.0)
    crit = tooth_critical_speeds(np.where(light, fd, 0.0), np.where(light, dshare, 0.0),
                                 model.gear_pair.z1, share_threshold)
    thr = None
    if stability_range_rpm is not None:
        thr = stability_threshold(model, stability_range_rpm, zeta=zeta)
    return ModalResult(speed_rpm, f, phi, share, fd, zd, lam, dshare, crit, thr)


@one_blas_thread()
def campbell(model, speeds_rpm, *, zeta=None, n_modes: int = 20):
    """Damped frequencies and damping ratios over speed: (speeds, freqs (n_s, n_modes), zetas)."""
    from tgear.analysis.linearise import linear_system

    F, Z = [], []
    for s in speeds_rpm:
        lin = linear_system(model, s, zeta=zeta)
        fd, zd, _, _ = complex_modes(lin.M, lin.C_total, lin.K_total)
        flex = fd > 1e-3
        F.append(fd[flex][:n_modes])
        Z.append(zd[flex][:n_modes])
    return np.asarray(speeds_rpm, float), np.array(F), np.array(Z)


@one_blas_thread()
def stability_threshold(model, speeds_rpm, *, zeta=None, tol_rpm: float = 1.0):
    """Lowest pinion speed (rpm) at which a complex eigenvalue of the linearised
    system crosses to a positive real part (oil whirl / whip onset), found on the
    grid ``speeds_rpm`` and refined by bisection; None if stable on the range."""
    from tgear.analysis.linearise import linear_system

    def unstable(s):
        lin = linear_system(model, s, zeta=zeta)
        _, _, lam, _ = complex_modes(lin.M, lin.C_total, lin.K_total)
        return bool(np.any(lam.real > 1e-6 * np.maximum(np.abs(lam), 1.0)))

    speeds = np.sort(np.asarray(speeds_rpm, float))
    prev = None
    for s in speeds:
        if unstable(s):
            if prev is None:
                return float(s)
            lo, hi = prev, s
            while hi - lo > tol_rpm:
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
            return float(hi)
        prev = s
    return None
