"""Test set-up: one Taichi initialisation per test run (CPU, f64)."""

import os

import pytest

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime():
    """Initialise Taichi once for the whole session, on the main thread."""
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
