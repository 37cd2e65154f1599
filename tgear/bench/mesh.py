"""Benchmark of the mesh contact evaluation: Taichi kernel vs its NumPy twin.

``bench_mesh(sizes)`` builds the paper's helical mesh on the real shaft model
with n_slices chosen so that n_points ≈ size, and times one evaluation (Δ, f,
F_mesh, Σ f V and K_M included) with each backend: medians over repeats after
a warm-up, the first Taichi call (compilation, or loading from Taichi's
offline cache) reported apart. The kernel runs on workspaces kept across the
repeats, as a solver keeps them. Also timed: the kernel forced serial and forced
parallel (``MeshWorkspace(serial=)``; the crossover sets
``tgear.kernels.mesh.PARALLEL_POINTS``), the
kernel without K_M followed by the twin's BLAS assembly from per-slice weights
(the alternative assembly), and a batch of 16 states in one launch.

No assertion here: the numbers go to docs/mesh.md. Run
``python -m tgear.bench.mesh``.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

__all__ = ["bench_mesh"]


def _median_time(fn, min_time: float = 0.3, min_reps: int = 5, max_reps: int = 2000) -> float:
    fn()  # warm-up
    times = []
    start = time.perf_counter()
    while len(times) < min_reps or (time.perf_counter() - start < min_time
                                    and len(times) < max_reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _mesh_of_size(points: int):
    from tgear.config import load_config
    from tgear.elements.mesh import build_mesh
    from tgear.model.assembly import build_model
    model = build_model(load_config("paper_helical"))
    n_lines = 3
    ns = max(2, int(round(points / n_lines)))
    mesh = build_mesh(model.config, model.gear_pair, model.shafts, model.offsets, n_slices=ns)
    return mesh


def _state(mesh, batch: int = 1, seed: int = 0):
    rng = np.random.default_rng(seed)
    q = np.zeros((batch, mesh.n_dofs))
    q[:, mesh.pinion_rotation > 0] = 2e-5 / mesh.base_radius1
    q += 1e-7 * rng.standard_normal(q.shape)
    return q, rng.uniform(0.0, 2 * np.pi / mesh.z1, batch)


def _blas_assembly(mesh, state, theta):
    """K_M from the kernel's per-point outputs by the twin's per-slice BLAS products."""
    from tgear.reference.mesh import _assemble
    xi = mesh.xi(theta)
    ka = np.where(state.active, state.stiffness, 0.0)
    return np.stack([_assemble(mesh.A, mesh.B, k.sum(0), (k * x).sum(0), (k * x * x).sum(0))
                     for k, x in zip(ka, xi)])


def bench_mesh(sizes=(1e2, 1e3, 1e4, 1e5)) -> dict:
    """Median time per evaluation (s) for each size; see the module docstring."""
    from tgear.kernels import mesh as km
    from tgear.kernels.runtime import ensure_taichi
    from tgear.reference.mesh import mesh_contact as twin
    ensure_taichi()
    rows = []
    for size in sizes:
        mesh = _mesh_of_size(int(size))
        q, th = _state(mesh)
        ws = km.MeshWorkspaces(mesh)     # the buffers a solver would keep

        def taichi(q=q, th=th, need_K=True, workspace=ws):
            return km.mesh_contact(mesh, q, th, need_K, workspace=workspace)
        t0 = time.perf_counter()
        taichi()
        first = time.perf_counter() - t0
        row = {"points": mesh.n_points, "slices": mesh.n_slices, "mesh_dofs": mesh.n_dofs,
               "first_taichi_call_s": first,
               "taichi_s": _median_time(taichi),
               "numpy_s": _median_time(lambda: twin(mesh, q, th), min_reps=3)}
        for name, serial in (("taichi_serial_s", True), ("taichi_parallel_s", False)):
            forced = km.MeshWorkspace(mesh, True, 1, serial=serial)
            row[name] = _median_time(lambda: taichi(workspace=forced))
        row["taichi_noK_plus_blas_s"] = _median_time(
            lambda: _blas_assembly(mesh, taichi(need_K=False), th), min_reps=3)
        qb, tb = _state(mesh, 16)
        row["taichi_batch16_s"] = _median_time(lambda: taichi(qb, tb))
        row["numpy_batch16_s"] = _median_time(lambda: twin(mesh, qb, tb), min_reps=3)
        row["speedup"] = row["numpy_s"] / row["taichi_s"]
        rows.append(row)
    return {"case": "paper_helical on the shaft model, K_M included", "rows": rows}


if __name__ == "__main__":  # pragma: no cover
    from tgear.blas import one_blas_thread
    with one_blas_thread():     # the twin's products, as the solvers run them
        print(json.dumps(bench_mesh(), indent=1))
