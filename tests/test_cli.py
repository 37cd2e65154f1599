"""The tgear command end to end (subprocess): summaries, overrides, exit codes."""

import subprocess
import sys

import pytest


def tgear(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "tgear.app.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_version():
    r = tgear("--version")
    assert r.returncode == 0 and r.stdout.startswith("tgear ")


def test_info_prints_model_summary():
    r = tgear("info", "paper_helical")
    assert r.returncode == 0, r.stderr
    for text in ("DOFs:", "contact ratios", "ISO 6336", "free-free"):
        assert text in r.stdout


def test_static_and_modes_tables():
    r = tgear("static", "--speed-rpm", "4000")
    assert r.returncode == 0, r.stderr
    assert "Static solution at 4000.0 rpm" in r.stdout and "B4" in r.stdout
    r = tgear("modes", "--speed-rpm", "4000")
    assert r.returncode == 0, r.stderr
    assert "Tooth critical speeds" in r.stdout and "mesh energy share" in r.stdout


@pytest.mark.parametrize("args,text", [
    (("static", "--set", "gear.teeth_pinion=2"), "gear.teeth_pinion = 2"),
    (("modes", "--set", "nope.key=1"), "unknown key override section.'nope'"),
    (("info", "/nonexistent.toml"), "does not exist"),
    (("static", "--speed-rpm", "-5"), "speed_rpm = -5.0"),
])
def test_bad_input_exit_2_one_line(args, text):
    r = tgear(*args)
    assert r.returncode == 2
    assert text in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow     # whole programs in fresh processes: the system tier
def test_run_sweep_plot_round_trip(tmp_path):
    """run and sweep write a Dataset, CSV and figures; plot re-plots; existing
    outputs are kept without --force; results reopen identical."""
    from tgear import load_results
    out = tmp_path / "r"
    r = tgear("run", "--speed-rpm", "3000", "--steps-per-mesh", "16", "--out", str(out),
                          "--set", "solver.max_transient_revolutions=1", "--set",
                          "solver.record_revolutions=1", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "R = " in r.stdout and (out / "run_3000rpm.nc").exists()
    assert (out / "time_spectrum_B1.png").stat().st_size > 10_000
    ds = load_results(out / "run_3000rpm.nc")
    assert ds.attrs["speed_rpm"] == 3000.0 and "line_force" in ds
    r = tgear("run", "--speed-rpm", "3000", "--steps-per-mesh", "16", "--out", str(out),
              "--set", "solver.max_transient_revolutions=1", "--quiet")
    assert r.returncode == 2 and "exists" in r.stderr
    sw = tmp_path / "s"
    r = tgear("sweep", "--speeds-rpm", "2000:3000:1000", "--param", "bearing_model=linear,nonlinear",
              "--steps-per-mesh", "16", "--set", "solver.max_transient_revolutions=1",
              "--set", "solver.record_revolutions=1", "--out", str(sw), "--quiet")
    assert r.returncode == 0, r.stderr
    ds = load_results(sw / "sweep.nc")
    assert dict(ds.sizes)["bearing_model"] == 2 and dict(ds.sizes)["speed_rpm"] == 2
    assert (sw / "sweep.csv").read_text().count("\n") >= 3
    r = tgear("plot", str(sw / "sweep.nc"), "--out", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "p" / "dynamic_coefficient.png").exists()


@pytest.mark.slow     # a fresh process compiles the kernel: the system tier
def test_run_with_the_compiled_engine(tmp_path):
    """`tgear run --engine compiled` (or the config's solver.engine) integrates with
    the compiled steps and says so in the results; --engine overrides the config's;
    an unknown engine is refused by the parser."""
    from tgear import load_results
    common = ("run", "--speed-rpm", "3000", "--steps-per-mesh", "16", "--set",
              "solver.max_transient_revolutions=1", "--set", "solver.record_revolutions=1",
              "--set", "solver.engine=compiled", "--quiet", "--format", "svg", "--force")
    for flag, expected in (((), "compiled"), (("--engine", "compiled"), "compiled"),
                           (("--engine", "python"), "python")):
        out = tmp_path / expected / str(len(flag))
        r = tgear(*common, "--out", str(out), *flag)
        assert r.returncode == 0, r.stderr
        assert load_results(out / "run_3000rpm.nc").attrs["engine"] == expected, flag
    r = tgear("run", "--engine", "fast")
    assert r.returncode == 2 and "invalid choice: 'fast'" in r.stderr


def test_numerical_failure_exits_1_and_says_where(tmp_path):
    """A journal driven into its clearance (an absurd 0.5 m imbalance) is a numerical
    failure: exit status 1, one line naming the speed, the time and the bearing."""
    r = tgear("run", "--speed-rpm", "3000", "--steps-per-mesh", "16", "--out", str(tmp_path),
              "--set", "operating.imbalance_pinion_mm=500", "--set",
              "solver.max_transient_revolutions=2", "--quiet")
    assert r.returncode == 1, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert "numerical failure" in line and "3000.0 rpm" in line and "t = " in line and "B" in line
    assert "Traceback" not in r.stderr


def test_demo_runs_the_sweep_and_writes_results(tmp_path):
    """`tgear demo` (what `make demo` runs): the model summary, then a sweep written
    to the output folder (here one speed at low resolution; the default is the
    config's 29 speeds)."""
    r = tgear("demo", "--speeds-rpm", "3000", "--steps-per-mesh", "16", "--workers", "1",
              "--set", "solver.max_transient_revolutions=1", "--set", "solver.record_revolutions=1",
              "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "DOFs:" in r.stdout and "swept 1 speeds" in r.stdout
    assert (tmp_path / "sweep.nc").exists() and (tmp_path / "dynamic_coefficient.png").exists()


def test_plot_of_a_folder_or_foreign_file_exits_2(tmp_path):
    r = tgear("plot", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    bad = tmp_path / "x.nc"
    bad.write_bytes(b"not a netcdf file")
    r = tgear("plot", str(bad))
    assert r.returncode == 2 and "x.nc" in r.stderr
