"""Figures of the static and modal results: quasi-static transmission error and
mesh stiffness, load distribution over the face, Campbell diagram, mode shapes.

Functions take :class:`tgear.analysis.static.StaticResult` / :class:`tgear.analysis.modal.ModalResult`
(plus the model where geometry is needed) and return a matplotlib ``Figure``;
nothing is shown. Units: µm, N/µm, N/mm, mm, Hz, rpm.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_transmission_error", "plot_load_distribution", "plot_campbell",
           "plot_mode_shapes"]


def _figure(w, h) -> Figure:
    return Figure(figsize=(w, h), layout="constrained")


def plot_transmission_error(static, title: str = "") -> Figure:
    """Quasi-static TE (µm) and tangent mesh stiffness (N/µm) over one mesh period."""
    fig = _figure(7.5, 5.0)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    period = static.theta1[-1] + (static.theta1[1] - static.theta1[0])
    x = static.theta1 / period
    ax1.plot(x, static.transmission_error * 1e6, "o-", ms=3)
    ax1.set_ylabel("transmission error (µm)")
    ax1.set_title(title or f"quasi-static transmission error at {static.speed_rpm:.0f} rpm "
                  f"(peak-to-peak {static.transmission_error_ptp * 1e6:.2f} µm)")
    ax2.step(x, static.mesh_stiffness_curve / 1e6, where="mid")
    ax2.set_ylabel("mesh stiffness (N/µm)")
    ax2.set_xlabel("pinion position (mesh periods)")
    for a in (ax1, ax2):
        a.grid(alpha=0.3)
    return fig


def plot_load_distribution(static, model) -> Figure:
    """Load per unit length along each contact line across the face (N/mm vs η, mm)
    and the contact pattern in the base plane (ξ, η) at θ1 = 0."""
    mesh = model.mesh
    st = static.mesh_state
    xi = mesh.xi(0.0)
    eta = np.broadcast_to(mesh.eta, xi.shape)
    q = st.force / mesh.weight / 1e3   # N per mm of contact line
    fig = _figure(10.0, 4.2)
    ax1, ax2 = fig.subplots(1, 2)
    zone = st.stiffness > 0
    for k in range(xi.shape[0]):
        if np.any(st.force[k] > 0):
            ax1.plot(eta[k] * 1e3, np.where(zone[k], q[k], np.nan), ".-", label=f"line {k}")
    ax1.set_xlabel("position across the face η (mm)")
    ax1.set_ylabel("load per unit length (N/mm)")
    ax1.set_title(f"load distribution, F_mesh = {st.total_force:.0f} N")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    sc = ax2.scatter(xi[zone] * 1e3, eta[zone] * 1e3, c=q[zone], s=12, cmap="viridis")
    ax2.axvline(mesh.xi_A * 1e3, color="0.5", ls="--")
    ax2.axvline(mesh.xi_E * 1e3, color="0.5", ls="--")
    ax2.set_xlabel("position along the line of action ξ (mm)")
    ax2.set_ylabel("η (mm)")
    ax2.set_title("contact pattern (zone A–E dashed)")
    fig.colorbar(sc, ax=ax2, label="N/mm")
    return fig


def plot_campbell(speeds_rpm, frequencies_hz, z1: int, harmonics=(1, 2, 3), damping=None,
                  max_hz=None) -> Figure:
    """Damped frequencies vs pinion speed with the mesh orders n·Z1 and the
    rotation order; crossings are the critical speeds. ``frequencies_hz``
    (n_speeds, n_modes) from :func:`tgear.analysis.modal.campbell`."""
    s = np.asarray(speeds_rpm, float)
    F = np.asarray(frequencies_hz, float)
    fig = _figure(7.5, 5.0)
    ax = fig.subplots()
    top = max_hz or float(np.nanmax(F)) * 1.05
    for j in range(F.shape[1]):
        ax.plot(s, F[:, j], color="C0", lw=1)
    for n in harmonics:
        ax.plot(s, n * z1 * s / 60, "--", color="C3", lw=1)
        xe = min(s[-1], top * 60 / (n * z1))
        ax.text(xe, n * z1 * xe / 60, f" {n}·f_m", color="C3", va="bottom", fontsize=8)
    ax.plot(s, s / 60, ":", color="0.3", lw=1)
    ax.set_ylim(0, top)
    ax.set_xlim(s[0], s[-1])
    ax.set_xlabel("pinion speed N₁ (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("Campbell diagram of the linearised system (mesh orders dashed)")
    ax.grid(alpha=0.3)
    return fig


def plot_mode_shapes(model, modal_result, n_modes: int = 4) -> Figure:
    """Lateral (u_x, u_y) and torsional (R θ_z) deflection along both shafts for the
    modes with the largest mesh energy share (undamped, mass-normalised)."""
    share = modal_result.mesh_energy_share
    idx = np.argsort(-share)[:n_modes]
    fig = _figure(10.0, 2.4 * n_modes)
    axes = fig.subplots(len(idx), 2, squeeze=False)
    pair = model.gear_pair
    for row, m in zip(axes, idx):
        phi = modal_result.shapes[:, m]
        scale = np.abs(phi).max() or 1.0
        for ax, name, rb in zip(row, ("pinion_shaft", "gear_shaft"),
                                (pair.base_radius1, pair.base_radius2)):
            sh, o = model.shafts[name], model.offsets[name]
            z = sh.z * 1e3
            for k, lab in ((0, "u_x"), (1, "u_y")):
                ax.plot(z, phi[o + k::6][: sh.n_nodes] / scale, label=lab)
            ax.plot(z, rb * phi[o + 5::6][: sh.n_nodes] / scale, label="R_b θ_z")
            ax.set_title(f"{name}: mode {m}, {modal_result.frequencies_hz[m]:.0f} Hz, "
                         f"mesh share {share[m]:.2f}", fontsize=9)
            ax.set_xlabel("z (mm)")
            ax.grid(alpha=0.3)
        row[0].set_ylabel("normalised deflection")
        row[0].legend(fontsize=7)
    return fig
