"""Headless benchmark harness: ``tgear bench`` (no plotting; docs/architecture.md §7).

Sections (``only``):

* ``mesh`` — the mesh contact kernel vs its NumPy twin at 10², 10³, 10⁴, 10⁵
  contact points (wraps :func:`tgear.bench.mesh.bench_mesh`);
* ``bearing`` — the short-bearing kernels vs their twins at 4, 64, 4096 states,
  aligned and tilted (wraps :func:`tgear.bench.bearing.bench_bearing`);
* ``step`` — the full time step of the paper's spur and helical models at the
  config's time step (Newmark predictor, linear solve, Newton iterations with
  the contact algorithm, the recording), linear and nonlinear bearings, the
  spur nonlinear case also on the reduced structure, ``backend="taichi"`` vs
  ``"numpy"`` with the one-speed driver, and the Taichi kernels on the compiled
  steps (``simulate(engine="compiled")``): µs per step and Newton iterations per
  step;
* ``sweep`` — a nonlinear speed sweep of the paper's spur model: wall time, s per
  speed, µs per speed-step, one speed at a time and in lock-step batches, on the
  full and the Craig–Bampton reduced structure, in one process or two
  (``SWEEP_VARIANTS``), at the config's time step;
* ``steady`` — steps to the steady state, transient against shooting
  (``solver.steady_state``, :mod:`tgear.dynamics.periodic`) at a few speeds of the paper's
  spur model without imbalance (mesh-periodic) and with the pinion's only
  (revolution-periodic): steps before the record, wall time, ΔR, ΔRMS;
* ``profile`` — where a spur nonlinear Taichi step goes: cProfile of a run through
  the public entry point, its top entries, own time per layer and the cumulative
  time of the step's parts (found by their function names, :data:`PROFILE_PARTS`);
* ``startup`` — a fresh process from the interpreter start to the end of the first
  time step (import, model, static solution, Taichi kernels from the offline
  cache, the step with the forces kernel's first launch), as ``tgear run`` does it:
  the first (possibly cold) and the warm runs.

Only public entry points are timed (``setup_dynamics``, ``run_one_speed`` of
:mod:`tgear.runs.sweep` with either engine, ``run_dynamics``, ``sweep``, the
kernels' own functions): nothing of the solver is patched or imported privately,
so the bench keeps working while the solver's internals change; the step's parts
come from cProfile. The bench runs BLAS on one thread, as ``simulate`` does
(:mod:`tgear.blas`).

Timings are medians over repeats after a warm-up; first calls (Taichi compilation
or its offline cache, the first run of a set-up) are reported apart. µs per step
is the slope between a short and a long run of the same set-up, so that the
per-run costs (factorisation of the Newmark matrix, initial acceleration) are
reported apart as ``run_overhead_ms``. Ratio fields (``speedup``) are the NumPy
time over the Taichi time: > 1 means the kernel is faster than its twin.

The result is a plain dict (JSON-serialisable): ``machine``, one entry per
section, ``targets`` (the performance targets with the measured value and
whether it is met). :func:`format_report` renders it as Markdown tables.
Numbers depend on the machine and its load: no assertion here.
"""

from __future__ import annotations

import cProfile
import datetime
import json
import os
import platform
import pstats
import statistics
import sys
import time

import numpy as np

from tgear.blas import blas_threads, one_blas_thread

__all__ = ["SECTIONS", "run_bench", "bench_step", "bench_sweep", "bench_startup", "profile_step",
           "machine_info", "evaluate_targets", "format_report", "write_json"]

SECTIONS = ("mesh", "bearing", "step", "sweep", "steady", "profile", "startup")
STEP_MODELS = ("paper_spur", "paper_helical")
REDUCED_STEP = (("paper_spur", "nonlinear", 24e3),)
"""(model, bearing model, reduction cutoff Hz) rows of the step bench run again on the
reduced structure."""
SWEEP_SPEEDS = (1000.0, 8000.0)   # rpm, the paper spur config's [sweep] range


# --------------------------------------------------------------------------- machine

def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(dist: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def machine_info() -> dict:
    """CPU model, cores, load, Python and library versions, date (UTC, ISO 8601)."""
    from tgear.version import __version__
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        usable = os.cpu_count()
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        load = None
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "load_average_1_5_15min": load,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": _version("scipy"),
        "taichi": _version("taichi"),
        "tgear": __version__,
        "blas_threads": blas_threads(),
    }


# --------------------------------------------------------------------------- helpers

def _model(name):
    from tgear.config import load_config
    from tgear.model.assembly import build_model
    return build_model(load_config(name))


def _run_steps(setup, n_steps, engine="python"):
    """Exactly ``n_steps`` recorded steps (no transient) of one speed with the
    one-speed driver or the compiled steps (``engine``: the public
    :func:`tgear.runs.sweep.run_one_speed`, what ``simulate`` runs after its
    set-up), BLAS on one thread as in ``simulate``; (seconds, traj). The
    trajectory tells the steps taken and the Newton iterations."""
    from tgear.runs.sweep import run_one_speed
    per_rev = setup.model.gear_pair.z1 * setup.steps_per_mesh
    t = time.perf_counter()
    with one_blas_thread():
        traj, used = run_one_speed(setup, engine, dict(record_revolutions=n_steps / per_rev,
                                                       max_transient_revolutions=0))
    if used != engine:   # the compiled steps stopped and the driver reran: not their time
        raise ValueError(f"engine {engine!r} gave {used!r}")
    return time.perf_counter() - t, traj


def _nearest(rows, key, value):
    return min(rows, key=lambda r: abs(np.log(r[key] / value))) if rows else None


# --------------------------------------------------------------------------- sections

def bench_mesh_section(quick: bool = False) -> dict:
    """:func:`tgear.bench.mesh.bench_mesh` at 10²…10⁵ points (10² when quick)."""
    from tgear.bench.mesh import bench_mesh
    sizes = (1e2,) if quick else (1e2, 1e3, 1e4, 1e5)
    return bench_mesh(sizes)


def bench_bearing_section(quick: bool = False, repeats: int = 5) -> dict:
    """:func:`tgear.bench.bearing.bench_bearing` at 4, 64, 4096 states (4, 64 when quick)."""
    from tgear.bench.bearing import bench_bearing
    sizes = (4, 64) if quick else (4, 64, 4096)
    return bench_bearing(sizes, repeats=2 if quick else repeats)


@one_blas_thread()
def bench_step(models=STEP_MODELS, bearing_models=("linear", "nonlinear"),
               backends=("taichi", "numpy", "compiled"), *, speed_rpm=None, n_steps=416,
               n_short=16, repeats=5, steps_per_mesh=None, reduced=REDUCED_STEP) -> dict:
    """µs per full time step of the paper's models, Taichi vs NumPy-twin kernels.

    For each model and bearing model, ``setup_dynamics`` once (timed as ``setup_s``:
    static solution, linearisation, loads), then once per backend on that static
    solution (``setup_dynamics(backend=, static=)``); for each backend a first run of
    ``n_short + n_steps`` steps (``first_run_s``: compilation or the offline cache
    on the first Taichi use; Newton iterations per step from its trajectory), then ``repeats``
    pairs of runs of ``n_short`` and ``n_short + n_steps`` steps: µs per step is
    the median slope (``_min``: the smallest, a guide on a loaded machine),
    ``run_overhead_ms`` the per-run cost left at zero steps. The
    backends' repeats are interleaved so that a change of load hits both.
    "compiled" (a pseudo-backend) is the Taichi kernels with the compiled steps
    (``simulate(engine="compiled")``, :mod:`tgear.dynamics.march`): ``compiled_first_run_s``
    holds its kernel's first launch in the process's first row, and
    ``compiled_speedup`` is the one-speed driver's (Taichi) time over its own; a
    row where the compiled steps do not apply or stop (the driver reran) has none
    and says why in ``compiled_not_applicable``.
    The speed is the config's operating speed unless given; the step is the
    config's (``solver.steps_per_mesh`` with its time-step bound) unless
    ``steps_per_mesh`` is given. ``reduced``: (model, bearing model, cutoff Hz)
    rows run again on the Craig–Bampton reduced structure
    (``solver.reduction_cutoff_kHz``); each row's ``structure`` says which. BLAS
    runs on one thread.
    """
    from tgear.dynamics.setup import setup_dynamics
    rows = []
    cases = [(name, bm, None) for name in models for bm in bearing_models]
    cases += [(name, bm, cut) for name, bm, cut in reduced if name in models and bm in bearing_models]
    built = {}
    for name, bm, cutoff in cases:
        model = built.get(name) or built.setdefault(name, _model(name))
        speed = float(speed_rpm or model.config.operating.speed)
        row = {"model": name, "bearing_model": bm, "speed_rpm": speed,
               "structure": "full" if cutoff is None else f"reduced {cutoff / 1e3:g} kHz",
               "timed_steps": n_steps}
        kw = dict(bearing_model=bm, steps_per_mesh=steps_per_mesh,
                  reduction_cutoff_hz=cutoff or 0)
        t = time.perf_counter()
        base = setup_dynamics(model, speed, backend="numpy" if backends[0] == "numpy"
                              else "taichi", **kw)
        row["setup_s"] = time.perf_counter() - t
        row["steps_per_mesh"] = int(base.steps_per_mesh)
        row["nonlinear_dofs"] = int(len(base.nl_dofs))
        row["dofs"] = int(base.M.shape[0])
        setups = {be: setup_dynamics(model, speed, static=base.static, **kw,
                                     backend="taichi" if be == "compiled" else be)
                  for be in backends}

        def run(be, n):
            """_run_steps of ``be``; None where the compiled steps do not apply
            (ConfigError) or stop (_run_steps): ``be`` is dropped, the reason kept."""
            try:
                return _run_steps(setups[be], n, "compiled" if be == "compiled" else "python")
            except ValueError as exc:
                if be != "compiled":
                    raise
                row["compiled_not_applicable"] = str(exc)
                del setups[be]
                return None

        for be in list(setups):
            done = run(be, n_short + n_steps)
            if done is None:
                continue
            first, traj = done
            row[f"{be}_first_run_s"] = first
            row[f"{be}_newton_iterations_per_step"] = traj.newton_iterations / max(traj.steps, 1)
        slopes = {be: [] for be in backends}
        shorts = {be: [] for be in backends}
        for _ in range(repeats):  # backends interleaved: a change of load hits both
            for be in list(setups):
                short = run(be, n_short)
                long_ = run(be, n_short + n_steps) if short is not None else None
                if long_ is None:
                    continue
                t_short, t_long = short[0], long_[0]
                shorts[be].append(t_short)
                slopes[be].append((t_long - t_short) / n_steps)
        for be in setups:
            per_step = statistics.median(slopes[be])
            if not per_step > 0:
                # load noise can swamp a short run's difference (--quick): fall back
                # to the plain mean over the long runs, an upper bound
                per_step = statistics.median(shorts[be]) / n_short
                slopes[be] = [per_step]
            row[f"{be}_us_per_step"] = per_step * 1e6
            row[f"{be}_us_per_step_min"] = min(slopes[be]) * 1e6
            row[f"{be}_run_overhead_ms"] = max(
                statistics.median(shorts[be]) - n_short * per_step, 0.0) * 1e3
        if "taichi" in setups and "numpy" in setups:
            row["speedup"] = row["numpy_us_per_step"] / row["taichi_us_per_step"]
        if "taichi" in setups and "compiled" in setups:
            row["compiled_speedup"] = row["taichi_us_per_step"] / row["compiled_us_per_step"]
        rows.append(row)
    return {"rows": rows, "note": "µs per step = slope between runs of n_short and "
            "n_short + timed_steps steps (Newmark predictor, linear solve, Newton with the "
            "contact algorithm, recording); run_overhead_ms = factorisation and set-up of a run"}


_STARTUP = r"""
import json, sys, time
t0 = float(sys.argv[1])
t_py = time.time()
import tgear, tgear.app.cli   # what `tgear run` imports before it computes
t_import = time.time()
from tgear.blas import one_blas_thread   # as simulate runs them
from tgear.dynamics.run import run_dynamics
from tgear.dynamics.setup import setup_dynamics
model = tgear.build_model(tgear.load_config("paper_spur"))
with one_blas_thread():
    setup = setup_dynamics(model, 3000.0, bearing_model="nonlinear")
t_ready = time.time()
with one_blas_thread():
    run_dynamics(setup, record_revolutions=1.0 / (model.gear_pair.z1 * setup.steps_per_mesh),
                 max_transient_revolutions=0)
t_step = time.time()
print("RESULT", json.dumps({"interpreter_s": t_py - t0, "import_s": t_import - t_py,
                            "model_static_kernels_s": t_ready - t_import,
                            "ready_s": t_ready - t0, "first_step_s": t_step - t_ready,
                            "to_first_step_s": t_step - t0}))
"""


def bench_startup(repeats: int = 3) -> dict:
    """Seconds from launching a fresh Python process to the first time step of the
    paper spur model (``tgear run``'s path), each run in its own process: the
    first run (cold when the Taichi offline cache is empty) and the median of the
    warm ones. ``ready_s``: to the end of the set-up (import, model, static
    solution and its kernels); ``to_first_step_s``: to the end of the first time
    step (``first_step_s``: the step's set-up, the forces kernel's first launch and
    the step)."""
    import subprocess
    env = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")
    runs = []
    for _ in range(1 + max(int(repeats), 1)):
        t0 = time.time()
        p = subprocess.run([sys.executable, "-c", _STARTUP, repr(t0)], env=env,
                           capture_output=True, text=True, timeout=600)
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
        if p.returncode or not line:
            raise RuntimeError(f"startup benchmark failed: {p.stderr[-2000:]}")
        runs.append(json.loads(line[-1][7:]))
    warm = runs[1:]
    med = {k: statistics.median(r[k] for r in warm) for k in warm[0]}
    return {"first_run": runs[0], "warm_median": med, "warm_runs": len(warm)}


SWEEP_VARIANTS = (("serial", 0, None, 1, "auto"), ("batch", 16, None, 1, "auto"),
                  ("serial_reduced", 0, 24e3, 1, "auto"),
                  ("batch_reduced_numpy", 32, 24e3, 1, "numpy"),
                  ("batch_reduced", 32, 24e3, 1, "auto"))
"""(name, batch size (0: one speed at a time), reduction cutoff in Hz or None, worker
processes (1: this process; more: a spawn process pool, each worker sweeping its
chunks of speeds: 2 chunks per worker), the batch's engine ("auto": the compiled
steps, :mod:`tgear.dynamics.march`; "numpy": their NumPy twin)). Worker processes
are left out since the steps are compiled: each worker would load the compiled
kernel again (a long first launch even from a warm cache) and the kernel
already uses the machine's cores."""


def bench_sweep(n_speeds=32, *, config="paper_spur", speed_range=SWEEP_SPEEDS,
                steps_per_mesh=None, max_transient_revolutions=1, record_revolutions=1,
                variants=SWEEP_VARIANTS) -> dict:
    """Wall time of a nonlinear speed sweep (``tgear.runs.sweep.sweep``) in the
    ``variants``: one speed at a time or lock-step batches (``batch=``), on the
    full structure or its Craig–Bampton reduction (``solver.reduction_cutoff_kHz``),
    in this process or on a pool of worker processes (``executor=``). The step is
    the config's (``solver.steps_per_mesh`` and its time-step bound, so more steps
    per mesh period at low speed) unless ``steps_per_mesh`` is given.

    A short run at the first speed first (``warmup_s``: compilation, caches) is
    timed apart. ``us_per_speed_step`` is a sweep's wall time over all time steps
    of all speeds (each speed's steps from its ``time_steps_per_mesh``), so it
    includes each speed's static solution and linearisation (and, with workers,
    their start-up). ``setup_s_per_speed`` (static solution, linearisation,
    reduction; the median of 3 speeds) is timed apart, and
    ``us_per_speed_step_stepping`` is the wall time less the set-ups (shared by
    the workers; the workers' start-up stays in) over the steps. The first variant's numbers are also the
    section's top-level fields; ``speedup`` of a variant is the first variant's
    wall time over its own, and ``max_rel_diff_R`` its largest relative
    difference of R from the first's.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from tgear.dynamics.setup import setup_dynamics
    from tgear.model.assembly import build_model
    from tgear.runs.sweep import sweep
    model = _model(config)
    speeds = np.linspace(*speed_range, n_speeds)
    opts = dict(steps_per_mesh=steps_per_mesh, max_transient_revolutions=max_transient_revolutions,
                record_revolutions=record_revolutions, critical_speeds=False)
    t = time.perf_counter()
    _run_steps(setup_dynamics(model, speeds[0], steps_per_mesh=steps_per_mesh), 16)
    if any(v[1] and v[4] != "python" for v in variants):   # the compiled steps' kernel
        from tgear.dynamics.run import run_batch
        run_batch([setup_dynamics(model, speeds[0], steps_per_mesh=steps_per_mesh)],
                  max_transient_revolutions=0.01, record_revolutions=0.01)
    warm = time.perf_counter() - t
    z1 = model.gear_pair.z1
    rows, base = {}, None
    for name, batch, cutoff, workers, engine in variants:
        m = model if cutoff is None else build_model(model.config.with_overrides(
            {"solver.reduction_cutoff_kHz": cutoff / 1e3}))
        kw = dict(opts, batch=batch, engine=None if engine == "auto" else engine) if batch \
            else dict(opts)
        pool = None
        if workers > 1:
            pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            kw["executor"] = pool
        try:
            t = time.perf_counter()
            ds = sweep(m, speeds, "nonlinear", **kw)
            wall = time.perf_counter() - t
        finally:
            if pool is not None:
                pool.shutdown(cancel_futures=True)
        ok = ds.status.values == "ok"
        revs = ds.transient_revolutions.values[ok] + record_revolutions
        steps = np.rint(revs * z1 * ds.time_steps_per_mesh.values[ok]).astype(int)
        total = int(steps.sum())
        R = ds.dynamic_coefficient.values
        setup = []
        for v in speeds[:: max(1, n_speeds // 3)][:3]:
            t = time.perf_counter()
            setup_dynamics(m, v, steps_per_mesh=steps_per_mesh)
            setup.append(time.perf_counter() - t)
        setup_s = statistics.median(setup)
        row = {"batch": int(batch), "reduction_cutoff_hz": cutoff, "workers": int(workers),
               "engine": engine if batch else None,
               "failed": int((~ok).sum()),
               "steps_per_speed": float(statistics.median(steps)) if len(steps) else 0,
               "total_steps": total, "wall_s": wall, "s_per_speed": wall / n_speeds,
               "us_per_speed_step": wall / max(total, 1) * 1e6,
               "setup_s_per_speed": setup_s,
               "us_per_speed_step_stepping": max(wall - n_speeds * setup_s / workers, 0.0)
               / max(total, 1) * 1e6}
        if base is None:
            base = (wall, R)
        row["speedup"] = base[0] / wall
        row["max_rel_diff_R"] = float(np.nanmax(np.abs(R / base[1] - 1)))
        rows[name] = row
    first = rows[variants[0][0]]
    return {"config": config, "bearing_model": "nonlinear", "n_speeds": int(n_speeds),
            "speed_min_rpm": float(speeds[0]), "speed_max_rpm": float(speeds[-1]),
            "steps_per_mesh": steps_per_mesh or "config",
            "max_transient_revolutions": max_transient_revolutions,
            "record_revolutions": record_revolutions, "warmup_s": warm,
            **{k: first[k] for k in ("failed", "steps_per_speed", "total_steps", "wall_s",
                                     "s_per_speed", "us_per_speed_step")},
            "variants": rows}


def _layer(key) -> str:
    """The layer of a cProfile entry: Taichi launch (C++), Taichi Python, linear
    algebra (NumPy/SciPy linalg), tgear Python (tgear/ and kernels/), other."""
    file, _, func = key
    if "launch_kernel" in func and file == "~":
        return "taichi_launch_cpp"
    if "taichi" in file:
        return "taichi_python"
    if "linalg" in file or "lu_solve" in func or "_lu_solve" in func:
        return "dense_linear_algebra"
    if "/tgear/" in file or "/kernels/" in file:
        return "tgear_python"
    return "other"


#: the parts of a step in the profile's breakdown: (part, the (path fragment, function
#: name) pairs of the profile entries whose cumulative times add up to it). The names
#: are the solver's internal ones: a part whose functions the profile does not show
#: (renamed) reads None and is listed in ``breakdown_missing``; nothing fails.
PROFILE_PARTS = (
    ("forces", (("/dynamics/", "__call__"),)),
    ("forces_launch", (("kernels/forces.py", "launch"), ("reference/forces.py", "launch"))),
    ("tangent", (("/dynamics/", "tangent"),)),
    ("newton_factorise", (("/dynamics/", "_factorise"),)),
    ("record_transmission_error", (("/dynamics/", "transmission_error"),)),
)
BREAKDOWN_PARTS = ("forces_launch", "forces_python", "tangent", "newton_factorise",
                   "record_transmission_error", "driver_and_matvecs")


def _profile_parts(stats, steps) -> tuple[dict, dict, list]:
    """(cumulative µs per step, calls per step, missing parts) of each part of
    :data:`PROFILE_PARTS` in cProfile ``stats`` ({(file, line, function): (cc, nc,
    tt, ct, callers)}) of a run of ``steps`` steps."""
    cum, calls = {}, {}
    for part, names in PROFILE_PARTS:
        hits = [v for (file, _, func), v in stats.items()
                if any(frag in file.replace("\\", "/") and func == name for frag, name in names)]
        if hits:
            cum[part] = sum(v[3] for v in hits) / steps * 1e6
            calls[part] = sum(v[1] for v in hits) / steps
    missing = [part for part, _ in PROFILE_PARTS if part not in cum]
    return cum, calls, missing


def _breakdown(cum, total) -> dict:
    """µs per step of :data:`BREAKDOWN_PARTS` from the parts' cumulative times
    (``forces_python`` = forces − the launch; ``driver_and_matvecs`` = ``total`` −
    the parts found: predictors, dense matvecs, Newton bookkeeping, recording
    buffers); a part not found is None."""
    out = {k: cum.get(k) for k in ("forces_launch", "tangent", "newton_factorise",
                                   "record_transmission_error")}
    out["forces_python"] = (cum["forces"] - cum["forces_launch"]
                            if "forces" in cum and "forces_launch" in cum else None)
    inner = sum(cum.get(k, 0.0) for k in ("forces", "tangent", "newton_factorise",
                                          "record_transmission_error"))
    out["driver_and_matvecs"] = total - inner
    out["total"] = total
    return out


@one_blas_thread()
def profile_step(config="paper_spur", bearing_model="nonlinear", backend="taichi", *,
                 n_steps=832, top=15, repeats=5, steps_per_mesh=None) -> dict:
    """Where a time step goes, from the public entry point alone: after a warm-up run
    (Newton iterations per step from its trajectory) a plain run of ``n_steps``
    steps (``us_per_step_unprofiled``) and a run under cProfile: its top entries by
    own time, own time per layer (:func:`_layer`), and the cumulative µs per step
    and calls per step of the step's parts (``breakdown_us_per_step``,
    ``calls_per_step``: :data:`PROFILE_PARTS`, :func:`_breakdown`; profiled times).
    ``repeats`` is accepted for the callers' symmetry."""
    from tgear.dynamics.setup import setup_dynamics
    model = _model(config)
    speed = float(model.config.operating.speed)
    s = setup_dynamics(model, speed, bearing_model=bearing_model, backend=backend,
                       steps_per_mesh=steps_per_mesh)
    _, warm = _run_steps(s, 64)
    iters = warm.newton_iterations / max(warm.steps, 1)
    plain, _ = _run_steps(s, n_steps)
    prof = cProfile.Profile()
    prof.enable()
    _, traj = _run_steps(s, n_steps)
    prof.disable()
    stats = pstats.Stats(prof).stats  # {(file, line, func): (cc, nc, tt, ct, callers)}
    total = sum(v[2] for v in stats.values())
    layers: dict[str, float] = {}
    for key, v in stats.items():
        layers[_layer(key)] = layers.get(_layer(key), 0.0) + v[2]
    entries = []
    for key, v in sorted(stats.items(), key=lambda kv: -kv[1][2])[:top]:
        file, line, func = key
        short = file if file == "~" else "/".join(file.split("/")[-2:])
        entries.append({"function": f"{short}:{line}({func})", "ncalls": int(v[1]),
                        "tottime_s": v[2], "cumtime_s": v[3],
                        "tottime_us_per_step": v[2] / traj.steps * 1e6})
    cum, calls, missing = _profile_parts(stats, traj.steps)
    return {"config": config, "bearing_model": bearing_model, "backend": backend,
            "speed_rpm": speed, "steps": int(traj.steps),
            "newton_iterations_per_step": iters,
            "us_per_step_unprofiled": plain / n_steps * 1e6,
            "us_per_step_profiled": total / traj.steps * 1e6,
            "layers_us_per_step": {k: v / traj.steps * 1e6 for k, v in
                                   sorted(layers.items(), key=lambda kv: -kv[1])},
            "top": entries, "breakdown_us_per_step": _breakdown(cum, total / traj.steps * 1e6),
            "calls_per_step": calls, "breakdown_missing": missing}


# --------------------------------------------------------------------------- targets

def evaluate_targets(result: dict) -> list:
    """The performance targets against what ``result`` measured (those it has)."""
    out = []

    def add(name, target, value, ok):
        out.append({"name": name, "target": target, "value": value, "met": bool(ok)})

    mesh = result.get("mesh", {}).get("rows", [])
    for size, goal, text in ((1e4, 3.0, "≥ 3× the twin at 10⁴ points"),
                             (1e2, 1.0, "no slower than the twin at the model's size (10² points)")):
        r = _nearest(mesh, "points", size)
        if r is not None and abs(np.log10(r["points"] / size)) < 0.5:
            add(f"mesh kernel {r['points']} points: speed-up", text, r["speedup"],
                r["speedup"] >= goal)
    bearing = result.get("bearing", {}).get("rows", [])
    for r in bearing:
        if r["speedup"] is None:
            continue
        if r["n"] >= 4096:
            add(f"bearing kernel {r['n']} states {r['model']}: speed-up", "≥ 3× the twin",
                r["speedup"], r["speedup"] >= 3.0)
        elif r["n"] <= 4:
            add(f"bearing kernel {r['n']} states {r['model']}: speed-up",
                "no slower than the twin (the model's size)", r["speedup"], r["speedup"] >= 1.0)
    for r in result.get("step", {}).get("rows", []):
        structure = r.get("structure", "full")
        suffix = "" if structure == "full" else f" ({structure})"
        if "speedup" in r:
            add(f"{r['model']} {r['bearing_model']} time step{suffix}: speed-up",
                "no slower than the NumPy-twin kernels", r["speedup"], r["speedup"] >= 1.0)
        if r["model"] == "paper_spur" and r["bearing_model"] == "nonlinear" \
                and "taichi_us_per_step" in r:
            inner = "Taichi" if structure == "full" else f"Taichi, {structure}"
            steps = f" ({r['steps_per_mesh']} steps per mesh)" if "steps_per_mesh" in r else ""
            add(f"paper_spur nonlinear time step ({inner}): µs", f"≤ 150 µs per time step{steps}",
                r["taichi_us_per_step"], r["taichi_us_per_step"] <= 150.0)
            if "compiled_us_per_step" in r:
                inner = "compiled steps" + ("" if structure == "full" else f", {structure}")
                add(f"paper_spur nonlinear time step ({inner}): µs",
                    f"≤ 150 µs per time step{steps}", r["compiled_us_per_step"],
                    r["compiled_us_per_step"] <= 150.0)
    for name, v in result.get("sweep", {}).get("variants", {}).items():
        if v["batch"]:
            add(f"sweep, {name}: µs per speed-step", "≤ 40 µs per speed-step (32 speeds)",
                v["us_per_speed_step"], v["us_per_speed_step"] <= 40.0)
    st = result.get("startup")
    if st:
        first = st["warm_median"]["to_first_step_s"]
        add("start-up to the first time step, warm Taichi cache: s", "≤ 3 s", first, first <= 3.0)
    return out


# --------------------------------------------------------------------------- driver

STEADY_SPEEDS = (2000.0, 4000.0, 6000.0)
STEADY_CASES = (("mesh-periodic", {"operating.imbalance_pinion_mm": 0.0,
                                   "operating.imbalance_gear_mm": 0.0}),
                ("revolution-periodic", {"operating.imbalance_gear_mm": 0.0}))


def bench_steady(speeds=STEADY_SPEEDS, *, cases=STEADY_CASES, steps_per_mesh=None,
                 reduction_cutoff_hz=24e3, record_revolutions=1.0) -> dict:
    """Steps and wall time to reach the steady state, ``steady_state`` =
    "transient" against "periodic" (shooting), one speed at a time on the paper
    spur model (reduced structure, ``steps_per_mesh``; None: the config's, with
    its time-step bound), for each case of ``cases`` (config overrides), after a
    warm-up run (kernel compilation). ``steps_ratio``: the transient's steps before
    the record over the shooting's; ``speedup``: the transient's wall time (set-up
    excluded, record included) over the shooting's; ``rel_diff_R`` / ``_rms``:
    the shooting's R and bearing RMS against the transient's."""
    from tgear.dynamics.run import run_dynamics
    from tgear.dynamics.setup import setup_dynamics
    from tgear.model.assembly import build_model
    from tgear.analysis.signals import dynamic_coefficient, rms
    base = _model("paper_spur")
    out = {"steps_per_mesh": steps_per_mesh, "reduction_cutoff_hz": reduction_cutoff_hz,
           "record_revolutions": record_revolutions, "cases": {}}
    _run_steps(setup_dynamics(base, speeds[0], steps_per_mesh=16,
                              reduction_cutoff_hz=reduction_cutoff_hz), 16)
    for name, over in cases:
        model = build_model(base.config.with_overrides(over))
        rows = []
        for v in speeds:
            s = setup_dynamics(model, v, steps_per_mesh=steps_per_mesh,
                               reduction_cutoff_hz=reduction_cutoff_hz)
            row = {"speed_rpm": float(v), "steps_per_mesh": s.steps_per_mesh}
            per_rev = model.gear_pair.z1 * s.steps_per_mesh
            res = {}
            for mode in ("transient", "periodic"):
                t = time.perf_counter()
                traj = run_dynamics(s, record_revolutions=record_revolutions, steady_state=mode)
                row[f"{mode}_wall_s"] = time.perf_counter() - t
                row[f"{mode}_steps_before_record"] = int(round(traj.transient_revolutions * per_rev))
                res[mode] = (dynamic_coefficient(np.array([traj.mesh_force_peak]),
                                                 s.static.mesh_force), rms(traj.bearing_force))
                if traj.periodic is not None:
                    row["periods"] = traj.periodic.periods
                    row["converged"] = bool(traj.periodic.converged)
            row["steps_ratio"] = row["transient_steps_before_record"] / max(
                row["periodic_steps_before_record"], 1)
            row["speedup"] = row["transient_wall_s"] / row["periodic_wall_s"]
            row["rel_diff_R"] = float(res["periodic"][0] / res["transient"][0] - 1)
            row["rel_diff_rms"] = float(np.max(np.abs(res["periodic"][1] / res["transient"][1] - 1)))
            rows.append(row)
        out["cases"][name] = rows
    return out


@one_blas_thread()
def run_bench(only=SECTIONS, *, quick=False, repeats=None, log=None) -> dict:
    """Run the sections in ``only``; ``quick`` for small sizes and few repeats
    (BLAS on one thread throughout).

    ``log(text)`` receives one line per section (progress); the result is
    described in the module docstring.
    """
    unknown = set(only) - set(SECTIONS)
    if unknown:
        raise ValueError(f"unknown bench sections {sorted(unknown)}: allowed {', '.join(SECTIONS)}")
    from tgear.kernels.runtime import ensure_taichi
    log = log or (lambda text: None)
    reps = int(repeats or (1 if quick else 5))
    t_all = time.perf_counter()
    t = time.perf_counter()
    ensure_taichi()
    result = {"machine": machine_info(), "quick": bool(quick), "repeats": reps,
              "sections": [s for s in SECTIONS if s in only],
              "taichi_init_s": time.perf_counter() - t}
    jobs = {
        "mesh": lambda: bench_mesh_section(quick),
        "bearing": lambda: bench_bearing_section(quick, max(reps, 2)),
        "step": lambda: bench_step(n_steps=32 if quick else 416, n_short=8 if quick else 16,
                                   repeats=reps),
        "sweep": lambda: bench_sweep(2, steps_per_mesh=16) if quick else bench_sweep(32),
        "steady": lambda: bench_steady(STEADY_SPEEDS[1:2] if quick else STEADY_SPEEDS,
                                       steps_per_mesh=16 if quick else None),
        "profile": lambda: profile_step(n_steps=64 if quick else 832, repeats=max(reps, 3)),
        "startup": lambda: bench_startup(1 if quick else 3),
    }
    for name in result["sections"]:
        log(f"bench: {name} ...")
        t = time.perf_counter()
        result[name] = jobs[name]()
        result[name]["section_wall_s"] = time.perf_counter() - t
    result["targets"] = evaluate_targets(result)
    result["wall_s"] = time.perf_counter() - t_all
    return result


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def write_json(result: dict, path) -> None:
    """``result`` as indented JSON (NumPy scalars converted)."""
    with open(path, "w") as fh:
        json.dump(_plain(result), fh, indent=1)
        fh.write("\n")


# --------------------------------------------------------------------------- tables

def _f(x, fmt=".3g", none="—") -> str:
    return none if x is None else format(x, fmt)


def format_report(result: dict) -> str:
    """Markdown tables of :func:`run_bench`'s result."""
    m = result["machine"]
    lines = [f"tgear {m['tgear']} bench{' (quick)' if result.get('quick') else ''}, {m['date']}",
             f"{m['cpu']}, {m['cores']} cores ({m['usable_cores']} usable), load "
             f"{m['load_average_1_5_15min']}; Python {m['python']}, NumPy {m['numpy']}, "
             f"SciPy {m['scipy']}, Taichi {m['taichi']}",
             f"Taichi init {result['taichi_init_s']:.2f} s; medians of {result['repeats']} repeats "
             "after a warm-up", ""]
    if "mesh" in result:
        lines += ["Mesh contact kernel (paper helical mesh, K_M included), µs per evaluation:", "",
                  "| points | Taichi | NumPy twin | speed-up | serial | parallel | Taichi ×16 "
                  "| twin ×16 | first call (s) |",
                  "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for r in result["mesh"]["rows"]:
            lines.append(
                f"| {r['points']} | {r['taichi_s'] * 1e6:.3g} | {r['numpy_s'] * 1e6:.3g} "
                f"| {r['speedup']:.2f}× | {r['taichi_serial_s'] * 1e6:.3g} "
                f"| {r['taichi_parallel_s'] * 1e6:.3g} | {r['taichi_batch16_s'] * 1e6:.3g} "
                f"| {r['numpy_batch16_s'] * 1e6:.3g} | {r['first_taichi_call_s']:.3f} |")
        lines.append("")
    if "bearing" in result:
        b = result["bearing"]
        lines += [f"Bearing kernels (the paper's 4 bearings; tilted grid {b['n_theta']}×{b['n_z']}), "
                  "µs per call:", "",
                  "| states | model | Taichi | NumPy twin | speed-up | Taichi eval/s |",
                  "| ---: | --- | ---: | ---: | ---: | ---: |"]
        for r in b["rows"]:
            sp = "—" if r["speedup"] is None else f"{r['speedup']:.2f}×"
            tn = "—" if r["numpy_s"] is None else f"{r['numpy_s'] * 1e6:.3g}"
            lines.append(f"| {r['n']} | {r['model']} | {r['taichi_s'] * 1e6:.3g} | {tn} | {sp} "
                         f"| {r['taichi_eval_per_s']:.3g} |")
        lines += ["", f"Packed launch (4 bearings, aligned): BearingBatch.evaluate "
                  f"{b['hot_path_us']:.1f} µs, bearing.force_many "
                  f"{b['force_many_4_bearings_us']:.1f} µs, "
                  f"kernel call {b['kernel_call_4_bearings_us']:.1f} µs; first calls (s): "
                  + ", ".join(f"{k} {v:.3f}" for k, v in b["compile_s"].items()), ""]
    if "step" in result:
        rows = result["step"]["rows"]
        lines += [f"Full time step (the config's step, {rows[0]['timed_steps']} timed steps), "
                  "µs per step:", "",
                  "| model | bearings | structure (DOFs) | steps/mesh | s DOFs | Taichi "
                  "| NumPy twin | speed-up | compiled steps | Newton it./step "
                  "| run overhead (ms) | first run (s) |",
                  "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
                  "| ---: |"]
        for r in rows:
            g = r.get
            its = g("taichi_newton_iterations_per_step", g("numpy_newton_iterations_per_step"))
            lines.append(
                f"| {r['model']} @ {r['speed_rpm']:.0f} rpm | {r['bearing_model']} "
                f"| {g('structure', 'full')} ({g('dofs', '?')}) | {g('steps_per_mesh', '?')} "
                f"| {r['nonlinear_dofs']} | {_f(g('taichi_us_per_step'), '.0f')} "
                f"| {_f(g('numpy_us_per_step'), '.0f')} | {_f(g('speedup'), '.2f')}× "
                f"| {_f(g('compiled_us_per_step'), '.0f')} "
                f"| {_f(its, '.2f')} "
                f"| {_f(g('taichi_run_overhead_ms'), '.1f')} / {_f(g('numpy_run_overhead_ms'), '.1f')} "
                f"| {_f(g('taichi_first_run_s'), '.2f')} / {_f(g('numpy_first_run_s'), '.2f')} "
                f"/ {_f(g('compiled_first_run_s'), '.2f')} |")
        lines += ["", "(Taichi and NumPy twin: the one-speed driver; compiled steps: "
                  "simulate(engine=\"compiled\"), the Taichi kernels. Run overhead: Taichi / "
                  "NumPy; first run: Taichi / NumPy / compiled, the last with its kernel's "
                  "first launch)", ""]
    if "sweep" in result:
        s = result["sweep"]
        spm = "the config's" if s["steps_per_mesh"] == "config" else s["steps_per_mesh"]
        lines += [f"Sweep: {s['config']} {s['bearing_model']}, {s['n_speeds']} speeds "
                  f"{s['speed_min_rpm']:.0f}–{s['speed_max_rpm']:.0f} rpm, {spm} "
                  f"steps per mesh, {s['max_transient_revolutions']} + {s['record_revolutions']} "
                  f"revolutions ({s['steps_per_speed']:.0f} steps per speed, {s['failed']} failed):",
                  f"warm-up {s['warmup_s']:.1f} s", "",
                  "| variant | batch | steps | reduction | workers | wall (s) | s per speed "
                  "| µs per speed-step | set-up s per speed | µs per speed-step, stepping "
                  "| speed-up | max ΔR/R | failed |",
                  "| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
                  "| ---: | ---: |"]
        for name, v in s.get("variants", {}).items():
            cut = v["reduction_cutoff_hz"]
            eng = {"python": "NumPy", "auto": "compiled", None: "—"}.get(v.get("engine"), "—")
            lines.append(f"| {name} | {v['batch'] or '—'} | {eng} | "
                         f"{'—' if cut is None else f'{cut / 1e3:g} kHz'} "
                         f"| {v.get('workers', 1)} | {v['wall_s']:.1f} "
                         f"| {v['s_per_speed']:.2f} | {v['us_per_speed_step']:.0f} "
                         f"| {v['setup_s_per_speed']:.2f} | {v['us_per_speed_step_stepping']:.0f} "
                         f"| {v['speedup']:.2f}× | {v['max_rel_diff_R']:.1e} | {v['failed']} |")
        lines.append("")
    if "steady" in result:
        st = result["steady"]
        spm = st['steps_per_mesh'] or "the config's"
        lines += [f"Steady state, transient vs shooting (paper spur, {spm} steps "
                  f"per mesh, reduced {st['reduction_cutoff_hz'] / 1e3:g} kHz, "
                  f"{st['record_revolutions']:g} revolution recorded):", "",
                  "| case | rpm | steps per mesh | steps before record: transient / shooting | ratio | periods "
                  "| wall (s): transient / shooting | speed-up | ΔR/R | ΔRMS/RMS |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for case, rows in st["cases"].items():
            for r in rows:
                lines.append(
                    f"| {case} | {r['speed_rpm']:.0f} | {r['steps_per_mesh']} "
                    f"| {r['transient_steps_before_record']} / "
                    f"{r['periodic_steps_before_record']} | {r['steps_ratio']:.1f}× "
                    f"| {r.get('periods', '—')}{'' if r.get('converged', True) else ' (not converged)'} "
                    f"| {r['transient_wall_s']:.2f} / {r['periodic_wall_s']:.2f} "
                    f"| {r['speedup']:.2f}× | {r['rel_diff_R']:.1e} | {r['rel_diff_rms']:.1e} |")
        lines.append("")
    if "startup" in result:
        st = result["startup"]
        w, f = st["warm_median"], st["first_run"]
        lines += [f"Start-up (fresh process to the end of the first time step, paper spur): warm "
                  f"{w['to_first_step_s']:.2f} s (interpreter {w['interpreter_s']:.2f}, import "
                  f"{w['import_s']:.2f}, model + static + kernels {w['model_static_kernels_s']:.2f}, "
                  f"first step {w['first_step_s']:.2f}); first run {f['to_first_step_s']:.2f} s", ""]
    if "profile" in result:
        p = result["profile"]
        lines += [f"Profile: {p['config']} {p['bearing_model']} {p['backend']}, {p['steps']} steps, "
                  f"{p['newton_iterations_per_step']:.2f} Newton iterations per step; "
                  f"{p['us_per_step_unprofiled']:.0f} µs per step unprofiled, "
                  f"{p['us_per_step_profiled']:.0f} µs profiled", "",
                  "Own time per layer (µs per step, profiled): "
                  + ", ".join(f"{k} {v:.0f}" for k, v in p["layers_us_per_step"].items()), "",
                  "| function | calls | own µs/step | cum. s |", "| --- | ---: | ---: | ---: |"]
        for e in p["top"]:
            lines.append(f"| `{e['function']}` | {e['ncalls']} | {e['tottime_us_per_step']:.1f} "
                         f"| {e['cumtime_s']:.3f} |")
        b = p["breakdown_us_per_step"]
        how = ("light wrappers" if "budget_us" in p
               else "cumulative times in the profile")
        lines += ["", f"Breakdown of a run ({how}, µs per step; total {b['total']:.0f}):", "",
                  "| part | µs/step |", "| --- | ---: |"]
        for key in BREAKDOWN_PARTS:
            lines.append(f"| {key} | {_f(b.get(key), '.0f')} |")
        lines.append("")
        if p.get("calls_per_step") is not None:
            lines.append("Calls per step: " + ", ".join(
                f"{k} {v:.2f}" for k, v in p["calls_per_step"].items())
                + (f" (not found in the profile: {', '.join(p['breakdown_missing'])})"
                   if p.get("breakdown_missing") else ""))
            lines.append("")
        if "budget_us" in p:      # a run saved before the bench timed public calls only
            lines += ["Budget (µs per call, unprofiled): "
                      + ", ".join(f"{k} {v:.1f}" for k, v in p["budget_us"].items())
                      + f"; estimate {p['budget_estimate_us_per_step']:.0f} µs per step", ""]
    if result.get("targets"):
        lines += ["Targets:", "", "| quantity | target | measured | met |", "| --- | --- | ---: | --- |"]
        for t in result["targets"]:
            lines.append(f"| {t['name']} | {t['target']} | {t['value']:.3g} | "
                         f"{'yes' if t['met'] else 'no'} |")
        lines.append("")
    lines.append(f"bench wall time {result['wall_s']:.1f} s")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover (``tgear bench`` is the entry point)
    sys.exit("run `tgear bench` (this module is imported by the command line, not run)")
