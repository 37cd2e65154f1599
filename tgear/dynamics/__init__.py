"""Time integration: the dynamic set-up of one speed (:mod:`~tgear.dynamics.setup`),
the contact-event sub-steps (:mod:`~tgear.dynamics.events`), the nonlinear forces
(:mod:`~tgear.dynamics.forces`), the condensed Newmark–Newton step
(:mod:`~tgear.dynamics.integrator`) over the sub-steps of one speed
(:mod:`~tgear.dynamics.stepper`) or compiled for a batch of speeds in lock step
(:mod:`~tgear.dynamics.batch`, :mod:`~tgear.dynamics.march`), the run schedule
of both (:mod:`~tgear.dynamics.run`) and the periodic steady state
(:mod:`~tgear.dynamics.periodic`).
"""

from tgear.dynamics.run import Trajectory, run_batch, run_dynamics
from tgear.dynamics.setup import (DynamicSetup, SimulationError, continued_state, setup_dynamics,
                                  steps_per_mesh_at)

__all__ = ["DynamicSetup", "SimulationError", "Trajectory", "continued_state", "run_batch",
           "run_dynamics", "setup_dynamics", "steps_per_mesh_at"]
