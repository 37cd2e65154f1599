"""Figures of tgear results (the paper's Figs. 4-7 and more).

Every function takes a results Dataset (``tgear.simulate``: one speed; ``tgear.sweep``:
a speed sweep, optionally over a second parameter) plus options and returns a
``matplotlib.figure.Figure`` built with the object-oriented API (``Figure()``, not
pyplot): nothing is shown, no global figure is left open, and a figure is freed
when it is no longer referenced. Layouts are constrained. ``save_figure`` writes
PNG / SVG / PDF.

Frequencies are in Hz (order × f_r, f_r = speed / 60), speeds in rpm (with rad/s
on a secondary axis), forces in N, journal positions in µm. Label names: f_m the
mesh frequency, f_r the pinion rotation frequency, m_i the modulation index of
the i-th mesh harmonic.

Only matplotlib (and ``mpl_toolkits.mplot3d`` for the 3-D waterfall); never any
widget library: the dashboard imports this module, not the other way round.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib import colors as mcolors
from matplotlib import transforms as mtransforms
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.collections import PolyCollection
from matplotlib.patches import Circle, Patch

from tgear.io.results import _file_mode

__all__ = ["plot_dynamic_coefficient", "plot_bearing_rms", "plot_time_and_spectrum",
           "plot_waterfall", "plot_orbits", "plot_mesh_force", "save_figure"]

RPM_TO_RAD_S = math.pi / 30.0
_CRITICAL_STYLE = dict(color="0.35", linestyle="--", linewidth=0.9)
_FAILED_STYLE = dict(marker="x", linestyle="none", markersize=7, markeredgewidth=1.6, clip_on=False)
#: labels of the known second sweep dimensions
_PARAM_FORMAT = {
    "helix_angle_deg": lambda v: f"β = {float(v):g}°",
    "base_helix_angle_deg": lambda v: f"β_b = {float(v):g}°",
    "bearing_model": lambda v: f"{v} bearings",
}
_PER_SPEED_DIMS = {"speed_rpm", "bearing", "order", "harmonic", "sideband", "axis", "time"}


# --------------------------------------------------------------------------- helpers

def _figure(width, height) -> Figure:
    return Figure(figsize=(width, height), layout="constrained")


def _speed_of(ds) -> float:
    return float(ds.attrs["speed_rpm"])


def _rotation_frequency(ds) -> float:
    if "rotation_frequency_hz" in ds.attrs:
        return float(ds.attrs["rotation_frequency_hz"])
    return _speed_of(ds) / 60.0


def _teeth(ds) -> int:
    try:
        return int(ds.attrs["teeth_pinion"])
    except KeyError:
        raise ValueError("the Dataset has no 'teeth_pinion' attribute (needed for the mesh orders)") from None


def _harmonic_label(i: int, k: int = 0) -> str:
    """Mathtext label of i·f_m + k·f_r, e.g. '$2f_m-f_r$'."""
    base = "f_m" if i == 1 else f"{i}f_m"
    if i == 0:
        base = ""
    if k == 0:
        return f"${base}$"
    mag = "f_r" if abs(k) == 1 else f"{abs(k)}f_r"
    if not base:
        return f"${mag}$" if k > 0 else f"$-{mag}$"
    return f"${base}{'+' if k > 0 else '-'}{mag}$"


def _rad_s_axis(ax):
    """Top axis in rad/s for an x axis in rpm."""
    sec = ax.secondary_xaxis("top", functions=(lambda r: r * RPM_TO_RAD_S, lambda w: w / RPM_TO_RAD_S))
    sec.set_xlabel(r"pinion speed $\Omega_1$ (rad/s)")
    return sec


def _as_list(sweeps) -> list[xr.Dataset]:
    if isinstance(sweeps, xr.Dataset):
        return [sweeps]
    sweeps = list(sweeps)
    if not sweeps or not all(isinstance(s, xr.Dataset) for s in sweeps):
        raise TypeError("expected a sweep Dataset or a non-empty list of them")
    return sweeps


def _extra_dims(ds: xr.Dataset, var: str) -> list[str]:
    if var not in ds:
        raise ValueError(f"the Dataset has no {var!r} variable (is it a sweep?)")
    if "speed_rpm" not in ds[var].dims:
        raise ValueError(f"{var!r} has no speed_rpm dimension: pass a sweep Dataset (tgear.sweep)")
    return [d for d in ds[var].dims if d not in _PER_SPEED_DIMS]


def _format_param(dim, value) -> str:
    fmt = _PARAM_FORMAT.get(dim)
    if fmt:
        return fmt(value)
    return f"{dim} = {value:g}" if isinstance(value, (float, np.floating)) else f"{dim} = {value}"


def _default_label(ds: xr.Dataset, i: int) -> str:
    return str(ds.attrs.get("title") or f"sweep {i + 1}")


def _curves(sweeps, labels, var):
    """(label, sweep over speed_rpm only, index of the source Dataset) for each curve.

    A Dataset with a second parameter dimension gives one curve per value.
    ``labels`` names either each Dataset or each curve.
    """
    sweeps = _as_list(sweeps)
    groups = []
    for i, ds in enumerate(sweeps):
        extra = _extra_dims(ds, var)
        if len(extra) > 1:
            raise ValueError(f"sweep {i + 1} has several parameter dimensions {extra}; "
                             "select all but one first (ds.sel(...))")
        if extra:
            dim = extra[0]
            groups.append([(_format_param(dim, v), ds.sel({dim: v}), i) for v in ds[dim].values])
        else:
            groups.append([(None, ds, i)])
    n_curves = sum(len(g) for g in groups)
    if labels is not None:
        labels = list(labels)
        if len(labels) not in (n_curves, len(sweeps)):
            raise ValueError(f"got {len(labels)} labels for {len(sweeps)} Datasets / {n_curves} curves")
    out = []
    k = 0
    for i, group in enumerate(groups):
        for sub, ds, src in group:
            if labels is not None and len(labels) == n_curves:
                label = str(labels[k])
            else:
                head = str(labels[i]) if labels is not None else (
                    _default_label(ds, i) if (len(sweeps) > 1 or sub is None) else None)
                label = ", ".join(x for x in (head, sub) if x)
            out.append((label, ds.sortby("speed_rpm"), src))
            k += 1
    if labels is None and len(sweeps) > 1 and len({c[0] for c in out}) < len(out):
        out = [(f"{lab} [{c + 1}]", ds, c) for (lab, ds, c) in out]
    return out


def _failed_mask(ds: xr.Dataset) -> np.ndarray:
    if "status" not in ds:
        return np.zeros(ds.sizes["speed_rpm"], bool)
    return np.asarray(ds["status"].values != "ok")


def _mark_failed(ax, ds, color, y=None):
    """Crosses on the bottom edge (or at ``y``) at the failed speeds."""
    bad = _failed_mask(ds)
    if not bad.any():
        return False
    x = ds["speed_rpm"].values[bad]
    if y is None:
        trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
        ax.plot(x, np.full_like(x, 0.025), transform=trans, color=color, **_FAILED_STYLE, zorder=5,
                gid="failed")
    else:
        ax.plot(x, np.full_like(x, y), color=color, **_FAILED_STYLE, gid="failed")
    return True


def _critical_speeds(sweeps, given):
    """Critical speeds to mark: ``given`` or the union of the sweeps' attributes."""
    if given is not None:
        return np.unique(np.asarray(given, dtype=float))
    found = []
    for ds in sweeps:
        found.extend(np.atleast_1d(np.asarray(ds.attrs.get("critical_speeds_rpm", []), dtype=float)))
    found = np.sort(np.asarray(found, dtype=float))
    keep = []  # merge speeds closer than 0.5 % (the same mode seen by several sweeps)
    for s in found:
        if not keep or s > keep[-1] * 1.005:
            keep.append(s)
    return np.asarray(keep)


def _mark_critical(ax, speeds, lo, hi, label_text=True):
    speeds = [s for s in np.atleast_1d(speeds) if lo <= s <= hi]
    trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    for s in speeds:
        ax.axvline(s, **_CRITICAL_STYLE, zorder=1, gid=f"critical-{s:.6g}")
        if label_text:
            ax.text(s, 0.985, f" {s:.0f} rpm", transform=trans, rotation=90, va="top", ha="right",
                    fontsize=8, color="0.25",
                    bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.7))
    return len(speeds)


def _speed_range(curves):
    """The speed axis limits (a single speed gets ±5 %)."""
    lo = min(float(ds["speed_rpm"].min()) for _, ds, _ in curves)
    hi = max(float(ds["speed_rpm"].max()) for _, ds, _ in curves)
    if hi <= lo:
        lo, hi = 0.95 * lo, 1.05 * hi
    return lo, hi


def _legend_handles(ax, n_critical, any_failed):
    handles, labels = ax.get_legend_handles_labels()
    if n_critical:
        handles.append(Line2D([], [], **_CRITICAL_STYLE))
        labels.append("predicted tooth critical speed")
    if any_failed:
        style = {k: v for k, v in _FAILED_STYLE.items() if k != "clip_on"}
        handles.append(Line2D([], [], color="0.2", **style))
        labels.append("failed speed (no result)")
    return handles, labels


_ISO_KV_LABEL = "ISO 6336-1 K_v (method B)"
_ISO_KV_STYLE = dict(linestyle=(0, (6, 3)), linewidth=1.3, zorder=3)
#: sections of a dotted config key, longest first (a grid dimension ``mesh_iso_CM``
#: came from the key ``mesh.iso_CM``: tgear.runs.sweep.parameter_sweep)
_CONFIG_SECTIONS = ("pinion_shaft", "gear_shaft", "couplings", "operating", "material",
                    "solver", "sweep", "mesh", "gear")


def _curve_config(ds):
    """The Config of one curve: the ``config_toml`` attribute with the curve's parameter
    value applied, or None where that is missing or unreadable (older files)."""
    from tgear.config import ConfigError, loads_config
    from tgear.runs.sweep import PARAM_SHORTCUTS
    text = ds.attrs.get("config_toml")
    if not text:
        return None
    overrides = {}
    for dim, coord in ds.coords.items():
        if coord.ndim or dim in _PER_SPEED_DIMS or dim == "bearing_model":
            continue
        keys = PARAM_SHORTCUTS.get(dim)
        if keys is None:
            section = next((s for s in _CONFIG_SECTIONS if dim.startswith(s + "_")), None)
            if section is None:
                return None  # a parameter that cannot be mapped back to a key
            keys = (f"{section}.{dim[len(section) + 1:]}",)
        value = coord.values.item()
        overrides.update({k: value for k in keys})
    try:
        return loads_config(str(text), overrides or None)
    except (ConfigError, ValueError, TypeError):
        return None


def _iso_kv_of(item, lo, hi):
    """(speeds, K_v) of one ISO line: an IsoDynamicFactor over speeds, or a Config (its
    K_v on 400 speeds over [lo, hi] plus the range limits, the jump at N_S kept sharp)."""
    from tgear.analysis.iso_dynamic_factor import IsoDynamicFactor, iso_dynamic_factor_for_config
    if isinstance(item, IsoDynamicFactor):
        return (np.atleast_1d(np.asarray(item.speed_rpm, float)),
                np.atleast_1d(np.asarray(item.dynamic_factor, float)))
    limits = iso_dynamic_factor_for_config(item, lo).range_limits_rpm
    extra = [limits[0], limits[0] * (1.0 + 1e-9), *limits[1:]]
    grid = np.unique(np.concatenate([np.linspace(lo, hi, 400),
                                     [s for s in extra if lo < s < hi]]))
    return grid, np.asarray(iso_dynamic_factor_for_config(item, grid).dynamic_factor)


def _plot_iso_kv(ax, curves, colors, iso_kv, lo, hi) -> int:
    """Dashed ISO 6336-1 K_v lines (one per distinct line); returns how many were drawn."""
    if iso_kv is None or iso_kv is False:
        return 0
    if isinstance(iso_kv, str):
        if iso_kv != "auto":
            raise ValueError(f"iso_kv = {iso_kv!r}: allowed 'auto', None, a Config, an "
                             "IsoDynamicFactor or a list of them")
        items = []
        for _, ds, _ in curves:
            cfg = _curve_config(ds)
            try:
                items.append(None if cfg is None else _iso_kv_of(cfg, lo, hi))
            except ValueError:  # a config outside ISO's method: no line
                items.append(None)
    else:
        given = list(iso_kv) if isinstance(iso_kv, (list, tuple)) else [iso_kv]
        if len(given) not in (1, len(curves)):
            raise ValueError(f"iso_kv: got {len(given)} entries for {len(curves)} curves; "
                             "give one, or one per curve")
        items = [None if g is None else _iso_kv_of(g, lo, hi) for g in given]
    lines = []  # (speeds, K_v, index of the curve it belongs to)
    for k, item in enumerate(items):
        if item is None:
            continue
        if not any(len(x) == len(item[0]) and np.allclose(x, item[0]) and np.allclose(y, item[1])
                   for x, y, _ in lines):
            lines.append((*item, k))
    single = len(lines) == 1
    for x, y, k in lines:
        own = single or len(items) != len(curves)
        ax.plot(x, y, color="0.15" if own else colors[k], gid="iso-kv",
                label=_ISO_KV_LABEL if own else f"ISO 6336-1 K_v, {curves[k][0]}",
                **_ISO_KV_STYLE)
    return len(lines)


# --------------------------------------------------------------------------- sweeps

def plot_dynamic_coefficient(sweeps, labels=None, critical_speeds_rpm=None, *,
                             iso_kv="auto") -> Figure:
    """Dynamic coefficient R = max F_mesh / F_mesh,0 vs pinion speed (paper Figs. 4, 5).

    ``sweeps``: a sweep Dataset (a second parameter dimension, e.g.
    ``helix_angle_deg`` or ``bearing_model``, gives one curve per value) or a list
    of them. ``labels``: one per Dataset or one per curve (default: titles and
    parameter values). ``critical_speeds_rpm``: speeds to mark (default: the
    sweeps' ``critical_speeds_rpm`` attributes); pass ``[]`` to mark none.
    Failed speeds leave a gap in the curve and a cross on the speed axis.

    ``iso_kv``: dashed line(s) of the ISO 6336-1 method B dynamic factor K_v over
    the speed range (:mod:`tgear.analysis.iso_dynamic_factor`), the standard's single-mass
    estimate of the same load ratio. "auto": from each curve's ``config_toml``
    attribute and parameter value, left out where that is missing or unreadable
    (older files); a :class:`~tgear.config.Config` or an
    :class:`~tgear.analysis.iso_dynamic_factor.IsoDynamicFactor` over speeds, or a list of
    them (one, or one per curve); None: no line. Identical lines are drawn once;
    several distinct ones take their curve's colour and label.
    """
    sweeps = _as_list(sweeps)
    curves = _curves(sweeps, labels, "dynamic_coefficient")
    fig = _figure(8.0, 4.8)
    ax = fig.add_subplot()
    any_failed = False
    colors = []
    for label, ds, _ in curves:
        (line,) = ax.plot(ds["speed_rpm"].values, ds["dynamic_coefficient"].values, marker=".",
                          markersize=3, linewidth=1.4, label=label)
        colors.append(line.get_color())
        any_failed |= _mark_failed(ax, ds, line.get_color())
    lo, hi = _speed_range(curves)
    n_iso = _plot_iso_kv(ax, curves, colors, iso_kv, lo, hi)
    n_crit = _mark_critical(ax, _critical_speeds(sweeps, critical_speeds_rpm), lo, hi)
    ax.axhline(1.0, color="0.6", linewidth=0.8, zorder=0)
    ax.set_xlabel(r"pinion speed $N_1$ (rpm)")
    ax.set_ylabel(r"dynamic coefficient $\mathcal{R} = \max F_{mesh} / F_{mesh,0}$ (–)")
    ax.set_xlim(lo, hi)
    _rad_s_axis(ax)
    ax.grid(True, alpha=0.3)
    handles, texts = _legend_handles(ax, n_crit, any_failed)
    ncols = min(len(texts), 4)
    if n_iso:  # the K_v labels are long: fewer columns, so that the legend fits the width
        ncols = min(ncols, max(1, 110 // (max(map(len, texts)) + 6)))
    fig.legend(handles, texts, loc="outside lower center", ncols=ncols, fontsize=9)
    ax.set_title("Dynamic coefficient vs pinion speed")
    return fig


def plot_bearing_rms(sweeps, labels=None, dynamic=False, bearings=None,
                     critical_speeds_rpm=None) -> Figure:
    """RMS bearing reactions (over the last 5 mesh periods) vs speed, one panel per
    bearing (paper Fig. 6). ``dynamic=True``: RMS of the fluctuating part.
    ``sweeps`` and ``labels`` as in ``plot_dynamic_coefficient``; ``bearings``
    selects panels (default: all). Critical speeds are drawn without labels.
    """
    var = "bearing_reaction_rms_dynamic" if dynamic else "bearing_reaction_rms"
    sweeps = _as_list(sweeps)
    curves = _curves(sweeps, labels, var)
    names = [str(b) for b in (bearings if bearings is not None else curves[0][1]["bearing"].values)]
    n = len(names)
    ncols = 1 if n == 1 else 2
    nrows = math.ceil(n / ncols)
    fig = _figure(4.6 * ncols, 3.0 * nrows + 0.9)
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    lo, hi = _speed_range(curves)
    crit = _critical_speeds(sweeps, critical_speeds_rpm)
    any_failed = False
    n_crit = 0
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.set_visible(False)
            continue
        b = names[k]
        for label, ds, _ in curves:
            if b not in ds["bearing"].values:
                raise ValueError(f"bearing {b!r} is not in the sweep "
                                 f"(bearings: {list(ds['bearing'].values)})")
            (line,) = ax.plot(ds["speed_rpm"].values, ds[var].sel(bearing=b).values, marker=".",
                              markersize=3, linewidth=1.3, label=label)
            any_failed |= _mark_failed(ax, ds, line.get_color())
        n_crit = _mark_critical(ax, crit, lo, hi, label_text=False)
        ax.set_title(f"bearing {b}")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(lo, hi)
        if k % ncols == 0:
            ax.set_ylabel("dynamic RMS reaction (N)" if dynamic else "RMS reaction (N)")
        if k >= n - ncols:
            ax.set_xlabel("pinion speed (rpm)")
            ax.xaxis.set_tick_params(labelbottom=True)
        if k < ncols:
            _rad_s_axis(ax)
    handles, texts = _legend_handles(axes.flat[0], n_crit, any_failed)
    fig.legend(handles, texts, loc="outside lower center", ncols=min(len(texts), 4), fontsize=9)
    what = "fluctuating part" if dynamic else "total"
    fig.suptitle(f"RMS bearing reactions ({what}, last 5 mesh periods)")
    return fig


# --------------------------------------------------------------------------- one speed

def _reaction_signal(ds, bearing, component):
    F = ds["bearing_reaction"].sel(bearing=bearing).transpose("time", "axis").values
    if component == "load":
        mean = F.mean(axis=0)
        norm = np.linalg.norm(mean)
        u = mean / norm if norm > 0 else np.array([1.0, 0.0])
        return {"along static load": F @ u}
    if component == "magnitude":
        return {"magnitude": np.hypot(F[:, 0], F[:, 1])}
    if component == "xy":
        return {"x": F[:, 0], "y": F[:, 1]}
    raise ValueError(f"component must be 'load', 'magnitude' or 'xy', got {component!r}")


def _time_window(ds, revolutions):
    """Indices of the last ``revolutions`` pinion revolutions of the record."""
    t = ds["time"].values
    fr = _rotation_frequency(ds)
    dt = t[1] - t[0]
    n = min(len(t), int(round(revolutions / (fr * dt))))
    return slice(len(t) - n, len(t)), t[len(t) - n]


def _time_axes(ax, ds, t_start):
    """x in ms with a top axis in pinion revolutions from ``t_start``."""
    fr = _rotation_frequency(ds)
    sec = ax.secondary_xaxis("top", functions=(lambda ms: (ms * 1e-3 - t_start) * fr,
                                               lambda rev: (rev / fr + t_start) * 1e3))
    sec.set_xlabel("pinion revolutions")
    return sec


_LOG_RANGE = 1e5  # decades shown under the highest line on a log amplitude axis


def _stems(ax, freq, amp, color="C0", log=False):
    """Spectral lines; ``log``: a log amplitude axis over ``_LOG_RANGE``."""
    keep = np.isfinite(amp)
    freq, amp = freq[keep], amp[keep]
    top = float(amp.max()) if amp.size and amp.max() > 0 else 1.0
    floor = top / _LOG_RANGE if log else 0.0
    ax.vlines(freq, floor, np.maximum(amp, floor), color=color, linewidth=1.2)
    ax.plot(freq, np.maximum(amp, floor), "o", color=color, markersize=2.5)
    if log:
        ax.set_yscale("log")
        ax.set_ylim(floor, top * 4.0)
    else:
        ax.set_ylim(0.0, top * 1.2)
    return top


def _label_line(ax, f, a, text):
    ax.annotate(text, (f, a), xytext=(0, 3), textcoords="offset points", ha="center",
                va="bottom", fontsize=9, clip_on=True)


#: signals of the time/spectrum figure: (key of tgear.io.results.LINE_VARIABLES, axis
#: selected, words naming the signal, default time trace)
_SPECTRUM_SIGNALS = {
    "projection": ("projection", None, "projection on the static load", "load"),
    "modulus": ("modulus", None, "modulus |F|", "magnitude"),
    "x": ("xy", "x", "x component", "x"),
    "y": ("xy", "y", "y component", "y"),
}


def _signal_lines(ds, bearing, signal):
    """(order, amplitudes, modulation indices over ``harmonic`` or None, words naming
    the signal) of one bearing reaction signal: the stored spectrum and indices
    or, in a Dataset without them (older files), computed from ``bearing_reaction``."""
    from tgear.io.results import LINE_VARIABLES
    if signal not in _SPECTRUM_SIGNALS:
        raise ValueError(f"signal = {signal!r}: allowed {', '.join(map(repr, _SPECTRUM_SIGNALS))}")
    key, axis, what, _ = _SPECTRUM_SIGNALS[signal]
    spectrum, _, _, index = LINE_VARIABLES[key]
    where = {"bearing": bearing} | ({"axis": axis} if axis else {})
    if spectrum in ds:
        spec = ds[spectrum].sel(where)
        mi = ds[index].sel(where) if index in ds else None
        return spec["order"].values, spec.values, mi, what
    if signal == "projection":
        raise ValueError(f"signal = 'projection': the Dataset has no {spectrum!r}")
    return _lines_from_reaction(ds, bearing, axis) + (what,)


def _lines_from_reaction(ds, bearing, axis):
    """(order, amplitudes, modulation indices) of the modulus (``axis`` None) or one
    component of the recorded ``bearing_reaction`` (:func:`tgear.analysis.signals.modulation_lines`)."""
    from tgear.analysis.signals import modulation_lines
    F = ds["bearing_reaction"].sel(bearing=bearing).transpose("time", "axis")
    x = F.sel(axis=axis).values if axis else np.hypot(*F.values.T)
    t = ds["time"].values
    fr = _rotation_frequency(ds)
    n_h = ds.sizes.get("harmonic", 5)
    mod = modulation_lines(x, t[1] - t[0], fr, _teeth(ds), n_h, 1)
    mi = xr.DataArray(mod.index, dims="harmonic", coords={"harmonic": np.arange(1, n_h + 1)})
    return mod.frequencies / fr, mod.spectrum, mi


def _signal_trace(ds, bearing, signal, component):
    """Time trace(s) of the figure: ``component`` or, None, the trace of ``signal``."""
    trace = component if component is not None else _SPECTRUM_SIGNALS[signal][3]
    if trace not in ("load", "magnitude", "xy", "x", "y"):
        raise ValueError(f"component = {trace!r}: allowed 'load', 'magnitude', 'xy', 'x', 'y' "
                         "or None (the trace of the signal)")
    if trace in ("x", "y"):
        return {f"{trace} component": _reaction_signal(ds, bearing, "xy")[trace]}
    return _reaction_signal(ds, bearing, trace)


def plot_time_and_spectrum(ds: xr.Dataset, bearing: str = "B1", revolutions: float = 2,
                           component: str | None = None, n_harmonics: int = 5,
                           log: bool = False, *, signal: str = "projection") -> Figure:
    """Reaction of one bearing over ``revolutions`` pinion revolutions and its
    spectrum (paper Fig. 7).

    ``signal``: the reaction signal whose spectrum and modulation indices are shown,
    "projection" (on the static load direction: ``bearing_spectrum``,
    ``modulation_index``, the paper's), "modulus" (|F|: ``bearing_spectrum_modulus``,
    ``modulation_index_modulus``), "x" or "y" (``bearing_spectrum_xy``,
    ``modulation_index_xy``); the figure's titles name it. In a Dataset without
    these variables, modulus and components are computed from ``bearing_reaction``.
    m_i = (A(i f_m − f_r) + A(i f_m + f_r)) / A(i f_m).

    Top: the time trace (``component``, default that of ``signal``: "load" = along
    the static load direction; "magnitude"; "xy" = both components, one panel
    each; "x"; "y"). Middle: the amplitude spectrum (mean value left out) up to
    ``n_harmonics`` mesh harmonics, harmonics labelled. Bottom: zooms on the
    rotation orders (f_r, 2f_r, 3f_r) and on f_m and 2f_m with their sidebands
    labelled and the modulation indices m_1, m_2 in boxes.
    """
    if "time" not in ds.dims:
        raise ValueError("plot_time_and_spectrum needs a single-speed Dataset (tgear.simulate)")
    bearing = str(bearing)
    if bearing not in ds["bearing"].values:
        raise ValueError(f"bearing {bearing!r} is not in the Dataset "
                         f"(bearings: {list(ds['bearing'].values)})")
    fr = _rotation_frequency(ds)
    z1 = _teeth(ds)
    fm = z1 * fr
    order, amp, mi, what = _signal_lines(ds, bearing, signal)
    signals = _signal_trace(ds, bearing, signal, component)
    rows = [[f"time{k}"] * 3 for k in range(len(signals))] + [["spec"] * 3, ["z0", "z1", "z2"]]
    ratios = [1.2 / len(signals)] * len(signals) + [1.0, 0.9]
    ratios = [max(r, 0.7) for r in ratios]
    fig = _figure(10.0, 2.6 + 2.4 * sum(ratios))
    axd = fig.subplot_mosaic(rows, height_ratios=ratios)

    window, t_start = _time_window(ds, revolutions)
    t_ms = ds["time"].values[window] * 1e3
    for k, (name, sig) in enumerate(signals.items()):
        ax = axd[f"time{k}"]
        ax.plot(t_ms, sig[window], linewidth=0.8, color="C0")
        mean = float(np.mean(sig[window]))
        ax.axhline(mean, color="0.5", linewidth=0.8, linestyle=":")
        ax.set_ylabel(f"{bearing} {name} (N)" if len(signals) == 1 else f"$F_{name}$ (N)")
        ax.set_xlim(t_ms[0], t_ms[-1])
        ax.grid(True, alpha=0.3)
        if k == 0:
            _time_axes(ax, ds, t_start)
        if k < len(signals) - 1:
            ax.tick_params(labelbottom=False)
        else:
            ax.set_xlabel("time (ms)")
    if len(signals) > 1:
        for k in range(1, len(signals)):
            axd[f"time{k}"].sharex(axd["time0"])

    freq = order * fr
    ax = axd["spec"]
    band = (order > 0) & (order <= (n_harmonics + 0.5) * z1)
    _stems(ax, freq[band], amp[band], log=log)
    for i in range(1, n_harmonics + 1):
        j = np.argmin(np.abs(order - i * z1))
        if abs(order[j] - i * z1) < 1e-9:
            _label_line(ax, freq[j], amp[j], _harmonic_label(i))
    ax.set_xlim(0, (n_harmonics + 0.5) * fm)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude (N)")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"spectrum of the {bearing} reaction, {what} "
                 f"(mean {amp[0]:.0f} N not shown; $f_m$ = {fm:.0f} Hz, $f_r$ = {fr:.2f} Hz)",
                 fontsize=10)

    zooms = [("z0", 0, "rotation orders (imbalance)"), ("z1", 1, "first mesh harmonic"),
             ("z2", 2, "second mesh harmonic")]
    for key, i, title in zooms:
        ax = axd[key]
        centre = i * z1
        lo, hi = (0.0, 3.6) if i == 0 else (centre - 3.6, centre + 3.6)
        sel = (order > max(lo, 0.0)) & (order <= hi)
        ztop = _stems(ax, freq[sel], amp[sel], color="C0" if i == 0 else "C3", log=log)
        if not log:
            ax.set_ylim(0, 1.25 * ztop)  # room for the labels
        ks = (1, 2, 3) if i == 0 else (-1, 0, 1)
        for k in ks:
            target = centre + k
            j = np.argmin(np.abs(order - target))
            if abs(order[j] - target) < 1e-9:
                _label_line(ax, freq[j], amp[j], _harmonic_label(i, k))
        ax.set_xlim(max(lo, 0.0) * fr, hi * fr)
        ax.set_xlabel("frequency (Hz)")
        if i == 0:
            ax.set_ylabel("amplitude (N)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.xaxis.set_major_locator(_locator(4))
        if i > 0 and mi is not None and i in mi["harmonic"].values:
            m = float(mi.sel(harmonic=i))
            ax.text(0.03, 0.96, f"$m_{i}$ = {m:.3f}", transform=ax.transAxes, va="top", ha="left",
                    fontsize=10, bbox=dict(boxstyle="round", fc="white", ec="0.6"))

    speed = _speed_of(ds)
    head = ds.attrs.get("title", "")
    model = ds.attrs.get("bearing_model")
    line1 = (f"{head}\n" if head else "") + (f"{bearing} reaction, {what}, at {speed:.0f} rpm "
                                             f"($\\Omega_1$ = {speed * RPM_TO_RAD_S:.0f} rad/s)")
    if model:
        line1 += f", {model} bearing model"
    if mi is not None:
        line1 += "\nmodulation indices: " + ", ".join(
            f"$m_{int(h)}$ = {float(v):.2f}" for h, v in zip(mi["harmonic"].values, mi.values))
    fig.suptitle(line1, fontsize=11)
    return fig


def _locator(n):
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(n)


def plot_orbits(ds: xr.Dataset, bearings=None, zoom: bool = True) -> Figure:
    """Journal orbits inside the clearance circle, one column per bearing, in µm.

    Top row: the clearance circle (radius C from the ``clearance_m`` attribute),
    the bearing centre and the orbit with its mean position; bottom row
    (``zoom``): the same orbit magnified around its mean. Equal aspect.
    """
    if "journal_position" not in ds:
        raise ValueError("the Dataset has no 'journal_position' (a single-speed Dataset is needed)")
    names = [str(b) for b in (bearings if bearings is not None else ds["bearing"].values)]
    all_names = [str(b) for b in ds["bearing"].values]
    clearance = np.atleast_1d(np.asarray(ds.attrs.get("clearance_m", []), dtype=float))
    if clearance.size not in (1, len(all_names)):
        raise ValueError(f"clearance_m has {clearance.size} values for {len(all_names)} bearings")
    n = len(names)
    rows = 2 if zoom else 1
    fig = _figure(max(3.2 * n, 5.0), 3.3 * rows + 0.8)
    axes = fig.subplots(rows, n, squeeze=False)
    for k, b in enumerate(names):
        if b not in all_names:
            raise ValueError(f"bearing {b!r} is not in the Dataset (bearings: {all_names})")
        C = float(clearance[all_names.index(b)] if clearance.size > 1 else clearance[0]) * 1e6
        xy = ds["journal_position"].sel(bearing=b).transpose("time", "axis").values * 1e6
        mean = xy.mean(axis=0)
        ecc = np.hypot(*mean) / C
        ax = axes[0, k]
        ax.add_patch(Circle((0, 0), C, fill=False, color="0.3", linewidth=1.2, gid="clearance"))
        ax.plot([0], [0], "+", color="0.3", markersize=8)
        ax.plot(xy[:, 0], xy[:, 1], color="C3", linewidth=1.0)
        ax.plot(*mean, "o", color="C3", markersize=3)
        ax.set_xlim(-1.12 * C, 1.12 * C)
        ax.set_ylim(-1.12 * C, 1.12 * C)
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(f"{b}: C = {C:.0f} µm, ε = {ecc:.2f}", fontsize=10)
        ax.set_xlabel("x (µm)")
        if k == 0:
            ax.set_ylabel("y (µm)")
        ax.grid(True, alpha=0.3)
        if zoom:
            az = axes[1, k]
            d = xy - mean
            span = max(np.abs(d).max(), 1e-6 * C)
            az.plot(d[:, 0], d[:, 1], color="C3", linewidth=0.8)
            az.plot([d[0, 0]], [d[0, 1]], ">", color="C2", markersize=5, label="start")
            az.set_xlim(-1.15 * span, 1.15 * span)
            az.set_ylim(-1.15 * span, 1.15 * span)
            az.set_aspect("equal", adjustable="box")
            pp = np.ptp(xy, axis=0)
            az.set_title(f"{b} orbit about its mean\npeak-to-peak {pp[0]:.2f} × {pp[1]:.2f} µm",
                         fontsize=10)
            az.set_xlabel("x − x̄ (µm)")
            if k == 0:
                az.set_ylabel("y − ȳ (µm)")
            az.grid(True, alpha=0.3)
            az.xaxis.set_major_locator(_locator(5))
    speed = _speed_of(ds)
    fig.suptitle(f"Journal orbits at {speed:.0f} rpm"
                 + (f", {ds.attrs['bearing_model']} bearing model" if "bearing_model" in ds.attrs else ""),
                 fontsize=11)
    return fig


def plot_mesh_force(ds: xr.Dataset, revolutions: float | None = None) -> Figure:
    """Mesh force vs time with the static value F_mesh,0 and the maximum (giving R)
    marked; a second panel shows the contact loss (fraction of the active zone
    separated) when the Dataset has it. ``revolutions``: the last ones only
    (default: the whole record).
    """
    if "mesh_force" not in ds or "time" not in ds.dims:
        raise ValueError("plot_mesh_force needs a single-speed Dataset (tgear.simulate)")
    t = ds["time"].values
    if revolutions is None:
        window, t_start = slice(0, len(t)), t[0]
    else:
        window, t_start = _time_window(ds, revolutions)
    t_ms = t[window] * 1e3
    F = ds["mesh_force"].values[window]
    F0 = float(ds.attrs["static_mesh_force_N"])
    R = float(ds["dynamic_coefficient"]) if "dynamic_coefficient" in ds else float(np.max(F) / F0)
    has_loss = "contact_loss" in ds
    fig = _figure(9.0, 5.6 if has_loss else 4.2)
    if has_loss:
        ax, al = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
    else:
        ax, al = fig.add_subplot(), None
    ax.plot(t_ms, F, color="C0", linewidth=0.9, label=r"$F_{mesh}(t)$")
    ax.axhline(F0, color="C1", linestyle="--", linewidth=1.2, label=rf"$F_{{mesh,0}}$ = {F0:.0f} N (static)")
    j = int(np.nanargmax(F))
    ax.plot(t_ms[j], F[j], "v", color="C3", markersize=7,
            label=rf"max = {F[j]:.0f} N, $\mathcal{{R}}$ = {R:.3f}")
    ax.set_ylabel("mesh force (N)")
    ax.grid(True, alpha=0.3)
    ax.set_xlim(t_ms[0], t_ms[-1])
    lo, hi = np.nanmin(F), np.nanmax(F)
    ax.set_ylim(min(lo, F0) - 0.05 * (hi - lo), max(hi, F0) + 0.32 * (hi - lo))
    ax.legend(loc="upper right", fontsize=9, ncols=3, framealpha=0.9)
    _time_axes(ax, ds, t_start)
    if al is not None:
        loss = ds["contact_loss"].values[window] * 100.0
        al.fill_between(t_ms, 0, loss, color="C3", alpha=0.5, linewidth=0)
        al.plot(t_ms, loss, color="C3", linewidth=0.8)
        al.set_ylabel("contact loss (%)")
        al.set_ylim(0, max(5.0, 1.15 * float(np.nanmax(loss))))
        al.grid(True, alpha=0.3)
        al.set_xlabel("time (ms)")
        if not np.nanmax(loss) > 0:
            al.text(0.5, 0.5, "no contact loss", transform=al.transAxes, ha="center", va="center",
                    color="0.4")
    else:
        ax.set_xlabel("time (ms)")
    speed = _speed_of(ds)
    fig.suptitle(f"Mesh force at {speed:.0f} rpm: $\\mathcal{{R}}$ = {R:.3f}", fontsize=11)
    return fig


# --------------------------------------------------------------------------- waterfall

def _edges(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        h = 0.01 * abs(x[0]) or 0.5
        return np.array([x[0] - h, x[0] + h])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])


def _waterfall_data(sweep, bearing, select):
    if select:
        sweep = sweep.sel(select)
    if bearing is None:
        var, what = "mesh_force_spectrum", "mesh force"
        da = sweep[var]
    else:
        var, what = "bearing_spectrum", f"bearing {bearing} reaction along its static load"
        if str(bearing) not in sweep["bearing"].values:
            raise ValueError(f"bearing {bearing!r} is not in the sweep "
                             f"(bearings: {list(sweep['bearing'].values)})")
        da = sweep[var].sel(bearing=str(bearing))
    extra = [d for d in da.dims if d not in ("speed_rpm", "order")]
    if extra:
        raise ValueError(f"the sweep has the parameter dimension(s) {extra}: pick one value, "
                         f"e.g. select={{'{extra[0]}': {sweep[extra[0]].values[0]!r}}}")
    da = da.sortby("speed_rpm").transpose("speed_rpm", "order")
    return sweep.sortby("speed_rpm"), da, what


def _order_lines(z1, max_order):
    mesh = [(n * z1, _harmonic_label(n)) for n in range(1, int(max_order // z1) + 1)]
    rot = [(k, _harmonic_label(0, k)) for k in (1, 2, 3) if k <= max_order]
    return mesh, rot


def plot_waterfall(sweep: xr.Dataset, bearing: str | None = "B1", kind: str = "map",
                   max_order: float | None = None, select: dict | None = None,
                   dynamic_range: float | None = None, log_frequency: bool = False,
                   max_lines: int = 40) -> Figure:
    """Spectra over a speed sweep: ``kind="map"`` a speed × frequency map
    (pcolormesh, log colour over ``dynamic_range``, default 1e4), ``kind="3d"``
    stacked spectra (one filled profile per speed, at most ``max_lines``, amplitude in
    dB re 1 N over ``dynamic_range``, default 50 dB).

    ``bearing``: whose reaction (``bearing_spectrum``, along the static load) or
    None for the mesh force (``mesh_force_spectrum``). Frequency = order × speed / 60.
    ``max_order`` (default 5.5 Z1): highest order shown; the mean (order 0) is left
    out. The mesh orders n·Z1 (n f_m) and the imbalance orders 1, 2, 3 (f_r, 2f_r,
    3f_r) are drawn and labelled. A sweep with a second parameter needs
    ``select``, e.g. ``{"helix_angle_deg": 10}``. Failed speeds are hatched
    (map) or skipped (3-D). ``log_frequency`` puts the map's frequency axis on a
    log scale, which separates the low imbalance orders from the mesh orders.
    """
    if kind not in ("map", "3d"):
        raise ValueError(f"kind must be 'map' or '3d', got {kind!r}")
    sweep, da, what = _waterfall_data(sweep, bearing, select)
    z1 = _teeth(sweep)
    if max_order is None:
        max_order = 5.5 * z1
    order = da["order"].values
    keep = (order > 0) & (order <= max_order)
    order = order[keep]
    amp = da.values[:, keep]
    speeds = da["speed_rpm"].values
    failed = _failed_mask(sweep)
    mesh_lines, rot_lines = _order_lines(z1, max_order)
    finite = amp[np.isfinite(amp)]
    vmax = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    if dynamic_range is None:
        dynamic_range = 1e4 if kind == "map" else 10 ** (50 / 20)
    vmin = vmax / dynamic_range
    title = f"Waterfall of the {what}"
    s_lo, s_hi = float(speeds.min()), float(speeds.max())

    if kind == "map":
        fig = _figure(9.0, 6.0)
        ax = fig.add_subplot()
        se = _edges(speeds)
        oe = _edges(order)
        oe[0] = max(oe[0], 1e-3 * order[0])
        X = oe[None, :] * se[:, None] / 60.0
        Y = np.broadcast_to(se[:, None], X.shape)
        # lines below the dynamic range show as its floor (black), not as holes;
        # only missing values (failed speeds) are masked
        C = np.ma.masked_where(~np.isfinite(amp), np.clip(np.nan_to_num(amp), vmin, None))
        mesh = ax.pcolormesh(X, Y, C, norm=mcolors.LogNorm(vmin=vmin, vmax=vmax),
                             cmap="magma", shading="flat", rasterized=True)
        cb = fig.colorbar(mesh, ax=ax, pad=0.02)
        cb.set_label("amplitude (N)")
        f_hi = max_order * s_hi / 60.0
        for (o, text), style in ([(m, dict(color="white", ls="--", lw=0.8, alpha=0.55)) for m in mesh_lines]
                                 + [(r, dict(color="cyan", ls=":", lw=0.9, alpha=0.7)) for r in rot_lines]):
            x = o * np.array([0.0, se[-1]]) / 60.0
            ax.plot(x, [0.0, se[-1]], gid=f"order-{o:g}", **style)
        for k, (s, bad) in enumerate(zip(speeds, failed)):
            if bad:
                ax.axhspan(se[k], se[k + 1], facecolor="none", edgecolor="0.5", hatch="////",
                           linewidth=0, gid=f"failed-{s:g}")
        ax.set_ylim(se[0], se[-1])
        if log_frequency:
            ax.set_xscale("log")
            ax.set_xlim(0.5 * s_lo / 60.0, f_hi)
        else:
            ax.set_xlim(0.0, f_hi)
        _label_order_lines_map(ax, mesh_lines, rot_lines, se[-1], log_frequency)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("pinion speed (rpm)")
        sec = ax.secondary_yaxis("right", functions=(lambda r: r * RPM_TO_RAD_S, lambda w: w / RPM_TO_RAD_S))
        sec.set_ylabel(r"$\Omega_1$ (rad/s)")
        ax.set_facecolor("0.92")
        handles = [Line2D([], [], color="0.3", ls="--", lw=0.9, label="mesh orders $n Z_1$"),
                   Line2D([], [], color="c", ls=":", lw=1.0, label="imbalance orders 1, 2, 3")]
        if failed.any():
            handles.append(Patch(facecolor="none", edgecolor="0.5", hatch="////", label="failed speed"))
        ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
        ax.set_title(title, fontsize=11)
        return fig

    # 3-D stacked spectra: filled profiles, drawn back to front so that the
    # nearer spectra hide the farther ones (the classic waterfall)
    fig = _figure(9.0, 6.5)
    ax = fig.add_subplot(projection="3d")
    ok = np.flatnonzero(~failed & np.isfinite(amp).all(axis=1))
    if ok.size > max_lines:
        ok = ok[np.round(np.linspace(0, ok.size - 1, max_lines)).astype(int)]
    floor_db = 20 * np.log10(vmin)
    cmap = mcolors.LinearSegmentedColormap.from_list("speed", ["#1f4e79", "#c0392b"])
    verts, edge, zs = [], [], []
    for j, k in enumerate(ok):
        f = order * speeds[k] / 60.0
        db = 20 * np.log10(np.clip(amp[k], vmin, None))
        verts.append(np.column_stack([np.r_[f[0], f, f[-1]], np.r_[floor_db, db, floor_db]]))
        edge.append(cmap(j / max(len(ok) - 1, 1)))
        zs.append(speeds[k])
    polys = PolyCollection(verts, facecolors=(1, 1, 1, 0.85), edgecolors=edge, linewidths=0.6)
    ax.add_collection3d(polys, zs=zs, zdir="y")
    sl = np.array([s_lo, s_hi])
    for o, text in mesh_lines + rot_lines:
        ax.plot(o * sl / 60.0, sl, [floor_db, floor_db], color="0.3",
                ls="--" if o >= z1 else ":", lw=0.9, gid=f"order-{o:g}")
    for o, text in mesh_lines:  # at the far end of the lines, above the profiles
        ax.text(o * s_hi / 60.0, s_hi * 1.03, floor_db, text, fontsize=9, color="0.15", zorder=1000)
    if rot_lines:
        ax.text(3 * s_hi / 60.0, s_hi * 1.03, floor_db, ", ".join(t for _, t in rot_lines) + "  ",
                fontsize=9, color="0.15", ha="right", zorder=1000)
    ax.set_xlabel("frequency (Hz)", labelpad=8)
    ax.set_ylabel("pinion speed (rpm)", labelpad=8)
    ax.set_zlabel("amplitude (dB re 1 N)", labelpad=6)
    ax.set_xlim(0, max_order * s_hi / 60.0)
    ax.set_ylim((s_lo, s_hi) if s_hi > s_lo else (0.95 * s_lo, 1.05 * s_hi))
    ax.set_zlim(floor_db, 20 * np.log10(vmax) + 3)
    ax.view_init(elev=30, azim=-70)
    ax.set_title(title + (f"\n({int(failed.sum())} failed speed(s) left out)" if failed.any() else ""),
                 fontsize=11)
    return fig


def _label_order_lines_map(ax, mesh_lines, rot_lines, s_top, log_frequency):
    """Labels near the top end of the order lines (inside the axes); a label that
    would touch the previous one goes one step lower along its line."""
    box = dict(boxstyle="round,pad=0.15", fc="black", ec="none", alpha=0.45)
    if log_frequency or not rot_lines:
        items = [(o, t, "cyan", "right") for o, t in rot_lines]
    else:  # too close together on a linear axis: one label for the group, right of it
        items = [(max(o for o, _ in rot_lines), ", ".join(t for _, t in rot_lines), "cyan", "left")]
    items += [(o, t, "white", "right") for o, t in mesh_lines]
    fig = ax.figure
    min_gap = 0.04 * fig.get_figwidth() * fig.dpi  # pixels, about one label width
    placed: list[tuple[float, int]] = []
    for o, text, color, ha in items:
        for level in range(5):
            y = (0.985 - 0.065 * level) * s_top
            x_pix = ax.transData.transform((o * y / 60.0, y))[0]
            if all(lv != level or abs(x_pix - xp) >= min_gap for xp, lv in placed):
                break
        placed.append((x_pix, level))
        ax.text(o * y / 60.0, y, text, color=color, fontsize=9, ha=ha, va="top", bbox=box)


# --------------------------------------------------------------------------- files

def save_figure(fig: Figure, path, formats=("png",), dpi: float | None = None) -> list[Path]:
    """Write ``fig`` as ``path.<fmt>`` for each of ``formats`` ("png", "svg", "pdf").

    An image suffix on ``path`` is replaced; missing folders are created; each file
    is written to a temporary file and renamed into place. Returns the paths.
    """
    path = Path(path)
    if path.suffix.lower() in (".png", ".svg", ".pdf"):
        path = path.with_suffix("")
    path.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in formats:
        fmt = fmt.lower().lstrip(".")
        if fmt not in ("png", "svg", "pdf"):
            raise ValueError(f"unsupported figure format {fmt!r} (png, svg, pdf)")
        target = path.with_name(f"{path.name}.{fmt}")
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fig.savefig(fh, format=fmt, dpi=dpi)
            os.chmod(tmp, _file_mode())  # mkstemp makes 0o600 files
            os.replace(tmp, target)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        written.append(target)
    return written
