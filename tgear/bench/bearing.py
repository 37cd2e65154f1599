"""Benchmark of the bearing kernels: evaluations per second, Taichi vs the NumPy twin.

``bench_bearing()`` times ``force_many`` (aligned) and ``force_tilted_many`` (tilted,
default grid) of :mod:`tgear.kernels.bearing` and :mod:`tgear.reference.bearing` on
batches spread over the paper's four bearings (n states = 4 bearings × n/4). Each
timing is the median of ``repeats`` runs after a warm-up call; the first Taichi call
(JIT compilation, or the offline cache) is reported apart as ``compile_s``. It also
times the solver's hot path, one aligned call for the 4 bearings: through
:class:`tgear.elements.bearing.BearingBatch` (packed single array) and through
:func:`tgear.elements.bearing.force_many` (three arrays), status checks included.

Timings only, no assertions: numbers depend on the machine and its load.
"""

from __future__ import annotations

import time

import numpy as np

from tgear.bench.timing import per_call_times

__all__ = ["bench_bearing", "paper_params", "random_states"]


def paper_params():
    """(4, 4) [R, L, C, μ] of the paper's bearings (Table 3)."""
    b12 = [0.035, 0.050, 75e-6, 0.01]
    b34 = [0.045, 0.065, 55e-6, 0.01]
    return np.array([b12, b12, b34, b34])


def random_states(params, m, tilted=False, seed=0):
    """Random states (nb, m, 5 or 9) inside the clearance: ε ≤ 0.8, |Ω| ≤ 600 rad/s."""
    rng = np.random.default_rng(seed)
    nb = params.shape[0]
    C, L = params[:, 2:3], params[:, 1:2]
    eps = rng.uniform(0.0, 0.8, (nb, m))
    ang = rng.uniform(0.0, 2 * np.pi, (nb, m))
    om = rng.choice([-1.0, 1.0], (nb, m)) * rng.uniform(50.0, 600.0, (nb, m))
    x, y = eps * C * np.cos(ang), eps * C * np.sin(ang)
    vx, vy = 0.2 * C * np.abs(om) * rng.normal(size=(2, nb, m))
    if not tilted:
        return np.stack([x, y, vx, vy, om], axis=-1)
    room = (0.95 - eps) * C / L  # keeps both ends inside the clearance
    tilt = rng.uniform(0.0, 1.0, (nb, m)) * room
    ta = rng.uniform(0.0, 2 * np.pi, (nb, m))
    vt = 0.2 * C / L * np.abs(om) * rng.normal(size=(2, nb, m))
    return np.stack([x, y, tilt * np.cos(ta), tilt * np.sin(ta), vx, vy, vt[0], vt[1], om],
                    axis=-1)


def _median_time(fn, repeats, inner):
    return float(np.median(per_call_times(fn, repeats, inner)))


def _inner(n, per_state_s):
    """Calls per timed run: enough work that the timer's resolution does not
    matter, at least 1."""
    return max(1, int(0.02 / max(per_state_s * n, 1e-6)))


def _compile_time(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def bench_bearing(sizes=(4, 64, 4096), repeats=5, n_theta=32, n_z=12, twin_tilted_max=4096):
    """Evaluations per second of the bearing kernels and their NumPy twins.

    Returns a dict: ``compile_s`` (first Taichi call of each kernel), ``rows`` (one
    per size and model: n, model, taichi_s, numpy_s, taichi_eval_per_s,
    numpy_eval_per_s, speedup), ``hot_path_us`` (one 4-bearing aligned call through
    :meth:`tgear.elements.bearing.BearingBatch.evaluate`), ``force_many_4_bearings_us`` and
    ``kernel_call_4_bearings_us`` (the same through the three-array entry points).
    Twin timings of the tilted model are skipped (None) above ``twin_tilted_max`` states.
    """
    from tgear.elements import bearing as phys
    from tgear.kernels import bearing as kb
    from tgear.kernels.runtime import ensure_taichi
    from tgear.reference import bearing as rb

    ensure_taichi()
    params = paper_params()
    nb = params.shape[0]
    small_a, small_t = random_states(params, 1), random_states(params, 1, tilted=True)
    big_a = random_states(params, 512)
    big_t = random_states(params, 128, tilted=True)
    compile_s = {
        "aligned_serial": _compile_time(lambda: kb.force_many(params, small_a)),
        "aligned_parallel": _compile_time(lambda: kb.force_many(params, big_a)),
        "tilted_serial": _compile_time(lambda: kb.force_tilted_many(params, small_t, n_theta, n_z)),
        "tilted_parallel": _compile_time(lambda: kb.force_tilted_many(params, big_t, n_theta, n_z)),
    }
    rows = []
    for n in sizes:
        m = max(1, int(n) // nb)
        for model in ("aligned", "tilted"):
            st = random_states(params, m, tilted=model == "tilted", seed=n)
            if model == "aligned":
                fk = lambda: kb.force_many(params, st)  # noqa: E731
                fn = lambda: rb.force_many(params, st)  # noqa: E731
                cost = (1e-6, 3e-5)
            else:
                fk = lambda: kb.force_tilted_many(params, st, n_theta, n_z)  # noqa: E731
                fn = lambda: rb.force_tilted_many(params, st, n_theta, n_z)  # noqa: E731
                cost = (3e-5, 5e-4)
            tk = _median_time(fk, repeats, _inner(nb * m, cost[0]))
            run_twin = model == "aligned" or nb * m <= twin_tilted_max
            tn = None
            if run_twin:
                tn = _median_time(fn, max(1, min(repeats, 3)), _inner(nb * m, cost[1]))
            rows.append(dict(n=nb * m, model=model, taichi_s=tk, numpy_s=tn,
                             taichi_eval_per_s=nb * m / tk,
                             numpy_eval_per_s=None if tn is None else nb * m / tn,
                             speedup=None if tn is None else tn / tk))
    out = np.empty((nb, 1, 11))
    batch = phys.BearingBatch([phys.ShortBearing(2 * r, l, c, mu, f"B{i + 1}")
                               for i, (r, l, c, mu) in enumerate(params)])
    hot = _median_time(lambda: batch.evaluate(small_a), repeats, 2000)
    three = _median_time(lambda: phys.force_many(params, small_a, out=out), repeats, 2000)
    raw = _median_time(lambda: kb.force_many(params, small_a, out), repeats, 2000)
    return dict(compile_s=compile_s, rows=rows, hot_path_us=hot * 1e6,
                force_many_4_bearings_us=three * 1e6, kernel_call_4_bearings_us=raw * 1e6,
                n_theta=n_theta, n_z=n_z)


def format_table(result):
    """Markdown table of :func:`bench_bearing`'s result."""
    lines = ["| n states | model | Taichi eval/s | NumPy eval/s | speed-up |",
             "| ---: | --- | ---: | ---: | ---: |"]
    for r in result["rows"]:
        npv = "—" if r["numpy_eval_per_s"] is None else f"{r['numpy_eval_per_s']:.3g}"
        sp = "—" if r["speedup"] is None else f"{r['speedup']:.1f}×"
        lines.append(f"| {r['n']} | {r['model']} | {r['taichi_eval_per_s']:.3g} | {npv} | {sp} |")
    lines.append(f"\n4-bearing aligned call: {result['hot_path_us']:.1f} µs "
                 "(BearingBatch.evaluate, packed single array), "
                 f"{result['force_many_4_bearings_us']:.1f} µs (tgear.elements.bearing.force_many), "
                 f"{result['kernel_call_4_bearings_us']:.1f} µs "
                 "(tgear.kernels.bearing.force_many, three arrays)")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    res = bench_bearing()
    print(format_table(res))
    print("compile (s):", {k: round(v, 3) for k, v in res["compile_s"].items()})
