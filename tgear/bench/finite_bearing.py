"""Benchmark of the finite-length bearing: µs per evaluation, direct solve and database.

``bench_finite_bearing()`` times, for the paper's four bearings (Table 3, default grid
96 × 12 unless told otherwise):

* the direct PSOR solve (Taichi, all four bearings in one launch, tol 1e-10): cold
  (zero start) and warm (from the solution of a state 0.1 % away, as in a time step);
* the direct sparse twin (NumPy/SciPy), per bearing;
* the force database: one 4-bearing call through :class:`FiniteBearingBatch`
  (the hot path), and through :func:`tgear.elements.finite_bearing.force_many`;
* for comparison, the short bearing's 4-bearing :class:`tgear.elements.bearing.BearingBatch`;
* the database build (once per geometry; 0 if it came from the cache).

Timings only, no assertions. The machine is shared: each figure is reported as the
best and the median of ``repeats`` runs.
"""

from __future__ import annotations

import time

import numpy as np

from tgear.bench.timing import per_call_times

__all__ = ["bench_finite_bearing", "bench_finite_step", "paper_bearings", "format_table",
           "format_step"]


def paper_bearings(n_theta=96, n_z=12):
    """The paper's four bearings (Table 3) as FiniteBearing objects."""
    from tgear.elements.finite_bearing import FiniteBearing

    b12 = dict(diameter=0.070, length=0.050, clearance=75e-6, viscosity=0.01)
    b34 = dict(diameter=0.090, length=0.065, clearance=55e-6, viscosity=0.01)
    return [FiniteBearing(**kw, name=f"B{i + 1}", n_theta=n_theta, n_z=n_z)
            for i, kw in enumerate((b12, b12, b34, b34))]


def _states(bearings, seed=0):
    """(4, 1, 5) moving states near the static positions (ε 0.4–0.6, small squeeze)."""
    rng = np.random.default_rng(seed)
    st = np.zeros((len(bearings), 1, 5))
    for k, b in enumerate(bearings):
        om = 525.0 if k < 2 else -525.0 * 26 / 157
        e, a = rng.uniform(0.4, 0.6), rng.uniform(0, 2 * np.pi)
        C = b.clearance
        v = 0.05 * C * abs(om) * rng.normal(size=2)
        st[k, 0] = [e * C * np.cos(a), e * C * np.sin(a), v[0], v[1], om]
    return st


def _timeit(fn, repeats, inner):
    runs = per_call_times(fn, repeats, inner)
    return float(np.min(runs)), float(np.median(runs))


def bench_finite_bearing(n_theta=96, n_z=12, repeats=5, tol=1e-10):
    """µs per call / per bearing of the direct solves and the database (module docstring).

    Returns a dict of (best, median) pairs in µs per 4-bearing call (``*_call_us``)
    and per bearing (``*_bearing_us``), the database build time (s) and the grid.
    """
    from tgear.elements import finite_bearing as fb
    from tgear.elements.bearing import BearingBatch, ShortBearing
    from tgear.kernels import finite_bearing as kfb
    from tgear.kernels.runtime import ensure_taichi
    from tgear.reference import finite_bearing as rfb

    ensure_taichi()
    bs = paper_bearings(n_theta, n_z)
    params = np.stack([b.params for b in bs])
    st = _states(bs)
    near = st.copy()
    near[..., :4] *= 1.001
    nb = len(bs)
    shape = (nb, 1, n_theta, n_z)

    def cold():
        kfb.force_many(params, st, n_theta, n_z, pressure=np.zeros(shape),
                       adjoint=np.zeros((nb, 1, 2, n_theta, n_z)), tol=tol)

    P, A = np.zeros(shape), np.zeros((nb, 1, 2, n_theta, n_z))
    flip = [0]

    def warm():
        flip[0] ^= 1
        kfb.force_many(params, near if flip[0] else st, n_theta, n_z, pressure=P, adjoint=A,
                       tol=tol)

    t_build = time.perf_counter()
    dbs = [b.database for b in bs]
    t_build = time.perf_counter() - t_build
    batch = fb.FiniteBearingBatch(bs)
    short = BearingBatch([ShortBearing(b.diameter, b.length, b.clearance, b.viscosity, b.name)
                          for b in bs])
    res = dict(n_theta=n_theta, n_z=n_z, tol=tol, database_build_s=t_build,
               database_build_recorded_s=[d.build_seconds for d in dbs])
    res["direct_cold_call_us"] = _us(_timeit(cold, repeats, 2))
    res["direct_warm_call_us"] = _us(_timeit(warm, repeats, 4))
    res["direct_twin_bearing_us"] = _us(_timeit(
        lambda: rfb.force_many(params[:1], st[:1], n_theta, n_z), repeats, 2))
    res["database_call_us"] = _us(_timeit(lambda: batch.evaluate(st), repeats, 2000))
    res["database_force_many_call_us"] = _us(_timeit(
        lambda: fb.force_many(bs, st, backend="database"), repeats, 200))
    res["short_call_us"] = _us(_timeit(lambda: short.evaluate(st), repeats, 2000))
    for k in ("direct_cold", "direct_warm", "database", "short"):
        res[f"{k}_bearing_us"] = tuple(v / nb for v in res[f"{k}_call_us"])
    res["database_over_short"] = res["database_call_us"][0] / res["short_call_us"][0]
    return res


def _us(pair):
    return tuple(v * 1e6 for v in pair)


def format_table(r):
    """Markdown table of :func:`bench_finite_bearing`'s result."""
    rows = [("direct PSOR, cold (4 bearings, one launch)", "direct_cold"),
            ("direct PSOR, warm", "direct_warm"),
            ("database (FiniteBearingBatch.evaluate)", "database"),
            ("short bearing (BearingBatch.evaluate)", "short")]
    lines = [f"grid {r['n_theta']} × {r['n_z']}, PSOR tol {r['tol']:g}", "",
             "| path | µs per 4-bearing call (best / median) | µs per bearing (best) |",
             "| --- | ---: | ---: |"]
    for label, k in rows:
        c = r[f"{k}_call_us"]
        lines.append(f"| {label} | {c[0]:.4g} / {c[1]:.4g} | {r[f'{k}_bearing_us'][0]:.4g} |")
    t = r["direct_twin_bearing_us"]
    lines.append(f"| direct sparse twin (NumPy/SciPy), 1 bearing | {t[0]:.4g} / {t[1]:.4g} | "
                 f"{t[0]:.4g} |")
    fm = r["database_force_many_call_us"]
    lines.append(f"| database via force_many | {fm[0]:.4g} / {fm[1]:.4g} | {fm[0] / 4:.4g} |")
    lines.append("")
    lines.append(f"database / short = {r['database_over_short']:.2f}×; database build "
                 f"{max(r['database_build_recorded_s']):.1f} s per geometry "
                 f"({r['database_build_s']:.1f} s this run, 0 when cached)")
    return "\n".join(lines)


def bench_finite_step(config="paper_spur", speed_rpm=None, *, n_steps=320, n_short=16,
                      repeats=5, steps_per_mesh=32):
    """µs per nonlinear time step of the paper model, short vs finite bearings.

    Two set-ups of the same config (``bearing.model = "short"`` and ``"finite"``,
    the latter through its force database), nonlinear bearings, Taichi backend; µs
    per step is the median slope between runs of ``n_short`` and ``n_short +
    n_steps`` steps (as :func:`tgear.bench.suite.bench_step`), the two models' repeats
    interleaved so that a change of machine load hits both. Returns a dict with
    ``short_us``, ``finite_us`` (median, min), Newton iterations per step and
    ``ratio`` (median finite / median short; the target is ≤ 1.5).
    """
    import statistics

    from tgear.bench.suite import _count_newton, _run_steps
    from tgear.config import load_config
    from tgear.dynamics.setup import setup_dynamics
    from tgear.model.assembly import build_model

    setups, res = {}, dict(config=config, steps_per_mesh=steps_per_mesh, timed_steps=n_steps)
    for kind in ("short", "finite"):
        model = build_model(load_config(config, overrides={"bearing.model": kind}))
        speed = float(speed_rpm or model.config.operating.speed)
        res["speed_rpm"] = speed
        setups[kind] = setup_dynamics(model, speed, bearing_model="nonlinear", backend="taichi",
                                      steps_per_mesh=steps_per_mesh)
        with _count_newton() as counts:                          # warm-up, compilation
            _, traj = _run_steps(setups[kind], n_short + n_steps)
        res[f"{kind}_newton_iterations_per_step"] = (
            traj.newton_iterations or counts["iterations"]) / max(traj.steps, 1)
    slopes = {k: [] for k in setups}
    for _ in range(repeats):
        for kind, s in setups.items():
            t_short, _ = _run_steps(s, n_short)
            t_long, _ = _run_steps(s, n_short + n_steps)
            slopes[kind].append((t_long - t_short) / n_steps * 1e6)
    for kind in setups:
        res[f"{kind}_us"] = (statistics.median(slopes[kind]), min(slopes[kind]))
        res[f"{kind}_us_all"] = slopes[kind]
    res["ratio"] = res["finite_us"][0] / res["short_us"][0]
    return res


def format_step(r):
    """One Markdown table of :func:`bench_finite_step`'s result."""
    lines = [f"{r['config']}, {r['speed_rpm']:g} rpm, {r['steps_per_mesh']} steps per mesh "
             f"period, nonlinear bearings, Taichi; {r['timed_steps']} timed steps", "",
             "| bearings | µs per step (median / min) | Newton iterations per step |",
             "| --- | ---: | ---: |"]
    for kind in ("short", "finite"):
        u = r[f"{kind}_us"]
        lines.append(f"| {kind} | {u[0]:.4g} / {u[1]:.4g} | "
                     f"{r[f'{kind}_newton_iterations_per_step']:.2f} |")
    lines += ["", f"finite / short = {r['ratio']:.2f}× (median; target ≤ 1.5×)"]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(format_table(bench_finite_bearing()))
    print()
    print(format_step(bench_finite_step()))
