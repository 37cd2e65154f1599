"""tgear: dynamic behaviour of geared transmissions on hydrodynamic journal bearings.

Data flows one way: config -> model -> solver -> results -> plots/dashboard.
"""

import os as _os

# Small dense products dominate the solver (60x60 blocks): BLAS threading makes
# them far slower on a 2-core machine, so a single thread unless the user chose.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

from tgear.version import __version__  # noqa: E402
from tgear.config import Config, ConfigError, load_config  # noqa: E402
from tgear.elements.geometry import GearPair  # noqa: E402
from tgear.elements.bearing import BearingError, ShortBearing  # noqa: E402
from tgear.model.assembly import Model, build_model  # noqa: E402
from tgear.elements.mesh import GearMesh, quasi_static_te  # noqa: E402
from tgear.analysis.static import solve_static  # noqa: E402
from tgear.analysis.modal import modal, campbell  # noqa: E402
from tgear.dynamics.setup import SimulationError  # noqa: E402
from tgear.runs.sweep import simulate, sweep  # noqa: E402
from tgear.io.results import load_results, save_results  # noqa: E402

__all__ = ["Config", "ConfigError", "load_config", "GearPair", "ShortBearing", "BearingError",
           "Model", "build_model", "GearMesh", "quasi_static_te", "solve_static", "modal",
           "campbell", "SimulationError", "simulate", "sweep", "load_results", "save_results",
           "__version__"]
