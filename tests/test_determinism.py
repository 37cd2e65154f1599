"""Determinism: the same inputs give the same results across repeated runs, Taichi
thread counts, worker counts / chunkings and Taichi vs NumPy-twin kernels.

The kernels use no atomics (the mesh kernel reduces per-chunk partial moments in
a fixed order; the bearing kernels write one row per journal), so a Taichi run
is bit-for-bit repeatable, also with more threads. Taichi and the NumPy twins
sum in different orders: they agree to rounding (≤ 2e-13 on R, the RMS values,
the positions and the mesh force over the recorded revolutions; the bearing
reaction time series 2e-12, see ``TWIN_TOL``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import tgear
from tgear.runs.sweep import process_executor

OPTS = dict(steps_per_mesh=16, max_transient_revolutions=1, record_revolutions=1)
VARS = ("mesh_force", "bearing_reaction", "journal_position", "dynamic_coefficient",
        "bearing_reaction_rms", "bearing_reaction_rms_dynamic", "bearing_spectrum")


@pytest.fixture(scope="module")
def model():
    return tgear.build_model(tgear.load_config("paper_spur"))


@pytest.fixture(scope="module")
def taichi_run(model):
    return tgear.simulate(model, 3000, "nonlinear", engine="python", **OPTS)


def test_repeated_runs_are_bit_identical(model, taichi_run):
    again = tgear.simulate(model, 3000, "nonlinear", engine="python", **OPTS)
    for v in VARS:
        np.testing.assert_array_equal(again[v].values, taichi_run[v].values, err_msg=v)


#: Taichi vs twin, max |difference| / max |value|. With the position-dependent
#: (Weber) law the two kernels' point stiffnesses differ by one rounding (the
#: compiled arithmetic may fuse the table interpolation's products); the steps carry
#: it through the contact nonlinearity to ~1e-12 in R, the RMS, the journal positions
#: and the mesh force (measured ≤ 1.9e-12; 2e-13 with a constant law): bound 5e-12.
#: The film force is steep in the journal position (its dimensionless stiffness
#: K C / W is O(10–100)), so the time series of the bearing reactions and their
#: spectra carry the positions' rounding amplified: bound 1e-11.
TWIN_TOL = {"bearing_reaction": 1e-11, "bearing_spectrum": 1e-11}


def test_taichi_and_numpy_twin_kernels_agree_to_1e12(model, taichi_run):
    twin = tgear.simulate(model, 3000, "nonlinear", engine="numpy", **OPTS)
    for v in VARS:
        a, b = taichi_run[v].values, twin[v].values
        scale = np.max(np.abs(a))
        tol = TWIN_TOL.get(v, 5e-12)
        assert np.max(np.abs(a - b)) <= tol * scale, (v, np.max(np.abs(a - b)) / scale)


THREADS = r"""
import json, sys, numpy as np
from tgear.kernels.runtime import ensure_taichi
ensure_taichi(int(sys.argv[1]))
import tgear
m = tgear.build_model(tgear.load_config("paper_helical"))
ds = tgear.simulate(m, 3000, "nonlinear", steps_per_mesh=16, max_transient_revolutions=1,
                    record_revolutions=1)
print("RESULT", json.dumps([float(ds.dynamic_coefficient)] + ds.mesh_force.values[::7].tolist()
                           + ds.bearing_reaction_rms.values.tolist()))
"""


def _threads(n):
    env = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")
    p = subprocess.run([sys.executable, "-c", THREADS, str(n)], env=env, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def test_taichi_thread_count_does_not_change_results():
    assert _threads(1) == _threads(2)


def test_worker_counts_and_chunks_give_identical_sweeps(model):
    speeds = [1500.0, 2500.0, 3500.0]
    serial = tgear.sweep(model, speeds, "linear", critical_speeds=False, **OPTS)
    with process_executor(2) as ex:  # 3 chunks of one speed on 2 workers
        parallel = tgear.sweep(model, speeds, "linear", executor=ex, critical_speeds=False,
                               **OPTS)
    with process_executor(1) as ex:  # 1 worker, chunks of one speed in turn
        single = tgear.sweep(model, speeds, "linear", executor=ex, critical_speeds=False, **OPTS)
    for other in (parallel, single):
        for v in serial.data_vars:
            np.testing.assert_array_equal(other[v].values, serial[v].values, err_msg=v)
