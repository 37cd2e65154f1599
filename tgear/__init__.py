"""tgear: dynamic behaviour of geared transmissions on hydrodynamic journal bearings.

Data flows one way: config -> model -> solver -> results -> plots/dashboard.

Importing tgear changes nothing in the process: the solvers' entry points run BLAS
on one thread inside (tgear.blas).
"""

from tgear.version import __version__
from tgear.config import Config, ConfigError, load_config
from tgear.elements.geometry import GearPair
from tgear.elements.bearing import BearingError, ShortBearing
from tgear.model.assembly import Model, build_model
from tgear.elements.mesh import GearMesh, quasi_static_te
from tgear.analysis.static import solve_static
from tgear.analysis.modal import modal, campbell
from tgear.dynamics.setup import SimulationError
from tgear.runs.sweep import simulate, sweep
from tgear.io.results import load_results, save_results

__all__ = ["Config", "ConfigError", "load_config", "GearPair", "ShortBearing", "BearingError",
           "Model", "build_model", "GearMesh", "quasi_static_te", "solve_static", "modal",
           "campbell", "SimulationError", "simulate", "sweep", "load_results", "save_results",
           "__version__"]
