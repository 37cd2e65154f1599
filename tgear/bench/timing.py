"""Timing loops shared by the benchmarks (never used in tests' assertions)."""

from __future__ import annotations

import time

__all__ = ["per_call_times"]


def per_call_times(fn, repeats: int, inner: int) -> list[float]:
    """Seconds per call of ``fn`` in each of ``repeats`` runs of ``inner`` calls,
    after one warm-up call."""
    fn()
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(inner):
            fn()
        runs.append((time.perf_counter() - t) / inner)
    return runs
