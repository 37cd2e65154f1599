"""ISO 6336-1 method B K_v in the command line (tgear info, tgear static) and on the
R-vs-speed figures (tgear.viz.plots, the dashboard's R tab, the paper's Figs. 4 and 5).

The expected numbers are hand evaluations of ISO 6336-1 for the paper pair
(tests/test_iso_dynamic_factor.py): m_red = 35.13 g/mm, c_γα = 22.87 N/(mm·µm) with
C_B = 1 (n_E1 = 9371 rpm) and 22.30 with C_B = 0.975 (n_E1 = 9254 rpm);
K_v = 1 + 0.23 N in the subcritical range, 1 + 0.90 in the main resonance range.
"""

import subprocess
import sys

import numpy as np
import pytest

from tgear.studies import paper
from tgear.viz import plots
from tgear.config import load_config
from tgear.analysis.iso_dynamic_factor import iso_dynamic_factor_for_config
from tgear.io.results import load_results, save_results

from synthetic import synthetic_run, synthetic_sweep

CB1 = ("--set", "mesh.iso_CB=1.0")


def tgear(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "tgear.app.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


# --------------------------------------------------------------------------- command line
def test_info_prints_the_iso_dynamic_factor():
    r = tgear("info", "paper_spur", *CB1)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "35.13 g/mm / 22.87 N/(mm·µm) (C_B = 1.000) / 9371 rpm" in out
    # at operating.speed_rpm = 5013.38: N = 5013.38/9371.4 = 0.535, K_v = 1 + 0.23 N
    assert "ISO 6336-1 K_v at 5013.4 rpm" in out
    assert "N = 0.535, K_v = 1.123 (subcritical range" in out
    r = tgear("info", "paper_spur", "--set", "mesh.iso_CB=0.975", "--speed-rpm", "8000")
    assert r.returncode == 0, r.stderr
    assert "22.30 N/(mm·µm) (C_B = 0.975) / 9254 rpm" in r.stdout
    assert "N = 0.865, K_v = 1.900 (main resonance range" in r.stdout


def test_static_prints_the_iso_dynamic_factor_at_its_speed():
    r = tgear("static", "paper_spur", "--speed-rpm", "3250", *CB1)
    assert r.returncode == 0, r.stderr
    # N = 3250/9371.4 = 0.3468, K_v = 1 + 0.23 × 0.3468 = 1.0798
    assert "ISO 6336-1 K_v at 3250.0 rpm: N = 0.347, K_v = 1.080 (subcritical range" in r.stdout
    assert "9371 rpm" in r.stdout


def test_info_rejects_a_bad_speed():
    r = tgear("info", "paper_spur", "--speed-rpm", "-5")
    assert r.returncode == 2
    assert "speed_rpm=-5.0" in r.stderr and "> 0" in r.stderr


# --------------------------------------------------------------------------- figures
@pytest.fixture(scope="module")
def config():
    return load_config("paper_spur").with_overrides({"mesh.iso_CB": 1.0})


def _iso_lines(fig):
    return [line for line in fig.axes[0].get_lines() if line.get_gid() == "iso-kv"]


def _legend(fig):
    return [t.get_text() for t in fig.legends[0].get_texts()]


def test_sweep_figure_draws_Kv_from_the_dataset(config, tmp_path):
    speeds = np.linspace(1000.0, 16000.0, 7)
    ds = synthetic_sweep(speeds)
    ds.attrs["config_toml"] = config.to_toml()
    path = save_results(ds, tmp_path / "sweep.nc")
    fig = plots.plot_dynamic_coefficient(load_results(path))   # a saved file, as `tgear plot`
    (line,) = _iso_lines(fig)
    assert line.get_label() == "ISO 6336-1 K_v (method B)" in _legend(fig)
    assert line.get_linestyle() == "--"
    x, y = line.get_xdata(), line.get_ydata()
    assert x[0] == 1000.0 and x[-1] == 16000.0
    np.testing.assert_allclose(y, iso_dynamic_factor_for_config(config, x).dynamic_factor)
    # the main-resonance plateau 1 + C_v4 = 1.90 and the subcritical line 1 + 0.23 N
    assert y.max() == pytest.approx(1.90)
    assert y[0] == pytest.approx(1 + 0.23 * 1000.0 / 9371.41, rel=1e-5)
    # ISO's jump at N_S = 0.85 is kept sharp: two points at N_S n_E1
    ns = 0.85 * 9371.41
    assert np.sum(np.abs(x - ns) < 1e-3) == 2
    fig = plots.plot_dynamic_coefficient(ds, iso_kv=None)
    assert _iso_lines(fig) == []


def test_sweep_figure_without_the_needed_attributes_still_works():
    ds = synthetic_sweep(np.linspace(1000.0, 8000.0, 5))
    for attrs in ({}, {"config_toml": "not a config"}):
        old = ds.copy()
        old.attrs = {k: v for k, v in ds.attrs.items() if k != "config_toml"} | attrs
        fig = plots.plot_dynamic_coefficient(old)
        assert _iso_lines(fig) == [] and fig.axes[0].get_lines()


def test_sweep_figure_one_Kv_per_parameter_value(config):
    ds = synthetic_sweep(np.linspace(1000.0, 16000.0, 5), helix_angles_deg=[0.0, 10.0])
    ds.attrs["config_toml"] = config.to_toml()
    fig = plots.plot_dynamic_coefficient(ds)
    lines = _iso_lines(fig)
    assert [line.get_label() for line in lines] == ["ISO 6336-1 K_v, β = 0°",
                                                    "ISO 6336-1 K_v, β = 10°"]
    helical = config.with_overrides({"gear.base_helix_angle_deg": 10.0})
    x = lines[1].get_xdata()
    np.testing.assert_allclose(lines[1].get_ydata(),
                               iso_dynamic_factor_for_config(helical, x).dynamic_factor)
    # the same K_v for both bearing models: drawn once
    ds = synthetic_sweep(np.linspace(1000.0, 8000.0, 4), bearing_models=["linear", "nonlinear"])
    ds.attrs["config_toml"] = config.to_toml()
    assert len(_iso_lines(plots.plot_dynamic_coefficient(ds))) == 1


def test_sweep_figure_takes_given_Kv(config):
    ds = synthetic_sweep(np.linspace(1000.0, 8000.0, 4))
    given = iso_dynamic_factor_for_config(config, [1000.0, 5000.0, 8000.0])
    (line,) = _iso_lines(plots.plot_dynamic_coefficient(ds, iso_kv=given))
    np.testing.assert_allclose(line.get_ydata(), given.dynamic_factor)
    (line,) = _iso_lines(plots.plot_dynamic_coefficient(ds, iso_kv=config))
    assert line.get_xdata()[0] == 1000.0
    with pytest.raises(ValueError, match="iso_kv"):
        plots.plot_dynamic_coefficient(ds, iso_kv=[config, config])
    with pytest.raises(ValueError, match="iso_kv"):
        plots.plot_dynamic_coefficient(ds, iso_kv="sometimes")


def test_paper_figs_4_and_5_have_Kv():
    ds = synthetic_sweep(np.linspace(1000.0, 8000.0, 4), helix_angles_deg=[0.0, 10.0])
    fig4 = paper._fig4(ds, [])
    (line,) = _iso_lines(fig4)
    x = line.get_xdata()
    np.testing.assert_allclose(line.get_ydata(),
                               iso_dynamic_factor_for_config(paper._config(0.0), x).dynamic_factor)
    fig5 = paper._fig5(ds, [])
    assert len(_iso_lines(fig5)) == 2


def test_dashboard_R_tab_has_Kv(monkeypatch):
    import tgear.app.dashboard as dashboard_module
    from tgear.app.dashboard import QUICK_OVERRIDES, Dashboard

    def fake_sweep(model, speeds, bearing_model="nonlinear", *, progress=None, cancel=None,
                   **options):
        for i, s in enumerate(speeds):
            if progress is not None:
                progress(i + 1, len(speeds), float(s))
        return synthetic_sweep([float(s) for s in speeds], bearing_model=bearing_model)

    monkeypatch.setattr(dashboard_module, "run_sweep", fake_sweep)
    monkeypatch.setattr(dashboard_module, "run_simulate",
                        lambda model, speed, bearing_model="nonlinear", **kw:
                        synthetic_run(speed, n_rev=1, steps_per_mesh=16))
    dash = Dashboard(load_config("paper_spur", overrides=QUICK_OVERRIDES))
    dash.controls["analysis"].value = False
    dash.buttons["run"].click()
    assert dash.wait(180), "the worker did not finish"
    lines = _iso_lines(dash._figures["R"])
    assert len(lines) == 1
    run = dash.runs[0]
    x = lines[0].get_xdata()
    np.testing.assert_allclose(lines[0].get_ydata(),
                               iso_dynamic_factor_for_config(run.config, x).dynamic_factor)
