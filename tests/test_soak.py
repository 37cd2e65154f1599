"""Soak: a 200-speed sweep runs to the end with stable memory.

The sweep runs in a fresh process (its RSS is not the test runner's), with the
store that ``tgear sweep`` uses (every speed written to disk as it finishes),
and samples its resident set size after every speed. Cheap settings keep it
short: linear films, 8 steps per mesh period, one recorded revolution.

Asserted: all 200 speeds finish; RSS grows < 10 % from the 20th speed (after the
kernels and caches are warm) to the end; the peak stays below 2 GiB; the sweep
Dataset in memory holds only the summary (no time series, < 10 MB).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

SCRIPT = r"""
import json, sys, numpy as np, tgear
from tgear.runs.store import SweepStore, fingerprint
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS"):
            return int(line.split()[1]) * 1024
model = tgear.build_model(tgear.load_config("paper_spur"))
opts = dict(steps_per_mesh=8, max_transient_revolutions=0, record_revolutions=1)
store = SweepStore(sys.argv[1], fingerprint(model.config.to_toml(), "linear", opts))
samples = []
ds = tgear.sweep(model, np.linspace(1000, 8000, 200), "linear", critical_speeds=False,
                 store=store, on_result=lambda s, d: samples.append(rss()), **opts)
print("RESULT", json.dumps({"rss": samples, "ok": int((ds.status == "ok").sum()),
                            "n": int(ds.sizes["speed_rpm"]), "nbytes": int(ds.nbytes),
                            "vars": sorted(ds.data_vars), "peak": rss()}))
"""


@pytest.mark.slow
def test_200_speed_sweep_has_stable_memory(tmp_path):
    env = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "parts")], env=env,
                       capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr[-3000:]
    res = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])
    assert res["n"] == 200 and res["ok"] == 200
    rss = res["rss"]
    assert len(rss) == 200
    growth = max(rss[20:]) / rss[19] - 1.0
    assert growth < 0.10, f"RSS grew {100 * growth:.1f} % (from {rss[19] / 2**20:.0f} MiB)"
    assert max(rss + [res["peak"]]) < 2 * 2**30
    assert res["nbytes"] < 10 * 2**20 and "mesh_force" not in res["vars"]
    assert len(list((tmp_path / "parts").glob("speed-*.nc"))) == 200
