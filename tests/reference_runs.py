"""A fixed set of runs whose numbers the solver must keep: the guard of any change
that is not meant to change results (tests/test_reference_runs.py).

Spur and helical sets, nonlinear and linear bearings, one speed on each engine,
a batched sweep of four speeds, the static solution and the modes, all through
the public API. ``python tests/reference_runs.py`` rewrites
``tests/data/reference_runs.npz``: do it only for a change meant to change the
results, and say which in the changelog.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

import tgear

FILE = pathlib.Path(__file__).with_name("data") / "reference_runs.npz"
OPTS = dict(steps_per_mesh=16, max_transient_revolutions=1, record_revolutions=1)
SPEED = 3000.0
SWEEP_SPEEDS = (2500.0, 3000.0, 3500.0, 4000.0)
SERIES = ("mesh_force", "transmission_error", "bearing_reaction", "journal_position")
SCALARS = ("dynamic_coefficient", "bearing_reaction_rms", "bearing_reaction_rms_dynamic")
SWEPT = ("dynamic_coefficient", "bearing_reaction_rms", "bearing_reaction_rms_dynamic",
         "mesh_force_harmonic_amplitude")


def _run(model, bearing_model, engine) -> dict:
    ds = tgear.simulate(model, SPEED, bearing_model, engine=engine, **OPTS)
    return {name: ds[name].values for name in SERIES + SCALARS}


def compute() -> dict:
    """name → array of every reference quantity."""
    out = {}
    for config in ("paper_spur", "paper_helical"):
        model = tgear.build_model(tgear.load_config(config))
        static = tgear.solve_static(model, SPEED)
        out[f"{config}/static/displacement"] = static.displacement
        out[f"{config}/static/journal_position"] = np.array([b.position for b in static.bearings])
        out[f"{config}/static/transmission_error"] = static.transmission_error
        modes = tgear.modal(model, SPEED, static=static)
        out[f"{config}/modes/frequency_hz"] = modes.frequencies_hz
        out[f"{config}/modes/damped_frequency_hz"] = modes.damped_frequencies_hz
        out[f"{config}/modes/damping_ratio"] = modes.damping_ratios
        for bearing_model in ("nonlinear", "linear"):
            for engine in ("python", "compiled"):
                for name, value in _run(model, bearing_model, engine).items():
                    out[f"{config}/{bearing_model}/{engine}/{name}"] = value
    model = tgear.build_model(tgear.load_config("paper_spur"))
    ds = tgear.sweep(model, SWEEP_SPEEDS, "nonlinear", batch=4, critical_speeds=False, **OPTS)
    for name in SWEPT:
        out[f"paper_spur/sweep/{name}"] = ds[name].values
    return out


if __name__ == "__main__":
    values = compute()
    FILE.parent.mkdir(exist_ok=True)
    np.savez_compressed(FILE, **values)
    print(f"{len(values)} arrays -> {FILE}", file=sys.stderr)
