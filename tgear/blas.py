"""BLAS on one thread for the solvers' dense algebra.

The solvers' dense products and solves are small (60 × 60 blocks of the time
step, the 420-DOF paper models' static Newton and eigen-problems). On the 2-core
machines a multithreaded OpenBLAS makes them several times slower (the modal
analysis of the paper spur set: 2.4 s on one thread, 23 s on two; a
(60 × 333)·(333 × 60) product of the mesh twin: 66 µs against 16 ms,
docs/mesh.md), and it may round differently with the number of threads, so
results would depend on the machine and on what the process did first (NumPy
imported before tgear or not).

tgear sets nothing at import. The public entry points that run such algebra —
``build_model`` (and a ``GearMesh``'s derived data, an SVD), the static solution
and the static states, the modal analysis and its eigen-solutions, the
Craig–Bampton reduction, ``simulate`` and ``sweep`` (tgear.runs.sweep), the bench
— run BLAS on one thread inside :func:`one_blas_thread` and restore the
process's setting on leaving (threadpoolctl). Worker processes of a parallel
sweep run those entry points, so they need nothing of their own. A caller that
drives the time integration itself (``setup_dynamics`` and ``run_dynamics``)
wraps it in :func:`one_blas_thread`, as ``simulate`` does.
"""

from __future__ import annotations

import contextlib
import functools

__all__ = ["one_blas_thread", "blas_threads"]


@functools.lru_cache(maxsize=1)
def _controller():
    """The process's BLAS libraries (threadpoolctl), listed once: listing them costs
    ~3 ms (``threadpool_limits`` does it at every call), a limit through the list
    ~20 µs. NumPy's and SciPy's BLAS are loaded before the list is made."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import ThreadpoolController
    return ThreadpoolController()


@contextlib.contextmanager
def one_blas_thread():
    """Context manager (and, called, a decorator): BLAS on one thread inside, the
    previous numbers of threads restored on leaving. Nests."""
    with _controller().limit(limits=1, user_api="blas"):
        yield


def blas_threads() -> int:
    """The largest number of threads of the process's BLAS libraries now."""
    return max((lib["num_threads"] for lib in _controller().select(user_api="blas").info()),
               default=0)
