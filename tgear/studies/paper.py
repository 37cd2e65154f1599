"""The paper's §3 studies, recomputed: analogues of its Figs. 4-7.

The paper's gear sets (``paper_spur``; the base helix angle β_b set by override)
at C_m = 255 N·m:

* Fig. 4 — dynamic coefficient R vs pinion speed, spur (β_b = 0), with the
  predicted tooth critical speeds (modal analysis, :func:`tgear.analysis.modal.modal`);
* Fig. 5 — R vs speed for β_b = 0°, 5°, 10° (one sweep, dims
  ``(helix_angle_deg, speed_rpm)``; Fig. 4 is its β_b = 0 slice);
* Fig. 6 — RMS reactions of bearings B1, B2 (pinion shaft) vs speed for those
  angles, total and fluctuating part, over the last 5 mesh periods;
* Fig. 7 — at Ω1 = 525 rad/s with the 0.2 mm imbalance of pinion and gear: the
  B1 reaction over two pinion revolutions and its spectrum for (a) spur, linear
  bearings (P6), (b) spur, nonlinear bearings (P4), (c) β_b = 10°, nonlinear;
  modulation indices m_1, m_2 and the rotation-order lines f_r, 2f_r, 3f_r.

* "finite" variant — R and the bearing RMS reactions of the spur set vs speed
  with all four bearings ``model = "finite"`` (the Reynolds equation on a (θ, z)
  grid, through its force database: docs/finite_bearing.md) against the
  short-bearing results, over a coarse speed set (:func:`finite_variant`).

Choices (see docs/paper.md): Figs. 4-6 use nonlinear bearings and no imbalance
(the paper introduces the imbalance with Fig. 7 only); Fig. 7 uses it.

:func:`paper_studies` computes everything and writes, under ``out_dir``:
``fig5_helix_sweep.nc`` / ``.csv`` (the sweep), ``critical_speeds.csv``,
``fig7_<case>.nc``, ``fig7_lines.csv``, ``checks.csv`` (full mode: time-step
and imbalance checks), ``finite_variant.nc`` / ``.csv`` (full mode: the finite
variant), the PNG figures and ``summary.txt``.
:func:`render_figures` redraws the figures from those files (e.g. small PNGs for
the docs) without recomputing.

Orchestration only (like :mod:`tgear.viz.report`): physics modules never import it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from tgear.viz import plots
from tgear.config import load_config
from tgear.io.results import load_results, save_results, write_summary_csv

__all__ = ["FIG7_SPEED_RPM", "HELIX_ANGLES_DEG", "FIG7_CASES", "StudyPlan", "study_plan",
           "PaperResults", "paper_studies", "critical_speeds", "helix_sweep", "fig7_runs",
           "sweep_numbers", "fig7_numbers", "summary_text", "figures", "render_figures",
           "write_report", "rebuild_report", "FINITE_SPEEDS_RPM", "finite_variant",
           "finite_numbers", "finite_text"]

#: Ω1 = 525 rad/s, the paper's Fig. 7 speed, in rpm
FIG7_SPEED_RPM = 525.0 * 30.0 / math.pi
#: the base helix angles of the paper's Figs. 5 and 6
HELIX_ANGLES_DEG = (0.0, 5.0, 10.0)
#: Fig. 7 cases: name -> (base helix angle (deg), bearing model)
FIG7_CASES = {
    "a_spur_linear": (0.0, "linear"),
    "b_spur_nonlinear": (0.0, "nonlinear"),
    "c_helix10_nonlinear": (10.0, "nonlinear"),
}
_FIG7_TITLES = {
    "a_spur_linear": "a) β_b = 0°, linear bearings",
    "b_spur_nonlinear": "b) β_b = 0°, nonlinear bearings",
    "c_helix10_nonlinear": "c) β_b = 10°, nonlinear bearings",
}
BASE_CONFIG = "paper_spur"
#: the coarse speed set of the "finite" variant (rpm): both ends of the paper's
#: range, Fig. 7's speed and the spur R peak region
FINITE_SPEEDS_RPM = (1500.0, 4500.0, FIG7_SPEED_RPM, 6000.0, 7500.0)
FINITE_FILE = "finite_variant"
#: modes whose mesh strain-energy share is at least this count as tooth modes
SHARE_THRESHOLD = 0.2
#: mesh harmonics n for the tooth critical speeds 60 f_k / (n Z1)
CRITICAL_HARMONICS = (1, 2)
SWEEP_FILE = "fig5_helix_sweep"
CRITICAL_FILE = "critical_speeds.csv"
CHECKS_FILE = "checks.csv"
STUDY_FILE = "study.json"
_CRITICAL_FIELDS = ["helix_angle_deg", "speed_rpm", "mode", "harmonic", "frequency_hz",
                    "mesh_energy_share"]


@dataclass(frozen=True)
class StudyPlan:
    """Resolution and transient settings of the studies.

    ``None`` means the config's ``[solver]`` value: for the steps per mesh period
    the config's count raised to keep Δt ≤ ``max_time_step_us``
    (:func:`tgear.dynamics.setup.steps_per_mesh_at`: 128 and 8 µs for the paper
    configs), for the transient max_transient_revolutions = 20,
    record_revolutions = 2, steady_tolerance = 0.005.
    """

    speeds_rpm: tuple
    helix_angles_deg: tuple = HELIX_ANGLES_DEG
    sweep_steps_per_mesh: int | None = None
    sweep_max_transient_revolutions: float | None = None
    sweep_record_revolutions: float | None = None
    sweep_imbalance: bool = False
    fig7_speed_rpm: float = FIG7_SPEED_RPM
    fig7_steps_per_mesh: int | None = None
    fig7_max_transient_revolutions: float | None = None
    fig7_record_revolutions: float | None = 2.0
    checks: bool = True
    quick: bool = False
    finite_speeds_rpm: tuple = FINITE_SPEEDS_RPM

    def sweep_options(self) -> dict:
        return _drop_none(steps_per_mesh=self.sweep_steps_per_mesh, imbalance=self.sweep_imbalance,
                          max_transient_revolutions=self.sweep_max_transient_revolutions,
                          record_revolutions=self.sweep_record_revolutions)

    def fig7_options(self) -> dict:
        return _drop_none(steps_per_mesh=self.fig7_steps_per_mesh, imbalance=True,
                          max_transient_revolutions=self.fig7_max_transient_revolutions,
                          record_revolutions=self.fig7_record_revolutions)


def _drop_none(**kw) -> dict:
    return {k: v for k, v in kw.items() if v is not None}


def study_plan(quick: bool = False, *, n_speeds: int | None = None,
               steps_per_mesh: int | None = None) -> StudyPlan:
    """The full plan (the config's [sweep] speeds, its time step and transient
    criterion) or the quick one (4 speeds, 16 steps per mesh, 2 transient + 1
    recorded revolutions, no checks: a smoke test, not results)."""
    sw = load_config(BASE_CONFIG).sweep
    if quick:
        n = n_speeds or 4
        spm = steps_per_mesh or 16
        return StudyPlan(speeds_rpm=tuple(np.linspace(sw.speed_min, sw.speed_max, n)),
                         sweep_steps_per_mesh=spm, sweep_max_transient_revolutions=2.0,
                         sweep_record_revolutions=1.0, fig7_steps_per_mesh=spm,
                         fig7_max_transient_revolutions=2.0, fig7_record_revolutions=1.0,
                         checks=False, quick=True, finite_speeds_rpm=())
    n = n_speeds or sw.n_speeds
    return StudyPlan(speeds_rpm=tuple(np.linspace(sw.speed_min, sw.speed_max, n)),
                     sweep_steps_per_mesh=steps_per_mesh, fig7_steps_per_mesh=steps_per_mesh)


def _config(helix_angle_deg: float, overrides=None):
    """The paper config at a base helix angle; each run on the fastest engine that
    applies (``solver.engine = "compiled"``: the compiled steps for a transient, the
    one-speed driver where they do not apply, e.g. the shooting steady state)."""
    return load_config(BASE_CONFIG).with_overrides({
        "gear.base_helix_angle_deg": float(helix_angle_deg), "solver.engine": "compiled",
        **(overrides or {})})


# --------------------------------------------------------------------------- computing

def critical_speeds(helix_angle_deg: float, speed_range_rpm, *, share_threshold=SHARE_THRESHOLD,
                    harmonics=CRITICAL_HARMONICS, overrides=None) -> list[dict]:
    """Tooth critical speeds (rpm) in ``speed_range_rpm`` for a base helix angle.

    The model is linearised at the middle of the range (the bearing coefficients
    move the tooth modes by < 1 % over 1500-7500 rpm on the paper's sets). A mode
    counts when its mesh strain-energy share is ≥ ``share_threshold``; it gives
    Ω1 = 60 f_k / (n Z1) rpm for each mesh harmonic n in ``harmonics``.
    ``overrides``: further config overrides (e.g. the drive line's inertias).
    """
    from tgear.model.assembly import build_model
    from tgear.analysis.modal import modal

    lo, hi = float(min(speed_range_rpm)), float(max(speed_range_rpm))
    model = build_model(_config(helix_angle_deg, overrides))
    res = modal(model, 0.5 * (lo + hi), share_threshold=share_threshold)
    rows = [dict(helix_angle_deg=float(helix_angle_deg), speed_rpm=float(r[0]), mode=int(r[1]),
                 harmonic=int(r[2]), frequency_hz=float(r[3]), mesh_energy_share=float(r[4]))
            for r in res.critical_speeds if r[2] in harmonics and lo <= r[0] <= hi]
    return sorted(rows, key=lambda r: r["speed_rpm"])


def helix_sweep(plan: StudyPlan, *, executor=None, progress=None) -> xr.Dataset:
    """The Figs. 4-6 sweep: dims ``(helix_angle_deg, speed_rpm)``, nonlinear bearings."""
    from tgear.runs.sweep import parameter_sweep

    opts = plan.sweep_options()
    if executor is not None:
        opts["executor"] = executor
    ds = parameter_sweep(_config(0.0), "helix_angle_deg", list(plan.helix_angles_deg),
                         list(plan.speeds_rpm), "nonlinear", progress=progress, **opts)
    ds.attrs["title"] = "Paper gear set, base helix angle 0/5/10 deg (Figs. 4-6)"
    ds.attrs["imbalance"] = int(plan.sweep_imbalance)
    return ds


def _fig7_run(helix_angle_deg, bearing_model, speed_rpm, options):
    """One Fig. 7 run (module level: it runs in worker processes too)."""
    from tgear.model.assembly import build_model
    from tgear.runs.sweep import simulate

    model = build_model(_config(helix_angle_deg))
    ds = simulate(model, speed_rpm, bearing_model, **options)
    ds.attrs["base_helix_angle_deg"] = float(helix_angle_deg)
    ds.attrs["imbalance"] = int(options.get("imbalance", True))
    return ds


def fig7_runs(plan: StudyPlan, *, executor=None, progress=None) -> dict[str, xr.Dataset]:
    """The three Fig. 7 runs at ``plan.fig7_speed_rpm`` with the imbalance."""
    opts = plan.fig7_options()
    jobs = [(beta, bm, plan.fig7_speed_rpm, opts) for beta, bm in FIG7_CASES.values()]
    results = _run_jobs(_fig7_run, jobs, executor, progress, plan.fig7_speed_rpm)
    return dict(zip(FIG7_CASES, results))


def _run_jobs(fn, jobs, executor, progress, speed_rpm) -> list:
    """``fn(*job)`` for each job, in order: on ``executor`` (submitted at once) or
    here; ``progress(done, total, speed_rpm)`` after each result."""
    calls = ([executor.submit(fn, *job) for job in jobs] if executor is not None else jobs)
    out = []
    for k, call in enumerate(calls):
        out.append(call.result() if executor is not None else fn(*call))
        if progress is not None:
            progress(k + 1, len(jobs), speed_rpm)
    return out


#: motor and brake (propeller) inertias (kg·m²) of the drive-line table: none (the
#: configs' choice, the paper gives none) and representative values
DRIVELINE_INERTIAS = ((0.0, 0.0), (0.5, 5.0))
DRIVELINE_FILE = "driveline_critical_speeds.csv"


def driveline_critical_speeds(speed_range_rpm, inertias=DRIVELINE_INERTIAS,
                              helix_angle_deg: float = 0.0) -> list[dict]:
    """:func:`critical_speeds` of the spur set with each (motor, brake) inertia pair
    lumped on the end nodes' θ_z: how much the tooth critical speeds depend on the
    drive line's ends, which the paper does not give."""
    rows = []
    for motor, brake in inertias:
        over = {"couplings.motor_inertia_kg_m2": float(motor),
                "couplings.brake_inertia_kg_m2": float(brake)}
        for r in critical_speeds(helix_angle_deg, speed_range_rpm, overrides=over):
            rows.append(dict(motor_inertia_kg_m2=float(motor), brake_inertia_kg_m2=float(brake), **r))
    return rows


#: readings of the paper's Fig. 7 imbalance and errors (name -> config overrides),
#: each run for the spur set with linear and nonlinear bearings at the Fig. 7 speed
FIG7_READINGS = {
    "imbalance on the body mass": {"operating.imbalance_mass": "body"},
    "imbalance on the rotor mass": {"operating.imbalance_mass": "rotor"},
    "body imbalance + 2 µm pinion run-out": {"operating.imbalance_mass": "body",
                                             "gear.runout_pinion_um": 2.0},
}
READINGS_FILE = "fig7_readings.csv"
#: the paper's Fig. 7 indices of bearing 1 (read from its text)
PAPER_FIG7_INDICES = {"linear": (0.07, 0.15), "nonlinear": (0.2, 0.15)}


def _reading_row(name, bearing_model, ds, bearing="B1") -> dict:
    """m_1, m_2 of ``bearing`` on each signal (projection on the static load, modulus,
    x, y), of the mesh force and of the transmission error; R and the RMS."""
    row = dict(reading=name, bearing_model=bearing_model, R=float(ds["dynamic_coefficient"]),
               B1_rms_dynamic_N=float(ds["bearing_reaction_rms_dynamic"].sel(bearing=bearing)))
    sel = {"projection": ds["modulation_index"].sel(bearing=bearing),
           "modulus": ds["modulation_index_modulus"].sel(bearing=bearing),
           "x": ds["modulation_index_xy"].sel(bearing=bearing, axis="x"),
           "y": ds["modulation_index_xy"].sel(bearing=bearing, axis="y"),
           "mesh_force": ds["mesh_force_modulation_index"],
           "transmission_error": ds["transmission_error_modulation_index"]}
    for signal, m in sel.items():
        for i in (1, 2):
            row[f"{signal}_m{i}"] = float(m.sel(harmonic=i))
    return row


def _reading_run(name, overrides, bearing_model, speed_rpm, options):
    """One Fig. 7 reading (module level: it runs in worker processes too)."""
    from tgear.model.assembly import build_model
    from tgear.runs.sweep import simulate
    ds = simulate(build_model(_config(0.0, overrides)), speed_rpm, bearing_model, **options)
    return _reading_row(name, bearing_model, ds)


def fig7_readings(plan: StudyPlan, readings=None, *, executor=None, progress=None) -> list[dict]:
    """The Fig. 7 spur cases (linear and nonlinear bearings) under each reading of
    :data:`FIG7_READINGS`: one row per (reading, bearing model) with the indices on
    every signal (:func:`_reading_row`)."""
    readings = FIG7_READINGS if readings is None else readings
    opts = plan.fig7_options()
    jobs = [(name, over, bm, plan.fig7_speed_rpm, opts) for name, over in readings.items()
            for bm in ("linear", "nonlinear")]
    return _run_jobs(_reading_run, jobs, executor, progress, plan.fig7_speed_rpm)


def finite_variant(speeds_rpm=FINITE_SPEEDS_RPM, *, steps_per_mesh=None,
                   max_transient_revolutions=None, record_revolutions=None, overrides=None,
                   executor=None, progress=None) -> xr.Dataset:
    """The spur set with short and with finite bearings: R and bearing RMS vs speed.

    Two nonlinear sweeps of the paper's spur config (no imbalance, as Figs. 4-6),
    ``bearing.model = "short"`` and ``"finite"`` (every bearing; the finite ones
    through their force database, built once per geometry and cached), stacked
    along a new dim ``bearing_type`` = ["short", "finite"]. ``overrides``: extra
    config overrides for both (e.g. a coarse finite grid in tests). Transient
    settings as :class:`StudyPlan` (``None``: the config's).
    """
    from tgear.model.assembly import build_model
    from tgear.runs.sweep import sweep as run_sweep

    opts = _drop_none(steps_per_mesh=steps_per_mesh, imbalance=False,
                      max_transient_revolutions=max_transient_revolutions,
                      record_revolutions=record_revolutions)
    if executor is not None:
        opts["executor"] = executor
    parts = []
    for k, kind in enumerate(("short", "finite")):
        over = dict(overrides or {}, **{"bearing.model": kind})
        model = build_model(load_config(BASE_CONFIG, overrides=over))
        ds = run_sweep(model, sorted(speeds_rpm), "nonlinear", critical_speeds=False, **opts)
        keep = [v for v in ("dynamic_coefficient", "bearing_reaction_rms",
                            "bearing_reaction_rms_dynamic", "status") if v in ds]
        parts.append(ds[keep])
        if progress is not None:
            progress(k + 1, 2, None)
    out = xr.concat(parts, dim="bearing_type", coords="minimal", compat="override",
                    combine_attrs="override")
    out = out.assign_coords(bearing_type=["short", "finite"])
    out.attrs = {"title": "Paper spur set, short vs finite bearings (finite variant)",
                 "imbalance": 0, "steps_per_mesh": int(steps_per_mesh or 0)}
    return out


def finite_numbers(ds: xr.Dataset) -> dict:
    """Per speed: R and each bearing's RMS (total, fluctuating), short and finite,
    and finite/short ratios; means of the ratios over the speeds."""
    rows = []
    bearings = [str(b) for b in ds["bearing"].values]
    for sp in ds["speed_rpm"].values:
        s = ds.sel(speed_rpm=sp)
        row = {"speed_rpm": float(sp)}
        for kind in ("short", "finite"):
            k = s.sel(bearing_type=kind)
            row[f"R_{kind}"] = float(k["dynamic_coefficient"])
            for b in bearings:
                row[f"{b}_rms_{kind}_N"] = float(k["bearing_reaction_rms"].sel(bearing=b))
                row[f"{b}_rms_dynamic_{kind}_N"] = float(
                    k["bearing_reaction_rms_dynamic"].sel(bearing=b))
        row["R_ratio"] = row["R_finite"] / row["R_short"]
        for b in bearings:
            row[f"{b}_rms_ratio"] = row[f"{b}_rms_finite_N"] / row[f"{b}_rms_short_N"]
            row[f"{b}_rms_dynamic_ratio"] = (row[f"{b}_rms_dynamic_finite_N"]
                                             / row[f"{b}_rms_dynamic_short_N"])
        rows.append(row)
    means = {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0]
             if k.endswith("ratio")} if rows else {}
    return {"bearings": bearings, "rows": rows, "mean_ratios": means}


def finite_text(nums: dict) -> str:
    """The finite variant as a plain-text table (for summary.txt and the docs)."""
    bs = nums["bearings"]
    head = ["rpm", "R short", "R finite"] + [f"{b} dyn RMS short/finite (N)" for b in bs]
    lines = ["Finite-bearing variant (spur, nonlinear bearings, no imbalance)",
             " | ".join(head)]
    for r in nums["rows"]:
        cells = [f"{r['speed_rpm']:.0f}", f"{r['R_short']:.3f}", f"{r['R_finite']:.3f}"]
        cells += [f"{r[f'{b}_rms_dynamic_short_N']:.1f} / {r[f'{b}_rms_dynamic_finite_N']:.1f}"
                  for b in bs]
        lines.append(" | ".join(cells))
    m = nums["mean_ratios"]
    if m:
        lines.append("mean finite/short: R " + f"{m['R_ratio']:.3f}; " + ", ".join(
            f"{b} RMS {m[f'{b}_rms_ratio']:.3f} (fluct. {m[f'{b}_rms_dynamic_ratio']:.3f})"
            for b in bs))
    return "\n".join(lines) + "\n"


def _checks(plan: StudyPlan, sweep: xr.Dataset, progress=None) -> list[dict]:
    """Full mode only: at the spur's R peak and at the speed nearest the middle of the
    range, the sweep's value and runs at half and double its steps per mesh
    (time-step convergence); and the Fig. 7 spur nonlinear case without imbalance
    (what the imbalance changes)."""
    from tgear.model.assembly import build_model
    from tgear.runs.sweep import simulate

    spur = sweep.sel(helix_angle_deg=0.0)
    R = spur["dynamic_coefficient"].values
    speeds = spur["speed_rpm"].values
    ok = np.isfinite(R)
    good = speeds[ok] if ok.any() else speeds
    peak = float(good[np.argmax(R[ok])]) if ok.any() else float(speeds[0])
    rest = good[good != peak]
    mid = 0.5 * (speeds[0] + speeds[-1])
    check_speeds = [peak] + ([float(rest[np.argmin(np.abs(rest - mid))])] if rest.size else [])
    from tgear.dynamics.setup import steps_per_mesh_at
    model = build_model(_config(0.0))
    rows = []
    base = plan.sweep_options()
    jobs = []
    for speed in check_speeds:
        spm0 = plan.sweep_steps_per_mesh or steps_per_mesh_at(model, speed)
        jobs += [("time step", speed, spm0 // 2), ("time step (sweep value)", speed, spm0),
                 ("time step", speed, spm0 * 2)]
    jobs.append(("no imbalance (Fig. 7 b without it)", plan.fig7_speed_rpm,
                 plan.fig7_steps_per_mesh or steps_per_mesh_at(model, plan.fig7_speed_rpm)))
    for k, (what, speed, spm) in enumerate(jobs):
        if what.startswith("no imbalance"):
            opts = {**plan.fig7_options(), "imbalance": False}
        else:
            opts = {**base, "steps_per_mesh": spm}
        if what == "time step (sweep value)":
            ds = spur.sel(speed_rpm=speed)
            ds.attrs = {"transient_revolutions": float(ds["transient_revolutions"])}
        else:
            if spm < 8:
                continue
            ds = simulate(model, speed, "nonlinear", **opts)
        rows.append(dict(check=what, helix_angle_deg=0.0, speed_rpm=float(speed),
                         steps_per_mesh=int(spm),
                         imbalance=int(opts["imbalance"]),
                         R=float(ds["dynamic_coefficient"]),
                         B1_rms_N=float(ds["bearing_reaction_rms"].sel(bearing="B1")),
                         B2_rms_N=float(ds["bearing_reaction_rms"].sel(bearing="B2")),
                         B1_rms_dynamic_N=float(ds["bearing_reaction_rms_dynamic"].sel(bearing="B1")),
                         B2_rms_dynamic_N=float(ds["bearing_reaction_rms_dynamic"].sel(bearing="B2")),
                         B1_m1=float(ds["modulation_index"].sel(bearing="B1", harmonic=1)),
                         B1_m2=float(ds["modulation_index"].sel(bearing="B1", harmonic=2)),
                         transient_revolutions=float(ds.attrs["transient_revolutions"])))
        if progress is not None:
            progress(k + 1, len(jobs), speed)
    return rows


# --------------------------------------------------------------------------- numbers

def _local_peaks(x, y, n=3):
    """(x, y) of the ``n`` highest local maxima of y (ends included), highest first."""
    y = np.asarray(y, float)
    idx = []
    for i in range(len(y)):
        if not np.isfinite(y[i]):
            continue
        left = y[i - 1] if i > 0 else -np.inf
        right = y[i + 1] if i < len(y) - 1 else -np.inf
        if y[i] >= np.nan_to_num(left, nan=-np.inf) and y[i] >= np.nan_to_num(right, nan=-np.inf):
            idx.append(i)
    idx.sort(key=lambda i: -y[i])
    return [(float(x[i]), float(y[i])) for i in idx[:n]]


def sweep_numbers(sweep: xr.Dataset, crit: list[dict] | None = None) -> dict:
    """Key numbers of the Figs. 4-6 sweep, per base helix angle.

    R: maximum and its speed, the three highest local peaks (each with the nearest
    predicted critical speed), mean over the speeds. Bearings B1, B2: mean over
    the speeds of the total and fluctuating RMS, the fluctuating RMS maximum and
    its speed; B1 vs B2: mean |B1 − B2| / mean (B1 + B2)/2 of each RMS. Ratios to
    the spur (β_b = 0) values where it is in the sweep. Means over the speeds
    where every angle has a result.
    """
    crit = crit or []
    speeds = sweep["speed_rpm"].values
    R_all = sweep["dynamic_coefficient"].transpose("helix_angle_deg", "speed_rpm").values
    common = np.all(np.isfinite(R_all), axis=0)
    out = {"speeds_rpm": speeds.tolist(), "n_common": int(common.sum()), "angles": {}}
    for beta in sweep["helix_angle_deg"].values:
        s = sweep.sel(helix_angle_deg=beta)
        R = s["dynamic_coefficient"].values
        cs = [c["speed_rpm"] for c in crit if c["helix_angle_deg"] == float(beta)]
        ok = np.isfinite(R)
        peaks = []
        for x, y in _local_peaks(speeds, R):
            near = min(cs, key=lambda c: abs(c - x)) if cs else float("nan")
            peaks.append(dict(speed_rpm=x, R=y, nearest_critical_rpm=near))
        entry = {
            "R_max": float(np.nanmax(R)) if ok.any() else float("nan"),
            "R_max_speed_rpm": float(speeds[ok][np.argmax(R[ok])]) if ok.any() else float("nan"),
            "R_min": float(np.nanmin(R)) if ok.any() else float("nan"),
            "R_mean": float(np.mean(R[common])) if common.any() else float("nan"),
            "R_peaks": peaks,
            "failed": int((s["status"].values != "ok").sum()) if "status" in s else 0,
            "critical_speeds_rpm": cs,
        }
        for b in ("B1", "B2"):
            tot = s["bearing_reaction_rms"].sel(bearing=b).values
            dyn = s["bearing_reaction_rms_dynamic"].sel(bearing=b).values
            okd = np.isfinite(dyn)
            entry[b] = {
                "rms_mean_N": float(np.mean(tot[common])) if common.any() else float("nan"),
                "rms_dynamic_mean_N": float(np.mean(dyn[common])) if common.any() else float("nan"),
                "rms_dynamic_max_N": float(np.nanmax(dyn)) if okd.any() else float("nan"),
                "rms_dynamic_max_speed_rpm": (float(speeds[okd][np.argmax(dyn[okd])])
                                              if okd.any() else float("nan")),
                "rms_dynamic_peaks": [dict(speed_rpm=x, rms_N=y)
                                      for x, y in _local_peaks(speeds, dyn, 3)],
            }
        d1 = s["bearing_reaction_rms_dynamic"].sel(bearing="B1").values[common]
        d2 = s["bearing_reaction_rms_dynamic"].sel(bearing="B2").values[common]
        ratio = d1 / d2
        entry["B1_over_B2_dynamic_range"] = ([float(ratio.min()), float(ratio.max())]
                                             if common.any() else [float("nan")] * 2)
        for key, var in (("B1_vs_B2_total", "bearing_reaction_rms"),
                         ("B1_vs_B2_dynamic", "bearing_reaction_rms_dynamic")):
            b1 = s[var].sel(bearing="B1").values[common]
            b2 = s[var].sel(bearing="B2").values[common]
            entry[key] = (float(np.mean(np.abs(b1 - b2)) / np.mean(0.5 * (b1 + b2)))
                          if common.any() else float("nan"))
        out["angles"][float(beta)] = entry
    spur = out["angles"].get(0.0)
    if spur is not None:
        for beta, e in out["angles"].items():
            e["R_mean_vs_spur"] = e["R_mean"] / spur["R_mean"]
            e["R_max_vs_spur"] = e["R_max"] / spur["R_max"]
            for b in ("B1", "B2"):
                e[b]["rms_mean_vs_spur"] = e[b]["rms_mean_N"] / spur[b]["rms_mean_N"]
                e[b]["rms_dynamic_mean_vs_spur"] = (e[b]["rms_dynamic_mean_N"]
                                                    / spur[b]["rms_dynamic_mean_N"])
    return out


def _line(ds, bearing, order):
    spec = ds["bearing_spectrum"].sel(bearing=bearing)
    o = spec["order"].values
    j = int(np.argmin(np.abs(o - order)))
    return float(spec.values[j]) if abs(o[j] - order) < 1e-6 else float("nan")


def fig7_numbers(runs: dict[str, xr.Dataset], bearing: str = "B1") -> dict:
    """Per Fig. 7 case: R, the bearing's RMS, mesh harmonic amplitudes A(i f_m),
    modulation indices m_1..m_5, rotation lines A(k f_r) (k = 1, 2, 3) and the
    transient length."""
    out = {}
    for name, ds in runs.items():
        mi = ds["modulation_index"].sel(bearing=bearing).values
        harm = ds["harmonic_amplitude"].sel(bearing=bearing).values
        out[name] = {
            "R": float(ds["dynamic_coefficient"]),
            "rms_N": float(ds["bearing_reaction_rms"].sel(bearing=bearing)),
            "rms_dynamic_N": float(ds["bearing_reaction_rms_dynamic"].sel(bearing=bearing)),
            "harmonics_N": [float(v) for v in harm],
            "m": [float(v) for v in mi],
            "rotation_lines_N": [_line(ds, bearing, k) for k in (1, 2, 3)],
            "contact_loss_max": float(ds["contact_loss_max"]),
            "transient_revolutions": float(ds.attrs["transient_revolutions"]),
            "steps_per_mesh": int(ds.attrs["steps_per_mesh"]),
            "bearing_model": str(ds.attrs["bearing_model"]),
            "base_helix_angle_deg": float(ds.attrs.get("base_helix_angle_deg", float("nan"))),
        }
    return out


def _f(v, fmt="{:.3f}"):
    return "nan" if v is None or not np.isfinite(v) else fmt.format(v)


def _steps_text(steps_per_mesh) -> str:
    if steps_per_mesh:
        return f"{steps_per_mesh} steps/mesh period"
    solver = load_config(BASE_CONFIG).solver
    bound = f", Δt ≤ {solver.max_time_step * 1e6:g} µs" if solver.max_time_step else ""
    return f"the config's time step ({solver.steps_per_mesh} steps/mesh period{bound})"


def summary_text(plan: StudyPlan, sweep_nums: dict, fig7_nums: dict, checks: list[dict],
                 wall_s: float | None = None, max_transient: float | None = None,
                 record: float | None = None) -> str:
    """The human-readable ``summary.txt``."""
    L = []
    L.append("tgear — analogues of the paper's Figs. 4-7 (C_m = 255 N·m, paper_spur set)")
    L.append("QUICK MODE: short transients, coarse steps — a smoke test, not results"
             if plan.quick else "full mode")
    sp = np.asarray(plan.speeds_rpm)
    L.append(f"Figs. 4-6: {len(sp)} speeds {sp[0]:.0f}-{sp[-1]:.0f} rpm, base helix angles "
             f"{', '.join(f'{b:g}' for b in plan.helix_angles_deg)} deg, nonlinear bearings, "
             f"imbalance {'on' if plan.sweep_imbalance else 'off'}, {_steps_text(plan.sweep_steps_per_mesh)}, "
             f"transient cap "
             f"{_f(plan.sweep_max_transient_revolutions or max_transient, '{:g}')} rev, "
             f"record {_f(plan.sweep_record_revolutions or record, '{:g}')} rev")
    L.append(f"Fig. 7: {plan.fig7_speed_rpm:.2f} rpm (525 rad/s), imbalance 0.2 mm on pinion and "
             f"gear, {_steps_text(plan.fig7_steps_per_mesh)}, transient cap "
             f"{_f(plan.fig7_max_transient_revolutions or max_transient, '{:g}')} rev, record "
             f"{_f(plan.fig7_record_revolutions or record, '{:g}')} rev")
    if wall_s is not None:
        L.append(f"wall time: {wall_s:.0f} s")
    L.append("")
    L.append("Dynamic coefficient R (Figs. 4, 5); critical speeds: tooth modes with mesh "
             f"energy share >= {SHARE_THRESHOLD}, mesh harmonics {CRITICAL_HARMONICS}")
    for beta, e in sweep_nums["angles"].items():
        cs = ", ".join(f"{c:.0f}" for c in e["critical_speeds_rpm"]) or "none in range"
        L.append(f"  beta_b = {beta:g} deg: R max {_f(e['R_max'])} at {e['R_max_speed_rpm']:.0f} rpm; "
                 f"mean {_f(e['R_mean'])} (x{_f(e.get('R_mean_vs_spur'), '{:.3f}')} spur); "
                 f"min {_f(e['R_min'])}; failed speeds {e['failed']}")
        L.append(f"      predicted critical speeds (rpm): {cs}")
        pk = "; ".join(f"R {_f(p['R'])} at {p['speed_rpm']:.0f} rpm (nearest critical "
                       f"{_f(p['nearest_critical_rpm'], '{:.0f}')})" for p in e["R_peaks"])
        L.append(f"      highest local peaks: {pk}")
    L.append("")
    L.append("RMS bearing reactions (Fig. 6), means over the speeds, N (ratio to spur)")
    for beta, e in sweep_nums["angles"].items():
        parts = []
        for b in ("B1", "B2"):
            d = e[b]
            parts.append(f"{b} total {d['rms_mean_N']:.0f} (x{_f(d.get('rms_mean_vs_spur'))}), "
                         f"fluctuating {d['rms_dynamic_mean_N']:.0f} "
                         f"(x{_f(d.get('rms_dynamic_mean_vs_spur'))}), fluct. max "
                         f"{d['rms_dynamic_max_N']:.0f} at {d['rms_dynamic_max_speed_rpm']:.0f} rpm")
        L.append(f"  beta_b = {beta:g} deg: " + "; ".join(parts))
        lo, hi = e["B1_over_B2_dynamic_range"]
        L.append(f"      B1 vs B2 mean relative difference: total {_f(e['B1_vs_B2_total'])}, "
                 f"fluctuating {_f(e['B1_vs_B2_dynamic'])}; fluctuating B1/B2 from {_f(lo, '{:.2f}')} "
                 f"to {_f(hi, '{:.2f}')}")
        for b in ("B1", "B2"):
            pk = ", ".join(f"{p['rms_N']:.0f} N at {p['speed_rpm']:.0f}" for p in e[b]["rms_dynamic_peaks"])
            L.append(f"      {b} fluctuating-RMS peaks (rpm): {pk}")
    L.append("")
    L.append("Fig. 7, bearing B1 at 525 rad/s with imbalance (paper: m1 ~ 0.07, m2 ~ 0.15 linear; "
             "m1 ~ 0.2, m2 ~ 0.15 nonlinear)")
    for name, e in fig7_nums.items():
        L.append(f"  {_FIG7_TITLES[name]}: m1 = {_f(e['m'][0], '{:.3g}')}, m2 = {_f(e['m'][1], '{:.3g}')}, "
                 f"m3 = {_f(e['m'][2], '{:.3g}')}; A(f_m) = {e['harmonics_N'][0]:.1f} N, "
                 f"A(2f_m) = {e['harmonics_N'][1]:.1f} N; A(f_r, 2f_r, 3f_r) = "
                 + ", ".join(f"{v:.2f}" for v in e["rotation_lines_N"])
                 + f" N; R = {_f(e['R'])}; RMS {e['rms_N']:.0f} N (fluct. {e['rms_dynamic_N']:.0f} N); "
                 f"contact loss max {_f(e['contact_loss_max'], '{:.2f}')}; "
                 f"transient {e['transient_revolutions']:.0f} rev")
    if checks:
        L.append("")
        L.append("Checks (spur, nonlinear bearings)")
        for c in checks:
            L.append(f"  {c['check']}: {c['speed_rpm']:.0f} rpm, {c['steps_per_mesh']} steps/mesh, "
                     f"imbalance {'on' if c['imbalance'] else 'off'}: R = {_f(c['R'])}, "
                     f"B1/B2 RMS {c['B1_rms_N']:.0f}/{c['B2_rms_N']:.0f} N, fluct. "
                     f"{c['B1_rms_dynamic_N']:.0f}/{c['B2_rms_dynamic_N']:.0f} N, "
                     f"transient {c['transient_revolutions']:.0f} rev")
    return "\n".join(L) + "\n"


# --------------------------------------------------------------------------- figures

_ANGLE_COLORS = ("C0", "C1", "C2", "C3", "C4")


def _mark_angle_criticals(ax, crit, angles):
    """Triangles on the top edge at each angle's critical speeds, in its colour."""
    from matplotlib import transforms as mtransforms
    trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    for k, beta in enumerate(angles):
        xs = [c["speed_rpm"] for c in crit if c["helix_angle_deg"] == float(beta)]
        if xs:
            ax.plot(xs, np.full(len(xs), 0.97), "v", color=_ANGLE_COLORS[k % 5], markersize=7,
                    transform=trans, clip_on=False, zorder=6)


def _angle_labels(sweep):
    return [f"β_b = {float(b):g}°" for b in sweep["helix_angle_deg"].values]


def _fig4(sweep, crit):
    spur = sweep.sel(helix_angle_deg=0.0)
    cs = [c["speed_rpm"] for c in crit if c["helix_angle_deg"] == 0.0]
    fig = plots.plot_dynamic_coefficient(spur, labels=["β_b = 0° (spur), nonlinear bearings"],
                                         critical_speeds_rpm=cs, iso_kv=_config(0.0))
    fig.axes[0].set_title("Fig. 4 analogue: dynamic coefficient, spur, C_m = 255 N·m")
    return fig


def _fig5(sweep, crit):
    fig = plots.plot_dynamic_coefficient(sweep, labels=_angle_labels(sweep), critical_speeds_rpm=[],
                                         iso_kv=[_config(b) for b in sweep["helix_angle_deg"].values])
    ax = fig.axes[0]
    _mark_angle_criticals(ax, crit, sweep["helix_angle_deg"].values)
    ax.set_title("Fig. 5 analogue: influence of β_b on R (▼ predicted tooth critical speeds)")
    return fig


def _fig6(sweep, crit, dynamic):
    fig = plots.plot_bearing_rms(sweep, labels=_angle_labels(sweep), dynamic=dynamic,
                                 bearings=["B1", "B2"], critical_speeds_rpm=[])
    for ax, tag in zip(fig.axes, ("a) bearing 1 (B1)", "b) bearing 2 (B2)")):
        if ax.get_title().startswith("bearing"):
            ax.set_title(tag)
            _mark_angle_criticals(ax, crit, sweep["helix_angle_deg"].values)
    what = "fluctuating part" if dynamic else "total"
    fig.suptitle(f"Fig. 6 analogue: RMS reactions of the pinion bearings ({what}, last 5 mesh "
                 "periods; ▼ critical speeds)")
    return fig


def _along_load(ds, bearing):
    F = ds["bearing_reaction"].sel(bearing=bearing).transpose("time", "axis").values
    s = ds["bearing_reaction_static"].sel(bearing=bearing).values
    u = s / np.linalg.norm(s) if np.linalg.norm(s) > 0 else np.array([1.0, 0.0])
    return F @ u


def _fig7_combined(runs, bearing="B1", n_harmonics=5, decades=4.0):
    """Fig. 7 analogue: for each case the B1 reaction (along its static load) over
    the last two recorded pinion revolutions (fewer if fewer were recorded) and its
    amplitude spectrum on a log scale over ``decades`` (so that the sidebands
    n f_m ± k f_r and the rotation orders k f_r show)."""
    fig = plots._figure(10.0, 2.3 * len(runs) + 0.8)
    axes = fig.subplots(len(runs), 2, squeeze=False, width_ratios=[1.0, 1.15])
    for row, (name, ds) in enumerate(runs.items()):
        fr = float(ds.attrs["rotation_frequency_hz"])
        z1 = int(ds.attrs["teeth_pinion"])
        t = ds["time"].values
        sig = _along_load(ds, bearing)
        n = min(len(t), int(round(2.0 / (fr * (t[1] - t[0])))))
        revs = n * (t[1] - t[0]) * fr
        ax = axes[row, 0]
        ax.plot((t[-n:] - t[-n]) * 1e3, sig[-n:], linewidth=0.6, color="C0")
        ax.set_ylabel(f"{bearing} (N)")
        ax.set_title(_FIG7_TITLES.get(name, name), fontsize=10, loc="left")
        ax.grid(True, alpha=0.3)
        if row == len(runs) - 1:
            ax.set_xlabel(f"time over the last {revs:.2g} pinion revolution{'s' if revs > 1.01 else ''} (ms)")
        spec = ds["bearing_spectrum"].sel(bearing=bearing)
        order = spec["order"].values
        amp = spec.values
        band = (order > 0) & (order <= (n_harmonics + 0.5) * z1)
        ax = axes[row, 1]
        top = float(np.nanmax(amp[band])) if band.any() else 1.0
        floor = top / 10 ** decades
        ax.vlines(order[band] * fr, floor, np.maximum(amp[band], floor), color="C3", linewidth=0.9)
        ax.set_yscale("log")
        ax.set_ylim(floor, 30 * top)
        ax.set_xlim(0, (n_harmonics + 0.5) * z1 * fr)
        mi = ds["modulation_index"].sel(bearing=bearing).values
        rot = [_line(ds, bearing, k) for k in (1, 2, 3)]
        ax.text(0.98, 0.95, f"$m_1$ = {mi[0]:.3f}, $m_2$ = {mi[1]:.3f}\n"
                f"A($f_r$, 2$f_r$, 3$f_r$) = {rot[0]:.0f}, {rot[1]:.2g}, {rot[2]:.2g} N",
                transform=ax.transAxes, ha="right", va="top", fontsize=9,
                bbox=dict(boxstyle="round", fc="white", ec="0.6"))
        for i in range(1, n_harmonics + 1):
            ax.axvline(i * z1 * fr, color="0.8", linewidth=0.6, zorder=0)
        ax.set_ylabel("amplitude (N)")
        ax.grid(True, alpha=0.3, axis="y")
        if row == len(runs) - 1:
            ax.set_xlabel("frequency (Hz) — grey lines: f_m … 5 f_m")
    sp = float(next(iter(runs.values())).attrs["speed_rpm"])
    fig.suptitle(f"Fig. 7 analogue: reaction of bearing {bearing} and its spectrum (log) at "
                 f"{sp:.0f} rpm (Ω1 = {sp * math.pi / 30:.0f} rad/s), C_m = 255 N·m, 0.2 mm imbalance",
                 fontsize=11)
    return fig


def figures(sweep: xr.Dataset, crit: list[dict], runs: dict[str, xr.Dataset]) -> dict:
    """name -> Figure of every study figure."""
    figs = {"fig4_R_spur": _fig4(sweep, crit),
            "fig5_R_helix": _fig5(sweep, crit),
            "fig6_rms": _fig6(sweep, crit, dynamic=False),
            "fig6_rms_dynamic": _fig6(sweep, crit, dynamic=True)}
    if runs:
        figs["fig7_B1"] = _fig7_combined(runs)
        for name, ds in runs.items():
            ds = ds.copy()
            ds.attrs["title"] = f"Fig. 7 {_FIG7_TITLES.get(name, name)}"
            f = plots.plot_time_and_spectrum(ds, bearing="B1", revolutions=2, log=True)
            figs[f"fig7{name[0]}_detail"] = f
    return figs


def _save_png(fig, path: Path, dpi=None, small=False) -> Path:
    (p,) = plots.save_figure(fig, path, formats=("png",), dpi=dpi)
    if small:  # 256-colour PNG for the docs (as tests/synthetic.py does)
        from PIL import Image
        with Image.open(p) as im:
            q = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
        q.save(p, optimize=True)
    return p


def _write_rows(path: Path, rows: list[dict], force: bool, fields=None) -> Path:
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists: pass --force to overwrite")
    buf = io.StringIO()
    fields = fields or (list(rows[0]) if rows else [])
    if fields:
        w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    path.write_text(buf.getvalue())
    return path


def read_csv_rows(path: Path) -> list[dict]:
    """Rows of a study CSV, numbers as floats (text fields kept)."""
    def value(v):
        try:
            return float(v)
        except ValueError:
            return v
    with open(path, newline="") as fh:
        return [{k: value(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def readings_text(rows: list[dict]) -> str:
    """The Fig. 7 readings table of ``summary.txt``."""
    L = ["Fig. 7 readings, bearing B1 at 525 rad/s: m1 / m2 on each signal "
         "(paper: 0.07 / 0.15 linear, 0.2 / 0.15 nonlinear)"]
    for r in rows:
        sig = "; ".join(f"{s} {r[f'{s}_m1']:.3g} / {r[f'{s}_m2']:.3g}"
                        for s in ("projection", "modulus", "x", "y", "mesh_force",
                                  "transmission_error"))
        L.append(f"  {r['reading']}, {r['bearing_model']}: {sig}")
    return "\n".join(L) + "\n"


def driveline_text(rows: list[dict]) -> str:
    """The drive-line table of ``summary.txt``: critical speeds per end inertia pair."""
    L = ["Tooth critical speeds (spur) with motor / brake inertias (kg·m²)"]
    pairs = sorted({(r["motor_inertia_kg_m2"], r["brake_inertia_kg_m2"]) for r in rows})
    for m, b in pairs:
        cs = ", ".join(f"{r['speed_rpm']:.0f} ({r['frequency_hz']:.0f} Hz, n = {r['harmonic']:.0f})"
                       for r in rows if (r["motor_inertia_kg_m2"], r["brake_inertia_kg_m2"]) == (m, b))
        L.append(f"  {m:g} / {b:g}: {cs or 'none in range'}")
    return "\n".join(L) + "\n"


def _read_checks(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: (v if k == "check" else int(v) if k in ("steps_per_mesh", "imbalance") else float(v))
             for k, v in r.items()} for r in rows]


def _read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        out.append({k: (int(v) if k in ("mode", "harmonic") else float(v)) for k, v in r.items()})
    return out


def _load_saved(out_dir: Path):
    sweep = load_results(out_dir / f"{SWEEP_FILE}.nc")
    crit = _read_rows(out_dir / CRITICAL_FILE)
    runs = {name: load_results(out_dir / f"fig7_{name}.nc") for name in FIG7_CASES
            if (out_dir / f"fig7_{name}.nc").exists()}
    return sweep, crit, runs


def render_figures(out_dir, img_dir, *, prefix="paper_", dpi=80, names=None) -> list[Path]:
    """Redraw the figures from the files of :func:`paper_studies` in ``out_dir``
    as small 256-colour PNGs ``img_dir/<prefix><name>.png`` (for the docs)."""
    out_dir, img_dir = Path(out_dir), Path(img_dir)
    sweep, crit, runs = _load_saved(out_dir)
    written = []
    for name, fig in figures(sweep, crit, runs).items():
        if names is None or name in names:
            written.append(_save_png(fig, img_dir / f"{prefix}{name}.png", dpi=dpi, small=True))
    return written


# --------------------------------------------------------------------------- driver

@dataclass
class PaperResults:
    """What :func:`paper_studies` computed and wrote."""

    out_dir: Path
    plan: StudyPlan
    sweep: xr.Dataset
    critical_speeds: list
    fig7: dict
    checks: list
    sweep_numbers: dict
    fig7_numbers: dict
    summary: str
    wall_time_s: float
    files: list = field(default_factory=list)


def _outputs(plan: StudyPlan) -> list[str]:
    names = [f"{SWEEP_FILE}.nc", f"{SWEEP_FILE}.csv", CRITICAL_FILE, "fig7_lines.csv", "summary.txt",
             STUDY_FILE, DRIVELINE_FILE, READINGS_FILE]
    names += [f"fig7_{n}.nc" for n in FIG7_CASES]
    if plan.checks:
        names.append(CHECKS_FILE)
    if plan.finite_speeds_rpm:
        names += [f"{FINITE_FILE}.nc", f"{FINITE_FILE}.csv"]
    return names


def _fig7_rows(fnums: dict) -> list[dict]:
    rows = []
    for name, e in fnums.items():
        row = dict(case=name, base_helix_angle_deg=e["base_helix_angle_deg"],
                   bearing_model=e["bearing_model"], R=e["R"], B1_rms_N=e["rms_N"],
                   B1_rms_dynamic_N=e["rms_dynamic_N"])
        row |= {f"m{i + 1}": v for i, v in enumerate(e["m"])}
        row |= {f"A_{i + 1}fm_N": v for i, v in enumerate(e["harmonics_N"])}
        row |= {f"A_{k + 1}fr_N": v for k, v in enumerate(e["rotation_lines_N"])}
        row |= dict(transient_revolutions=e["transient_revolutions"],
                    steps_per_mesh=e["steps_per_mesh"])
        rows.append(row)
    return rows


def write_report(out_dir, plan: StudyPlan, sweep, crit, runs, checks, *, wall_time_s=None,
                 force=False, machine=None):
    """The derived files: ``fig7_lines.csv``, the PNG figures, ``study.json`` (the
    plan, the wall time and the machine that computed it: ``machine``, default
    this one's :func:`tgear.bench.suite.machine_info`) and ``summary.txt``. Returns
    (files, sweep numbers, Fig. 7 numbers, summary text)."""
    if machine is None:
        from tgear.bench.suite import machine_info
        machine = machine_info()
    import matplotlib
    matplotlib.use("Agg", force=False)
    out = Path(out_dir)
    snums = sweep_numbers(sweep, crit)
    fnums = fig7_numbers(runs)
    files = [_write_rows(out / "fig7_lines.csv", _fig7_rows(fnums), force)]
    for name, fig in figures(sweep, crit, runs).items():
        files.append(_save_png(fig, out / f"{name}.png", dpi=110))
    info = out / STUDY_FILE
    if info.exists() and not force:
        raise FileExistsError(f"{info} exists: pass --force to overwrite")
    info.write_text(json.dumps({"plan": asdict(plan), "wall_time_s": wall_time_s,
                                "machine": machine}, indent=1) + "\n")
    files.append(info)
    max_tr = load_config(BASE_CONFIG).solver.max_transient_revolutions
    rec = load_config(BASE_CONFIG).solver.record_revolutions
    text = summary_text(plan, snums, fnums, checks, wall_s=wall_time_s, max_transient=max_tr,
                        record=rec)
    for name, fn in ((READINGS_FILE, readings_text), (DRIVELINE_FILE, driveline_text)):
        if (out / name).exists():
            text += "\n" + fn(read_csv_rows(out / name))
    summary_path = out / "summary.txt"
    if summary_path.exists() and not force:
        raise FileExistsError(f"{summary_path} exists: pass --force to overwrite")
    summary_path.write_text(text)
    files.append(summary_path)
    return files, snums, fnums, text


def rebuild_report(out_dir, *, plan: StudyPlan | None = None, wall_time_s=None) -> str:
    """Rewrite the derived files of ``out_dir`` from its saved Datasets and CSVs (after
    a change to the figures or the summary; nothing is recomputed). ``plan``
    defaults to the one in ``study.json``. Returns the summary text."""
    out = Path(out_dir)
    sweep, crit, runs = _load_saved(out)
    info = out / STUDY_FILE
    saved = json.loads(info.read_text()) if info.exists() else {}
    if plan is None or wall_time_s is None:
        if info.exists():
            plan = plan or StudyPlan(**{k: tuple(v) if isinstance(v, list) else v
                                        for k, v in saved["plan"].items()})
            wall_time_s = wall_time_s if wall_time_s is not None else saved.get("wall_time_s")
        elif plan is None:
            raise FileNotFoundError(f"{info} does not exist: pass plan=")
    checks = _read_checks(out / CHECKS_FILE) if (out / CHECKS_FILE).exists() else []
    return write_report(out, plan, sweep, crit, runs, checks, wall_time_s=wall_time_s,
                        force=True, machine=saved.get("machine", {}))[3]


def paper_studies(out_dir, *, quick: bool = False, workers: int = 1, progress=None,
                  force: bool = False, plan: StudyPlan | None = None) -> PaperResults:
    """Compute the Figs. 4-7 analogues and write them under ``out_dir``.

    ``quick``: 4 speeds, 16 steps per mesh period, 2 transient + 1 recorded
    revolutions (a smoke test); otherwise :func:`study_plan` (full). ``workers``
    > 1: the sweep speeds and the Fig. 7 runs go to that many spawned processes.
    ``progress(stage, done, total)`` is called as work finishes. Existing files
    are only overwritten with ``force`` (checked before computing).
    """
    t0 = time.time()
    plan = plan or study_plan(quick)
    out = Path(out_dir)
    if not force:
        clash = [n for n in _outputs(plan) if (out / n).exists()]
        if clash:
            raise FileExistsError(f"{out / clash[0]} exists: pass --force to overwrite")
    out.mkdir(parents=True, exist_ok=True)

    def stage(name):
        def cb(done, total, *_):
            if progress is not None:
                progress(name, done, total)
        return cb

    crit = []
    for k, beta in enumerate(plan.helix_angles_deg):
        crit += critical_speeds(beta, plan.speeds_rpm)
        stage("critical speeds")(k + 1, len(plan.helix_angles_deg))
    driveline = driveline_critical_speeds(plan.speeds_rpm)

    executor = None
    if workers and workers > 1:
        from tgear.runs.sweep import process_executor
        executor = process_executor(workers)
    try:
        sweep = helix_sweep(plan, executor=executor, progress=stage("Figs. 4-6 sweep"))
        runs = fig7_runs(plan, executor=executor, progress=stage("Fig. 7 runs"))
        readings = fig7_readings(plan, executor=executor, progress=stage("Fig. 7 readings"))
        finite = (finite_variant(plan.finite_speeds_rpm, steps_per_mesh=plan.sweep_steps_per_mesh,
                                 max_transient_revolutions=plan.sweep_max_transient_revolutions,
                                 record_revolutions=plan.sweep_record_revolutions,
                                 executor=executor, progress=stage("finite variant"))
                  if plan.finite_speeds_rpm else None)
    finally:
        if executor is not None:
            executor.shutdown()
    checks = _checks(plan, sweep, progress=stage("checks")) if plan.checks else []

    files = [save_results(sweep, out / f"{SWEEP_FILE}.nc", force=force)]
    csv_path = out / f"{SWEEP_FILE}.csv"
    write_summary_csv(sweep, csv_path)
    files.append(csv_path)
    files.append(_write_rows(out / CRITICAL_FILE, crit, force, fields=_CRITICAL_FIELDS))
    files.append(_write_rows(out / DRIVELINE_FILE, driveline, force))
    files.append(_write_rows(out / READINGS_FILE, readings, force))
    for name, ds in runs.items():
        files.append(save_results(ds, out / f"fig7_{name}.nc", force=force))
    if plan.checks:
        files.append(_write_rows(out / CHECKS_FILE, checks, force))
    wall = time.time() - t0
    more, snums, fnums, text = write_report(out, plan, sweep, crit, runs, checks, wall_time_s=wall,
                                            force=force)
    files += more
    if finite is not None:
        files.append(save_results(finite, out / f"{FINITE_FILE}.nc", force=force))
        nums = finite_numbers(finite)
        files.append(_write_rows(out / f"{FINITE_FILE}.csv", nums["rows"], force))
        text += "\n" + finite_text(nums)
        (out / "summary.txt").write_text(text)
    return PaperResults(out, plan, sweep, crit, runs, checks, snums, fnums, text, wall, files)
