"""BLAS on one thread for the solvers' dense algebra.

The solvers' dense products and solves are small (60 × 60 blocks of the time
step, the 420-DOF paper models' static Newton and eigen-problems). A
multithreaded OpenBLAS makes them several times slower on a machine of few cores
(docs/benchmarks.md, docs/mesh.md), and it may round differently with the number
of threads, so results would depend on the machine and on what the process did
first (NumPy imported before tgear or not).

tgear sets nothing at import. The public entry points that run such algebra —
``build_model`` (and a ``GearMesh``'s derived data, an SVD), the static solution
and the static states, the modal analysis and its eigen-solutions, the
Craig–Bampton reduction, the time integration (``run_dynamics``, ``run_batch``),
``simulate`` and ``sweep`` (tgear.runs.sweep), the bench — run BLAS on one thread
inside :func:`one_blas_thread` and restore the process's setting on leaving
(threadpoolctl). Worker processes of a parallel sweep run those entry points, so
they need nothing of their own.
"""

from __future__ import annotations

import contextlib
import functools

__all__ = ["one_blas_thread", "blas_threads"]


@functools.lru_cache(maxsize=1)
def _controller():
    """The process's BLAS libraries (threadpoolctl), listed once: the listing is the
    costly part (``threadpool_limits`` does it at every call), a limit set through
    the list is cheap. NumPy's and SciPy's BLAS are loaded before the list is made."""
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
