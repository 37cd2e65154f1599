"""Readable text summaries of a model (used by ``tgear info`` and ``make demo``)."""

from __future__ import annotations

import numpy as np

from tgear.config import Config
from tgear.analysis.iso_dynamic_factor import config_iso_factors, iso_dynamic_factor_for_config
from tgear.model.loads import Imbalance, body_center_node
from tgear.model.assembly import SHAFTS, build_model


def _table(rows, header):
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def iso_dynamic_factor_rows(config: Config,
                            speed_rpm: float | None = None) -> list[tuple[str, str]]:
    """Two (label, value) rows: ISO 6336-1 method B m_red, c_γα, n_E1, and N, K_v at a speed.

    ``speed_rpm``: default the config's ``operating.speed_rpm``
    (:func:`tgear.analysis.iso_dynamic_factor.iso_dynamic_factor_for_config`).
    """
    r = iso_dynamic_factor_for_config(config, speed_rpm)
    cb = config_iso_factors(config)[2]
    return [
        ("ISO 6336-1 m_red / c_γα / n_E1",
         f"{r.reduced_mass_g_mm:.2f} g/mm / {r.cgamma_alpha_N_mm_um:.2f} N/(mm·µm) "
         f"(C_B = {cb:.3f}) / {r.resonance_speed_rpm:.0f} rpm"),
        (f"ISO 6336-1 K_v at {r.speed_rpm:.1f} rpm",
         f"N = {r.resonance_ratio:.3f}, K_v = {r.dynamic_factor:.3f} ({r.speed_range} range; "
         f"N_S = {r.main_resonance_lower_limit:.2f}, B_p / B_f / B_k = "
         f"{r.Bp:.3g} / {r.Bf:.3g} / {r.Bk:.3g})"),
    ]


def excitation_lines(model, speed_rpm: float | None = None) -> list[str]:
    """The imbalance force m e Ω² of each body at ``speed_rpm`` (default the config's),
    with the mass it offsets and where e comes from, and the run-outs."""
    op, g = model.config.operating, model.config.gear
    speed = op.speed if speed_rpm is None else float(speed_rpm)
    rows = Imbalance(model, speed * np.pi / 30).rows
    amp = {node: a for node, _, a, _, _ in rows}
    out = [f"Excitations at {speed:.1f} rpm"]
    for who, shaft, w in (("pinion", "pinion_shaft", speed * np.pi / 30),
                          ("gear", "gear_shaft", speed * np.pi / 30 * model.gear_pair.z1
                           / model.gear_pair.z2)):
        e = getattr(op, f"imbalance_{who}")
        grade = getattr(op, f"balance_grade_{who}")
        bspeed = op.balance_speed if op.balance_speed is not None else op.speed
        src = (f"from G {grade * 1e3:g} mm/s at {bspeed:.1f} rpm" if grade is not None
               else "imbalance_" + who + "_mm")
        m = model.imbalance_mass(shaft)
        force = amp.get(body_center_node(model, shaft), 0.0)
        out.append(f"  {who} imbalance: e = {e * 1e3:.4g} mm ({src}) on m = {m:.2f} kg "
                   f"({op.imbalance_mass}): m e Ω² = {force:.1f} N at {w * 30 / np.pi:.1f} rpm")
        run = getattr(g, f"runout_{who}")
        if run > 0:
            out.append(f"  {who} run-out: e = {run * 1e6:.3g} µm at "
                       f"{getattr(g, f'runout_phase_{who}'):g}°, once per {who} revolution")
    return out


def model_summary(config: Config, bearing_stiffness: float = 1e8,
                  speed_rpm: float | None = None) -> str:
    """DOFs, masses, gear geometry and contact ratios, ISO 6336-1 K_v at ``speed_rpm``
    (default the config's), lowest shaft frequencies."""
    model = build_model(config)
    g = model.gear_pair
    iso = iso_dynamic_factor_for_config(config, speed_rpm)  # the config's C_M, C_R, C_B
    lines = [f"tgear model: {config.title or config.source}", ""]
    lines.append(f"DOFs: {model.n_dof} ({', '.join(f'{k}: {s.n_nodes} nodes' for k, s in model.shafts.items())})")
    lines.append("Masses: " + ", ".join(f"{k} {m:.2f} kg" for k, m in model.masses.items()))
    lines.append("")
    lines.append("Gear pair")
    geo = [
        ("teeth Z1 / Z2", f"{g.z1} / {g.z2}"),
        ("normal module", f"{g.normal_module * 1e3:.3f} mm"),
        ("helix angle β / base β_b", f"{np.degrees(g.helix_angle):.3f}° / {np.degrees(g.base_helix_angle):.3f}°"),
        ("operating pressure angle α_wt", f"{np.degrees(g.operating_pressure_angle):.3f}°"),
        ("centre distance", f"{g.center_distance * 1e3:.3f} mm"),
        ("base radii R_b1 / R_b2", f"{g.base_radius1 * 1e3:.3f} / {g.base_radius2 * 1e3:.3f} mm"),
        ("transverse base pitch", f"{g.base_pitch * 1e3:.4f} mm"),
        ("contact ratios ε_α / ε_β / ε_γ", f"{g.contact_ratio_profile:.4f} / {g.contact_ratio_overlap:.4f} / {g.contact_ratio_total:.4f}"),
        ("ISO 6336 c′ / c_γα", f"{iso.cprime / 1e9:.3f} / {iso.cgamma_alpha / 1e9:.3f} N/(mm·µm)"),
        *iso_dynamic_factor_rows(config, speed_rpm),
    ]
    lines += [f"  {k:32s} {v}" for k, v in geo]
    lines.append("")
    lines += excitation_lines(model, speed_rpm)
    lines.append("")
    rows = []
    for s in SHAFTS:
        free = model.shaft_frequencies(s)
        sup = model.shaft_frequencies(s, bearing_stiffness=bearing_stiffness)
        free = free[free > 1.0][:6]
        sup = sup[sup > 1.0][:6]
        rows.append((s, " ".join(f"{f:8.1f}" for f in free), " ".join(f"{f:8.1f}" for f in sup)))
    lines.append("Lowest natural frequencies of the uncoupled shafts (Hz; bending modes appear once per plane)")
    lines.append(_table(rows, ("shaft", "free-free", f"on {bearing_stiffness:.0e} N/m bearings")))
    return "\n".join(lines)


def static_summary(model, res) -> str:
    """Readable table of a :class:`~tgear.analysis.static.StaticResult`."""
    lines = [f"Static solution at {res.speed_rpm:.1f} rpm",
             f"  mesh force {res.mesh_force:.1f} N (C_m / (R_b1 cos β_b) = {res.nominal_mesh_force:.1f} N)",
             f"  operating centre distance {res.center_distance * 1e3:.4f} mm, "
             f"pressure angle {np.degrees(res.operating_pressure_angle):.4f}°",
             f"  transmission error: mean {res.mean_transmission_error * 1e6:.3f} µm, "
             f"peak-to-peak {res.transmission_error_ptp * 1e6:.3f} µm",
             f"  mesh stiffness {res.mesh_stiffness_curve.min() / 1e6:.1f} .. "
             f"{res.mesh_stiffness_curve.max() / 1e6:.1f} N/µm"]
    lines += [f"  {k}: {v}" for k, v in iso_dynamic_factor_rows(model.config, res.speed_rpm)]
    lines.append("")
    for s, (tx, ty) in res.shaft_tilts.items():
        lines.append(f"  {s} rigid-body tilts θx {tx * 1e6:.2f} µrad, θy {ty * 1e6:.2f} µrad")
    rows = [(b.name, f"{b.eccentricity_ratio:.4f}", f"{np.degrees(b.attitude_angle):.2f}",
             f"{b.load[0]:.1f}", f"{b.load[1]:.1f}",
             " ".join(f"{v / 1e6:.1f}" for v in b.K.ravel()),
             " ".join(f"{v / 1e3:.1f}" for v in b.C.ravel())) for b in res.bearings]
    lines += ["", _table(rows, ("bearing", "ε", "φ (°)", "load x (N)", "load y (N)",
                                "K xx xy yx yy (N/µm)", "C xx xy yx yy (kN·s/m)"))]
    return "\n".join(lines)


def modes_summary(res, n_modes: int = 20) -> str:
    """Readable table of a :class:`~tgear.analysis.modal.ModalResult`."""
    f, share = res.frequencies_hz, res.mesh_energy_share
    flex = np.flatnonzero(f > 0)[:n_modes]
    rows = [(str(i), f"{f[i]:.1f}", f"{share[i]:.3f}") for i in flex]
    lines = [f"Modes at {res.speed_rpm:.1f} rpm (undamped, mean mesh stiffness, bearings' direct stiffness)",
             _table(rows, ("mode", "frequency (Hz)", "mesh energy share"))]
    fd, zd = res.damped_frequencies_hz, res.damping_ratios
    osc = np.flatnonzero(fd > 1.0)[:n_modes]
    rows = [(f"{fd[i]:.1f}", f"{zd[i]:.4f}") for i in osc]
    lines += ["", "Damped modes (bearings K_b, C_b, gyroscopics, modal damping)",
              _table(rows, ("frequency (Hz)", "damping ratio"))]
    rows = [(f"{r[0]:.1f}", str(r[1]), str(r[2]), f"{r[3]:.1f}", f"{r[4]:.3f}")
            for r in res.critical_speeds[:12]]
    lines += ["", "Tooth critical speeds (n·f_m = f_k), by mesh energy share",
              _table(rows, ("pinion rpm", "mode", "harmonic n", "f_k (Hz)", "share"))]
    thr = res.stability_threshold_rpm
    lines += ["", "Oil-film stability threshold: " + ("none found in the range" if thr is None
                                                       else f"{thr:.0f} rpm")]
    return "\n".join(lines)
