"""Per-speed summaries stacked into a sweep Dataset along ``speed_rpm``: shared by
:mod:`tgear.runs.sweep` (a finished sweep) and :mod:`tgear.runs.store` (the speeds an
interrupted sweep had finished)."""

from __future__ import annotations

import numpy as np

from tgear.io.results import annotate
from tgear.version import __version__

__all__ = ["stack_runs"]


def _common_orders(runs):
    sized = [r for r in runs if r is not None and "order" in r.dims]
    if not sized:
        return runs
    shortest = min(sized, key=lambda r: r.sizes["order"])
    n, order = shortest.sizes["order"], shortest["order"].values
    return [r.isel(order=slice(0, n)).assign_coords(order=order)
            if r is not None and "order" in r.dims else r for r in runs]


def stack_runs(model, speeds, runs, status, messages, bearing_model, options) -> xr.Dataset:
    """Stack per-speed summaries (``None`` for a failed speed) along ``speed_rpm``.

    The spectra of all speeds share the order grid (steps of 1/recorded
    revolutions), but their lengths differ where the steps per mesh period differ
    (``solver.max_time_step_us`` at low speed): they are cut to the shortest, i.e.
    to the lowest Nyquist order of the sweep (still ≫ the mesh harmonics)."""
    import xarray as xr
    runs = _common_orders(runs)
    template = next((r for r in runs if r is not None), None)
    filled = []
    for r in runs:
        if r is None and template is not None:
            r = xr.full_like(template, np.nan)
        filled.append(r)
    if template is None:
        ds = xr.Dataset(coords={"speed_rpm": np.asarray(speeds, float)})
    else:
        ds = xr.concat(filled, dim=xr.DataArray(np.asarray(speeds, float), dims="speed_rpm",
                                                name="speed_rpm"),
                       coords="minimal", compat="override", join="override")
    ds["status"] = ("speed_rpm", np.array(status, dtype=str))
    ds["message"] = ("speed_rpm", np.array(messages, dtype=str))
    ds.attrs = {
        "title": model.config.title,
        "teeth_pinion": int(model.gear_pair.z1),
        "teeth_gear": int(model.gear_pair.z2),
        "bearing_model": bearing_model,
        "steps_per_mesh": int(options.get("steps_per_mesh") or model.config.solver.steps_per_mesh),
        "continuation": bool(options.get("continuation", False)),
        "batch": int(options.get("batch") or 0),
        "clearance_m": [float(b.bearing.clearance) for b in model.bearings],
        "config_toml": model.config.to_toml(),
        "tgear_version": __version__,
    }
    return annotate(ds)
