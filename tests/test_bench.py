"""``tgear bench --quick --json FILE``: the structure of the report, never the timings.

The bench runs once (in-process through the CLI, on the test run's Taichi runtime)
and the tests check keys, that times are positive and finite, and that the ratio
fields are NumPy time over Taichi time. No timing is asserted: the numbers depend
on the machine and its load.
"""

import json
import math

import pytest

from tgear.app import cli
from tgear.bench.suite import BREAKDOWN_PARTS, SECTIONS, evaluate_targets


def positive(x):
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = cli.main(["bench", "--quick", "--quiet", "--json", str(path)])
    assert rc == 0
    return json.loads(path.read_text()), out.getvalue()


def test_top_level_and_machine(bench):
    result, _ = bench
    assert result["quick"] is True
    assert result["sections"] == list(SECTIONS)
    for key in ("machine", "targets", "wall_s", "taichi_init_s", *SECTIONS):
        assert key in result
    m = result["machine"]
    for key in ("date", "cpu", "cores", "python", "numpy", "scipy", "taichi", "tgear"):
        assert m[key], key
    assert m["cores"] >= 1 and positive(result["wall_s"])


def test_kernel_sections_and_ratios(bench):
    result, _ = bench
    rows = result["mesh"]["rows"]
    assert rows and all(r["points"] > 0 for r in rows)
    for r in rows:
        for key in ("taichi_s", "numpy_s", "taichi_batch16_s", "numpy_batch16_s"):
            assert positive(r[key]), key
        assert r["first_taichi_call_s"] >= 0
        assert r["speedup"] == pytest.approx(r["numpy_s"] / r["taichi_s"])
    rows = result["bearing"]["rows"]
    assert {(r["n"], r["model"]) for r in rows} == {(4, "aligned"), (4, "tilted"),
                                                    (64, "aligned"), (64, "tilted")}
    for r in rows:
        assert positive(r["taichi_s"]) and positive(r["numpy_s"])
        assert r["speedup"] == pytest.approx(r["numpy_s"] / r["taichi_s"])
    assert all(v >= 0 for v in result["bearing"]["compile_s"].values())


def test_step_sweep_profile(bench):
    result, _ = bench
    rows = result["step"]["rows"]
    assert {(r["model"], r["bearing_model"]) for r in rows} == {
        (m, b) for m in ("paper_spur", "paper_helical") for b in ("linear", "nonlinear")}
    for r in rows:
        for be in ("taichi", "numpy"):
            assert positive(r[f"{be}_us_per_step"])
            assert r[f"{be}_newton_iterations_per_step"] >= 1   # the mesh is always nonlinear
            assert r[f"{be}_run_overhead_ms"] >= 0 and positive(r[f"{be}_first_run_s"])
        assert r["speedup"] == pytest.approx(r["numpy_us_per_step"] / r["taichi_us_per_step"])
        # the compiled steps of one speed (simulate(engine="compiled")) apply to every row
        assert "compiled_not_applicable" not in r and positive(r["compiled_us_per_step"])
        assert r["compiled_speedup"] == pytest.approx(r["taichi_us_per_step"]
                                                      / r["compiled_us_per_step"])
        assert r["compiled_newton_iterations_per_step"] == pytest.approx(
            r["taichi_newton_iterations_per_step"], rel=0.05)
        assert r["nonlinear_dofs"] > 0 and positive(r["setup_s"])
        assert r["steps_per_mesh"] >= 8 and r["dofs"] > r["nonlinear_dofs"]
    full = {r["structure"]: r for r in rows if (r["model"], r["bearing_model"])
            == ("paper_spur", "nonlinear")}
    assert set(full) == {"full", "reduced 24 kHz"}
    assert full["reduced 24 kHz"]["dofs"] < full["full"]["dofs"]
    sw = result["sweep"]
    assert sw["n_speeds"] == 2 and sw["failed"] == 0
    assert sw["steps_per_speed"] == sw["total_steps"] / sw["n_speeds"] > 0
    for key in ("wall_s", "s_per_speed", "us_per_speed_step", "warmup_s"):
        assert positive(sw[key]), key
    assert set(sw["variants"]) == {"serial", "batch", "serial_reduced", "batch_reduced",
                                   "batch_reduced_numpy"}
    assert sw["variants"]["batch_reduced_numpy"]["engine"] == "numpy"
    for v in sw["variants"].values():
        assert v["failed"] == 0 and positive(v["us_per_speed_step"])
        assert v["us_per_speed_step_stepping"] <= v["us_per_speed_step"]
    # the batch integrates the same scheme: R equal to rounding; the reduction changes
    # the bench's short, unsettled runs (1 transient revolution) by up to ~1 %
    assert sw["variants"]["batch"]["max_rel_diff_R"] < 1e-8
    assert sw["variants"]["batch_reduced"]["max_rel_diff_R"] < 3e-2
    # the compiled steps and their NumPy twin: the same scheme, R equal to rounding
    assert abs(sw["variants"]["batch_reduced_numpy"]["max_rel_diff_R"]
               - sw["variants"]["batch_reduced"]["max_rel_diff_R"]) < 1e-8
    p = result["profile"]
    assert p["top"] and all(e["ncalls"] > 0 and e["tottime_s"] >= 0 for e in p["top"])
    assert positive(p["us_per_step_unprofiled"]) and p["newton_iterations_per_step"] >= 1
    assert sum(p["layers_us_per_step"].values()) == pytest.approx(p["us_per_step_profiled"])
    # the step's parts from the profile of the public call: today's solver shows them all
    b = p["breakdown_us_per_step"]
    assert set(b) == set(BREAKDOWN_PARTS) | {"total"} and p["breakdown_missing"] == []
    assert b["total"] == pytest.approx(p["us_per_step_profiled"])
    assert all(b[k] >= 0 for k in BREAKDOWN_PARTS[:-1]) and positive(b["driver_and_matvecs"])
    assert p["calls_per_step"]["forces"] >= 1 and positive(p["calls_per_step"]["forces_launch"])
    st = result["startup"]
    for run in (st["first_run"], st["warm_median"]):
        assert positive(run["ready_s"])
        assert run["ready_s"] == pytest.approx(run["interpreter_s"] + run["import_s"]
                                               + run["model_static_kernels_s"], abs=1e-6)
        assert positive(run["first_step_s"])
        assert run["to_first_step_s"] == pytest.approx(run["ready_s"] + run["first_step_s"],
                                                       abs=1e-6)


def test_targets_and_table(bench):
    result, stdout = bench
    names = [t["name"] for t in result["targets"]]
    assert "paper_spur nonlinear time step (Taichi): µs" in names
    for t in result["targets"]:
        assert positive(t["value"]) and isinstance(t["met"], bool)
    assert "paper_spur nonlinear time step (compiled steps): µs" in {
        t["name"] for t in result["targets"]}
    for text in ("Mesh contact kernel", "Bearing kernels", "Full time step", "Sweep:",
                 "Profile:", "Start-up", "Targets:", "speed-up"):
        assert text in stdout


def test_targets_from_a_synthetic_result():
    result = {"mesh": {"rows": [{"points": 99, "speedup": 0.5}, {"points": 9999, "speedup": 4.0}]},
              "bearing": {"rows": [{"n": 4096, "model": "tilted", "speedup": 2.0},
                                   {"n": 64, "model": "aligned", "speedup": 9.0}]},
              "step": {"rows": [{"model": "paper_spur", "bearing_model": "nonlinear",
                                 "speedup": 2.0, "taichi_us_per_step": 120.0}]}}
    met = {t["name"]: t["met"] for t in evaluate_targets(result)}
    assert met == {"mesh kernel 9999 points: speed-up": True,
                   "mesh kernel 99 points: speed-up": False,
                   "bearing kernel 4096 states tilted: speed-up": False,
                   "paper_spur nonlinear time step: speed-up": True,
                   "paper_spur nonlinear time step (Taichi): µs": True}


def test_unknown_section_is_bad_input(capsys):
    assert cli.main(["bench", "--only", "mesh,nope"]) == 2
    assert "nope" in capsys.readouterr().err


def test_step_drops_compiled_steps_that_stop(monkeypatch):
    """Compiled steps that stop in the timed repeats (the driver reran: not their
    time) leave the row without a compiled time and say why; the driver's time
    is kept. Steps are faked: only the set-up runs."""
    from types import SimpleNamespace
    import tgear.bench.suite as tb
    calls = {"compiled": 0}

    def fake(setup, n, engine="python"):
        if engine == "compiled":
            calls["compiled"] += 1
            if calls["compiled"] > 1:
                raise ValueError("engine 'compiled' gave 'python (stopped)'")
        return n * 1e-6, SimpleNamespace(newton_iterations=n, steps=n)
    monkeypatch.setattr(tb, "_run_steps", fake)
    out = tb.bench_step(models=("paper_spur",), bearing_models=("nonlinear",), reduced=(),
                        backends=("taichi", "compiled"), n_steps=32, n_short=8, repeats=2,
                        steps_per_mesh=16)
    (row,) = out["rows"]
    assert row["compiled_not_applicable"] == "engine 'compiled' gave 'python (stopped)'"
    assert "compiled_us_per_step" not in row and "compiled_speedup" not in row
    assert row["taichi_us_per_step"] == pytest.approx(1.0)
    assert calls["compiled"] == 2


def test_profile_parts_tolerate_renamed_functions():
    """The step's parts are read from cProfile entries by function name; a part whose
    functions the profile does not show reads None and is listed, nothing fails."""
    from tgear.bench.suite import _breakdown, _profile_parts
    stats = {("/x/tgear/dynamics/setup.py", 1, "__call__"): (2, 2, 0.001, 0.004, {}),
             ("/x/kernels/forces.py", 9, "launch"): (2, 2, 0.001, 0.003, {}),
             ("/x/tgear/dynamics/integrator.py", 5, "_factorise_v2"): (1, 1, 0.002, 0.002, {})}
    cum, calls, missing = _profile_parts(stats, steps=2)
    assert missing == ["tangent", "newton_factorise", "record_transmission_error"]
    assert cum == pytest.approx({"forces": 2000.0, "forces_launch": 1500.0})
    assert calls == {"forces": 1.0, "forces_launch": 1.0}
    b = _breakdown(cum, total=5000.0)
    assert b["forces_python"] == pytest.approx(500.0) and b["tangent"] is None
    assert b["driver_and_matvecs"] == pytest.approx(3000.0) and b["total"] == 5000.0
