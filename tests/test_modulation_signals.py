"""Modulation indices m_i = (A(i f_m − f_r) + A(i f_m + f_r)) / A(i f_m) of every
analysed signal: the bearing reaction projected on its static load, its modulus,
its x and y components, the mesh force and the transmission error.

Synthetic signals with known amplitude modulation give the known m to 1e-9; a
short real run has every variable, annotated, equal to the helper applied to its
own time series, kept by a save/load round trip and by a sweep's stacking; the
time/spectrum figure names the signal it shows."""

from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from synthetic import synthetic_run
from tgear.viz import plots
from tgear.io.results import LINE_VARIABLES, METADATA, load_results, save_results
from tgear.analysis.signals import (amplitude_spectrum, harmonic_lines, modulation_index,
                           modulation_lines)
from tgear.runs.sweep import SUMMARY_VARS, analysed_signals, simulate, stack_runs, summary_variables

Z1, FR = 26, 80.0              # pinion teeth, rotation frequency (Hz)
FM = Z1 * FR
WR = 2 * np.pi * FR
NEW_NAMES = [name for key, names in LINE_VARIABLES.items() for name in names
             if key != "projection" and name != "mesh_force_spectrum"]


def record(n_rev=3, per_mesh=16):
    n = n_rev * Z1 * per_mesh
    dt = 1.0 / (FM * per_mesh)
    return np.arange(n) * dt, dt


def am(t, mean, amplitudes, indices, phase=0.0):
    """mean + Σ_i a_i (1 + m_i cos(Ω_r t + φ)) cos(i ω_m t): m_i is the known index."""
    out = np.full_like(t, mean)
    for i, (a, m) in enumerate(zip(amplitudes, indices), start=1):
        out += a * (1 + m * np.cos(WR * t + phase)) * np.cos(2 * np.pi * i * FM * t + 0.2 * i)
    return out


# --------------------------------------------------------------------------- helper

def test_helper_returns_the_known_index_of_every_channel():
    t, dt = record()
    m = np.array([[[0.2, 0.15, 0.05], [0.1, 0.3, 0.02]],
                  [[0.0, 0.25, 0.4], [0.35, 0.01, 0.12]]])        # (bearing, axis, harmonic)
    a = np.array([[[5.0, 2.0, 1.0], [3.0, 1.0, 0.5]], [[4.0, 6.0, 0.7], [1.0, 2.0, 3.0]]])
    x = np.stack([np.stack([am(t, 100.0 * (b + 1), a[b, k], m[b, k], phase=0.4 * k)
                            for k in range(2)], axis=-1) for b in range(2)], axis=1)
    x += 0.7 * np.cos(WR * t)[:, None, None]           # an imbalance line leaves m_i alone
    mod = modulation_lines(x, dt, FR, Z1, n_harmonics=3, n_sidebands=2)
    assert mod.spectrum.shape == (2, 2, len(mod.frequencies))
    assert mod.index.shape == mod.harmonics.shape == (2, 2, 3)
    assert mod.sidebands.shape == (2, 2, 3, 5)
    np.testing.assert_allclose(mod.index, m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mod.harmonics, a, rtol=1e-9)
    np.testing.assert_allclose(mod.sidebands[..., 1], a * m / 2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mod.spectrum[..., 0], [[100, 100], [200, 200]], rtol=1e-12)


def test_helper_of_a_scalar_signal_and_the_nan_rule():
    t, dt = record()
    x = am(t, 5.0, [2.0, 0.0, 1.0], [0.3, 0.5, 0.6])  # no second harmonic
    mod = modulation_lines(x, dt, FR, Z1, n_harmonics=3, n_sidebands=1)
    assert mod.index.shape == (3,) and mod.sidebands.shape == (3, 3)
    assert mod.index[0] == pytest.approx(0.3, abs=1e-9)
    assert np.isnan(mod.index[1])                      # A(2 f_m) < 1e-6 of the largest
    assert mod.index[2] == pytest.approx(0.6, abs=1e-9)


@pytest.mark.parametrize("kw, field", [({"dt": 0.0}, "dt = 0.0"),
                                       ({"rotation_frequency": np.nan}, "rotation_frequency = nan"),
                                       ({"z1": 2.5}, "z1 = 2.5"),
                                       ({"n_harmonics": 0}, "n_harmonics = 0"),
                                       ({"n_sidebands": 0}, "n_sidebands = 0")])
def test_helper_errors_name_the_field_and_value(kw, field):
    t, dt = record()
    args = dict(dt=dt, rotation_frequency=FR, z1=Z1, n_harmonics=3, n_sidebands=2) | kw
    with pytest.raises(ValueError, match=field):
        modulation_lines(np.cos(2 * np.pi * FM * t), **args)
    with pytest.raises(ValueError, match="signal"):
        modulation_lines(np.ones(1), dt, FR, Z1)


def test_analysed_signals_carry_the_known_modulation():
    """Bearing 0 pushes along a fixed direction (modulus, x, y, projection all give
    m); bearing 1 has x and y modulated differently (the projection on u gives the
    weighted index Σ u_k a_k m_k / Σ u_k a_k); mesh force and transmission error."""
    t, dt = record()
    r = am(t, 900.0, [40.0, 20.0], [0.2, 0.1])         # > 0: |F| = r
    c, s = np.cos(0.7), np.sin(0.7)
    fx, fy = am(t, -300.0, [30.0, 10.0], [0.25, 0.05]), am(t, 500.0, [10.0, 5.0], [0.05, 0.4])
    reaction = np.stack([np.column_stack([c * r, s * r]), np.column_stack([fx, fy])], axis=1)
    static = np.array([[2 * c, 2 * s], [-0.6, 0.8]])   # directions only matter
    traj = SimpleNamespace(bearing_force=-reaction,
                           mesh_force=am(t, 5000.0, [300.0, 100.0], [0.12, 0.07]),
                           transmission_error=am(t, 2e-5, [1e-6, 4e-7], [0.08, 0.33]))
    u = np.array([-0.6, 0.8])
    weighted = [abs((u[0] * 30 * 0.25 + u[1] * 10 * 0.05) / (u[0] * 30 + u[1] * 10)),
                abs((u[0] * 10 * 0.05 + u[1] * 5 * 0.4) / (u[0] * 10 + u[1] * 5))]
    expected = {"projection": [[0.2, 0.1], weighted],
                "modulus": [[0.2, 0.1], None],          # |F| of bearing 1 is not a pure AM
                "xy": [[[0.2, 0.1], [0.2, 0.1]], [[0.25, 0.05], [0.05, 0.4]]],
                "mesh_force": [0.12, 0.07],
                "transmission_error": [0.08, 0.33]}
    signals = analysed_signals(traj, static)
    assert set(signals) == set(LINE_VARIABLES)
    for key, (signal, dims) in signals.items():
        index = modulation_lines(signal, dt, FR, Z1, n_harmonics=2, n_sidebands=1).index
        assert index.shape == tuple({"bearing": 2, "axis": 2}[d] for d in dims) + (2,), key
        want = expected[key]
        if key == "modulus":
            np.testing.assert_allclose(index[0], want[0], rtol=0, atol=1e-9)
            continue
        np.testing.assert_allclose(index, want, rtol=0, atol=1e-9, err_msg=key)


# --------------------------------------------------------------------------- a real run

@pytest.fixture(scope="module")
def run(paper_spur_model):
    """One recorded revolution after one of transient, 16 steps per mesh."""
    return simulate(paper_spur_model, 3000.0, "nonlinear", steps_per_mesh=16,
                    max_transient_revolutions=1, record_revolutions=1, engine="python")


def _direct(ds, signal):
    t = ds["time"].values
    return modulation_lines(signal, t[1] - t[0], ds.attrs["rotation_frequency_hz"],
                            ds.attrs["teeth_pinion"], ds.sizes["harmonic"],
                            (ds.sizes["sideband"] - 1) // 2)


def test_every_new_variable_is_there_with_units_and_long_name(run):
    for name in NEW_NAMES + list(LINE_VARIABLES["projection"]):
        assert name in run, name
        attrs = run[name].attrs
        assert attrs["units"] == METADATA[name][0] and attrs["long_name"] == METADATA[name][1]
        assert "harmonic" in run[name].dims or "order" in run[name].dims, name
    for name in ("bearing_spectrum", "harmonic_amplitude", "sideband_amplitude",
                 "modulation_index"):
        assert "projection on the static load" in run[name].attrs["long_name"], name
    for key in LINE_VARIABLES:
        assert "NaN" in run[LINE_VARIABLES[key][3]].attrs["long_name"], key
    assert run["transmission_error_spectrum"].attrs["units"] == "m"
    assert run["modulation_index_xy"].dims == ("bearing", "axis", "harmonic")
    assert run["mesh_force_modulation_index"].dims == ("harmonic",)


def test_indices_equal_the_helper_on_the_recorded_time_series(run):
    F = run["bearing_reaction"].transpose("time", "bearing", "axis").values
    mod = _direct(run, np.linalg.norm(F, axis=2))
    np.testing.assert_allclose(run["modulation_index_modulus"].values, mod.index, rtol=1e-12)
    np.testing.assert_allclose(run["bearing_spectrum_modulus"].values, mod.spectrum, rtol=1e-12)
    xy = _direct(run, F)
    np.testing.assert_allclose(run["modulation_index_xy"].values, xy.index, rtol=1e-12)
    np.testing.assert_allclose(run["sideband_amplitude_xy"].values, xy.sidebands, rtol=1e-12)
    for name in ("mesh_force", "transmission_error"):
        mod = _direct(run, run[name].values)
        np.testing.assert_allclose(run[f"{name}_modulation_index"].values, mod.index, rtol=1e-12)
        np.testing.assert_allclose(run[f"{name}_harmonic_amplitude"].values, mod.harmonics,
                                   rtol=1e-12)
    np.testing.assert_allclose(run["transmission_error_spectrum"].values,
                               _direct(run, run["transmission_error"].values).spectrum, rtol=1e-12)


def test_projection_index_is_the_one_of_before(run):
    """The projection on u = F_0 / |F_0| through harmonic_lines and modulation_index."""
    F = run["bearing_reaction"].transpose("time", "bearing", "axis").values
    F0 = run["bearing_reaction_static"].values
    along = np.einsum("tbk,bk->tb", F, F0 / np.linalg.norm(F0, axis=1, keepdims=True))
    t = run["time"].values
    freq, amp = amplitude_spectrum(along, t[1] - t[0])
    for b in range(along.shape[1]):
        lines = harmonic_lines(freq, amp[:, b], run.attrs["rotation_frequency_hz"], Z1, 5, 2)
        np.testing.assert_allclose(run["modulation_index"].values[b], modulation_index(lines),
                                   rtol=1e-12)
        np.testing.assert_allclose(run["bearing_spectrum"].values[b], amp[:, b], rtol=1e-12)


def test_projection_modulus_and_components_differ(run):
    mi = {"projection": run["modulation_index"].values,
          "modulus": run["modulation_index_modulus"].values,
          "x": run["modulation_index_xy"].sel(axis="x").values,
          "y": run["modulation_index_xy"].sel(axis="y").values}
    for v in mi.values():
        assert np.isfinite(v[:, :2]).all() and (v[:, :2] > 0).all()
    keys = list(mi)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            assert not np.allclose(mi[a], mi[b], rtol=1e-3), (a, b)
    # where they must agree: the mean values (order 0) are |u·F̄|, |F̄_x|, |F̄_y|
    mean = run["bearing_reaction"].mean("time").transpose("bearing", "axis").values
    u = run["bearing_reaction_static"].values
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    np.testing.assert_allclose(run["bearing_spectrum_xy"].values[..., 0], np.abs(mean), rtol=1e-9)
    np.testing.assert_allclose(run["bearing_spectrum"].values[:, 0],
                               np.abs((mean * u).sum(axis=1)), rtol=1e-9)
    assert (run["bearing_spectrum_modulus"].values[:, 0] >= np.linalg.norm(mean, axis=1)).all()


def test_save_and_load_keep_them(run, tmp_path):
    loaded = load_results(save_results(run, tmp_path / "run.nc"))
    for name in NEW_NAMES + list(LINE_VARIABLES["projection"]):
        xr.testing.assert_identical(loaded[name], run[name])


def test_sweep_keeps_the_summaries(run, paper_spur_model, tmp_path):
    summary = summary_variables(run)
    assert set(NEW_NAMES) <= set(SUMMARY_VARS) and set(NEW_NAMES) <= set(summary.data_vars)
    ds = stack_runs(paper_spur_model, [3000.0, 3100.0], [summary, None], ["ok", "failed"],
                    ["", "diverged"], "nonlinear", {})
    assert ds["modulation_index_xy"].dims == ("speed_rpm", "bearing", "axis", "harmonic")
    np.testing.assert_array_equal(ds["modulation_index_modulus"].sel(speed_rpm=3000.0),
                                  run["modulation_index_modulus"])
    assert np.isnan(ds["transmission_error_modulation_index"].sel(speed_rpm=3100.0)).all()
    loaded = load_results(save_results(ds, tmp_path / "sweep.nc"))
    for name in NEW_NAMES:
        xr.testing.assert_identical(loaded[name], ds[name])


# --------------------------------------------------------------------------- the figure

def _box(fig, i):
    """The m_i box of the zoom on the i-th mesh harmonic."""
    ax = fig.axes[-3 + i]
    return next(t for t in (x.get_text() for x in ax.texts) if t.startswith(f"$m_{i}$"))


@pytest.mark.parametrize("signal, words, index", [
    ("projection", "projection on the static load", lambda r: r["modulation_index"]),
    ("modulus", "modulus |F|", lambda r: r["modulation_index_modulus"]),
    ("x", "x component", lambda r: r["modulation_index_xy"].sel(axis="x")),
    ("y", "y component", lambda r: r["modulation_index_xy"].sel(axis="y"))])
def test_figure_names_and_shows_the_chosen_signal(run, signal, words, index):
    fig = plots.plot_time_and_spectrum(run, bearing="B1", signal=signal)
    assert f"B1 reaction, {words}" in fig.get_suptitle()
    spec = fig.axes[-4]
    assert f"B1 reaction, {words}" in spec.get_title()
    m1 = float(index(run).sel(bearing="B1", harmonic=1))
    assert _box(fig, 1) == f"$m_1$ = {m1:.3f}"
    if signal in ("x", "y"):
        assert fig.axes[0].get_ylabel() == f"B1 {signal} component (N)"


def test_figure_of_a_dataset_without_the_new_variables():
    """Older files (and the synthetic run) hold the projection only: the modulus and
    components are computed from the recorded bearing_reaction."""
    run = synthetic_run(steps_per_mesh=8)
    assert "modulation_index_modulus" not in run
    fig = plots.plot_time_and_spectrum(run, bearing="B2", signal="modulus", component="xy")
    assert len(fig.axes) == 6 and "modulus |F|" in fig.get_suptitle()
    F = run["bearing_reaction"].sel(bearing="B2").transpose("time", "axis").values
    t = run["time"].values
    mod = modulation_lines(np.hypot(F[:, 0], F[:, 1]), t[1] - t[0],
                           run.attrs["rotation_frequency_hz"], Z1)
    assert _box(fig, 2) == f"$m_2$ = {mod.index[1]:.3f}"
    with pytest.raises(ValueError, match="signal = 'z'"):
        plots.plot_time_and_spectrum(run, signal="z")
    with pytest.raises(ValueError, match="component = 'q'"):
        plots.plot_time_and_spectrum(run, component="q")
