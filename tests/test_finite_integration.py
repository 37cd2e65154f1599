"""The finite-length bearing in the coupled model: statics and dynamics use it like
the short bearing (through its force database)."""

import warnings

import numpy as np
import pytest

import tgear
from tgear.model.assembly import build_model
from tgear.analysis.static import solve_static
from tgear.runs.sweep import simulate

warnings.filterwarnings("ignore", message="tgear.io.results")


@pytest.fixture(autouse=True)
def cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("TGEAR_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "tgear-cache"))


def test_finite_bearings_in_statics_and_dynamics():
    """At L/D ≈ 0.71 the finite bearing carries less than the short-bearing
    approximation, so the journals sit at higher eccentricity (≈ 0.54 against
    0.47 under the mesh load alone: docs/finite_bearing.md); the static state is
    still a force equilibrium with the same mesh force, and a short dynamic run works."""
    short = build_model(tgear.load_config("paper_spur"))
    finite = build_model(tgear.load_config("paper_spur", overrides={"bearing.model": "finite"}))
    s_short = solve_static(short, 5013.38, n_positions=4)
    s_fin = solve_static(finite, 5013.38, n_positions=4)
    assert s_fin.mesh_force == pytest.approx(s_short.mesh_force, rel=1e-6)
    for a, b in zip(s_short.bearings, s_fin.bearings):
        assert b.eccentricity_ratio > a.eccentricity_ratio * 1.05
        # the softer films let the shafts move more, so the coupling springs take a
        # little more of the load (≈ 6 % on B1)
        assert np.hypot(*b.load) == pytest.approx(np.hypot(*a.load), rel=0.1)
        eq = finite.bearings[[x.name for x in finite.bearings].index(b.name)].bearing.equilibrium(
            b.load, b.speed)
        assert eq.eccentricity_ratio == pytest.approx(b.eccentricity_ratio, rel=5e-3)
    ds = simulate(finite, 5013.38, "nonlinear", steps_per_mesh=16, imbalance=False,
                  max_transient_revolutions=1, record_revolutions=1)
    assert np.isfinite(float(ds.dynamic_coefficient)) and float(ds.dynamic_coefficient) >= 1.0


def test_finite_with_tilt_is_refused():
    with pytest.raises(tgear.ConfigError, match="finite bearing has no tilted model"):
        tgear.load_config("paper_spur", overrides={"bearing.model": "finite", "bearing.tilt": True})


def test_jfo_bearings_in_statics():
    """``cavitation = "jfo"`` (with its supply line, ``film_start = "max_film"``) runs
    through solve_static by direct solves (no database). Steady, supplied at the
    maximum film, JFO is the Swift–Stieber film exactly (tests/test_finite_bearing_jfo.py),
    so the static state matches the Swift–Stieber ``max_film`` model through its
    database to the database's accuracy (coarse 48 × 6 grid: ε within 1 %)."""
    over = {"bearing.model": "finite", "bearing.finite_n_theta": 48, "bearing.finite_n_z": 6,
            "bearing.film_start": "max_film"}
    jfo = build_model(tgear.load_config("paper_spur", overrides=dict(over, **{
        "bearing.cavitation": "jfo"})))
    ss = build_model(tgear.load_config("paper_spur", overrides=over))
    s_j = solve_static(jfo, 5013.38, n_positions=1)
    s_s = solve_static(ss, 5013.38, n_positions=1)
    for a, b in zip(s_s.bearings, s_j.bearings):
        assert b.eccentricity_ratio == pytest.approx(a.eccentricity_ratio, rel=1e-2)
    with pytest.raises(tgear.BearingError, match="film_start"):
        build_model(tgear.load_config("paper_spur", overrides={"bearing.model": "finite",
                                                               "bearing.cavitation": "jfo"}))
