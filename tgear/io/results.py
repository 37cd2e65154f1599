"""Results on disk: NetCDF files of the xarray Datasets made by ``simulate`` and
``sweep``, and a CSV summary of a sweep.

Format. NetCDF3 (64-bit offset) written and read by xarray's SciPy engine, so no
HDF5/netCDF4 binary is needed. NetCDF3 knows neither strings, booleans, 64-bit
integers nor list-valued attributes of length one, so ``save_results`` stores
them in the closest NetCDF3 type (strings as UTF-8 char arrays, booleans as int8,
int64 as int32 where the values fit, else float64) and writes one global
attribute, ``tgear_encoding`` (JSON text), that says what to restore;
``load_results`` reads it back and returns the Dataset as it was. A NetCDF file
without that attribute is not a tgear results file and is refused.

Every variable and coordinate gets ``units`` and ``long_name`` attributes: those
already set are kept, the others come from ``METADATA``. Labels (string
coordinates and variables such as ``bearing`` or ``status``) have a
``long_name`` only: a unit means nothing for them.

Writing is atomic: the bytes go to a temporary file in the target folder, which
is flushed and renamed over the target (``os.replace``), so a crash leaves either
the old file or the new one, never half a file. An existing file is only
replaced with ``force=True``.

Reading never unpickles anything: the file's bytes are parsed by SciPy's
NetCDF3 reader from memory; whatever goes wrong (not a NetCDF file, truncated,
written by another program) raises ``ResultsError`` naming the file.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:   # xarray is imported where it is used: a run starts without its import cost
    import xarray as xr

__all__ = ["ResultsError", "METADATA", "LINE_VARIABLES", "annotate", "save_results",
           "load_results", "write_summary_csv", "summary_rows"]

#: Format version written into ``tgear_encoding``; bump it when the layout changes.
FORMAT_VERSION = 1
_ENCODING_ATTR = "tgear_encoding"
_INT32 = np.iinfo(np.int32)

#: Default (units, long_name) of the variables and coordinates of the results
#: schema. ``None`` as units marks a label (strings): no units attribute.
METADATA: dict[str, tuple[str | None, str]] = {
    # coordinates
    "time": ("s", "time"),
    "bearing": (None, "bearing"),
    "axis": (None, "component axis (x: pinion centre to gear centre, y = z × x)"),
    "order": ("1", "frequency order, f / f_r (multiples of the pinion rotation frequency)"),
    "harmonic": ("1", "mesh harmonic number i (frequency i·f_m)"),
    "sideband": ("1", "sideband number k (frequency i·f_m + k·f_r)"),
    "speed_rpm": ("rpm", "pinion speed"),
    "helix_angle_deg": ("degree", "helix angle"),
    "base_helix_angle_deg": ("degree", "base helix angle"),
    "bearing_model": (None, "bearing model"),
    # single-speed variables
    "mesh_force": ("N", "total mesh force F_mesh"),
    "transmission_error": ("m", "dynamic transmission error along the line of action"),
    "bearing_reaction": ("N", "bearing reaction on the housing"),
    "journal_position": ("m", "journal centre relative to the bearing centre"),
    "contact_loss": ("1", "fraction of the potential contact points of the active zone separated"),
    "dynamic_coefficient": ("1", "dynamic coefficient R = max F_mesh(t) / F_mesh,0"),
    "bearing_reaction_rms": ("N", "RMS bearing reaction over the last 5 mesh periods"),
    "bearing_reaction_rms_dynamic": ("N", "RMS of the fluctuating bearing reaction over the last "
                                          "5 mesh periods"),
    # spectral lines of each analysed signal (see LINE_VARIABLES), added below
    # sweep variables
    "contact_loss_max": ("1", "maximum fraction of separated contact points"),
    "time_steps_per_mesh": ("1", "time steps per mesh period used at this speed"),
    "mesh_separation_fraction": ("1", "fraction of the recorded time steps with every contact "
                                      "point open (loss of mesh)"),
    "bearing_reaction_static": ("N", "static bearing reaction on the housing"),
    "line_force": ("N", "force on each potential contact line (from the zone entry)"),
    "transient_revolutions": ("1", "pinion revolutions of transient before the record"),
    "shooting_periods": ("1", "forcing periods integrated by the periodic steady-state "
                              "solver (0: a transient only)"),
    "status": (None, "run status (ok or failed)"),
    "message": (None, "error message of a failed run"),
}


#: The analysed signals of a run and their variables: (spectrum, amplitudes at the
#: mesh harmonics i·f_m, amplitudes at i·f_m + k·f_r, modulation indices m_i).
LINE_VARIABLES: dict[str, tuple[str, str, str, str]] = {
    "projection": ("bearing_spectrum", "harmonic_amplitude", "sideband_amplitude",
                   "modulation_index"),
    "modulus": ("bearing_spectrum_modulus", "harmonic_amplitude_modulus",
                "sideband_amplitude_modulus", "modulation_index_modulus"),
    "xy": ("bearing_spectrum_xy", "harmonic_amplitude_xy", "sideband_amplitude_xy",
           "modulation_index_xy"),
    "mesh_force": ("mesh_force_spectrum", "mesh_force_harmonic_amplitude",
                   "mesh_force_sideband_amplitude", "mesh_force_modulation_index"),
    "transmission_error": ("transmission_error_spectrum", "transmission_error_harmonic_amplitude",
                           "transmission_error_sideband_amplitude",
                           "transmission_error_modulation_index"),
}
#: (units, words naming the signal) of each entry of LINE_VARIABLES
_LINE_SIGNALS = {
    "projection": ("N", "the bearing reaction, projection on the static load"),
    "modulus": ("N", "the bearing reaction, modulus |F|"),
    "xy": ("N", "the bearing reaction, x and y components"),
    "mesh_force": ("N", "the mesh force F_mesh"),
    "transmission_error": ("m", "the transmission error"),
}
_INDEX_TEXT = ("modulation index m_i = (A(i·f_m − f_r) + A(i·f_m + f_r)) / A(i·f_m) of {} "
               "(NaN where A(i·f_m) <= 1e-6 × the largest A(i·f_m) of the signal)")


def _line_metadata() -> dict[str, tuple[str, str]]:
    out = {}
    for key, (spectrum, harmonic, sideband, index) in LINE_VARIABLES.items():
        units, what = _LINE_SIGNALS[key]
        out[spectrum] = (units, f"amplitude spectrum of {what}")
        out[harmonic] = (units, f"amplitude at the mesh harmonic i·f_m of {what}")
        out[sideband] = (units, f"amplitude at i·f_m + k·f_r of {what}")
        out[index] = ("1", _INDEX_TEXT.format(what))
    return out


METADATA.update(_line_metadata())


class ResultsError(ValueError):
    """A results file cannot be read (or a Dataset cannot be stored)."""


# --------------------------------------------------------------------------- metadata

def _is_label(var: xr.Variable | xr.DataArray) -> bool:
    return var.dtype.kind in "USO"


def annotate(ds: xr.Dataset) -> xr.Dataset:
    """A copy of ``ds`` where every variable and coordinate has ``units`` and
    ``long_name`` (existing attributes win; defaults from ``METADATA``).

    A numeric variable that is neither annotated nor in the table gets
    ``long_name`` = its name and ``units`` = "unknown", with a warning.
    """
    out = ds.copy()
    for name in list(out.variables):
        var = out[name]
        attrs = dict(var.attrs)
        units, long_name = METADATA.get(str(name), (None, None))
        attrs.setdefault("long_name", long_name or str(name))
        if not _is_label(var) and "units" not in attrs:
            if units is None:
                warnings.warn(f"tgear.io.results: variable {name!r} has no units and is not in "
                              "METADATA; writing units='unknown'", stacklevel=3)
                units = "unknown"
            attrs["units"] = units
        out[name].attrs = attrs
    return out


# --------------------------------------------------------------------------- encoding

def _encode_attrs(attrs: dict, where: str, problems: list[str]) -> tuple[dict, dict]:
    """NetCDF3-compatible attributes and the types to restore them to."""
    out, types = {}, {}
    for key, value in attrs.items():
        label = f"attribute {key!r} of {where}"
        if key == _ENCODING_ATTR:
            continue
        if isinstance(value, (str, np.str_)):
            out[key] = str(value)
        elif isinstance(value, (bool, np.bool_)):
            out[key], types[key] = np.int8(value), "bool"
        elif isinstance(value, (int, np.integer)):
            if _INT32.min <= value <= _INT32.max:
                out[key] = np.int32(value)
            else:
                out[key] = float(value)
            types[key] = "int"
        elif isinstance(value, (float, np.floating)):
            out[key] = float(value)
        elif isinstance(value, (list, tuple, np.ndarray)):
            arr = np.asarray(value)
            if arr.ndim != 1 or (arr.size and arr.dtype.kind not in "biuf"):
                problems.append(f"{label} must be a string, a number or a 1-D list of numbers "
                                f"(got {type(value).__name__} {arr.dtype}, shape {arr.shape})")
                continue
            if arr.dtype.kind in "biu" and arr.size:
                if arr.min() < _INT32.min or arr.max() > _INT32.max:
                    out[key] = arr.astype(np.float64)
                else:
                    out[key] = arr.astype(np.int32)
                types[key] = "int_list"
            else:
                out[key] = arr.astype(np.float64)
                types[key] = "list"
        else:
            problems.append(f"{label} has type {type(value).__name__}; NetCDF3 stores strings, "
                            "numbers and 1-D lists of numbers only (serialise dicts, e.g. as TOML text)")
    return out, types


def _encode(ds: xr.Dataset) -> tuple[xr.Dataset, dict]:
    """The Dataset as NetCDF3 can hold it, and the JSON-able restore table."""
    import xarray as xr
    problems: list[str] = []
    info: dict = {"format": FORMAT_VERSION, "dtypes": {}, "attr_types": {},
                  "coords": [str(c) for c in ds.coords],
                  "data_vars": [str(v) for v in ds.data_vars]}
    variables = {}
    for name, var in ds.variables.items():
        name = str(name)
        data = var.values
        kind = data.dtype.kind
        if kind == "O":
            flat = data.ravel()
            if not all(isinstance(x, (str, np.str_)) for x in flat):
                problems.append(f"variable {name!r} holds Python objects that are not all strings")
                continue
            data = data.astype(str) if data.size else data.astype("U1")
            kind = "U"
        if kind == "U":
            info["dtypes"][name] = data.dtype.str.lstrip("<>=|")  # keep the width, e.g. "U6"
        elif kind == "S":
            data = np.char.decode(data, "utf-8")
            info["dtypes"][name] = "bytes"
        elif kind == "b":
            data = data.astype(np.int8)
            info["dtypes"][name] = "bool"
        elif kind in "iu" and data.dtype.itemsize >= 4 or kind == "u":
            info["dtypes"][name] = data.dtype.str.lstrip("<>=|")
            if data.size == 0 or (_INT32.min <= data.min() and data.max() <= _INT32.max):
                data = data.astype(np.int32)
            else:
                data = data.astype(np.float64)
        elif kind in "mMc":
            problems.append(f"variable {name!r} has dtype {data.dtype}, which tgear does not store "
                            "(use floats: seconds, real and imaginary parts)")
            continue
        elif kind == "f" and data.dtype.itemsize == 2:
            info["dtypes"][name] = "float16"
            data = data.astype(np.float32)
        attrs, types = _encode_attrs(var.attrs, f"variable {name!r}", problems)
        if types:
            info["attr_types"][name] = types
        variables[name] = xr.Variable(var.dims, data, attrs)
    gattrs, gtypes = _encode_attrs(ds.attrs, "the Dataset", problems)
    if gtypes:
        info["attr_types"][""] = gtypes
    if problems:
        raise ResultsError("cannot store this Dataset as NetCDF3:\n  " + "\n  ".join(problems))
    coords = {n: variables[n] for n in info["coords"] if n in variables}
    data_vars = {n: variables[n] for n in info["data_vars"] if n in variables}
    gattrs[_ENCODING_ATTR] = json.dumps(info, ensure_ascii=True, separators=(",", ":"))
    return xr.Dataset(data_vars, coords, gattrs), info


def _restore_attrs(attrs: dict, types: dict) -> dict:
    out = {}
    for key, value in attrs.items():
        kind = types.get(key)
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value.item()
        if kind == "bool":
            value = bool(np.asarray(value).item())
        elif kind == "int":
            value = int(np.asarray(value).item())
        elif kind == "list":
            value = np.atleast_1d(np.asarray(value, dtype=np.float64))
        elif kind == "int_list":
            value = np.atleast_1d(np.asarray(value)).astype(np.int64)
        elif isinstance(value, np.generic):
            value = value.item()
        elif isinstance(value, np.ndarray):
            value = value.astype(value.dtype.newbyteorder("="))
        out[key] = value
    return out


def _decode(raw: xr.Dataset, info: dict) -> xr.Dataset:
    import xarray as xr
    variables = {}
    dtypes = info.get("dtypes", {})
    attr_types = info.get("attr_types", {})
    for name, var in raw.variables.items():
        name = str(name)
        data = var.values
        target = dtypes.get(name)
        if target == "bool":
            data = data.astype(bool)
        elif target == "bytes":
            data = np.char.encode(data.astype(str), "utf-8")
        elif target is not None and target.startswith("U"):
            data = data.astype(str).astype(np.dtype(target))
        elif target is not None:
            data = data.astype(np.dtype(target))
        elif data.dtype.kind in "OU":
            data = data.astype(str) if data.size else data.astype("U1")
        elif data.dtype.byteorder not in "=|":
            data = data.astype(data.dtype.newbyteorder("="))
        variables[name] = xr.Variable(var.dims, data,
                                      _restore_attrs(var.attrs, attr_types.get(name, {})))
    gattrs = {k: v for k, v in raw.attrs.items() if k != _ENCODING_ATTR}
    gattrs = _restore_attrs(gattrs, attr_types.get("", {}))
    coords = {n: variables[n] for n in info.get("coords", []) if n in variables}
    data_vars = {n: variables[n] for n in info.get("data_vars", []) if n in variables}
    for n, v in variables.items():  # anything not listed (should not happen)
        if n not in coords and n not in data_vars:
            (coords if n in raw.coords else data_vars)[n] = v
    return xr.Dataset(data_vars, coords, gattrs)


# --------------------------------------------------------------------------- files

def _write_all(fh, data: bytes, chunk: int = 1 << 20) -> None:
    """Write ``data`` to the open binary file ``fh`` (in chunks)."""
    view = memoryview(data)
    for start in range(0, len(view), chunk):
        fh.write(view[start:start + chunk])


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _file_mode() -> int:
    """Permissions of a new file (0o666 less the umask), read without changing the umask."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # no /proc: the classic dance
    os.umask(mask)
    return 0o666 & ~mask


def _atomic_write(path: Path, data: bytes, force: bool) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; pass force=True to overwrite it")
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as fh:
            _write_all(fh, data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _file_mode())  # mkstemp makes 0o600 files
        if force:
            os.replace(tmp, path)
        else:
            try:  # link() refuses to clobber: no race between the check and the rename
                os.link(tmp, path)
            except FileExistsError:
                raise FileExistsError(f"{path} exists; pass force=True to overwrite it") from None
            except OSError:  # file system without hard links
                if path.exists():
                    raise FileExistsError(f"{path} exists; pass force=True to overwrite it") from None
                os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(folder)


def save_results(ds: xr.Dataset, path, *, force: bool = False) -> Path:
    """Write a results Dataset (single speed or sweep) to a NetCDF3 file.

    Fills in ``units`` / ``long_name`` (see ``annotate``), encodes what NetCDF3
    cannot hold (see the module docstring), writes atomically and returns the
    path. Raises ``FileExistsError`` if ``path`` exists and ``force`` is false,
    and ``ResultsError`` if the Dataset holds something NetCDF3 cannot store
    (e.g. a dict attribute); nothing is written then.
    """
    path = Path(path)
    encoded, info = _encode(annotate(ds))
    for name in encoded.variables:
        encoded[name].encoding = {"_FillValue": None}
    try:
        data = bytes(encoded.to_netcdf(None, engine="scipy", format="NETCDF3_64BIT"))
    except (TypeError, ValueError) as exc:
        raise ResultsError(f"cannot store this Dataset as NetCDF3: {exc}") from exc
    _atomic_write(path, data, force)
    return path


def _describe_magic(head: bytes) -> str | None:
    """Why these first bytes are not a NetCDF3 file (None if they may be one)."""
    if head[:3] == b"CDF" and head[3:4] in (b"\x01", b"\x02"):
        return None
    if head[:3] == b"CDF" and head[3:4] == b"\x05":
        return "it is a CDF-5 (NETCDF3_64BIT_DATA) file, which the SciPy reader does not read"
    if head[:8] == b"\x89HDF\r\n\x1a\n":
        return "it is an HDF5 / NetCDF4 file; tgear writes NetCDF3 (SciPy engine)"
    if not head:
        return "it is empty"
    return f"it does not start with the NetCDF3 signature (first bytes {head[:8]!r})"


def load_results(path) -> xr.Dataset:
    """Read a results file written by ``save_results``: the same Dataset, in memory.

    Raises ``FileNotFoundError`` if there is no such file and ``ResultsError``
    (a ``ValueError``) if it is not a complete tgear results file.
    """
    import xarray as xr
    path = Path(path)
    data = path.read_bytes()
    why = _describe_magic(data[:8])
    if why:
        raise ResultsError(f"{path} is not a tgear results file: {why}")
    try:
        with xr.open_dataset(io.BytesIO(data), engine="scipy", decode_times=False,
                             decode_timedelta=False, mask_and_scale=False) as raw:
            raw = raw.load()
    except Exception as exc:  # the reader raises many types on a damaged file
        raise ResultsError(f"{path} could not be read as NetCDF3 (truncated or damaged?): "
                           f"{type(exc).__name__}: {exc}") from exc
    text = raw.attrs.get(_ENCODING_ATTR)
    if text is None:
        raise ResultsError(f"{path} is a NetCDF file but not a tgear results file "
                           f"(no {_ENCODING_ATTR!r} attribute)")
    try:
        info = json.loads(str(text))
        version = int(info["format"])
    except (ValueError, KeyError, TypeError, OverflowError) as exc:  # int(Infinity): Overflow
        raise ResultsError(f"{path}: the {_ENCODING_ATTR!r} attribute is damaged ({exc})") from exc
    if version > FORMAT_VERSION:
        raise ResultsError(f"{path} has results format {version}; this tgear reads "
                           f"format {FORMAT_VERSION} and older (update tgear)")
    try:
        return _decode(raw, info)
    except Exception as exc:
        raise ResultsError(f"{path}: cannot restore the Dataset ({type(exc).__name__}: {exc})") from exc


# --------------------------------------------------------------------------- CSV summary

def _as_sweep(ds: xr.Dataset) -> xr.Dataset:
    """A single-speed Dataset seen as a one-speed sweep (the sweep is returned as is)."""
    import xarray as xr
    if "speed_rpm" in ds.dims:
        return ds
    out = {}
    for name in ("dynamic_coefficient", "bearing_reaction_rms", "bearing_reaction_rms_dynamic"):
        if name in ds:
            out[name] = ds[name]
    if "contact_loss" in ds:
        out["contact_loss_max"] = ds["contact_loss"].max()
    out = xr.Dataset(out, attrs=ds.attrs)
    out["status"] = xr.DataArray("ok")
    out["message"] = xr.DataArray("")
    return out.expand_dims(speed_rpm=[float(ds.attrs["speed_rpm"])])


def _cell(value) -> str:
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else repr(float(value))
    if isinstance(value, (np.integer, int)):
        return str(int(value))
    return " ".join(str(value).split())  # one line per row: collapse newlines


def summary_rows(sweep_ds: xr.Dataset) -> tuple[list[str], list[list[str]]]:
    """The header and rows of the sweep summary (see ``write_summary_csv``)."""
    ds = _as_sweep(sweep_ds)
    bearings = [str(b) for b in ds["bearing"].values] if "bearing" in ds.coords else []
    params = [d for d in ds["status"].dims if d != "speed_rpm"] if "status" in ds else []
    if len(params) > 1:
        raise ValueError(f"summary of a sweep over more than one extra parameter {params} "
                         "is not supported; select one value of each first")
    header = ["speed_rpm"] + params + ["R"]
    header += [f"{b}_rms_N" for b in bearings] + [f"{b}_rms_dynamic_N" for b in bearings]
    header += ["contact_loss_max", "status", "message"]

    def get(name, sel, default=np.nan):
        return ds[name].sel(sel).values.item() if name in ds else default

    rows = []
    param_values = ds[params[0]].values if params else [None]
    for speed in ds["speed_rpm"].values:
        for p in param_values:
            sel = {"speed_rpm": speed}
            if params:
                sel[params[0]] = p
            row = [speed] + ([p] if params else []) + [get("dynamic_coefficient", sel)]
            for name in ("bearing_reaction_rms", "bearing_reaction_rms_dynamic"):
                row += [get(name, {**sel, "bearing": b}) for b in bearings]
            row += [get("contact_loss_max", sel), get("status", sel, "ok"), get("message", sel, "")]
            rows.append([_cell(v) for v in row])
    return header, rows


def write_summary_csv(sweep_ds: xr.Dataset, path) -> Path:
    """One CSV row per speed (per speed and parameter value for a grid sweep).

    Columns: ``speed_rpm``, the second sweep parameter if any (e.g.
    ``helix_angle_deg``), ``R``, ``<bearing>_rms_N`` and ``<bearing>_rms_dynamic_N``
    for every bearing, ``contact_loss_max``, ``status``, ``message``. Missing
    values (failed speeds) are empty cells; units are in the column names. A
    single-speed Dataset gives one row. Overwrites ``path`` (atomically).
    """
    header, rows = summary_rows(sweep_ds)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    path = Path(path)
    _atomic_write(path, buf.getvalue().encode("utf-8"), force=True)
    return path
