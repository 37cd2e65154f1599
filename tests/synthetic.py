"""Synthetic tgear results: Datasets of the exact schema of ``tgear.simulate`` and
``tgear.sweep``, built from closed-form signals instead of the solver.

They are meant to exercise the results files, the plots and the dashboard, not to
validate physics, but they are physically plausible for the paper's spur set
(Z1 = 26, Z2 = 157, m = 4 mm, α = 20°, C_m = 255 N·m, clearances 75 / 55 µm):

* mesh force F0 (1 + Σ_i e_i |H(i f_m)| cos(2π i f_m t + φ_i) (1 + m cos Ω1 t)),
  H the response of two tooth modes (2600 Hz, ζ = 0.04; 4300 Hz, ζ = 0.05), e_i
  the static transmission-error harmonics, lowered by the helix angle; contact
  is lost (partly) when the load drops under 45 % of F0;
* bearing reactions on the housing: the static share of the mesh force and of the
  weight, plus the mesh harmonics through a shaft transmissibility, amplitude
  modulated at f_r (m_1 ≈ 0.2, m_2 ≈ 0.15 with nonlinear bearings, 0.07 / 0.15
  with linear ones, as in the paper's Fig. 7), the rotating imbalance force
  m e Ω² (e = 0.2 mm), its 2nd and 3rd harmonics with nonlinear bearings, and a
  resonant noise floor;
* journal positions: the Ocvirk eccentricity and attitude angle (ε = 0.5 / 0.45)
  plus the dynamic reaction through a film stiffness: an orbit of a few tenths of
  a µm well inside the clearance circle;
* the derived variables (R, RMS over the last 5 mesh periods, spectra over the
  whole revolutions of the record, harmonics, sidebands, modulation indices)
  computed with ``tgear.analysis.signals`` as the solver does.

``python tests/synthetic.py DIR`` renders the example figures of docs/figures.md.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

import tgear
from tgear.io.results import annotate
from tgear.analysis.signals import amplitude_spectrum, harmonic_lines, modulation_index, rms

Z1, Z2 = 26, 157
MODULE = 4e-3
ALPHA = np.radians(20.0)
TORQUE = 255.0                                  # N·m on the pinion
BASE_RADIUS1 = 0.5 * MODULE * Z1 * np.cos(ALPHA)
F_STATIC = TORQUE / BASE_RADIUS1                # ≈ 5219 N
BEARINGS = ("B1", "B2", "B3", "B4")
CLEARANCE = np.array([75e-6, 75e-6, 55e-6, 55e-6])
ECCENTRICITY = np.array([0.50, 0.50, 0.45, 0.45])
FILM_STIFFNESS = np.array([4e8, 4e8, 6e8, 6e8])  # N/m
SHAFT_WEIGHT = np.array([180.0, 590.0])         # N, pinion shaft, gear shaft
IMBALANCE_MASS = np.array([4.0, 40.0])          # kg (pinion body, gear body), e = 0.2 mm
ECCENTRIC_MASS = 0.2e-3
TOOTH_MODES = ((2600.0, 0.04, 1.0), (4300.0, 0.05, 0.35))   # f_n (Hz), ζ, weight
SHAFT_MODE = (3500.0, 0.08)                      # transmissibility to the bearings
TE_HARMONICS = np.array([0.09, 0.04, 0.02, 0.012, 0.008])
MESH_STIFFNESS = 4.0e8                           # N/m, mean
LINE_OF_ACTION = np.array([np.sin(ALPHA), np.cos(ALPHA)])

CONFIG_TOML = """\
# synthetic results (tests/synthetic.py), not a solver run
title = "Synthetic paper spur set"

[gear]
teeth_pinion = 26
teeth_gear = 157
normal_module_mm = 4.0
normal_pressure_angle_deg = 20.0
helix_angle_deg = {helix:g}

[operating]
pinion_torque_Nm = 255.0
speed_rpm = {speed:g}

[bearings]
model = "{model}"
radial_clearance_um = [75.0, 75.0, 55.0, 55.0]   # B1..B4 (µm)
"""


def _modal_response(f, helix_angle_deg=0.0, bearing_model="nonlinear"):
    """Mesh-force amplification H(f) of the tooth modes, H(0) = 1 (complex)."""
    shift = (1.0 + 0.003 * helix_angle_deg) * (1.0 if bearing_model == "nonlinear" else 1.012)
    h = sum(w / (1.0 - (f / (fn * shift)) ** 2 + 2j * z * f / (fn * shift)) for fn, z, w in TOOTH_MODES)
    return h / sum(w for _, _, w in TOOTH_MODES)


def critical_speeds_rpm(helix_angle_deg=0.0, harmonics=(1, 2)):
    """Speeds where a mesh harmonic i·f_m meets a tooth mode (sorted, rpm)."""
    shift = 1.0 + 0.003 * helix_angle_deg
    return np.sort([60.0 * fn * shift / (i * Z1) for fn, _, _ in TOOTH_MODES for i in harmonics])


def _transmissibility(f):
    fn, z = SHAFT_MODE
    return 0.5 + np.abs(1.0 / (1.0 - (f / fn) ** 2 + 2j * z * f / fn))


def _noise(n, dt, sigma, rng, shape):
    """Real noise whose amplitude spectrum is sigma·shape(f) (random phases)."""
    f = np.fft.rfftfreq(n, dt)
    amp = sigma * shape(f)
    amp[0] = 0.0
    spec = 0.5 * n * amp * np.exp(2j * np.pi * rng.random(f.size))
    return np.fft.irfft(spec, n)


def _ocvirk_attitude(eps):
    return np.arctan(np.pi * np.sqrt(1.0 - eps ** 2) / (4.0 * eps))


def synthetic_run(speed_rpm: float = 5013.0, n_rev: int = 2, steps_per_mesh: int = 32,
                  seed: int = 0, *, helix_angle_deg: float = 0.0,
                  bearing_model: str = "nonlinear", transient_revolutions: int = 10,
                  title: str | None = None) -> xr.Dataset:
    """One speed, as ``tgear.simulate`` returns it (see the module docstring)."""
    rng = np.random.default_rng(seed)
    fr = speed_rpm / 60.0
    fm = Z1 * fr
    wr = 2 * np.pi * fr
    n = n_rev * Z1 * steps_per_mesh
    dt = 1.0 / (fm * steps_per_mesh)
    t0 = transient_revolutions / fr
    t = t0 + np.arange(n) * dt
    tt = t - t0
    nonlinear = bearing_model == "nonlinear"
    helix_factor = np.exp(-helix_angle_deg / 12.0)

    # mesh force and contact loss
    harmonics = np.arange(1, 6)
    phases = 2 * np.pi * rng.random(5)
    response = _modal_response(harmonics * fm, helix_angle_deg, bearing_model)
    amp = F_STATIC * TE_HARMONICS * helix_factor * (0.25 + np.abs(response))
    lag = np.angle(response)
    mesh_mod = 1.0 + 0.05 * np.cos(wr * tt + 0.4)
    waves = np.array([a * np.cos(2 * np.pi * i * fm * tt + p + q)
                      for i, a, p, q in zip(harmonics, amp, phases, lag)])
    f_noise = _noise(n, dt, 0.6, rng, lambda f: np.abs(_modal_response(f, helix_angle_deg)))
    mesh = F_STATIC + waves.sum(axis=0) * mesh_mod + f_noise
    contact_loss = np.clip((0.45 * F_STATIC - mesh) / (0.45 * F_STATIC), 0.0, 1.0)
    mesh = np.maximum(mesh, 0.0)
    te = mesh / MESH_STIFFNESS + 1.5e-6 * helix_factor * np.cos(2 * np.pi * fm * tt + phases[0])

    # bearing reactions on the housing, (time, bearing, axis)
    asym = 0.06 * np.sin(np.radians(helix_angle_deg)) / np.sin(np.radians(10.0))
    share = np.array([0.5 + asym, 0.5 - asym, 0.5 - 0.7 * asym, 0.5 + 0.7 * asym])
    sign = np.array([-1.0, -1.0, 1.0, 1.0])           # pinion pushed along -d, gear along +d
    shaft = np.array([0, 0, 1, 1])
    m_nl = np.array([0.20, 0.15, 0.10, 0.08, 0.05])
    m_lin = np.array([0.07, 0.15, 0.05, 0.03, 0.02])
    m_i = m_nl if nonlinear else m_lin
    omega = np.array([wr, -wr * Z1 / Z2])             # pinion +z, gear -z
    reaction = np.empty((n, 4, 2))
    static = np.empty((4, 2))
    for b in range(4):
        s = shaft[b]
        weight = np.array([0.0, -SHAFT_WEIGHT[s]])
        static[b] = share[b] * (sign[b] * F_STATIC * LINE_OF_ACTION + weight)
        trans = 0.4 * _transmissibility(harmonics * fm) * (1.0 if s == 0 else 0.7)
        dyn = np.zeros(n)
        for k, i in enumerate(harmonics):
            w = 2 * np.pi * i * fm * tt + phases[k] + lag[k] + 0.3 * b
            ai = amp[k] * trans[k] * share[b]
            pm = 0.35 * m_i[k] * (1 if k == 1 else 0.3)   # a little phase modulation: unequal bands
            dyn += ai * ((1 + m_i[k] * np.cos(wr * tt + 0.5 * k + b)) * np.cos(w)
                         + pm * np.sin(wr * tt + 0.5 * k + b) * np.sin(w))
        dyn += _noise(n, dt, 0.08, rng, lambda f: 1 + 0.5 * _transmissibility(f))
        f_imb = share[b] * IMBALANCE_MASS[s] * ECCENTRIC_MASS * omega[s] ** 2
        ang = omega[s] * tt + 0.8 * s
        rot = f_imb * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        if nonlinear:
            rot += 0.15 * f_imb * np.stack([np.cos(2 * ang), np.sin(2 * ang)], axis=-1)
            rot += 0.07 * f_imb * np.stack([np.cos(3 * ang), np.sin(3 * ang)], axis=-1)
        reaction[:, b, :] = static[b] + dyn[:, None] * (sign[b] * LINE_OF_ACTION) + rot

    # journal positions: Ocvirk static position plus the dynamic reaction through the film
    position = np.empty((n, 4, 2))
    for b in range(4):
        s = shaft[b]
        rot_sign = 1.0 if s == 0 else -1.0
        load_angle = np.arctan2(static[b, 1], static[b, 0])
        ang = load_angle + rot_sign * _ocvirk_attitude(ECCENTRICITY[b])
        p0 = ECCENTRICITY[b] * CLEARANCE[b] * np.array([np.cos(ang), np.sin(ang)])
        c, sn = np.cos(rot_sign * 0.6), np.sin(rot_sign * 0.6)
        dF = reaction[:, b, :] - static[b]
        dx = (dF @ np.array([[c, sn], [-sn, c]])) / FILM_STIFFNESS[b] * np.array([1.0, 0.6])
        position[:, b, :] = p0 + dx

    # derived quantities, as the solver computes them
    last = 5 * steps_per_mesh
    rms_total = np.array([rms(reaction[-last:, b, :]) for b in range(4)])
    rms_dyn = np.array([rms(reaction[-last:, b, :], fluctuating=True) for b in range(4)])
    spectra, harm, side, mod = [], [], [], []
    for b in range(4):
        u = static[b] / np.linalg.norm(static[b])
        freq, a = amplitude_spectrum(reaction[:, b, :] @ u, dt)
        lines = harmonic_lines(freq, a, fr, Z1, n_harmonics=5, n_sidebands=2)
        spectra.append(a)
        harm.append(lines.harmonics)
        side.append(lines.sidebands)
        mod.append(modulation_index(lines))
    _, mesh_spec = amplitude_spectrum(mesh, dt)
    order = np.arange(n // 2 + 1) / n_rev

    ds = xr.Dataset(
        {
            "mesh_force": ("time", mesh),
            "transmission_error": ("time", te),
            "bearing_reaction": (("time", "bearing", "axis"), reaction),
            "journal_position": (("time", "bearing", "axis"), position),
            "contact_loss": ("time", contact_loss),
            "dynamic_coefficient": ((), float(mesh.max() / F_STATIC)),
            "bearing_reaction_rms": ("bearing", rms_total),
            "bearing_reaction_rms_dynamic": ("bearing", rms_dyn),
            "bearing_spectrum": (("bearing", "order"), np.array(spectra)),
            "mesh_force_spectrum": ("order", mesh_spec),
            "harmonic_amplitude": (("bearing", "harmonic"), np.array(harm)),
            "sideband_amplitude": (("bearing", "harmonic", "sideband"), np.array(side)),
            "modulation_index": (("bearing", "harmonic"), np.array(mod)),
        },
        coords={
            "time": t,
            "bearing": list(BEARINGS),
            "axis": ["x", "y"],
            "order": order,
            "harmonic": np.arange(1, 6),
            "sideband": np.arange(-2, 3),
        },
        attrs={
            "speed_rpm": float(speed_rpm),
            "rotation_frequency_hz": float(fr),
            "mesh_frequency_hz": float(fm),
            "teeth_pinion": Z1,
            "static_mesh_force_N": float(F_STATIC),
            "bearing_model": bearing_model,
            "steps_per_mesh": steps_per_mesh,
            "transient_revolutions": transient_revolutions,
            "clearance_m": CLEARANCE.copy(),
            "config_toml": CONFIG_TOML.format(helix=helix_angle_deg, speed=speed_rpm, model=bearing_model),
            "tgear_version": tgear.__version__,
            "title": title or f"Synthetic paper spur set, β = {helix_angle_deg:g}°",
        },
    )
    return annotate(ds)


SWEEP_VARIABLES = ("dynamic_coefficient", "bearing_reaction_rms", "bearing_reaction_rms_dynamic",
                   "bearing_spectrum", "mesh_force_spectrum", "modulation_index")
_PER_SPEED_ATTRS = ("speed_rpm", "rotation_frequency_hz", "mesh_frequency_hz")


def _reduce(run: xr.Dataset) -> xr.Dataset:
    out = run[list(SWEEP_VARIABLES)].drop_vars(["time", "axis", "sideband"], errors="ignore")
    out["contact_loss_max"] = run["contact_loss"].max()
    out["status"] = xr.DataArray("ok")
    out["message"] = xr.DataArray("")
    return out


def _failed(template: xr.Dataset, message: str) -> xr.Dataset:
    out = template.copy(deep=True)
    for name in out.data_vars:
        if out[name].dtype.kind == "f":
            out[name][...] = np.nan
    out["status"] = xr.DataArray("failed")
    out["message"] = xr.DataArray(message)
    return out


def synthetic_sweep(speeds, *, helix_angles_deg=None, bearing_models=None, failed_speeds=(),
                    n_rev: int = 2, steps_per_mesh: int = 16, seed: int = 0,
                    helix_angle_deg: float = 0.0, bearing_model: str = "nonlinear") -> xr.Dataset:
    """A sweep over ``speeds`` (rpm), as ``tgear.sweep`` returns it.

    ``helix_angles_deg`` or ``bearing_models`` (a list) adds a second grid
    dimension of that name; ``failed_speeds`` are marked ``status = "failed"``
    with NaN results and an error message.
    """
    if helix_angles_deg is not None and bearing_models is not None:
        raise ValueError("one second parameter at most")
    speeds = np.asarray(speeds, dtype=float)
    if helix_angles_deg is not None:
        param, values = "helix_angle_deg", [float(v) for v in helix_angles_deg]
    elif bearing_models is not None:
        param, values = "bearing_model", [str(v) for v in bearing_models]
    else:
        param, values = None, [None]
    failed = {float(s) for s in failed_speeds}
    columns = []
    for v in values:
        kw = {"helix_angle_deg": helix_angle_deg, "bearing_model": bearing_model}
        if param:
            kw[param] = v
        rows, template = [], None
        for s in speeds:
            run = synthetic_run(s, n_rev=n_rev, steps_per_mesh=steps_per_mesh, seed=seed, **kw)
            template = _reduce(run)
            rows.append(template)
        for k, s in enumerate(speeds):
            if float(s) in failed:
                t_fail = 1e3 * 10.0 / (s / 60.0)
                rows[k] = _failed(rows[k], f"Newton-Raphson did not converge at t = {t_fail:.2f} ms "
                                           f"(step 412, residual 3.1e+02 N); speed {s:g} rpm skipped")
        col = xr.concat(rows, dim=xr.DataArray(speeds, dims="speed_rpm"), coords="minimal",
                        compat="override", join="override")
        columns.append(col)
    ds = columns[0] if param is None else xr.concat(columns, dim=xr.DataArray(values, dims=param),
                                                    coords="minimal", compat="override",
                                                    join="override")
    order = ["speed_rpm"] + ([param] if param else [])
    ds = ds.transpose(*order, ...)
    coords = order + [c for c in ds.coords if c not in order]  # speed_rpm first, as tgear.sweep
    ds = xr.Dataset({k: ds[k].variable for k in ds.data_vars}, {k: ds[k].variable for k in coords})
    run = synthetic_run(float(speeds[0]), n_rev=n_rev, steps_per_mesh=steps_per_mesh,
                        helix_angle_deg=values[0] if param == "helix_angle_deg" else helix_angle_deg,
                        bearing_model=values[0] if param == "bearing_model" else bearing_model)
    attrs = {k: v for k, v in run.attrs.items() if k not in _PER_SPEED_ATTRS}
    if param == "bearing_model":
        del attrs["bearing_model"]
    h0 = values[0] if param == "helix_angle_deg" else helix_angle_deg
    crit = critical_speeds_rpm(h0)
    attrs["critical_speeds_rpm"] = crit[(crit >= speeds.min()) & (crit <= speeds.max())]
    attrs["title"] = "Synthetic paper spur set, speed sweep"
    ds.attrs = attrs
    return annotate(ds)


def render_examples(folder, dpi=80):  # pragma: no cover - documentation helper
    """Render the example figures of docs/figures.md from synthetic data."""
    from pathlib import Path

    from tgear.viz import plots

    folder = Path(folder)
    speeds = np.linspace(600.0, 10200.0, 97)
    sweep = synthetic_sweep(speeds, helix_angles_deg=[0.0, 10.0], failed_speeds=[speeds[70]])
    models = synthetic_sweep(speeds, bearing_models=["linear", "nonlinear"])
    run = synthetic_run()
    figures = {
        "dynamic_coefficient": plots.plot_dynamic_coefficient(sweep),
        "bearing_rms": plots.plot_bearing_rms(sweep),
        "bearing_rms_models": plots.plot_bearing_rms(models, dynamic=True),
        "time_and_spectrum": plots.plot_time_and_spectrum(run),
        "waterfall_map": plots.plot_waterfall(sweep.sel(helix_angle_deg=0.0)),
        "waterfall_3d": plots.plot_waterfall(sweep.sel(helix_angle_deg=0.0), kind="3d"),
        "orbits": plots.plot_orbits(run),
        "mesh_force": plots.plot_mesh_force(run),
    }
    from PIL import Image  # a matplotlib dependency

    for name, fig in figures.items():
        (path,) = plots.save_figure(fig, folder / name, formats=("png",), dpi=dpi)
        with Image.open(path) as im:  # 256-colour palette: a third of the size
            small = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
        small.save(path, optimize=True)
    return sorted(figures)


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(render_examples(sys.argv[1] if len(sys.argv) > 1 else "docs/img"))
