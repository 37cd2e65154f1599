"""The paper studies (tgear.studies.paper): the quick mode's files and the consistency of its
numbers (quick values are not results), the report generated from them, and the
paper's helix-angle trends measured with the config's own resolution.
"""

import math

import numpy as np
import pytest

from tgear.studies import paper
from tgear.io.results import load_results


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    stages = []
    res = paper.paper_studies(out, quick=True, progress=lambda s, d, n: stages.append((s, d, n)))
    return out, res, stages


def test_quick_study_writes_every_file(quick_study):
    out, res, stages = quick_study
    names = ["fig5_helix_sweep.nc", "fig5_helix_sweep.csv", "critical_speeds.csv",
             "fig7_lines.csv", "summary.txt", "fig4_R_spur.png", "fig5_R_helix.png",
             "fig6_rms.png", "fig6_rms_dynamic.png", "fig7_B1.png"]
    names += [f"fig7_{c}.nc" for c in paper.FIG7_CASES]
    for name in names:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert all(p.exists() for p in res.files)
    assert {s for s, _, _ in stages} >= {"critical speeds", "Figs. 4-6 sweep", "Fig. 7 runs"}
    text = (out / "summary.txt").read_text()
    assert "QUICK MODE" in text and "m1 =" in text


def test_quick_study_numbers_agree_with_its_files(quick_study):
    """The summary's numbers are those of the saved files: R max and its speed per
    angle from the sweep file; the Fig. 7 reading with the config's own imbalance
    mass repeats the Fig. 7 runs exactly (same settings, other processes)."""
    out, res, _ = quick_study
    sweep = load_results(out / "fig5_helix_sweep.nc")
    assert set(sweep["helix_angle_deg"].values) == set(paper.HELIX_ANGLES_DEG)
    assert (sweep["status"].values == "ok").all()
    for beta, e in res.sweep_numbers["angles"].items():
        R = sweep["dynamic_coefficient"].sel(helix_angle_deg=beta).values
        assert e["R_max"] == R.max()
        assert e["R_max_speed_rpm"] == float(sweep["speed_rpm"].values[np.argmax(R)])
    own = paper.load_config(paper.BASE_CONFIG).operating.imbalance_mass
    rows = paper.read_csv_rows(out / paper.READINGS_FILE)
    for bm, case in (("linear", "a_spur_linear"), ("nonlinear", "b_spur_nonlinear")):
        row = next(r for r in rows if r["bearing_model"] == bm
                   and r["reading"] == f"imbalance on the {own} mass")
        m = res.fig7_numbers[case]["m"]
        assert (row["projection_m1"], row["projection_m2"]) == pytest.approx(m[:2], rel=1e-12)


def test_report_is_generated_from_the_files(quick_study, tmp_path):
    """tgear paper --report writes the Markdown page; its Fig. 7 table carries the
    numbers of fig7_lines.csv; a folder without a study is refused (exit 2)."""
    from tgear.app.cli import main
    out, res, _ = quick_study
    md = tmp_path / "paper.md"
    assert main(["paper", "--report", str(out), "--md", str(md)]) == 0
    text = md.read_text()
    e = res.fig7_numbers["b_spur_nonlinear"]
    assert f"| {e['m'][0]:.4f} | {e['m'][1]:.4f} |" in text
    assert "## Comparison with the paper's statements" in text
    assert main(["paper", "--report", str(tmp_path)]) == 2


@pytest.mark.slow
def test_helix_angle_lowers_R_and_the_bearing_vibration():
    """The paper's Figs. 5 and 6 statements, measured with the config's time step and
    steady state (reduced structure, 24 kHz) at four speeds across the range: β_b = 10°
    lowers the mean R by at least 15 % and the mean dynamic (mean-removed) RMS of
    bearings 1 and 2 by at least 30 % against the spur (measured at these speeds: R
    −33 %, dynamic RMS −61 % and −58 %; the full study in docs/paper.md)."""
    from tgear import build_model, sweep
    speeds = [2000.0, 3500.0, 5000.0, 6500.0]
    out = {}
    for beta in (0.0, 10.0):
        cfg = paper._config(beta, {"solver.reduction_cutoff_kHz": 24.0})
        ds = sweep(build_model(cfg), speeds, "nonlinear", imbalance=False)
        out[beta] = (float(ds["dynamic_coefficient"].mean()),
                     ds["bearing_reaction_rms_dynamic"].sel(bearing=["B1", "B2"]).mean("speed_rpm").values)
    (R0, d0), (R10, d10) = out[0.0], out[10.0]
    assert R10 <= 0.85 * R0, (R0, R10)
    assert np.all(d10 <= 0.7 * d0), (d0, d10)


def test_existing_output_needs_force(quick_study):
    out, _, _ = quick_study
    with pytest.raises(FileExistsError):
        paper.paper_studies(out, quick=True)


def test_render_figures_from_saved_files(quick_study, tmp_path):
    out, _, _ = quick_study
    files = paper.render_figures(out, tmp_path, names={"fig5_R_helix", "fig7_B1"})
    assert sorted(p.name for p in files) == ["paper_fig5_R_helix.png", "paper_fig7_B1.png"]
    assert all(0 < p.stat().st_size < 200_000 for p in files)


def test_cli_paper_parses_and_refuses_to_overwrite(quick_study, capsys):
    from tgear.app.cli import build_parser, main
    args = build_parser().parse_args(["paper", "--quick", "--workers", "2", "--out", "x", "--force"])
    assert (args.quick, args.workers, args.out, args.force) == (True, 2, "x", True)
    assert build_parser().parse_args(["paper"]).out == "results/paper"
    out, _, _ = quick_study
    assert main(["paper", "--quick", "--quiet", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err


def test_finite_variant_short_vs_finite(tmp_path, monkeypatch):
    """The "finite" variant on 2 speeds, 1 + 1 revolutions, a coarse finite grid
    (48 × 6): both bearing types run, R >= 1, RMS > 0, and the finite bearings change
    R by little (the mesh dominates; docs/finite_bearing.md: < 1 % at full
    resolution) — sanity bounds, not validation (quick settings)."""
    import warnings
    monkeypatch.setenv("TGEAR_CACHE_DIR", str(tmp_path / "cache"))
    warnings.filterwarnings("ignore", message="tgear.io.results")
    ds = paper.finite_variant((2000.0, 5000.0), steps_per_mesh=16, max_transient_revolutions=1,
                              record_revolutions=1,
                              overrides={"bearing.finite_n_theta": 48, "bearing.finite_n_z": 6})
    assert list(ds["bearing_type"].values) == ["short", "finite"]
    assert (ds["status"].values == "ok").all()
    nums = paper.finite_numbers(ds)
    assert len(nums["rows"]) == 2
    for r in nums["rows"]:
        assert r["R_short"] >= 1.0 and r["R_finite"] >= 1.0
        assert abs(r["R_ratio"] - 1) < 0.05
        for b in nums["bearings"]:
            assert r[f"{b}_rms_short_N"] > 0 and 0.7 < r[f"{b}_rms_ratio"] < 1.3
    assert "Finite-bearing variant" in paper.finite_text(nums)
    assert paper.study_plan().finite_speeds_rpm == paper.FINITE_SPEEDS_RPM
    assert paper.study_plan(quick=True).finite_speeds_rpm == ()
