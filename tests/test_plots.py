"""Every figure on synthetic results: it builds and renders, has the expected panels,
axis labels with units, titles, labels of harmonics and order lines, and no
overlapping labels; figures are written as PNG and SVG."""

import io

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import QuadMesh
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from synthetic import Z1, critical_speeds_rpm, synthetic_run, synthetic_sweep
from tgear.viz import plots

SPEEDS = np.linspace(600.0, 10200.0, 25)
FAILED = SPEEDS[17]


@pytest.fixture(scope="module")
def run():
    return synthetic_run()


@pytest.fixture(scope="module")
def sweep():
    """Helix angles 0° and 10° as a grid, one failed speed."""
    return synthetic_sweep(SPEEDS, helix_angles_deg=[0.0, 10.0], failed_speeds=[FAILED])


@pytest.fixture(scope="module")
def models():
    return synthetic_sweep(SPEEDS, bearing_models=["linear", "nonlinear"])


def render(fig):
    """Draw the figure (errors in layout or text show up here)."""
    assert isinstance(fig, Figure)
    fig.savefig(io.BytesIO(), format="png", dpi=60)


def texts(ax):
    return [t.get_text() for t in ax.texts]


def all_labels(fig):
    out = []
    for ax in fig.axes:
        out += [ax.get_xlabel(), ax.get_ylabel(), ax.get_title()]
        out += [c.get_xlabel() if hasattr(c, "get_xlabel") else "" for c in ax.child_axes]
        out += [c.get_ylabel() if hasattr(c, "get_ylabel") else "" for c in ax.child_axes]
    return " | ".join(out)


def assert_no_overlap(fig, ax):
    """The text labels of ``ax`` do not overlap one another."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_visible() and t.get_text()]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (ax.texts[i].get_text(), ax.texts[j].get_text())


def test_no_pyplot_figures_are_left_open(run, sweep):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    plots.plot_mesh_force(run)
    plots.plot_dynamic_coefficient(sweep)
    assert plt.get_fignums() == before
    assert matplotlib.get_backend().lower() == "agg"


def test_dynamic_coefficient_grid_sweep(sweep):
    fig = plots.plot_dynamic_coefficient(sweep)
    render(fig)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    assert "rpm" in ax.get_xlabel() and "(–)" in ax.get_ylabel()
    assert "rad/s" in ax.child_axes[0].get_xlabel()  # secondary speed axis
    assert ax.get_title()
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[:2] == ["β = 0°", "β = 10°"]
    assert "predicted tooth critical speed" in legend and "failed speed (no result)" in legend
    curves = [line for line in ax.get_lines() if line.get_label() in ("β = 0°", "β = 10°")]
    k = int(np.flatnonzero(SPEEDS == FAILED)[0])
    for line in curves:  # the failed speed is a gap
        assert np.isnan(line.get_ydata()[k]) and np.isfinite(line.get_ydata()[k + 1])
    crit = [c for c in critical_speeds_rpm(0.0) if SPEEDS[0] <= c <= SPEEDS[-1]]
    gids = sorted(float(line.get_gid().split("-", 1)[1]) for line in ax.get_lines()
                  if (line.get_gid() or "").startswith("critical-"))
    np.testing.assert_allclose(gids, crit, rtol=1e-5)
    assert sum("rpm" in t for t in texts(ax)) == len(crit)
    assert any(line.get_gid() == "failed" for line in ax.get_lines())
    assert_no_overlap(fig, ax)


def test_dynamic_coefficient_several_datasets_and_labels(sweep, models):
    spur = sweep.sel(helix_angle_deg=0.0)
    fig = plots.plot_dynamic_coefficient([spur, models], labels=["spur", "linear", "nonlinear"],
                                         critical_speeds_rpm=[5000.0])
    render(fig)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[:3] == ["spur", "linear", "nonlinear"]
    assert texts(fig.axes[0]) == [" 5000 rpm"]
    fig = plots.plot_dynamic_coefficient([spur, models], labels=["A", "B"], critical_speeds_rpm=[])
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[:3] == ["A", "B, linear bearings", "B, nonlinear bearings"]
    with pytest.raises(ValueError, match="labels"):
        plots.plot_dynamic_coefficient([spur, models], labels=["only one"])
    with pytest.raises(ValueError, match="sweep"):
        plots.plot_dynamic_coefficient(synthetic_run(steps_per_mesh=8))


@pytest.mark.parametrize("dynamic", [False, True])
def test_bearing_rms_panels(sweep, dynamic):
    fig = plots.plot_bearing_rms(sweep, dynamic=dynamic)
    render(fig)
    assert len(fig.axes) == 4
    assert [ax.get_title() for ax in fig.axes] == [f"bearing B{i}" for i in range(1, 5)]
    assert all("(N)" in ax.get_ylabel() for ax in fig.axes[::2])
    assert all("rpm" in ax.get_xlabel() for ax in fig.axes[2:])
    assert ("dynamic" in fig.axes[0].get_ylabel()) == dynamic
    assert ("fluctuating" in fig.get_suptitle()) == dynamic
    var = "bearing_reaction_rms_dynamic" if dynamic else "bearing_reaction_rms"
    line = next(l for l in fig.axes[1].get_lines() if l.get_label() == "β = 10°")
    np.testing.assert_array_equal(line.get_ydata(), sweep[var].sel(bearing="B2", helix_angle_deg=10.0).values)


def test_bearing_rms_selected_bearings(models):
    fig = plots.plot_bearing_rms(models, bearings=["B1", "B2"])
    render(fig)
    assert [ax.get_title() for ax in fig.axes] == ["bearing B1", "bearing B2"]
    with pytest.raises(ValueError, match="B9"):
        plots.plot_bearing_rms(models, bearings=["B9"])


def test_time_and_spectrum(run):
    fig = plots.plot_time_and_spectrum(run, bearing="B1", revolutions=2)
    render(fig)
    assert len(fig.axes) == 5
    t_ax, spec, z0, z1, z2 = fig.axes
    assert t_ax.get_xlabel() == "time (ms)" and "(N)" in t_ax.get_ylabel()
    assert "revolutions" in t_ax.child_axes[0].get_xlabel()
    (line,) = t_ax.get_lines()[:1]
    n_window = 2 * Z1 * run.attrs["steps_per_mesh"]
    assert len(line.get_xdata()) == n_window  # two pinion revolutions
    assert all(ax.get_xlabel() == "frequency (Hz)" for ax in (spec, z0, z1, z2))
    assert spec.get_ylabel() == "amplitude (N)"
    assert texts(spec) == ["$f_m$", "$2f_m$", "$3f_m$", "$4f_m$", "$5f_m$"]
    assert texts(z0) == ["$f_r$", "$2f_r$", "$3f_r$"]
    assert texts(z1)[:3] == ["$f_m-f_r$", "$f_m$", "$f_m+f_r$"]
    assert texts(z2)[:3] == ["$2f_m-f_r$", "$2f_m$", "$2f_m+f_r$"]
    m1 = float(run["modulation_index"].sel(bearing="B1", harmonic=1))
    assert f"$m_1$ = {m1:.3f}" in texts(z1)
    title = fig.get_suptitle()
    assert "5013 rpm" in title and "525 rad/s" in title and "$m_2$" in title
    fm = run.attrs["mesh_frequency_hz"]
    assert z1.get_xlim()[0] < fm < z1.get_xlim()[1]
    for ax in (spec, z0, z1, z2):
        assert_no_overlap(fig, ax)


def test_time_and_spectrum_components(run):
    fig = plots.plot_time_and_spectrum(run, bearing="B3", component="xy")
    render(fig)
    assert len(fig.axes) == 6
    assert fig.axes[0].get_ylabel() == "$F_x$ (N)" and fig.axes[1].get_ylabel() == "$F_y$ (N)"
    assert fig.axes[0].get_xlabel() == "" and fig.axes[1].get_xlabel() == "time (ms)"
    fig = plots.plot_time_and_spectrum(run, component="magnitude", log=True)
    render(fig)
    assert "magnitude" in fig.axes[0].get_ylabel() and fig.axes[1].get_yscale() == "log"
    assert 0 < fig.axes[1].get_ylim()[0] < 1e-2 * fig.axes[1].get_ylim()[1]
    with pytest.raises(ValueError, match="B7"):
        plots.plot_time_and_spectrum(run, bearing="B7")
    with pytest.raises(ValueError, match="component"):
        plots.plot_time_and_spectrum(run, component="z")


def _order_gids(ax):
    return {line.get_gid() for line in ax.get_lines() if (line.get_gid() or "").startswith("order-")}


def test_waterfall_map(sweep):
    spur = sweep.sel(helix_angle_deg=0.0)
    fig = plots.plot_waterfall(spur, bearing="B1", kind="map")
    render(fig)
    assert len(fig.axes) == 2  # map and colour bar
    ax, cbar = fig.axes
    assert ax.get_xlabel() == "frequency (Hz)" and "rpm" in ax.get_ylabel()
    assert cbar.get_ylabel() == "amplitude (N)"
    assert "B1" in ax.get_title()
    assert _order_gids(ax) == {f"order-{o}" for o in (1, 2, 3, Z1, 2 * Z1, 3 * Z1, 4 * Z1, 5 * Z1)}
    labels = texts(ax)
    assert {"$f_m$", "$2f_m$", "$5f_m$"} <= set(labels)
    assert any("$f_r$" in t and "$3f_r$" in t for t in labels)
    (mesh,) = [c for c in ax.collections if isinstance(c, QuadMesh)]
    assert isinstance(mesh.norm, matplotlib.colors.LogNorm)
    coords = mesh.get_coordinates()  # (n_speed + 1, n_order + 1, 2): frequency = order × rpm / 60
    assert coords.shape[:2] == (len(SPEEDS) + 1, int(5.5 * Z1 / 0.5) + 1)
    order_edges = coords[..., 0] * 60.0 / coords[..., 1]
    np.testing.assert_allclose(order_edges, np.broadcast_to(0.25 + 0.5 * np.arange(coords.shape[1]),
                                                            order_edges.shape), rtol=1e-12)
    np.testing.assert_allclose(coords[1:-1, 0, 1], 0.5 * (SPEEDS[1:] + SPEEDS[:-1]))
    assert any(p.get_gid() == f"failed-{FAILED:g}" for p in ax.patches)
    assert_no_overlap(fig, ax)


def test_waterfall_map_log_frequency_and_mesh_force(sweep):
    fig = plots.plot_waterfall(sweep, bearing=None, select={"helix_angle_deg": 10.0},
                               log_frequency=True, max_order=2.5 * Z1)
    render(fig)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and "mesh force" in ax.get_title()
    assert _order_gids(ax) == {f"order-{o}" for o in (1, 2, 3, Z1, 2 * Z1)}
    assert {"$f_r$", "$2f_r$", "$3f_r$", "$f_m$", "$2f_m$"} == set(texts(ax))
    assert_no_overlap(fig, ax)
    with pytest.raises(ValueError, match="helix_angle_deg"):
        plots.plot_waterfall(sweep)  # a grid sweep needs a selection


def test_waterfall_3d(sweep):
    fig = plots.plot_waterfall(sweep.sel(helix_angle_deg=0.0), kind="3d", max_lines=10)
    render(fig)
    assert len(fig.axes) == 1 and fig.axes[0].name == "3d"
    ax = fig.axes[0]
    assert ax.get_xlabel() == "frequency (Hz)" and "rpm" in ax.get_ylabel()
    assert "dB re 1 N" in ax.get_zlabel()
    assert _order_gids(ax) == {f"order-{o}" for o in (1, 2, 3, Z1, 2 * Z1, 3 * Z1, 4 * Z1, 5 * Z1)}
    assert "$f_m$" in texts(ax) and "failed" in ax.get_title()
    assert len(ax.collections[0].get_paths()) == 10
    with pytest.raises(ValueError, match="kind"):
        plots.plot_waterfall(sweep.sel(helix_angle_deg=0.0), kind="surface")


def test_orbits(run):
    fig = plots.plot_orbits(run)
    render(fig)
    assert len(fig.axes) == 8  # four bearings, full view and zoom
    top = fig.axes[:4]
    for ax, b, c in zip(top, ["B1", "B2", "B3", "B4"], [75, 75, 55, 55]):
        assert "µm" in ax.get_xlabel() and ax.get_title().startswith(f"{b}: C = {c} µm")
        (circle,) = [p for p in ax.patches if isinstance(p, Circle)]
        assert circle.get_radius() == pytest.approx(c)
        assert ax.get_aspect() == 1.0
        xy = ax.get_lines()[1].get_xydata()
        assert np.all(np.hypot(xy[:, 0], xy[:, 1]) < c)  # the orbit is inside the clearance
    assert "µm" in fig.axes[0].get_ylabel() and "µm" in fig.axes[4].get_ylabel()
    assert "peak-to-peak" in fig.axes[4].get_title()
    assert "5013 rpm" in fig.get_suptitle()
    fig = plots.plot_orbits(run, bearings=["B3"], zoom=False)
    render(fig)
    assert len(fig.axes) == 1 and fig.axes[0].get_title().startswith("B3")


def test_mesh_force(run):
    fig = plots.plot_mesh_force(run)
    render(fig)
    assert len(fig.axes) == 2
    ax, loss = fig.axes
    assert ax.get_ylabel() == "mesh force (N)" and loss.get_xlabel() == "time (ms)"
    assert loss.get_ylabel() == "contact loss (%)"
    F0 = run.attrs["static_mesh_force_N"]
    R = float(run["dynamic_coefficient"])
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(f"{F0:.0f} N" in t for t in legend) and any(f"{R:.3f}" in t for t in legend)
    static = [l for l in ax.get_lines() if np.allclose(l.get_ydata(), F0)]
    assert static
    assert f"{R:.3f}" in fig.get_suptitle()
    assert "no contact loss" in texts(loss)  # 5013 rpm is below the first critical speed
    fig = plots.plot_mesh_force(synthetic_run(6000.0, steps_per_mesh=16), revolutions=1)
    render(fig)
    assert "no contact loss" not in texts(fig.axes[1])


def test_save_figure_png_and_svg(run, tmp_path):
    fig = plots.plot_mesh_force(run)
    paths = plots.save_figure(fig, tmp_path / "sub" / "mesh.png", formats=("png", "svg"), dpi=50)
    assert [p.name for p in paths] == ["mesh.png", "mesh.svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in paths[1].read_bytes()[:500]
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["mesh.png", "mesh.svg"]
    with pytest.raises(ValueError, match="format"):
        plots.save_figure(fig, tmp_path / "x", formats=("bmp",))
