"""Nothing computed is lost: every finished speed is on disk as soon as it
finishes; a killed sweep resumes with ``--resume`` and computes only the missing
speeds; the final file is byte-identical to an uninterrupted run's."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from tgear.config import ConfigError
from tgear.io.results import load_results
from tgear.runs.store import SweepStore, fingerprint, load_partial_sweep

#: a cheap sweep: linear films, 8 steps per mesh period, one transient and one
#: recorded revolution
CHEAP = ["paper_spur", "--bearing-model", "linear", "--steps-per-mesh", "8",
         "--set", "solver.max_transient_revolutions=1", "--set", "solver.record_revolutions=1",
         "--quiet"]
SPEEDS = "1000,1400,1800,2200"
ENV = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")


def _tgear(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "tgear.app.cli", *args], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _run(*args):
    p = _tgear(*args)
    out, err = p.communicate(timeout=600)
    return p.returncode, out, err


def _wait_for_parts(folder, n, proc, timeout=300):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if folder.exists() and len(list(folder.glob("speed-*.nc"))) >= n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"sweep ended before {n} speed(s) were stored: "
                                 f"{proc.communicate()}")
        time.sleep(0.02)
    raise AssertionError("timed out waiting for the first stored speed")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    rc, _, err = _run("sweep", *CHEAP, "--speeds-rpm", SPEEDS, "--out", str(out))
    assert rc == 0, err
    return out


def test_killed_sweep_resumes_to_the_identical_file(tmp_path, uninterrupted):
    out = tmp_path / "killed"
    proc = _tgear("sweep", *CHEAP, "--speeds-rpm", SPEEDS, "--out", str(out))
    parts = out / "sweep.parts"
    _wait_for_parts(parts, 1, proc)
    proc.kill()  # SIGKILL: no handler runs
    proc.communicate()
    # what was finished is a valid partial result
    partial = load_partial_sweep(parts)
    n_done = partial.sizes["speed_rpm"]
    assert 1 <= n_done < 4 and (partial.status.values == "ok").all()
    # without --resume the earlier speeds are not silently thrown away
    rc, _, err = _run("sweep", *CHEAP, "--speeds-rpm", SPEEDS, "--out", str(out))
    assert rc == 2 and "--resume" in err and "Traceback" not in err
    mtimes = {p.name: p.stat().st_mtime_ns for p in parts.glob("speed-*.nc")}
    rc, _, err = _run("sweep", *CHEAP, "--speeds-rpm", SPEEDS, "--out", str(out), "--resume")
    assert rc == 0, err
    # the stored speeds were not recomputed
    assert {p.name: p.stat().st_mtime_ns for p in parts.glob("speed-*.nc")
            if p.name in mtimes} == mtimes
    for name in ("sweep.nc", "sweep.csv"):
        assert (out / name).read_bytes() == (uninterrupted / name).read_bytes(), name


def test_sigterm_leaves_a_partial_file_and_exit_130(tmp_path, uninterrupted):
    out = tmp_path / "terminated"
    proc = _tgear("sweep", *CHEAP, "--speeds-rpm", SPEEDS, "--out", str(out))
    _wait_for_parts(out / "sweep.parts", 1, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    part = load_results(out / "sweep.nc")
    full = load_results(uninterrupted / "sweep.nc")
    n = part.sizes["speed_rpm"]
    assert 1 <= n < 4
    sel = full.sel(speed_rpm=part.speed_rpm)
    np.testing.assert_array_equal(part.dynamic_coefficient, sel.dynamic_coefficient)
    np.testing.assert_array_equal(part.bearing_reaction_rms, sel.bearing_reaction_rms)


def test_existing_results_are_refused_before_computing(tmp_path, uninterrupted):
    t0 = time.time()
    rc, _, err = _run("sweep", *CHEAP, "--speeds-rpm", SPEEDS, "--out", str(uninterrupted))
    assert rc == 2 and "exists" in err and "--force" in err
    assert time.time() - t0 < 60  # refused up front, not after the sweep


# ------------------------------------------------------------------ the store itself

def _summary(value):
    return xr.Dataset({"dynamic_coefficient": ((), value),
                       "bearing_reaction_rms": ("bearing", [value, 2 * value])},
                      coords={"bearing": ["B1", "B2"]})


def test_store_keeps_failed_speeds_and_checks_its_manifest(tmp_path):
    fp = fingerprint("[a]\nb = 1\n", "nonlinear", {"steps_per_mesh": np.int64(16)})
    store = SweepStore(tmp_path / "s", fp)
    store.put(1000.0, _summary(1.5))
    store.put(1200.5, None, "failed", "Newton failed at t = 0.1 s")
    assert sorted(store.done()) == [1000.0, 1200.5]
    ds, status, msg = store.get(1000.0)
    assert status == "ok" and float(ds.dynamic_coefficient) == 1.5
    assert store.get(1200.5) == (None, "failed", "Newton failed at t = 0.1 s")
    with pytest.raises(FileExistsError, match="--resume"):
        SweepStore(tmp_path / "s", fp)
    other = dict(fp, bearing_model="linear")
    with pytest.raises(ConfigError, match="bearing_model"):
        SweepStore(tmp_path / "s", other, resume=True)
    assert sorted(SweepStore(tmp_path / "s", fp, resume=True).done()) == [1000.0, 1200.5]
    assert SweepStore(tmp_path / "s", other, force=True).done() == {}
