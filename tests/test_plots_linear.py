"""Static and modal figures: they render with the expected axes and labels."""

import numpy as np
import pytest

import tgear
from tgear.analysis.modal import campbell, modal
from tgear.viz.plots_linear import (plot_campbell, plot_load_distribution, plot_mode_shapes,
                                plot_transmission_error)
from tgear.analysis.static import solve_static


@pytest.fixture(scope="module")
def helical():
    m = tgear.build_model(tgear.load_config("paper_helical"))
    return m, solve_static(m, 4000.0, n_positions=8)


def labels(fig):
    return " ".join(a.get_xlabel() + " " + a.get_ylabel() + " " + a.get_title() for a in fig.axes)


def test_te_and_load_distribution(helical, tmp_path):
    model, st = helical
    fig = plot_transmission_error(st)
    assert "µm" in labels(fig) and "N/µm" in labels(fig)
    fig = plot_load_distribution(st, model)
    text = labels(fig)
    assert "N/mm" in text and "η (mm)" in text and "ξ (mm)" in text
    fig.savefig(tmp_path / "load.png")
    # the plotted load per unit length integrates back to the mesh force
    q = st.mesh_state.force / model.mesh.weight
    assert (q * model.mesh.weight).sum() == pytest.approx(st.mesh_force, rel=1e-12)


def test_campbell_and_mode_shapes(helical):
    model, st = helical
    res = modal(model, 4000.0, static=st)
    fig = plot_mode_shapes(model, res, n_modes=2)
    assert len(fig.axes) == 4 and "mesh share" in labels(fig)
    s, F, Z = campbell(model, [3000.0, 5000.0], n_modes=8)
    fig = plot_campbell(s, F, model.gear_pair.z1, max_hz=6000)
    assert "rpm" in labels(fig) and "Hz" in labels(fig)
    assert F.shape == (2, 8) and np.all(F > 0)
