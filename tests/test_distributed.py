"""Sweeps beyond one process: a Dask ``LocalCluster`` on 127.0.0.1 with 2 worker
processes, through ``tgear.sweep(..., executor=client.get_executor())`` and through
``tgear sweep --scheduler ADDRESS``; and ``--workers 2``. Each must give results
identical (bit for bit) to the serial sweep."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import tgear
from tgear.io.results import load_results

distributed = pytest.importorskip("distributed")

OPTS = dict(steps_per_mesh=8, max_transient_revolutions=1, record_revolutions=1)
SPEEDS = [1200.0, 2600.0, 4000.0]
CLI = ["paper_spur", "--bearing-model", "linear", "--steps-per-mesh", "8",
       "--set", "solver.max_transient_revolutions=1", "--set", "solver.record_revolutions=1",
       "--speeds-rpm", ",".join(str(s) for s in SPEEDS), "--quiet"]
ENV = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster
    with LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module")
def serial():
    model = tgear.build_model(tgear.load_config("paper_spur"))
    return tgear.sweep(model, SPEEDS, "linear", critical_speeds=False, **OPTS)


def _same(a, b):
    for v in a.data_vars:
        np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)


def test_sweep_on_a_dask_local_cluster_equals_the_serial_sweep(cluster, serial):
    from distributed import Client
    from tgear.runs.sweep import executor_workers
    model = tgear.build_model(tgear.load_config("paper_spur"))
    with Client(cluster) as client:
        ex = client.get_executor()
        assert executor_workers(ex) == 2
        dask_ds = tgear.sweep(model, SPEEDS, "linear", executor=ex, critical_speeds=False, **OPTS)
    _same(serial, dask_ds)


def _cli(*args):
    p = subprocess.run([sys.executable, "-m", "tgear.app.cli", "sweep", *CLI, *args], env=ENV,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]


def test_cli_scheduler_and_workers_equal_the_serial_cli(cluster, tmp_path):
    _cli("--out", str(tmp_path / "serial"))
    _cli("--out", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address)
    _cli("--out", str(tmp_path / "workers"), "--workers", "2")
    ref = (tmp_path / "serial" / "sweep.nc").read_bytes()
    assert (tmp_path / "dask" / "sweep.nc").read_bytes() == ref
    assert (tmp_path / "workers" / "sweep.nc").read_bytes() == ref
    assert len(load_results(tmp_path / "dask" / "sweep.nc").speed_rpm) == 3


def test_unreachable_scheduler_is_one_line_exit_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "tgear.app.cli", "sweep", *CLI, "--out",
                        str(tmp_path), "--scheduler", "tcp://127.0.0.1:9"], env=ENV,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "cannot connect" in p.stderr and "Traceback" not in p.stderr
