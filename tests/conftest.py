"""Test set-up: one Taichi initialisation per test run (CPU, f64), and the tiers.

Every test gets one tier marker from its file (``pytest -m unit``, ``-m
integration``, ``-m system``):

* ``unit``: one element, law or function against its reference;
* ``integration``: the assembled model, time integration, runs, sweeps, files,
  the command line and the dashboard's code;
* ``system``: whole programs and environments (the browser, notebooks, Dask, the
  soak, the benchmark, the paper study) and the tests marked ``slow``.

``make test`` runs unit and integration, ``make test-all`` everything.
"""

import os

import pytest

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
os.environ.setdefault("MPLBACKEND", "Agg")

SYSTEM_FILES = {"test_browser.py", "test_notebooks.py", "test_distributed.py", "test_soak.py",
                "test_bench.py", "test_paper.py"}
INTEGRATION_FILES = {
    "test_batch.py", "test_blas_threads.py", "test_cli.py", "test_cli_iso.py", "test_continuation.py",
    "test_dashboard.py", "test_debug_mode.py", "test_determinism.py", "test_dynamics.py",
    "test_finite_integration.py", "test_march.py", "test_periodic.py", "test_plots.py",
    "test_plots_linear.py", "test_reduced_dynamics.py", "test_reference_runs.py", "test_results.py",
    "test_resume.py",
    "test_robustness.py", "test_runout.py", "test_runtime.py", "test_modulation_signals.py",
    "test_static.py", "test_modal.py"}


def tier(filename: str, slow: bool) -> str:
    """The tier of a test in ``filename`` (``slow``: it carries the slow marker)."""
    if slow or filename in SYSTEM_FILES:
        return "system"
    return "integration" if filename in INTEGRATION_FILES else "unit"


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = tier(item.path.name, item.get_closest_marker("slow") is not None)
        item.add_marker(getattr(pytest.mark, name))


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime():
    """Initialise Taichi once for the whole test run, on the main thread."""
    from tgear.kernels.runtime import ensure_taichi

    return ensure_taichi()


@pytest.fixture(scope="session")
def paper_spur_model():
    """The paper's spur set (configs/paper_spur), built once per test run."""
    import tgear
    return tgear.build_model(tgear.load_config("paper_spur"))


@pytest.fixture(scope="session")
def paper_helical_model():
    """The paper's helical set (configs/paper_helical), built once per test run."""
    import tgear
    return tgear.build_model(tgear.load_config("paper_helical"))
