"""Runs and speed sweeps: time integration → signals → ``xarray.Dataset``.

``simulate`` gives one speed's time series, spectra, R and RMS;
``sweep`` stacks the scalar and spectral results over speeds (and a second
parameter as a grid). A failing speed is recorded with ``status = "failed"``
and its message; the sweep goes on.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from threadpoolctl import threadpool_limits

from tgear.version import __version__
from tgear.elements.bearing import BearingError
from tgear.dynamics.setup import SimulationError, setup_dynamics
from tgear.dynamics.run import run_dynamics
from tgear.analysis.static import StaticError
from tgear.io.results import LINE_VARIABLES
from tgear.runs.stack import stack_runs  # noqa: F401 (part of this module's API)
from tgear.analysis.signals import dynamic_coefficient, modulation_lines, rms
from tgear.config import ConfigError
from tgear.runs.options import ENGINES, RunOptions  # noqa: F401 (ENGINES: part of this API)

if TYPE_CHECKING:   # xarray is imported where it is used: a run starts without its import cost
    import xarray as xr

__all__ = ["simulate", "sweep", "run_to_dataset", "summary_variables", "run_one_speed",
           "ENGINES", "RunOptions"]

N_HARMONICS = 5
N_SIDEBANDS = 2
#: per-speed variables a sweep keeps: the scalars and, of every analysed signal
#: (LINE_VARIABLES), its spectrum, harmonic and sideband amplitudes, modulation indices
SUMMARY_VARS = ("dynamic_coefficient", "bearing_reaction_rms", "bearing_reaction_rms_dynamic",
                "contact_loss_max", "transient_revolutions", "mesh_separation_fraction",
                "time_steps_per_mesh", "shooting_periods") + tuple(
                    name for names in LINE_VARIABLES.values() for name in names)


def simulate(model, speed_rpm, bearing_model="nonlinear", *, options=None, progress=None,
             cancel=None, **kwargs) -> xr.Dataset:
    """Dynamic response of ``model`` at one pinion speed (rpm) as a Dataset.

    Variables: ``mesh_force``, ``transmission_error``, ``bearing_reaction`` (on
    the housings), ``journal_position``, ``contact_loss`` over ``time``;
    ``dynamic_coefficient``; ``bearing_reaction_rms`` (total) and
    ``bearing_reaction_rms_dynamic`` (fluctuating part) over the last 5 mesh
    periods; spectra over the recorded whole revolutions (``order`` = f / f_r),
    harmonic and sideband amplitudes, modulation indices.

    The run's options are a :class:`tgear.runs.options.RunOptions` (``options``)
    and/or its fields as keywords: ``mesh_model``, ``steps_per_mesh``,
    ``record_revolutions``, ``max_transient_revolutions``, ``steady_tolerance``,
    ``steady_state``, ``imbalance``, ``engine``, ``static``,
    ``resolve_contact_events``. ``progress(revolutions)`` is called at the end of
    each transient window; ``cancel`` (a ``threading.Event``) stops the run.

    ``engine`` (default: the config's ``solver.engine``): "python", the one-speed
    steps; "compiled", the compiled steps for this one speed (every step of a
    revolution in one kernel launch: :mod:`tgear.dynamics.march`), the same
    scheme to rounding (tests/test_batch.py), faster per step after their
    kernel's first launch in a process (docs/benchmarks.md); "numpy", the
    one-speed steps on the NumPy twins of the kernels. The compiled steps do not
    apply to nonlinear finite-length bearings or a mesh grid too fine for their
    slice-product table: asked for here, a ``ConfigError`` says which; from the
    config, the one-speed steps run instead. A step they cannot take reruns the
    speed with the one-speed steps (its progress calls start again), as a
    batched sweep does; the Dataset's ``engine`` attribute says which engine
    gave it.

    BLAS runs on one thread inside (threadpoolctl), whatever the process set up:
    the dense products are small, and a multithreaded BLAS rounds differently,
    which would make results depend on the import order (numpy before tgear).
    """
    opts = RunOptions.of(options, **kwargs)
    if opts.batch or opts.continuation:
        raise ConfigError(f"batch = {opts.batch!r}, continuation = {opts.continuation!r}: "
                          "options of a sweep (tgear.sweep), not of one speed")
    return _simulate(model, speed_rpm, bearing_model, opts, progress=progress, cancel=cancel)[0]


def _simulate(model, speed_rpm, bearing_model, opts, *, progress=None, cancel=None,
              previous=None):
    """(Dataset, final state for continuation) of one speed with the RunOptions
    ``opts``; ``previous``: the final state of a neighbouring speed to start from
    (:func:`tgear.dynamics.setup.continued_state`)."""
    from tgear.dynamics.setup import continued_state
    _check_speed(speed_rpm)
    strict = opts.engine is not None     # asked for in the call, not the config's preference
    engine = opts.engine or model.config.solver.engine
    with threadpool_limits(limits=1, user_api="blas"):
        setup = setup_dynamics(model, speed_rpm, bearing_model=bearing_model,
                               **opts.setup_kwargs())
        initial = continued_state(setup, previous) if previous is not None else None
        traj, used = run_one_speed(setup, engine, opts.schedule_kwargs(), progress=progress,
                                   cancel=cancel, initial=initial, strict=strict)
        ds = run_to_dataset(setup, traj)
        ds.attrs["engine"] = used
        ds.attrs["continued_from_rpm"] = float(previous[3]) if previous is not None else float("nan")
        U, V = traj.final_state
        return ds, (U, V, setup.static.displacement, float(speed_rpm))


def run_one_speed(setup, engine, schedule, *, progress=None, cancel=None, initial=None,
                  strict=True):
    """(trajectory, the engine that gave it) of one speed: the one-speed steps
    (:func:`tgear.dynamics.run.run_dynamics`; on the NumPy twins for "numpy") or
    the compiled steps (:func:`tgear.dynamics.run.run_batch` of this speed alone,
    ``engine="compiled"``); see :func:`simulate`. Where the compiled steps do not
    apply, ``strict`` raises a ``ConfigError``; otherwise the one-speed steps
    run and the engine returned says why. ``schedule``: the keywords of
    :meth:`RunOptions.schedule_kwargs`."""
    note = engine
    if engine == "compiled":
        from tgear.dynamics.march import one_speed_reason
        why = one_speed_reason(setup)
        if why is None:
            return _run_compiled(setup, progress, cancel, initial, schedule)
        if strict:
            raise ConfigError(f"engine = 'compiled' at {setup.speed_rpm:.1f} rpm: the compiled "
                              f"steps do not apply ({why}); use engine = 'python'")
        note = f"python (the compiled steps do not apply: {why})"
    return run_dynamics(setup, progress=progress, cancel=cancel, initial=initial,
                        **schedule), note


def _run_compiled(setup, progress, cancel, initial, schedule):
    """:func:`run_one_speed` on the compiled steps; a speed they stop (Newton, a
    journal on its clearance circle) is rerun by the one-speed steps, as in a
    batched sweep."""
    from tgear.dynamics.run import run_batch
    trajs, failures = run_batch([setup], progress=progress, cancel=cancel,
                                initial=None if initial is None else [initial], **schedule)
    if 0 in trajs:
        return trajs[0], "compiled"
    rerun, message = failures[0]
    if not rerun:                  # a diverging response: the one-speed steps would say the same
        raise SimulationError(message)
    return run_dynamics(setup, progress=progress, cancel=cancel, initial=initial,
                        **schedule), f"python (the compiled steps stopped {message})"


def _check_speed(speed_rpm):
    if not (np.isfinite(speed_rpm) and speed_rpm > 0):
        raise ConfigError(f"speed_rpm = {speed_rpm!r}: must be a finite number > 0")


def run_to_dataset(setup, traj) -> xr.Dataset:
    """Signals of one run (see :func:`simulate`).

    Spectral lines are kept for each signal of :func:`analysed_signals`, under the
    names of ``tgear.io.results.LINE_VARIABLES``: the bearing reaction projected on
    its static load (``bearing_spectrum``, ``harmonic_amplitude``,
    ``sideband_amplitude``, ``modulation_index``), its modulus (``*_modulus``), its
    x and y components (``*_xy``, dim ``axis``), the mesh force (``mesh_force_*``)
    and the transmission error (``transmission_error_*``); see
    :func:`tgear.analysis.signals.modulation_lines` for the definition of m_i.
    """
    import xarray as xr
    model = setup.model
    names = [b.name for b in model.bearings]
    reaction = -traj.bearing_force                    # on the housings
    static_reaction = np.array([b.load for b in setup.static.bearings])
    dt = setup.dt
    n5 = 5 * setup.steps_per_mesh
    f_r = setup.omega1 / (2 * np.pi)
    z1 = model.gear_pair.z1
    n_rev_rec = len(traj.time) / (z1 * setup.steps_per_mesh)
    line_vars, freq = {}, None
    for key, (signal, dims) in analysed_signals(traj, static_reaction).items():
        mod = modulation_lines(signal, dt, f_r, z1, N_HARMONICS, N_SIDEBANDS)
        line_vars.update(_line_variables(LINE_VARIABLES[key], mod, dims))
        freq = mod.frequencies
    order = freq / f_r
    F0 = setup.static.mesh_force
    ds = xr.Dataset(
        {
            "mesh_force": ("time", traj.mesh_force),
            "transmission_error": ("time", traj.transmission_error),
            "bearing_reaction": (("time", "bearing", "axis"), reaction),
            "journal_position": (("time", "bearing", "axis"), traj.journal_position),
            "contact_loss": ("time", traj.contact_loss),
            "line_force": (("time", "line"), traj.line_force),
            "dynamic_coefficient": ((), dynamic_coefficient(np.array([traj.mesh_force_peak]), F0)),
            "bearing_reaction_rms": ("bearing", rms(reaction[-n5:])),
            "bearing_reaction_rms_dynamic": ("bearing", rms(reaction[-n5:], fluctuating=True)),
            "bearing_reaction_static": (("bearing", "axis"), static_reaction),
            **line_vars,
            "contact_loss_max": ((), float(np.max(traj.contact_loss))),
            "mesh_separation_fraction": ((), traj.mesh_separated_steps / max(len(traj.time), 1)),
            "time_steps_per_mesh": ((), float(setup.steps_per_mesh)),
            "transient_revolutions": ((), traj.transient_revolutions),
            "shooting_periods": ((), float(traj.periodic.periods if traj.periodic else 0)),
        },
        coords={"time": traj.time, "bearing": names, "axis": ["x", "y"], "order": order,
                "harmonic": np.arange(1, N_HARMONICS + 1),
                "sideband": np.arange(-N_SIDEBANDS, N_SIDEBANDS + 1)},
        attrs=_attrs(setup) | {
            "speed_rpm": setup.speed_rpm,
            "rotation_frequency_hz": f_r,
            "mesh_frequency_hz": z1 * f_r,
            "transient_revolutions": traj.transient_revolutions,
            "recorded_revolutions": n_rev_rec,
            "time_steps": traj.steps,
            "steady_state": _steady_state_label(traj),
            # first instant every contact point of the zone was open (NaN: never)
            "first_mesh_separation_s": float(traj.mesh_separation_time),
        })
    return _annotate(ds)


def analysed_signals(traj, static_reaction) -> dict:
    """The signals whose spectral lines a run keeps: key of ``LINE_VARIABLES`` →
    (signal, time along axis 0, and its channel dims). The bearing reactions on
    the housings F (n_t, bearing, axis) give the projection F·u on the static
    load direction u = F_0 / |F_0|, the modulus |F| and the x, y components."""
    reaction = -traj.bearing_force
    norm = np.linalg.norm(static_reaction, axis=1, keepdims=True)
    direction = static_reaction / np.maximum(norm, 1e-300)
    return {
        "projection": (np.einsum("tbk,bk->tb", reaction, direction), ("bearing",)),
        "modulus": (np.linalg.norm(reaction, axis=2), ("bearing",)),
        "xy": (reaction, ("bearing", "axis")),
        "mesh_force": (traj.mesh_force, ()),
        "transmission_error": (traj.transmission_error, ()),
    }


def _line_variables(names, mod, dims) -> dict:
    """Dataset variables (spectrum, harmonic and sideband amplitudes, modulation
    indices) of one analysed signal (a :class:`tgear.analysis.signals.Modulation`)."""
    spectrum, harmonic, sideband, index = names
    return {spectrum: (dims + ("order",), mod.spectrum),
            harmonic: (dims + ("harmonic",), mod.harmonics),
            sideband: (dims + ("harmonic", "sideband"), mod.sidebands),
            index: (dims + ("harmonic",), mod.index)}


def _steady_state_label(traj) -> str:
    p = traj.periodic
    if p is None:
        return "transient"
    return "periodic" if p.converged else "transient after shooting"


def _attrs(setup) -> dict:
    model = setup.model
    return {
        "title": model.config.title,
        "teeth_pinion": int(model.gear_pair.z1),
        "teeth_gear": int(model.gear_pair.z2),
        "static_mesh_force_N": float(setup.static.mesh_force),
        "bearing_model": setup.bearing_model,
        "mesh_model": setup.mesh_model,
        "steps_per_mesh": int(setup.steps_per_mesh),
        "clearance_m": [float(b.bearing.clearance) for b in model.bearings],
        "config_toml": model.config.to_toml(),
        "tgear_version": __version__,
    }


def _annotate(ds):
    try:
        from tgear.io.results import annotate
        return annotate(ds)
    except ImportError:  # pragma: no cover
        return ds


def summary_variables(run: xr.Dataset) -> xr.Dataset:
    """The per-speed variables a sweep keeps (time series dropped)."""
    keep = [v for v in SUMMARY_VARS if v in run]
    return run[keep].drop_vars(["time"], errors="ignore")


def sweep(model, speeds_rpm, bearing_model="nonlinear", *, options=None, progress=None,
          cancel=None, on_result=None, executor=None, critical_speeds=True, store=None,
          **kwargs) -> xr.Dataset:
    """R, RMS and spectra over pinion speeds (dim ``speed_rpm``).

    The run options are those of :func:`simulate` (a :class:`RunOptions` and/or
    its fields as keywords), and two of a sweep: ``batch`` and ``continuation``.
    A speed that fails is kept with ``status = "failed"`` and its ``message``.
    ``progress(done, total, speed)`` is called after each speed; ``cancel`` (a
    ``threading.Event``) stops after the current speed, keeping what was
    computed; ``on_result(speed, ds)`` receives each finished speed (serial
    sweeps). ``store`` (a :class:`tgear.runs.store.SweepStore`) writes every
    finished speed to disk as it finishes — in worker processes too — skips the
    speeds it already holds (resume), and the result is assembled from it.
    ``critical_speeds``: add the tooth critical speeds in the range (one modal
    analysis) as the attribute ``critical_speeds_rpm`` (skipped after a cancel).
    ``continuation``: start each speed from the final state of the previous one in
    its chunk instead of the static state at rest (fewer transient revolutions;
    the results then depend, within the steady-state tolerance, on the order and
    chunking of the speeds, so it is off by default).
    ``batch=B``: integrate B speeds at a time in lock step on the compiled steps
    (:mod:`tgear.dynamics.march`: every step of a revolution of the B speeds in
    one kernel launch; ``engine="numpy"``: their NumPy twin); a batch's speeds
    share one step count per mesh period, so where ``solver.max_time_step_us``
    gives low speeds their own counts, consecutive speeds within
    ``BATCH_STEP_SPREAD`` take the largest (a finer step; the count used is the
    variable ``time_steps_per_mesh``). With equal counts the results equal the
    one-by-one ones to rounding (tests/test_batch.py). Works inside worker
    processes too; models the compiled steps do not apply to (finite-length
    bearings) run one speed at a time (a warning says so).
    """
    opts = RunOptions.of(options, **kwargs)
    speeds = np.atleast_1d(np.asarray(speeds_rpm, dtype=float))
    for s in speeds:
        _check_speed(s)
    done = store.done() if store is not None else {}
    todo = np.array([s for s in speeds if float(s) not in done])
    if progress is not None and len(done):
        progress(len(speeds) - len(todo), len(speeds), float(speeds[0]))
    offset = len(speeds) - len(todo)

    def prog(i, n, speed):
        if progress is not None:
            progress(offset + i, len(speeds), speed)
    folder = str(store.folder) if store is not None else None
    if executor is not None and len(todo):
        rows = _sweep_parallel(model, todo, bearing_model, executor, prog, opts, folder)
    else:
        rows = _sweep_serial(model, todo, bearing_model, prog, cancel, on_result, opts, folder)
    if store is not None:
        finished = store.done()
        kept = [float(s) for s in speeds if float(s) in finished]
        rows = [(s, *store.get(s)) for s in kept]
    out = stack_runs(model, *_columns(rows), bearing_model, opts.as_dict())
    cancelled = cancel is not None and cancel.is_set()
    complete = len(rows) == len(speeds)
    out.attrs["critical_speeds_rpm"] = (critical_speeds_in_range(model, speeds)
                                        if critical_speeds and not cancelled and complete else [])
    return out


def _columns(rows):
    rows = list(rows)
    return ([r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows],
            [r[3] for r in rows])


def _sweep_serial(model, speeds, bearing_model, progress, cancel, on_result, opts,
                  store_folder=None):
    """Rows (speed, summary or None, status, message) of the speeds computed in turn;
    stops early (keeping the rows) on ``cancel`` or Ctrl-C."""
    store = None
    if store_folder is not None:
        from tgear.runs.store import SweepStore
        store = SweepStore(store_folder, attach=True)
    if opts.batch > 1:
        from tgear.dynamics.batch import batchable
        why = batchable(model, bearing_model, opts.mesh_model)
        if why is None:
            return _sweep_batched(model, speeds, bearing_model, opts, progress, cancel,
                                  on_result, store)
        import warnings
        warnings.warn(f"batch = {opts.batch} ignored: {why}", stacklevel=3)
    rows = []
    continuation = opts.continuation
    one = dataclasses.replace(opts, batch=0, continuation=False)
    previous = None
    for i, speed in enumerate(speeds):
        if cancel is not None and cancel.is_set():
            break
        try:
            row, state = _speed_row(model, speed, bearing_model, cancel, previous, one)
            previous = state if continuation else None
        except KeyboardInterrupt:
            if cancel is not None:
                cancel.set()  # tells a grid sweep's outer loop too
            break
        if store is not None:
            store.put(*row)
        rows.append(row)
        if on_result is not None:
            on_result(speed, row[1])
        if progress is not None:
            progress(i + 1, len(speeds), speed)
    return rows


def _speed_row(model, speed, bearing_model, cancel, previous, opts):
    """(row, final state or None) of one speed run alone: the row is (speed,
    summary, "ok", "") or, for a numerical failure, (speed, None, "failed",
    message)."""
    try:
        ds, state = _simulate(model, speed, bearing_model, opts, cancel=cancel, previous=previous)
        return (float(speed), summary_variables(ds), "ok", ""), state
    except (SimulationError, StaticError, BearingError) as exc:
        return _failed_row(speed, exc), None


def _failed_row(speed, exc):
    return (float(speed), None, "failed", str(exc))




#: A batch shares one step count per mesh period; where ``solver.max_time_step_us``
#: raises the count at low speed, consecutive speeds share a batch while the largest
#: count is at most this factor above the smallest, and all take the largest.
BATCH_STEP_SPREAD = 1.25


def batch_speeds(model, speeds, batch, steps_per_mesh=None):
    """(the first speeds of ``speeds`` that form one batch, their common steps per
    mesh period): at most ``batch`` consecutive speeds whose own counts
    (:func:`tgear.dynamics.setup.steps_per_mesh_at`) lie within ``BATCH_STEP_SPREAD``;
    the batch takes the largest (a finer step for the others)."""
    from tgear.dynamics.setup import steps_per_mesh_at
    counts = []
    for v in speeds[:batch]:
        n = steps_per_mesh_at(model, v, steps_per_mesh)
        if counts and max(counts + [n]) > BATCH_STEP_SPREAD * min(counts + [n]):
            break
        counts.append(n)
    return list(speeds[:len(counts)]), max(counts)


def _sweep_batched(model, speeds, bearing_model, opts, progress, cancel, on_result, store):
    """Rows of the speeds integrated ``opts.batch`` at a time in lock step
    (:func:`tgear.dynamics.run.run_batch`), grouped by :func:`batch_speeds`. A speed
    the batch cannot step is rerun alone by the one-speed steps (:func:`_simulate`,
    at the batch's step count), so its result or message is that of a serial sweep."""
    from tgear.dynamics.batch import batch_key
    from tgear.dynamics.run import run_batch
    batch = opts.batch
    alone = dataclasses.replace(opts, batch=0, engine="numpy" if opts.engine == "numpy"
                                else "python")
    rows = {}
    done = 0

    def emit(speed, row):
        nonlocal done
        rows[speed] = row
        if store is not None:
            store.put(*row)
        if on_result is not None:
            on_result(speed, row[1])
        done += 1
        if progress is not None:
            progress(done, len(speeds), speed)

    with threadpool_limits(limits=1, user_api="blas"):
        pending = list(map(float, speeds))
        try:
            while pending and not (cancel is not None and cancel.is_set()):
                chunk, n_steps = batch_speeds(model, pending, batch, opts.steps_per_mesh)
                del pending[:len(chunk)]
                group = []
                for speed in chunk:
                    try:
                        group.append(setup_dynamics(model, speed, bearing_model=bearing_model,
                                                    **dict(opts.setup_kwargs(),
                                                           steps_per_mesh=n_steps)))
                    except (StaticError, BearingError, SimulationError) as exc:
                        emit(speed, _failed_row(speed, exc))
                for part in _split_by_key(group, batch_key):

                    def finished(i, traj, part=part):
                        ds = run_to_dataset(part[i], traj)
                        ds.attrs["continued_from_rpm"] = float("nan")
                        emit(part[i].speed_rpm, (part[i].speed_rpm, summary_variables(ds), "ok", ""))

                    _, failures = run_batch(part, on_finished=finished, cancel=cancel,
                                            **opts.schedule_kwargs())
                    for i, (rerun, message) in sorted(failures.items()):
                        speed = part[i].speed_rpm
                        emit(speed, _speed_row(model, speed, bearing_model, cancel, None,
                                               dataclasses.replace(alone,
                                                                   steps_per_mesh=n_steps))[0]
                             if rerun else (speed, None, "failed", message))
        except KeyboardInterrupt:
            if cancel is not None:
                cancel.set()
    return [rows[float(v)] for v in speeds if float(v) in rows]


def _split_by_key(items, key):
    """Consecutive runs of ``items`` with equal ``key(item)`` (e.g. a reduced model
    whose size differs between speeds)."""
    out = []
    for it in items:
        if out and key(out[-1][-1]) == key(it):
            out[-1].append(it)
        else:
            out.append([it])
    return out


def critical_speeds_in_range(model, speeds, n_max: int = 6) -> list:
    """Tooth critical speeds (rpm, n = 1, 2) inside the speed range, from the modal
    analysis at the middle speed, the most mesh-loaded first (empty on failure)."""
    from tgear.analysis.modal import modal
    lo, hi = float(np.min(speeds)), float(np.max(speeds))
    try:
        res = modal(model, 0.5 * (lo + hi))
    except Exception:  # the sweep's own runs report their failures
        return []
    rows = [r[0] for r in res.critical_speeds if r[2] <= 2 and lo <= r[0] <= hi]
    return [float(v) for v in rows[:n_max]]


def _sweep_chunk(config_toml, speeds, bearing_model, opts, store_folder=None):
    """Worker side of a parallel sweep: rebuild the model, sweep a chunk of speeds
    (each finished speed goes to the store, if any, as it finishes)."""
    from tgear.config import loads_config
    from tgear.model.assembly import build_model
    model = build_model(loads_config(config_toml))
    return _sweep_serial(model, speeds, bearing_model, None, None, None, opts, store_folder)


def _sweep_parallel(model, speeds, bearing_model, executor, progress, opts, store_folder=None):
    """Chunks of contiguous speeds on a ``concurrent.futures.Executor`` (processes
    must use the spawn start method: Taichi hangs in forked children). Each
    worker initialises Taichi itself. Results are stacked in speed order."""
    n_workers = executor_workers(executor)
    n_chunks = min(len(speeds), 2 * n_workers)
    chunks = [c for c in np.array_split(speeds, n_chunks) if len(c)]
    toml = model.config.to_toml()
    futures = [executor.submit(_sweep_chunk, toml, c, bearing_model, opts, store_folder)
               for c in chunks]
    rows, done = [], 0
    for f, c in zip(futures, chunks):
        rows.extend(f.result())
        done += len(c)
        if progress is not None:
            progress(done, len(speeds), float(c[-1]))
    return rows


def executor_workers(executor) -> int:
    """How many tasks ``executor`` runs at once: a process/thread pool's size, or the
    number of workers of a Dask cluster (its ``ClientExecutor``); 2 if unknown."""
    n = getattr(executor, "_max_workers", None)
    if n:
        return int(n)
    client = getattr(executor, "_client", None)
    if client is not None:
        try:
            return max(1, len(client.scheduler_info()["workers"]))
        except Exception:  # a scheduler that cannot say: the default
            pass
    return 2


def dask_executor(address: str, timeout: float = 10.0):
    """(client, executor) of the Dask distributed scheduler at ``address``
    (e.g. ``tcp://10.0.0.5:8786``): ``client.get_executor()`` is a
    ``concurrent.futures.Executor``; each worker initialises Taichi itself when its
    first chunk arrives. Close the client when done."""
    from tgear.config import ConfigError
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--scheduler needs dask.distributed: pip install "
                          "'tgear[cluster]' (or 'distributed')") from None
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {address!r}: cannot connect to a Dask scheduler "
                          f"({type(exc).__name__}: {exc})") from None
    return client, client.get_executor()


def process_executor(workers: int):
    """A process pool with the spawn start method (safe with Taichi)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    return ProcessPoolExecutor(max_workers=int(workers), mp_context=mp.get_context("spawn"))


PARAM_SHORTCUTS = {
    "helix_angle_deg": ("gear.base_helix_angle_deg",),
    "base_helix_angle_deg": ("gear.base_helix_angle_deg",),
    "torque_Nm": ("operating.input_torque_Nm",),
    "imbalance_mm": ("operating.imbalance_pinion_mm", "operating.imbalance_gear_mm"),
    "clearance_um": ("bearing.clearance_um",),
    "viscosity_Pa_s": ("bearing.viscosity_Pa_s",),
}


def parameter_sweep(config, name, values, speeds_rpm, bearing_model="nonlinear", *,
                    options=None, progress=None, cancel=None, store=None,
                    **kwargs) -> xr.Dataset:
    """A grid sweep: speeds × values of a second parameter.

    ``name`` is ``bearing_model`` (values "linear"/"nonlinear"), a shortcut of
    :data:`PARAM_SHORTCUTS` (``helix_angle_deg`` is the base helix angle β_b, the
    paper's parameter) or any dotted config key. The result has the dims
    ``(name, speed_rpm)``. ``store``: as in :func:`sweep`, one subfolder per value;
    ``options`` and ``kwargs``: the run options, as in :func:`sweep`.
    """
    opts = RunOptions.of(options, **kwargs)
    import threading
    import xarray as xr
    from tgear.model.assembly import build_model
    cancel = cancel if cancel is not None else threading.Event()
    parts = []
    total = len(values) * len(np.atleast_1d(speeds_rpm))
    for j, value in enumerate(values):
        def prog(done, n, speed, j=j):
            if progress is not None:
                progress(j * n + done, total, speed)
        if name == "bearing_model":
            model, bm = build_model(config), value
        else:
            keys = PARAM_SHORTCUTS.get(name, (name,))
            model, bm = build_model(config.with_overrides({k: value for k in keys})), bearing_model
        sub = None
        if store is not None:
            from tgear.runs.store import fingerprint
            sub = store.child(f"{name}={value}", fingerprint(model.config.to_toml(), bm,
                                                              opts.as_dict()))
        ds = sweep(model, speeds_rpm, bm, options=opts, progress=prog, cancel=cancel, store=sub)
        parts.append(ds)
        if cancel is not None and cancel.is_set():
            break
    dim = name.replace(".", "_")
    out = xr.concat(parts, dim=xr.DataArray(list(values)[:len(parts)], dims=dim, name=dim),
                    coords="minimal", compat="override", join="outer")
    out.attrs = dict(parts[0].attrs)
    if name == "bearing_model":
        out.attrs.pop("bearing_model", None)
    return out
