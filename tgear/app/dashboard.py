"""An ipywidgets dashboard: parameters → runs in a worker thread → figures.

``Dashboard(config_or_path)`` builds the app; ``display(Dashboard(...))`` (or a
``Dashboard`` as the last expression of a cell) shows it in a notebook or Voila.

* **Parameters** (left, grouped): operating (sweep speed range and count or a
  single speed, torque, bearing model, imbalance), gear (base helix angle, tip
  relief, crowning, tooth stiffness model), bearings (clearances, viscosity),
  solver (steps per mesh period, damping ratio, transient cap, recorded
  revolutions). Each value is validated as the config is (dotted overrides
  through ``Config.with_overrides``); a bad value shows its ``ConfigError``
  message under the widget and blocks Run.
* **Run / Cancel / Clear runs**, a progress bar with the last speed and an ETA, a
  status line and an error area. The computation runs in a worker thread; Cancel
  stops it at the next time step and keeps the finished speeds. Taichi is
  initialised on the constructing (notebook) thread, as docs/architecture.md §7 requires:
  the first kernel launch must be on the thread of ``ti.init``.
* **Tabs**: R vs speed and RMS bearing reactions (every kept run on one plot),
  time trace + spectrum at a picked speed (``simulate`` on demand), waterfall,
  static solution (transmission error, load distribution, journal
  eccentricities), modes and critical speeds, export (NetCDF, CSV, PNG).

Figures come from :mod:`tgear.viz.plots` (and two small static/modal figures here),
rendered as PNG into ``ipywidgets.Image`` widgets, whose values can be set from
the worker thread. Physics modules never import this one.
"""

from __future__ import annotations

import html
import io
import math
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
import ipywidgets as W
from matplotlib.figure import Figure

from tgear.viz import plots
from tgear.config import SCHEMA, Config, ConfigError, load_config
from tgear.elements.geometry import GearPair
from tgear.model.assembly import build_model
from tgear.analysis.modal import modal as run_modal
from tgear.io.results import save_results, write_summary_csv
from tgear.analysis.static import solve_static as run_static
from tgear.runs.sweep import simulate as run_simulate
from tgear.runs.sweep import summary_variables
from tgear.runs.sweep import sweep as run_sweep

__all__ = ["Dashboard", "Run", "PARAMETERS", "QUICK_ENV", "QUICK_OVERRIDES", "quick_mode",
           "figure_png"]

#: environment variable of the notebooks' reduced resolution (a check that they run)
QUICK_ENV = "TGEAR_NOTEBOOK_QUICK"
#: the reduced resolution: 2 speeds, 16 steps per mesh period, 1 + 1 revolutions
QUICK_OVERRIDES = {
    "sweep.speed_min_rpm": 3000.0, "sweep.speed_max_rpm": 5000.0, "sweep.n_speeds": 2,
    "solver.steps_per_mesh": 16, "solver.max_time_step_us": 1000.0,
    "solver.max_transient_revolutions": 1.0, "solver.record_revolutions": 1.0,
}
#: the mesh strain-energy share from which a mode counts as a tooth mode (as tgear.studies.paper)
SHARE_THRESHOLD = 0.2
DPI = 80


def quick_mode() -> bool:
    """True when ``TGEAR_NOTEBOOK_QUICK`` is set to anything but "", "0", "false", "no"."""
    return os.environ.get(QUICK_ENV, "").strip().lower() not in ("", "0", "false", "no")


def figure_png(fig: Figure, dpi: float = DPI) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


# --------------------------------------------------------------------------- parameters

@dataclass(frozen=True)
class Param:
    """One parameter widget: its config keys (dotted; several = one value for all)."""

    name: str
    group: str
    label: str
    keys: tuple
    kind: str = "float"          # float | int | choice
    choices: tuple = ()


PARAMETERS = (
    Param("speed_min", "operating", "first speed (rpm)", ("sweep.speed_min_rpm",)),
    Param("speed_max", "operating", "last speed (rpm)", ("sweep.speed_max_rpm",)),
    Param("n_speeds", "operating", "number of speeds", ("sweep.n_speeds",), "int"),
    Param("speed", "operating", "single speed (rpm)", ("operating.speed_rpm",)),
    Param("torque", "operating", "input torque (N·m)", ("operating.input_torque_Nm",)),
    Param("bearing_model", "operating", "bearing model", ("solver.bearing_model",), "choice",
          ("linear", "nonlinear")),
    Param("imbalance_pinion", "operating", "pinion imbalance e (mm)",
          ("operating.imbalance_pinion_mm",)),
    Param("imbalance_gear", "operating", "gear imbalance e (mm)", ("operating.imbalance_gear_mm",)),
    Param("imbalance_mass", "operating", "imbalance offsets the mass of", ("operating.imbalance_mass",),
          "choice", ("body", "rotor")),
    Param("helix", "gear", "base helix angle β_b (°)", ("gear.base_helix_angle_deg",)),
    Param("tip_relief_pinion", "gear", "tip relief, pinion (µm)", ("mesh.tip_relief_pinion_um",)),
    Param("tip_relief_gear", "gear", "tip relief, gear (µm)", ("mesh.tip_relief_gear_um",)),
    Param("relief_length_pinion", "gear", "relief length, pinion (mm)",
          ("mesh.tip_relief_length_pinion_mm",)),
    Param("relief_length_gear", "gear", "relief length, gear (mm)",
          ("mesh.tip_relief_length_gear_mm",)),
    Param("crowning", "gear", "lead crowning (µm)", ("mesh.crowning_um",)),
    Param("runout_pinion", "gear", "run-out e, pinion (µm)", ("gear.runout_pinion_um",)),
    Param("runout_gear", "gear", "run-out e, gear (µm)", ("gear.runout_gear_um",)),
    Param("stiffness_model", "gear", "tooth stiffness", ("mesh.stiffness_model",), "choice",
          ("weber", "iso", "potential_energy")),
    Param("clearance_pinion", "bearings", "clearance, pinion bearings (µm)", ("@pinion.clearance_um",)),
    Param("clearance_gear", "bearings", "clearance, gear bearings (µm)", ("@gear.clearance_um",)),
    Param("viscosity", "bearings", "oil viscosity (Pa·s)", ("bearing.viscosity_Pa_s",)),
    Param("steps_per_mesh", "solver", "steps per mesh period", ("solver.steps_per_mesh",), "int"),
    Param("damping", "solver", "modal damping ratio ζ", ("solver.damping_ratio",)),
    Param("steady_state", "solver", "steady state", ("solver.steady_state",), "choice",
          ("auto", "periodic", "transient")),
    Param("transient", "solver", "max transient (rev)", ("solver.max_transient_revolutions",)),
    Param("record", "solver", "recorded (rev)", ("solver.record_revolutions",)),
    Param("engine", "solver", "engine of a speed run", ("solver.engine",), "choice",
          ("python", "compiled")),
)
GROUPS = ("operating", "gear", "bearings", "solver")
_SHORT = {"speed_min": "from", "speed_max": "to", "n_speeds": "n", "speed": "N", "torque": "C_m",
          "imbalance_pinion": "e1", "imbalance_gear": "e2", "imbalance_mass": "m_e",
          "runout_pinion": "runout1", "runout_gear": "runout2", "helix": "β_b",
          "tip_relief_pinion": "relief1", "tip_relief_gear": "relief2",
          "relief_length_pinion": "L_relief1", "relief_length_gear": "L_relief2",
          "crowning": "crown", "stiffness_model": "k", "clearance_pinion": "C1",
          "clearance_gear": "C2", "viscosity": "μ", "steps_per_mesh": "steps", "damping": "ζ",
          "steady_state": "steady", "transient": "transient", "record": "record",
          "engine": "engine"}


def _expand_keys(config: Config, keys) -> list[str]:
    """Dotted keys; ``@pinion.k`` / ``@gear.k`` = key k of every bearing of that shaft."""
    out = []
    for k in keys:
        if k.startswith("@"):
            shaft, leaf = k[1:].split(".", 1)
            out += [f"bearing.{i}.{leaf}" for i, b in enumerate(config.bearings) if b["shaft"] == shaft]
        else:
            out.append(k)
    return out


def _schema_key(dotted: str):
    parts = dotted.split(".")
    return next(k for k in SCHEMA[parts[0]] if k.name == parts[-1])


def _config_value(config: Config, dotted: str):
    """The value of a dotted key in the key's own unit (what the TOML holds)."""
    parts = dotted.split(".")
    key = _schema_key(dotted)
    if parts[0] == "bearing":   # bearing.<i>.key, or bearing.key (the first bearing's)
        section = config.bearings[int(parts[1]) if len(parts) == 3 else 0]
    else:
        section = getattr(config, parts[0])
    v = section[key.attr]
    if v is None and dotted == "gear.base_helix_angle_deg":
        return math.degrees(GearPair.from_config(config.gear).base_helix_angle)
    if isinstance(v, (int, float)) and not isinstance(v, bool) and key.kind is float:
        return float(v) / key.scale
    return v


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-15)
    return a == b


# --------------------------------------------------------------------------- runs

@dataclass
class Run:
    """One computation kept by the dashboard."""

    number: int
    label: str
    config: Config
    bearing_model: str
    imbalance: bool
    speeds_rpm: np.ndarray
    sweep: xr.Dataset | None = None
    static: Any = None
    modal: Any = None
    traces: dict = field(default_factory=dict)   # speed (rpm) -> simulate Dataset
    elapsed_s: float = 0.0
    cancelled: bool = False
    model: Any = field(default=None, repr=False)

    @property
    def ok_speeds(self) -> list[float]:
        if self.sweep is None or "speed_rpm" not in self.sweep.dims:
            return []
        st = self.sweep["status"].values if "status" in self.sweep else ["ok"] * self.sweep.sizes["speed_rpm"]
        return [float(s) for s, ok in zip(self.sweep["speed_rpm"].values, st) if ok == "ok"]

    @property
    def failures(self) -> list[str]:
        if self.sweep is None or "status" not in self.sweep:
            return []
        return [f"{float(s):g} rpm: {m}" for s, st, m in zip(self.sweep["speed_rpm"].values,
                                                             self.sweep["status"].values,
                                                             self.sweep["message"].values)
                if st != "ok"]

    def critical_speeds(self, lo: float, hi: float, harmonics=(1, 2)) -> list[float]:
        if self.modal is None:
            return []
        return sorted(r[0] for r in self.modal.critical_speeds
                      if r[2] in harmonics and r[4] >= SHARE_THRESHOLD and lo <= r[0] <= hi)


def _single_speed_sweep(run: xr.Dataset) -> xr.Dataset:
    """A one-speed simulate Dataset in the layout of a sweep (dim ``speed_rpm``)."""
    s = float(run.attrs["speed_rpm"])
    ds = summary_variables(run).expand_dims(speed_rpm=[s])
    ds["status"] = ("speed_rpm", np.array(["ok"]))
    ds["message"] = ("speed_rpm", np.array([""]))
    ds.attrs = {k: v for k, v in run.attrs.items()
                if k not in ("speed_rpm", "rotation_frequency_hz", "mesh_frequency_hz",
                             "transient_revolutions", "recorded_revolutions", "time_steps")}
    return ds


# --------------------------------------------------------------------------- figures

def static_figure(static, model) -> Figure:
    """Quasi-static transmission error over a mesh period, the load distribution
    across the face at θ1 = 0 and the journal eccentricity ratios."""
    fig = Figure(figsize=(11.0, 3.6), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3, width_ratios=[1.1, 1.1, 0.8])
    period = model.mesh.mesh_angle
    x = np.append(static.theta1, period) / period
    te = np.append(static.transmission_error, static.transmission_error[0]) * 1e6
    ax1.plot(x, te, marker=".", color="C0")
    ax1.set_xlabel(r"pinion angle $\theta_1$ / mesh period")
    ax1.set_ylabel("transmission error (µm)")
    ax1.set_title(f"quasi-static TE, peak-to-peak {static.transmission_error_ptp * 1e6:.3g} µm",
                  fontsize=10)
    ax1.grid(True, alpha=0.3)
    mesh = model.mesh
    force = np.asarray(static.mesh_state.force)
    force = force.reshape(-1, force.shape[-1])
    eta = np.asarray(mesh.eta) * 1e3
    per_length = force / np.asarray(mesh.weight)[None, :] * 1e-3   # N/mm of contact line
    order = np.argsort(eta)
    for k in range(per_length.shape[0]):
        if np.any(per_length[k] > 0):
            ax2.plot(eta[order], per_length[k, order], marker=".", markersize=3, label=f"line {k}")
    ax2.set_xlabel(r"position across the face $\eta$ (mm)")
    ax2.set_ylabel("load per unit length (N/mm)")
    ax2.set_title(rf"load distribution at $\theta_1$ = 0, F = {static.mesh_force:.0f} N", fontsize=10)
    ax2.grid(True, alpha=0.3)
    if ax2.lines:
        ax2.legend(fontsize=8)
    names = [b.name for b in static.bearings]
    eps = [b.eccentricity_ratio for b in static.bearings]
    bars = ax3.bar(names, eps, color=["C0" if "pinion" in str(s.shaft) else "C1"
                                      for s in model.bearings])
    for bar, b in zip(bars, static.bearings):
        ax3.text(bar.get_x() + bar.get_width() / 2, bar.get_height(),
                 f"ε={b.eccentricity_ratio:.2f}\nφ={math.degrees(b.attitude_angle):.0f}°",
                 ha="center", va="bottom", fontsize=8)
    ax3.set_ylim(0, 1.0)
    ax3.set_ylabel("eccentricity ratio ε = e / C")
    ax3.set_title(f"journals at {static.speed_rpm:.0f} rpm", fontsize=10)
    ax3.grid(True, axis="y", alpha=0.3)
    return fig


def modes_figure(result, z1: int, speed_range_rpm, n_modes: int = 40) -> Figure:
    """Left: mesh strain-energy share of the damped modes vs frequency. Right: the
    interference diagram — mesh harmonics n·Z1·N/60 over the speed range and the
    tooth modes (share ≥ threshold); their crossings are the critical speeds."""
    fig = Figure(figsize=(11.0, 3.8), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    f = np.asarray(result.damped_frequencies_hz)[:n_modes]
    share = np.asarray(result.damped_mesh_energy_share)[:n_modes]
    zeta = np.asarray(result.damping_ratios)[:n_modes]
    light = zeta < 0.3
    ax1.vlines(f[light], 0, share[light], color="C0", linewidth=1.5, label="ζ < 0.3")
    ax1.vlines(f[~light], 0, share[~light], color="0.7", linewidth=1.0, label="ζ ≥ 0.3")
    ax1.axhline(SHARE_THRESHOLD, **plots._CRITICAL_STYLE)
    ax1.set_xlabel("damped natural frequency (Hz)")
    ax1.set_ylabel("mesh strain-energy share (–)")
    ax1.set_title(f"modes at {result.speed_rpm:.0f} rpm", fontsize=10)
    ax1.set_ylim(0, min(1.05, max(1.5 * SHARE_THRESHOLD, 1.15 * float(np.max(share, initial=0.0)))))
    ax1.legend(fontsize=8)
    ax1.grid(True, alpha=0.3)
    lo, hi = speed_range_rpm
    if hi <= lo:
        lo, hi = 0.5 * lo, 1.5 * hi
    n = np.linspace(lo, hi, 50)
    tooth = sorted({r[3] for r in result.critical_speeds if r[4] >= SHARE_THRESHOLD})
    for h in (1, 2, 3):
        ax2.plot(n, h * z1 * n / 60.0, color=f"C{h - 1}", label=rf"${h if h > 1 else ''}f_m$")
    for fk in tooth:
        ax2.axhline(fk, color="0.4", linewidth=0.8, linestyle=":")
    crit = [r for r in result.critical_speeds if r[4] >= SHARE_THRESHOLD and r[2] in (1, 2, 3)
            and lo <= r[0] <= hi]
    if crit:
        ax2.plot([r[0] for r in crit], [r[3] for r in crit], "o", color="k", markersize=5,
                 label="critical speed")
    top = 3 * z1 * hi / 60.0
    ax2.set_ylim(0, max([top] + [fk * 1.05 for fk in tooth if fk < 2 * top]))
    ax2.set_xlim(lo, hi)
    ax2.set_xlabel("pinion speed (rpm)")
    ax2.set_ylabel("frequency (Hz)")
    ax2.set_title("mesh harmonics vs tooth modes", fontsize=10)
    ax2.legend(fontsize=8)
    ax2.grid(True, alpha=0.3)
    return fig


# --------------------------------------------------------------------------- the app

def _esc(text) -> str:
    return html.escape(str(text))


def _fmt_s(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.0f} s"
    return f"{seconds // 60:.0f} min {seconds % 60:02.0f} s"


class Dashboard:
    """The tgear dashboard (see the module docstring).

    ``config``: a :class:`tgear.Config`, a TOML path or an embedded config name.
    Attributes for scripts and tests: ``widget`` (the app), ``controls`` (name →
    parameter widget, see :data:`PARAMETERS`, plus "mode", "imbalance",
    "analysis"), ``errors`` (name → message widget), ``buttons``, ``images``
    (figure name → Image widget), ``status_line``, ``error_area``, ``progress``,
    ``runs`` (the kept :class:`Run` objects).
    """

    def __init__(self, config=None, *, export_folder: str = "results/dashboard"):
        from tgear.kernels.runtime import ensure_taichi

        ensure_taichi()   # on this (the notebook's main) thread, before any worker
        self.base = config if isinstance(config, Config) else load_config(config)
        self.runs: list[Run] = []
        self._number = 0
        self._thread: threading.Thread | None = None
        self._cancel = threading.Event()
        self._render_lock = threading.RLock()
        self._figures: dict[str, Figure] = {}
        self._initial: dict[str, Any] = {}
        self._quiet = False
        self.controls: dict[str, W.Widget] = {}
        self.errors: dict[str, W.HTML] = {}
        self._build(export_folder)
        self._set_status("ready", "")

    # ------------------------------------------------------------------ widgets
    def _build(self, export_folder):
        row = W.Layout(width="310px")
        style = {"description_width": "165px"}
        boxes = {g: [] for g in GROUPS}
        for p in PARAMETERS:
            keys = _expand_keys(self.base, p.keys)
            value = _config_value(self.base, keys[0])
            self._initial[p.name] = value
            if p.kind == "choice":
                options = list(p.choices) + ([value] if value not in p.choices else [])
                w = W.Dropdown(options=options, value=value, description=p.label,
                               style=style, layout=row)
            elif p.kind == "int":
                w = W.IntText(value=int(value), description=p.label, style=style, layout=row)
            else:
                w = W.FloatText(value=float(value), description=p.label, style=style, layout=row)
            w.add_class(f"tgear-param-{p.name}")
            err = W.HTML("", layout=W.Layout(width="310px"))
            err.add_class(f"tgear-error-{p.name}")
            w.observe(lambda change, name=p.name: self._on_param(name), names="value")
            self.controls[p.name] = w
            self.errors[p.name] = err
            boxes[p.group].append(W.VBox([w, err]))
        self.controls["mode"] = W.ToggleButtons(options=["sweep", "single speed"], value="sweep",
                                                description="run", style={"button_width": "110px"})
        self.controls["imbalance"] = W.Checkbox(value=True, description="imbalance forces",
                                                indent=False)
        self.controls["analysis"] = W.Checkbox(value=True, indent=False,
                                               description="static solution and modes")
        for name in ("mode", "imbalance", "analysis"):
            self.controls[name].add_class(f"tgear-param-{name}")
        boxes["operating"].insert(0, self.controls["mode"])
        boxes["operating"].insert(7, self.controls["imbalance"])
        boxes["solver"].append(self.controls["analysis"])
        titles = {"operating": "Operating", "gear": "Gear and mesh", "bearings": "Bearings",
                  "solver": "Solver"}
        params = W.Accordion(children=[W.VBox(boxes[g]) for g in GROUPS],
                             titles=[titles[g] for g in GROUPS], selected_index=0,
                             layout=W.Layout(width="360px"))

        def button(name, text, style, icon, tip):
            b = W.Button(description=text, button_style=style, icon=icon, tooltip=tip,
                         layout=W.Layout(width="auto"))
            b.add_class(f"tgear-{name}")
            return b

        self.buttons = {
            "run": button("run", "Run", "primary", "play", "compute with these parameters"),
            "cancel": button("cancel", "Cancel", "warning", "stop", "stop at the next time step"),
            "clear": button("clear", "Clear runs", "", "trash", "forget every kept run"),
            "simulate": button("simulate", "Simulate this speed", "info", "play",
                               "time response at the picked speed"),
            "save_results": button("save-results", "Save results (NetCDF, CSV)", "", "save", ""),
            "save_figures": button("save-figures", "Save figures (PNG)", "", "image", ""),
        }
        self.buttons["cancel"].disabled = True
        self.buttons["run"].on_click(lambda _: self.run())
        self.buttons["cancel"].on_click(lambda _: self.cancel())
        self.buttons["clear"].on_click(lambda _: self.clear_runs())
        self.buttons["simulate"].on_click(lambda _: self.simulate_trace())
        self.buttons["save_results"].on_click(lambda _: self.save_results())
        self.buttons["save_figures"].on_click(lambda _: self.save_figures())

        self.progress = W.IntProgress(value=0, min=0, max=1, layout=W.Layout(width="260px"))
        self.progress.add_class("tgear-progress")
        self.progress_label = W.HTML("")
        self.progress_label.add_class("tgear-progress-label")
        self.status_line = W.HTML("")
        self.status_line.add_class("tgear-status")
        self.error_area = W.HTML("")
        self.error_area.add_class("tgear-error-area")
        self.run_picker = W.Dropdown(options=[], description="current run",
                                     layout=W.Layout(width="560px"))
        self.run_picker.add_class("tgear-run-picker")
        self.run_picker.observe(lambda _: None if self._quiet else self._refresh_single(),
                                names="value")

        # tabs
        self.images: dict[str, W.Image] = {}
        self.notes: dict[str, W.HTML] = {}

        def image(name):
            im = W.Image(format="png", layout=W.Layout(display="none", max_width="100%"))
            im.add_class(f"tgear-fig-{name}")
            self.images[name] = im
            note = W.HTML("<i>no results yet: press Run</i>")
            note.add_class(f"tgear-note-{name}")
            self.notes[name] = note
            return W.VBox([note, im])

        bearings = [str(b["name"]) for b in self.base.bearings]
        self.rms_dynamic = W.Checkbox(value=False, description="fluctuating part only", indent=False)
        self.rms_dynamic.observe(lambda _: self._render("rms"), names="value")
        self.trace_speed = W.Dropdown(options=[], description="speed (rpm)")
        self.trace_speed.add_class("tgear-trace-speed")
        self.trace_bearing = W.Dropdown(options=bearings, value=bearings[0], description="bearing")
        self.trace_kind = W.ToggleButtons(options=["time and spectrum", "mesh force", "orbits"],
                                          value="time and spectrum",
                                          style={"button_width": "130px"})
        for w in (self.trace_speed, self.trace_bearing, self.trace_kind):
            w.observe(lambda _: None if self._quiet else self._render("trace"), names="value")
        self.waterfall_source = W.Dropdown(options=bearings + ["mesh force"], value=bearings[0],
                                           description="signal")
        self.waterfall_kind = W.ToggleButtons(options=["map", "3d"], value="map")
        for w in (self.waterfall_source, self.waterfall_kind):
            w.observe(lambda _: self._render("waterfall"), names="value")
        self.static_table = W.HTML("")
        self.modes_table = W.HTML("")
        self.export_folder = W.Text(value=export_folder, description="folder",
                                    layout=W.Layout(width="460px"))
        self.export_folder.add_class("tgear-export-folder")
        self.export_overwrite = W.Checkbox(value=False, description="overwrite", indent=False)
        self.export_log = W.HTML("")
        self.export_log.add_class("tgear-export-log")
        tabs = [
            ("R vs speed", W.VBox([W.HTML("Dynamic coefficient R = max F_mesh / F_mesh,0 of "
                                          "every kept run; dashed: tooth critical speeds of the "
                                          "current run."), image("R")])),
            ("RMS reactions", W.VBox([self.rms_dynamic, image("rms")])),
            ("Time & spectrum", W.VBox([W.HBox([self.trace_speed, self.trace_bearing,
                                                self.buttons["simulate"]]),
                                        self.trace_kind, image("trace")])),
            ("Waterfall", W.VBox([W.HBox([self.waterfall_source, self.waterfall_kind]),
                                  image("waterfall")])),
            ("Static", W.VBox([image("static"), self.static_table])),
            ("Modes", W.VBox([image("modes"), self.modes_table])),
            ("Export", W.VBox([
                W.HTML("Save the current run (sweep as NetCDF and a CSV summary, simulated "
                       "speeds as NetCDF) and the figures on show, into the folder (relative "
                       f"to {_esc(os.getcwd())})."),
                W.HBox([self.export_folder, self.export_overwrite]),
                W.HBox([self.buttons["save_results"], self.buttons["save_figures"]]),
                self.export_log])),
        ]
        self.tabs = W.Tab(children=[t[1] for t in tabs], titles=[t[0] for t in tabs],
                          layout=W.Layout(flex="1 1 auto"))
        self.tabs.add_class("tgear-tabs")
        bar = W.HBox([self.buttons["run"], self.buttons["cancel"], self.buttons["clear"],
                      self.progress, self.progress_label],
                     layout=W.Layout(align_items="center"))
        title = W.HTML(f"<b>tgear</b> — {_esc(self.base.title or self.base.source)}")
        right = W.VBox([self.run_picker, self.tabs], layout=W.Layout(flex="1 1 auto"))
        self.widget = W.VBox([title, bar, self.status_line, self.error_area,
                              W.HBox([params, right])])
        self.widget.add_class("tgear-dashboard")

    def _ipython_display_(self):
        from IPython.display import display
        display(self.widget)

    # ------------------------------------------------------------------ parameters
    def overrides(self) -> dict:
        """Dotted-key overrides of the parameters that differ from the base config."""
        out = {}
        for p in PARAMETERS:
            v = self.controls[p.name].value
            if not _same(v, self._initial[p.name]):
                out.update({k: v for k in _expand_keys(self.base, p.keys)})
        return out

    def _param_overrides(self, p: Param) -> dict:
        return {k: self.controls[p.name].value for k in _expand_keys(self.base, p.keys)}

    def validate(self) -> Config | None:
        """The config of the current parameters, or None (messages under the widgets)."""
        bad = {}
        for p in PARAMETERS:
            try:
                self.base.with_overrides(self._param_overrides(p))
            except ConfigError as exc:   # under the widget of the key it names
                bad[self._owner(str(exc)) or p.name] = str(exc)
        config, general = None, ""
        if not bad:
            try:
                config = self.base.with_overrides(self.overrides())
            except ConfigError as exc:
                msg = str(exc)
                owner = self._owner(msg)
                if owner:
                    bad[owner] = msg
                else:
                    general = msg
        for name, w in self.errors.items():
            w.value = (f"<span style='color:#b00020'>⚠ {_esc(bad[name])}</span>"
                       if name in bad else "")
        if general:
            self._show_error(general)
        if bad or general:
            return None
        return config

    def _owner(self, message: str) -> str | None:
        """The parameter a ConfigError message names ("sweep.speed_max_rpm = ...")."""
        import re
        head = message.split("=")[0].strip()
        head = re.sub(r"\[(\d+)\]", r".\1", head)        # bearing[2].x -> bearing.2.x
        for p in PARAMETERS:
            for k in _expand_keys(self.base, p.keys):
                if head == k or (k.count(".") == 1 and k.startswith("bearing.")
                                 and head.startswith("bearing.") and head.endswith(k.split(".")[1])):
                    return p.name
        return None

    def _on_param(self, name):
        if self.validate() is not None and self.status_line.value.find("invalid") >= 0:
            self._set_status("ready", "")
            self._show_error("")

    # ------------------------------------------------------------------ status
    @property
    def status(self) -> str:
        """The status line as plain text."""
        import re
        return html.unescape(re.sub("<[^>]+>", "", self.status_line.value))

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _set_status(self, state: str, text: str, color: str = "#333"):
        colors = {"ready": "#333", "running": "#0b61a4", "done": "#1b7f2a", "cancelled": "#a86400",
                  "error": "#b00020", "invalid": "#b00020"}
        color = colors.get(state, color)
        sep = ": " if text else ""
        self.status_line.value = (f"<span style='color:{color}'><b>{_esc(state)}</b>"
                                  f"{sep}{_esc(text)}</span>")

    def _show_error(self, text: str):
        self.error_area.value = ("" if not text else
                                 "<pre style='color:#b00020;white-space:pre-wrap;margin:2px 0'>"
                                 f"{_esc(text)}</pre>")

    def _set_progress(self, done, total, text):
        self.progress.max = max(int(total), 1)
        self.progress.value = int(done)
        self.progress_label.value = _esc(text)

    # ------------------------------------------------------------------ jobs
    def _start(self, target, *args):
        if self.running:
            return False
        self._cancel.clear()
        self.buttons["run"].disabled = True
        self.buttons["simulate"].disabled = True
        self.buttons["clear"].disabled = True
        self.buttons["cancel"].disabled = False
        self.progress.bar_style = "info"
        self._show_error("")

        def work():
            try:
                target(*args)
            except Exception as exc:  # shown to the user, never a traceback
                self._fail(exc)
            finally:
                self.buttons["run"].disabled = False
                self.buttons["simulate"].disabled = False
                self.buttons["clear"].disabled = False
                self.buttons["cancel"].disabled = True

        self._thread = threading.Thread(target=work, name="tgear-dashboard", daemon=True)
        self._thread.start()
        return True

    def _fail(self, exc):
        kind = type(exc).__name__
        self._set_status("error", f"{kind}: {exc}".splitlines()[0][:300])
        self._show_error(f"{kind}: {exc}")
        self.progress.bar_style = "danger"

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the worker; True when it has finished."""
        t = self._thread
        if t is not None:
            t.join(timeout)
        return not self.running

    def cancel(self):
        """Stop the worker at its next time step (the finished speeds are kept)."""
        if self.running:
            self._cancel.set()
            self._set_status("running", "cancelling at the next time step…")

    def run(self, wait: bool = False) -> bool:
        """Start a run with the current parameters (what the Run button does)."""
        if self.running:
            return False
        config = self.validate()
        if config is None:
            self._set_status("invalid", "fix the parameters marked in red")
            return False
        mode = self.controls["mode"].value
        if mode == "sweep":
            sw = config.sweep
            speeds = np.linspace(sw.speed_min, sw.speed_max, int(sw.n_speeds))
        else:
            speeds = np.array([config.operating.speed])
        self._number += 1
        run = Run(self._number, self._label(self._number, config, mode, speeds), config,
                  config.solver.bearing_model, bool(self.controls["imbalance"].value), speeds)
        started = self._start(self._compute, run, bool(self.controls["analysis"].value))
        if started and wait:
            self.wait()
        return started

    def _label(self, number, config, mode, speeds) -> str:
        diff = []
        for p in PARAMETERS:
            if p.name in ("speed_min", "speed_max", "n_speeds", "speed", "bearing_model"):
                continue
            v = self.controls[p.name].value
            if not _same(v, self._initial[p.name]):
                diff.append(f"{_SHORT[p.name]}={v:g}" if isinstance(v, (int, float)) else
                            f"{_SHORT[p.name]}={v}")
        if mode == "sweep":
            where = f"{speeds[0]:g}–{speeds[-1]:g} rpm ×{len(speeds)}" if len(speeds) > 1 else \
                f"{speeds[0]:g} rpm"
        else:
            where = f"{speeds[0]:g} rpm"
        imb = "" if self.controls["imbalance"].value else ", no imbalance"
        extra = (", " + ", ".join(diff)) if diff else ""
        return f"#{number} {config.solver.bearing_model}, {where}{imb}{extra}"

    def _compute(self, run: Run, analysis: bool):
        t0 = time.perf_counter()
        total = len(run.speeds_rpm)
        ref_speed = float(run.config.operating.speed)
        self._set_status("running", run.label)
        self._set_progress(0, total, "building the model…")
        run.model = build_model(run.config)
        if analysis:
            self._set_progress(0, total, f"static solution at {ref_speed:g} rpm…")
            run.static = run_static(run.model, ref_speed)
            run.static.transmission_error   # its curves solved here, not while drawing
        options = dict(imbalance=run.imbalance)
        t_sweep = time.perf_counter()
        if total == 1:   # one speed: keep its time response too
            speed = float(run.speeds_rpm[0])

            def prog(revs):
                self._set_progress(0, 1, f"{speed:g} rpm: transient revolution {revs:g}…")

            self._set_progress(0, 1, f"{speed:g} rpm…")
            try:
                ds = run_simulate(run.model, speed, run.bearing_model, progress=prog,
                                  cancel=self._cancel, **options)
            except KeyboardInterrupt:
                ds = None
            if ds is not None:
                run.traces[speed] = ds
                run.sweep = _single_speed_sweep(ds)
                self._set_progress(1, 1, f"{speed:g} rpm done in {time.perf_counter() - t_sweep:.1f} s")
        else:
            def prog(done, n, speed):
                el = time.perf_counter() - t_sweep
                eta = el / done * (n - done)
                nxt = f", next {run.speeds_rpm[done]:g} rpm" if done < n else ""
                self._set_progress(done, n, f"{done}/{n} speeds · {speed:g} rpm done{nxt} · "
                                            f"{el / done:.1f} s/speed · ETA {_fmt_s(eta)}")

            self._set_progress(0, total, f"0/{total} speeds · {run.speeds_rpm[0]:g} rpm…")
            ds = run_sweep(run.model, run.speeds_rpm, run.bearing_model, progress=prog,
                           cancel=self._cancel, critical_speeds=False, **options)
            run.sweep = ds if ds.sizes.get("speed_rpm", 0) and "dynamic_coefficient" in ds else None
            if run.sweep is None and ds.sizes.get("speed_rpm", 0) and "message" in ds:
                lines = [f"{float(v):g} rpm: {m}" for v, m in zip(ds["speed_rpm"].values,
                                                                   ds["message"].values)]
                self.progress.bar_style = "danger"
                self._set_status("error", f"every speed failed ({run.label}): {lines[0]}"[:300])
                self._show_error(f"{len(lines)} speed(s) failed:\n" + "\n".join(lines))
                return
        run.cancelled = self._cancel.is_set()
        if run.sweep is not None:
            run.sweep.attrs["run"] = run.label
        if analysis and not run.cancelled and run.sweep is not None:
            self._set_progress(self.progress.value, total, f"modes at {ref_speed:g} rpm…")
            run.modal = run_modal(run.model, ref_speed, static=run.static,
                                  share_threshold=SHARE_THRESHOLD)
        run.elapsed_s = time.perf_counter() - t0
        n_done = len(run.sweep["speed_rpm"]) if run.sweep is not None else 0
        if run.sweep is None:
            self.progress.bar_style = "warning"
            self._set_status("cancelled", f"{run.label}: no speed finished, nothing kept")
            return
        self._set_progress(n_done, total, f"{n_done}/{total} speeds in {time.perf_counter() - t_sweep:.1f} s"
                                          + (" (cancelled)" if run.cancelled else ""))
        self.runs.append(run)
        self._update_run_picker(select=run.number)
        self._refresh_all()
        failures = run.failures
        if failures:
            self._show_error(f"{len(failures)} speed(s) failed:\n" + "\n".join(failures))
        if run.cancelled:
            self.progress.bar_style = "warning"
            self._set_status("cancelled", f"{n_done} of {total} speeds kept ({run.label}, "
                                          f"{run.elapsed_s:.1f} s)")
        else:
            self.progress.bar_style = "danger" if failures else "success"
            fail = f", {len(failures)} failed" if failures else ""
            self._set_status("done", f"{n_done} speed(s){fail} in {run.elapsed_s:.1f} s "
                                     f"({run.label})")

    def simulate_trace(self, wait: bool = False) -> bool:
        """Run ``simulate`` at the picked speed of the current run (Simulate button)."""
        run = self.current_run
        speed = self.trace_speed.value
        if run is None or speed is None:
            self._set_status("error", "no run to simulate: press Run first")
            return False
        if float(speed) in run.traces:
            self._render("trace")
            return True
        started = self._start(self._compute_trace, run, float(speed))
        if started and wait:
            self.wait()
        return started

    def _compute_trace(self, run: Run, speed: float):
        t0 = time.perf_counter()
        self._set_status("running", f"time response at {speed:g} rpm ({run.label})")
        if run.model is None:
            run.model = build_model(run.config)

        def prog(revs):
            self._set_progress(0, 1, f"{speed:g} rpm: transient revolution {revs:g}…")

        self._set_progress(0, 1, f"{speed:g} rpm…")
        try:
            ds = run_simulate(run.model, speed, run.bearing_model, progress=prog,
                              cancel=self._cancel, imbalance=run.imbalance)
        except KeyboardInterrupt:
            self.progress.bar_style = "warning"
            self._set_status("cancelled", f"time response at {speed:g} rpm")
            return
        run.traces[speed] = ds
        el = time.perf_counter() - t0
        self._set_progress(1, 1, f"{speed:g} rpm done in {el:.1f} s")
        self._render("trace")
        self.progress.bar_style = "success"
        self._set_status("done", f"time response at {speed:g} rpm in {el:.1f} s ({run.label})")

    # ------------------------------------------------------------------ runs
    @property
    def current_run(self) -> Run | None:
        n = self.run_picker.value
        return next((r for r in self.runs if r.number == n), self.runs[-1] if self.runs else None)

    def _update_run_picker(self, select=None):
        opts = [(r.label, r.number) for r in self.runs]
        value = select if select is not None else (self.runs[-1].number if self.runs else None)
        self._quiet = True     # one refresh after both changes, not one per change
        try:
            self.run_picker.options = opts
            self.run_picker.value = value
        finally:
            self._quiet = False

    def clear_runs(self):
        """Forget every kept run (the Clear runs button)."""
        if self.running:
            return
        self.runs.clear()
        self._update_run_picker()
        self._figures.clear()
        for name, im in self.images.items():
            im.layout.display = "none"
            im.value = b""
            self.notes[name].value = "<i>no results yet: press Run</i>"
        self.static_table.value = self.modes_table.value = ""
        self.trace_speed.options = []
        self._set_progress(0, 1, "")
        self._set_status("ready", "runs cleared")
        self._show_error("")

    # ------------------------------------------------------------------ rendering
    def _refresh_all(self):
        for name in ("R", "rms"):
            self._render(name)
        self._refresh_single()

    def _refresh_single(self):
        run = self.current_run
        speeds = run.ok_speeds if run is not None else []
        old = self.trace_speed.value
        self._quiet = True
        try:
            self.trace_speed.options = [(f"{s:g}", s) for s in speeds]
            if speeds:
                traced = [s for s in speeds if s in run.traces]
                pick = old if old in speeds else (traced[0] if traced else speeds[len(speeds) // 2])
                self.trace_speed.value = pick
        finally:
            self._quiet = False
        for name in ("trace", "waterfall", "static", "modes"):
            self._render(name)

    def _figure_for(self, name):
        """(Figure or None, note text) of one tab."""
        runs = [r for r in self.runs if r.sweep is not None]
        run = self.current_run
        if not runs or run is None:
            return None, "<i>no results yet: press Run</i>"
        if name in ("R", "rms"):
            sweeps = [r.sweep for r in runs]
            labels = [r.label for r in runs]
            lo = min(float(s["speed_rpm"].min()) for s in sweeps)
            hi = max(float(s["speed_rpm"].max()) for s in sweeps)
            crit = run.critical_speeds(lo, hi)
            if name == "R":
                return plots.plot_dynamic_coefficient(sweeps, labels, critical_speeds_rpm=crit,
                                                      iso_kv=[r.config for r in runs]), ""
            return plots.plot_bearing_rms(sweeps, labels, dynamic=self.rms_dynamic.value,
                                          critical_speeds_rpm=crit), ""
        if name == "trace":
            speed = self.trace_speed.value
            ds = run.traces.get(speed) if speed is not None else None
            if ds is None:
                done = ", ".join(f"{s:g}" for s in sorted(run.traces)) or "none"
                return None, (f"<i>no time response at this speed: press “Simulate this speed” "
                              f"(simulated: {done} rpm)</i>")
            kind = self.trace_kind.value
            if kind == "mesh force":
                return plots.plot_mesh_force(ds), ""
            if kind == "orbits":
                return plots.plot_orbits(ds), ""
            return plots.plot_time_and_spectrum(ds, bearing=self.trace_bearing.value), ""
        if name == "waterfall":
            if len(run.ok_speeds) < 2:
                return None, "<i>the waterfall needs a sweep of at least 2 speeds</i>"
            src = self.waterfall_source.value
            return plots.plot_waterfall(run.sweep, bearing=None if src == "mesh force" else src,
                                        kind=self.waterfall_kind.value), ""
        if name == "static":
            if run.static is None:
                return None, "<i>no static solution for this run (tick “static solution and modes”)</i>"
            return static_figure(run.static, run.model), ""
        if name == "modes":
            if run.modal is None:
                return None, ("<i>no modal analysis for this run (tick “static solution and "
                              "modes”; skipped after a cancel)</i>")
            speeds = run.speeds_rpm
            return modes_figure(run.modal, int(run.model.gear_pair.z1),
                                (float(min(speeds)), float(max(speeds)))), ""
        raise KeyError(name)

    def _render(self, name):
        with self._render_lock:
            im, note = self.images[name], self.notes[name]
            try:
                fig, text = self._figure_for(name)
                png = figure_png(fig) if fig is not None else b""
            except Exception as exc:  # a plotting problem is a message, not a traceback
                fig, png, text = None, b"", f"<span style='color:#b00020'>cannot plot: {_esc(exc)}</span>"
            if fig is None:
                self._figures.pop(name, None)
                im.layout.display = "none"
                im.value = b""
            else:
                self._figures[name] = fig
                im.value = png
                im.layout.display = ""
            note.value = text
            if name == "static":
                self.static_table.value = self._static_html()
            if name == "modes":
                self.modes_table.value = self._modes_html()

    def _static_html(self) -> str:
        run = self.current_run
        if run is None or run.static is None:
            return ""
        st = run.static
        rows = "".join(
            f"<tr><td>{_esc(b.name)}</td><td>{b.eccentricity_ratio:.3f}</td>"
            f"<td>{math.degrees(b.attitude_angle):.1f}</td><td>{np.hypot(*b.load):.0f}</td>"
            f"<td>{np.hypot(*b.position) * 1e6:.1f}</td></tr>" for b in st.bearings)
        return (f"<p>speed {st.speed_rpm:g} rpm · static mesh force {st.mesh_force:.0f} N "
                f"(nominal {st.nominal_mesh_force:.0f} N) · operating centre distance "
                f"{st.center_distance * 1e3:.4f} mm · mean TE {st.mean_transmission_error * 1e6:.2f} µm, "
                f"peak-to-peak {st.transmission_error_ptp * 1e6:.3f} µm</p>"
                "<table><tr><th>bearing</th><th>ε</th><th>attitude (°)</th><th>load (N)</th>"
                f"<th>e (µm)</th></tr>{rows}</table>")

    def _modes_html(self) -> str:
        run = self.current_run
        if run is None or run.modal is None:
            return ""
        m = run.modal
        lo, hi = float(min(run.speeds_rpm)), float(max(run.speeds_rpm))
        rows = "".join(
            f"<tr><td>{r[0]:.0f}</td><td>{r[2]}</td><td>{r[3]:.0f}</td><td>{r[4]:.2f}</td>"
            f"<td>{'yes' if lo <= r[0] <= hi else ''}</td></tr>"
            for r in sorted(m.critical_speeds, key=lambda r: r[0])
            if r[4] >= SHARE_THRESHOLD and r[2] in (1, 2, 3))
        thr = ("" if m.stability_threshold_rpm is None else
               f" · oil-film stability threshold {m.stability_threshold_rpm:.0f} rpm")
        return (f"<p>modes linearised at {m.speed_rpm:g} rpm; tooth modes: mesh strain-energy "
                f"share ≥ {SHARE_THRESHOLD:g}{thr}</p><table><tr><th>critical speed (rpm)</th>"
                "<th>harmonic n</th><th>mode (Hz)</th><th>mesh share</th><th>in range</th></tr>"
                f"{rows}</table>")

    # ------------------------------------------------------------------ export
    def _folder(self) -> Path:
        text = self.export_folder.value.strip()
        if not text:
            raise ValueError("give a folder to save into")
        return Path(text).expanduser()

    def _check_free(self, paths):
        if self.export_overwrite.value:
            return
        taken = [str(p) for p in paths if p.exists()]
        if taken:
            raise FileExistsError(f"{', '.join(taken)} exist(s); tick “overwrite” to replace")

    def _export(self, what, action):
        try:
            written = action()
        except Exception as exc:
            self._set_status("error", f"saving {what}: {exc}")
            self._show_error(f"{type(exc).__name__}: {exc}")
            return []
        self.export_log.value = "<br>".join(f"wrote {_esc(p)}" for p in written)
        self._set_status("done", f"saved {what}: {len(written)} file(s) in {self._folder()}")
        return written

    def save_results(self) -> list[Path]:
        """Save the current run: sweep (NetCDF + CSV summary), simulated speeds (NetCDF)."""
        def action():
            run = self.current_run
            if run is None:
                raise ValueError("no run to save: press Run first")
            folder = self._folder()
            base = folder / f"run{run.number}"
            targets = [base.with_name(base.name + "_sweep.nc"), base.with_name(base.name + "_summary.csv")]
            traces = {s: base.with_name(f"{base.name}_{s:.0f}rpm.nc") for s in sorted(run.traces)}
            self._check_free(targets + list(traces.values()))
            folder.mkdir(parents=True, exist_ok=True)
            out = [save_results(run.sweep, targets[0], force=True),
                   write_summary_csv(run.sweep, targets[1])]
            out += [save_results(run.traces[s], p, force=True) for s, p in traces.items()]
            return out
        return self._export("results", action)

    def save_figures(self) -> list[Path]:
        """Save the figures on show (every tab that has one) as PNG."""
        def action():
            run = self.current_run
            figs = dict(self._figures)
            if run is None or not figs:
                raise ValueError("no figure to save: press Run first")
            folder = self._folder()
            stem = {"R": "dynamic_coefficient", "rms": "bearing_rms", "trace": "time_response",
                    "waterfall": "waterfall", "static": "static", "modes": "modes"}
            paths = {n: folder / f"run{run.number}_{stem[n]}" for n in figs}
            self._check_free([p.with_suffix(".png") for p in paths.values()])
            out = []
            for n, fig in figs.items():
                out += plots.save_figure(fig, paths[n], formats=("png",), dpi=100)
            return out
        return self._export("figures", action)
