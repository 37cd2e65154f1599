"""BLAS threads: importing tgear sets nothing; the solvers' entry points run BLAS on
one thread inside and restore the process's setting (tgear.blas).

Run in a fresh interpreter that imports NumPy first, so that its BLAS starts with
the machine's default number of threads, whatever this test run set up.
"""

import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = r"""
import json, os
import numpy as np          # before tgear: NumPy's BLAS keeps the default threads
import scipy.linalg
import tgear
from tgear import blas
from tgear.analysis import eigen, static
from tgear.analysis.reduction import craig_bampton

env = {v: os.environ.get(v) for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                      "MKL_NUM_THREADS")}
seen = {}

def spy(name, owner, attr):
    inner = getattr(owner, attr)
    def wrapped(*a, **k):
        seen.setdefault(name, set()).add(blas.blas_threads())
        return inner(*a, **k)
    setattr(owner, attr, wrapped)

spy("static", static, "_assemble_many")           # every static residual and tangent
spy("complex modes", np.linalg, "eig")            # tgear.analysis.eigen.complex_modes
spy("undamped modes", eigen.sla, "eigh")          # undamped modes, modal damping, reduction
spy("mesh basis", np.linalg, "svd")               # GearMesh's tangent basis (build_model)
before = blas.blas_threads()
model = tgear.build_model(tgear.load_config("paper_spur"))
res = tgear.solve_static(model, 3000.0, n_positions=4)
res.transmission_error                            # the curves, solved at their first read
tgear.modal(model, 3000.0, static=res)
M, K = model.M.toarray(), model.K_dense
craig_bampton(M, K + 1e6 * np.eye(len(K)), model.nonlinear_dofs, n_modes=4)
print("RESULT", json.dumps({"env": env, "before": before, "after": blas.blas_threads(),
                            "seen": {k: sorted(v) for k, v in seen.items()}}))
"""


def test_entry_points_pin_blas_to_one_thread_and_restore_it():
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(SCRIPT)], capture_output=True,
                       text=True, timeout=600, env=env)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert r.returncode == 0 and line, r.stderr[-3000:]
    import json
    out = json.loads(line[-1][7:])
    assert out["env"] == {"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": None,
                          "MKL_NUM_THREADS": None}      # importing tgear set nothing
    if out["before"] < 2:
        pytest.skip("one BLAS thread by default here: nothing to pin")
    assert out["after"] == out["before"]                # the process's setting restored
    assert set(out["seen"]) == {"static", "complex modes", "undamped modes", "mesh basis"}
    assert all(v == [1] for v in out["seen"].values()), out["seen"]


def test_one_blas_thread_nests_and_decorates():
    from tgear.blas import blas_threads, one_blas_thread
    start = blas_threads()

    @one_blas_thread()
    def inner():
        return blas_threads()
    with one_blas_thread():
        assert blas_threads() == 1
        assert inner() == 1
        assert blas_threads() == 1
    assert inner() == 1 and blas_threads() == start
