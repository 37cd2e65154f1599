"""Headless tests of the ipywidgets dashboard (tgear/app/dashboard.py).

Widgets work without a kernel (their comms are dummies), so a test sets widget
values, clicks buttons through their handlers and waits for the worker thread.
Two tests run the real solver on tiny sweeps (2-3 speeds, 16 steps per mesh
period, 1 transient + 1 recorded revolution); the others replace
the sweep by ``tests/synthetic.py`` Datasets of the same schema.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import tgear
import tgear.app.dashboard as dashboard_module
from tgear.app.dashboard import QUICK_OVERRIDES, Dashboard, quick_mode
from tgear.dynamics.setup import SimulationError
from tgear.io.results import load_results

from synthetic import synthetic_run, synthetic_sweep

PNG = b"\x89PNG\r\n\x1a\n"
WAIT_S = 180


@pytest.fixture(scope="module")
def quick_config():
    return tgear.load_config("paper_spur", overrides=QUICK_OVERRIDES)


def _wait(dash):
    assert dash.wait(WAIT_S), "the worker did not finish"


def _is_png(image) -> bool:
    return bytes(image.value[:8]) == PNG and image.layout.display != "none"


def _fake_sweep(delay_s=0.05, failed=()):
    """A stand-in for tgear.runs.sweep.sweep: synthetic results, progress, cancel."""
    calls = []

    def fake(model, speeds, bearing_model="nonlinear", *, progress=None, cancel=None, **options):
        calls.append(dict(speeds=list(speeds), bearing_model=bearing_model, **options))
        done = []
        for i, s in enumerate(speeds):
            t_end = time.monotonic() + delay_s
            while time.monotonic() < t_end:
                if cancel is not None and cancel.is_set():
                    break
                time.sleep(0.005)
            if cancel is not None and cancel.is_set():
                break
            done.append(float(s))
            if progress is not None:
                progress(i + 1, len(speeds), float(s))
        if not done:
            import xarray as xr
            return xr.Dataset(coords={"speed_rpm": np.array([], float)})
        return synthetic_sweep(done, bearing_model=bearing_model,
                               failed_speeds=[s for s in failed if s in done])

    fake.calls = calls
    return fake


@pytest.fixture()
def fake_dash(quick_config, monkeypatch, tmp_path):
    fake = _fake_sweep()
    monkeypatch.setattr(dashboard_module, "run_sweep", fake)
    monkeypatch.setattr(dashboard_module, "run_simulate",
                        lambda model, speed, bearing_model="nonlinear", **kw:
                        synthetic_run(speed, n_rev=1, steps_per_mesh=16, bearing_model=bearing_model))
    dash = Dashboard(quick_config, export_folder=str(tmp_path / "out"))
    dash.controls["analysis"].value = False
    dash.fake = fake
    return dash


# --------------------------------------------------------------------------- real solver

def test_real_tiny_sweep_plots_every_tab(quick_config):
    """Run → a real 2-speed sweep (linear bearings) with the static solution and
    modes; every tab holds a PNG; a picked speed is simulated on demand."""
    from tgear.kernels.runtime import is_initialised

    dash = Dashboard(quick_config)
    assert is_initialised()              # Taichi initialised on this (the main) thread
    dash.controls["bearing_model"].value = "linear"
    dash.controls["torque"].value = 200.0
    dash.buttons["run"].click()
    assert dash.running and not dash.buttons["cancel"].disabled
    _wait(dash)
    assert dash.status.startswith("done"), dash.status
    assert "2 speed(s)" in dash.status and "C_m=200" in dash.status
    (run,) = dash.runs
    assert list(run.sweep["speed_rpm"].values) == [3000.0, 5000.0]
    assert np.all(np.isfinite(run.sweep["dynamic_coefficient"].values))
    assert run.sweep.attrs["bearing_model"] == "linear"
    assert "input_torque_Nm = 200" in run.sweep.attrs["config_toml"]
    assert run.static is not None and run.modal is not None
    for name in ("R", "rms", "waterfall", "static", "modes"):
        assert _is_png(dash.images[name]), name
    assert "ε" in dash.static_table.value and "critical speed" in dash.modes_table.value
    assert not _is_png(dash.images["trace"])          # not simulated yet
    assert "Simulate this speed" in dash.notes["trace"].value
    dash.trace_speed.value = 3000.0
    dash.buttons["simulate"].click()
    _wait(dash)
    assert dash.status.startswith("done") and "3000 rpm" in dash.status, dash.status
    assert 3000.0 in run.traces and _is_png(dash.images["trace"])
    assert run.traces[3000.0].attrs["steps_per_mesh"] == 16
    assert dash.buttons["cancel"].disabled and not dash.buttons["run"].disabled


def test_real_cancel_keeps_finished_speeds(quick_config):
    """Cancel during the second speed of a real sweep: the first is kept and plotted."""
    dash = Dashboard(quick_config.with_overrides({"sweep.n_speeds": 3, "sweep.speed_max_rpm": 6000}))
    dash.controls["analysis"].value = False
    dash.controls["bearing_model"].value = "linear"
    seen = threading.Event()
    dash.progress.observe(lambda ch: seen.set() if ch["new"] >= 1 else None, names="value")
    dash.buttons["run"].click()
    assert seen.wait(WAIT_S), "no speed finished"
    assert "ETA" in dash.progress_label.value and "1/3" in dash.progress_label.value
    dash.buttons["cancel"].click()
    _wait(dash)
    assert dash.status.startswith("cancelled"), dash.status
    (run,) = dash.runs
    assert run.cancelled and list(run.sweep["speed_rpm"].values) == [3000.0]
    assert _is_png(dash.images["R"]) and _is_png(dash.images["rms"])
    assert "at least 2 speeds" in dash.notes["waterfall"].value


# --------------------------------------------------------------------------- parameters

def test_invalid_values_show_their_message(fake_dash):
    dash = fake_dash
    dash.controls["torque"].value = -3.0
    assert "input_torque_Nm = -3.0: out of range" in dash.errors["torque"].value
    assert not dash.run()
    assert dash.status.startswith("invalid") and not dash.runs and not dash.running
    assert "Traceback" not in dash.error_area.value
    dash.controls["torque"].value = 255.0
    assert dash.errors["torque"].value == ""
    # a consistency error between keys lands on the key it names
    dash.controls["speed_min"].value = 6000.0
    assert "speed_max_rpm = 5000" in dash.errors["speed_max"].value
    assert dash.errors["speed_min"].value == ""
    dash.controls["speed_min"].value = 3000.0
    assert dash.errors["speed_max"].value == ""
    # one widget for the clearance of both gear-shaft bearings
    dash.controls["clearance_gear"].value = 0.0
    assert "clearance_um = 0.0: out of range" in dash.errors["clearance_gear"].value
    assert dash.errors["clearance_pinion"].value == ""
    dash.controls["clearance_gear"].value = 60.0
    dash.controls["steps_per_mesh"].value = 4
    assert "steps_per_mesh = 4" in dash.errors["steps_per_mesh"].value
    dash.controls["steps_per_mesh"].value = 16
    assert all(e.value == "" for e in dash.errors.values())
    assert dash.overrides() == {"bearing.2.clearance_um": 60.0, "bearing.3.clearance_um": 60.0}


def test_overrides_reach_the_sweep(fake_dash):
    dash = fake_dash
    dash.controls["helix"].value = 10.0
    dash.controls["viscosity"].value = 0.02
    dash.controls["imbalance"].value = False
    dash.controls["n_speeds"].value = 3
    assert dash.run()
    _wait(dash)
    (call,) = dash.fake.calls
    assert call["speeds"] == [3000.0, 4000.0, 5000.0] and call["imbalance"] is False
    run = dash.runs[0]
    assert run.config.gear.base_helix_angle == 10.0
    assert all(b.viscosity == 0.02 for b in run.config.bearings)
    assert "β_b=10" in run.label and "no imbalance" in run.label
    assert run.config.solver.engine == "python"
    dash.controls["engine"].value = "compiled"      # reaches the config the runs use
    assert dash.run()
    _wait(dash)
    assert dash.runs[-1].config.solver.engine == "compiled"


# --------------------------------------------------------------------------- runs

def test_runs_are_kept_compared_and_cleared(fake_dash):
    dash = fake_dash
    dash.buttons["run"].click()
    _wait(dash)
    dash.controls["bearing_model"].value = "linear"
    dash.controls["helix"].value = 5.0
    dash.buttons["run"].click()
    _wait(dash)
    assert [r.number for r in dash.runs] == [1, 2]
    labels = [t.get_text() for t in dash._figures["R"].legends[0].get_texts()]
    assert any(t.startswith("#1 nonlinear") for t in labels)
    assert any(t.startswith("#2 linear") and "β_b=5" in t for t in labels)
    assert dash.run_picker.value == 2 and dash.current_run.number == 2
    dash.run_picker.value = 1
    assert dash.current_run.bearing_model == "nonlinear"
    assert _is_png(dash.images["waterfall"])
    dash.buttons["clear"].click()
    assert dash.runs == [] and dash.run_picker.options == ()
    assert not _is_png(dash.images["R"]) and "press Run" in dash.notes["R"].value


def test_cancel_mid_sweep_keeps_finished_speeds(fake_dash, monkeypatch):
    dash = fake_dash
    monkeypatch.setattr(dashboard_module, "run_sweep", _fake_sweep(delay_s=0.5))
    dash.controls["n_speeds"].value = 6
    two = threading.Event()
    dash.progress.observe(lambda ch: two.set() if ch["new"] >= 2 else None, names="value")
    dash.buttons["run"].click()
    assert two.wait(30)
    dash.buttons["cancel"].click()
    _wait(dash)
    assert dash.status.startswith("cancelled") and "of 6 speeds kept" in dash.status
    kept = dash.runs[0].sweep["speed_rpm"].values
    assert 2 <= len(kept) < 6 and kept[0] == 3000.0
    assert _is_png(dash.images["R"]) and dash.progress.bar_style == "warning"


def test_single_speed_mode_keeps_the_time_response(fake_dash):
    dash = fake_dash
    dash.controls["mode"].value = "single speed"
    dash.controls["speed"].value = 4500.0
    dash.buttons["run"].click()
    _wait(dash)
    assert dash.status.startswith("done"), dash.status
    run = dash.runs[0]
    assert list(run.sweep["speed_rpm"].values) == [4500.0] and 4500.0 in run.traces
    assert _is_png(dash.images["trace"]) and _is_png(dash.images["R"])
    for kind in ("mesh force", "orbits"):
        dash.trace_kind.value = kind
        assert _is_png(dash.images["trace"]), kind
    dash.trace_bearing.value = "B3"
    assert _is_png(dash.images["trace"])


def test_worker_errors_appear_with_their_message(fake_dash, monkeypatch):
    dash = fake_dash

    def broken(*args, **kwargs):
        raise SimulationError("Newton-Raphson did not converge at t = 1.25 ms (residual 3e+02 N)")

    monkeypatch.setattr(dashboard_module, "run_sweep", broken)
    dash.buttons["run"].click()
    _wait(dash)
    assert dash.status.startswith("error") and "did not converge at t = 1.25 ms" in dash.status
    assert "SimulationError" in dash.error_area.value and "Traceback" not in dash.error_area.value
    assert dash.runs == [] and not dash.buttons["run"].disabled

    def all_failed(model, speeds, *args, **kwargs):   # what tgear.sweep returns then
        import xarray as xr
        return xr.Dataset({"status": ("speed_rpm", ["failed"] * len(speeds)),
                           "message": ("speed_rpm", ["journal B3 at its clearance"] * len(speeds))},
                          coords={"speed_rpm": np.asarray(speeds, float)})

    monkeypatch.setattr(dashboard_module, "run_sweep", all_failed)
    dash.buttons["run"].click()
    _wait(dash)
    assert dash.status.startswith("error") and "every speed failed" in dash.status
    assert "5000 rpm: journal B3 at its clearance" in dash.error_area.value and dash.runs == []
    # a failed speed inside a sweep: the sweep is kept, the message is listed
    monkeypatch.setattr(dashboard_module, "run_sweep", _fake_sweep(failed=(4000.0,)))
    dash.controls["n_speeds"].value = 3
    dash.buttons["run"].click()
    _wait(dash)
    assert dash.status.startswith("done") and "1 failed" in dash.status
    assert "4000 rpm: Newton-Raphson did not converge" in dash.error_area.value
    assert _is_png(dash.images["R"])


# --------------------------------------------------------------------------- export

def test_export_results_and_figures(fake_dash, tmp_path):
    dash = fake_dash
    dash.buttons["save_results"].click()
    assert dash.status.startswith("error") and "press Run" in dash.status
    dash.controls["mode"].value = "single speed"
    dash.buttons["run"].click()
    _wait(dash)
    dash.controls["mode"].value = "sweep"
    dash.buttons["run"].click()
    _wait(dash)
    dash.buttons["save_results"].click()
    folder = tmp_path / "out"
    assert dash.status.startswith("done"), dash.status
    sweep = load_results(folder / "run2_sweep.nc")
    assert list(sweep["speed_rpm"].values) == [3000.0, 5000.0]
    lines = (folder / "run2_summary.csv").read_text().splitlines()
    assert lines[0].startswith("speed_rpm,") and len(lines) == 3
    dash.buttons["save_figures"].click()
    pngs = sorted(p.name for p in folder.glob("*.png"))
    assert "run2_dynamic_coefficient.png" in pngs and "run2_waterfall.png" in pngs
    assert all((folder / p).read_bytes()[:8] == PNG for p in pngs)
    dash.buttons["save_results"].click()                 # exists: refused, says why
    assert dash.status.startswith("error") and "overwrite" in dash.status
    dash.export_overwrite.value = True
    dash.run_picker.value = 1
    assert dash.save_results()[-1].name == "run1_5013rpm.nc"
    assert load_results(folder / "run1_5013rpm.nc")["mesh_force"].sizes["time"] > 0


def test_display_and_quick_mode(fake_dash, monkeypatch):
    import ipywidgets

    assert isinstance(fake_dash.widget, ipywidgets.Widget)
    assert callable(fake_dash._ipython_display_)
    monkeypatch.setenv("TGEAR_NOTEBOOK_QUICK", "1")
    assert quick_mode()
    monkeypatch.setenv("TGEAR_NOTEBOOK_QUICK", "0")
    assert not quick_mode()
    assert Dashboard("paper_spur").controls["n_speeds"].value == 29
