"""A sweep's finished speeds on disk, written as they finish (nothing computed is lost).

A :class:`SweepStore` is a folder (``results/sweep.parts/`` for ``tgear sweep``)
with a ``manifest.json`` that fingerprints the sweep (config TOML, bearing model,
run options, tgear version) and one results file per finished speed
(``speed-<value>.nc``, written atomically by :func:`tgear.io.results.save_results`).
A failed speed is stored too, with its status and message, so a resumed sweep
does not retry it.

A crash, Ctrl-C or ``kill -9`` leaves every speed finished so far readable:
:func:`load_partial_sweep` stacks them into a sweep Dataset, and a sweep given
the same store with ``resume=True`` computes only the missing speeds. Because a
sweep with a store always assembles its result from the stored files, a resumed
sweep's Dataset is identical to an uninterrupted one's.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import xarray as xr

from tgear.config import ConfigError
from tgear.io.results import ResultsError, _atomic_write, load_results, save_results

__all__ = ["SweepStore", "load_partial_sweep", "fingerprint"]

MANIFEST = "manifest.json"
_PREFIX = "speed-"


def fingerprint(config_toml: str, bearing_model: str, options: dict) -> dict:
    """What must match for stored speeds to belong to the same sweep."""
    from tgear.version import __version__
    opts = {k: _jsonable(v) for k, v in sorted(options.items()) if k not in ("progress", "cancel")}
    return {"config_toml": config_toml, "bearing_model": bearing_model, "options": opts,
            "tgear_version": __version__}


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in v]
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return repr(v)


def _speed_name(speed: float) -> str:
    return f"{_PREFIX}{float(speed)!r}.nc"


class SweepStore:
    """A folder of per-speed results of one sweep.

    ``resume=False`` and ``force=False`` refuse an existing folder (an earlier,
    perhaps interrupted sweep: say ``resume`` or ``force``); ``force=True`` wipes
    it; ``resume=True`` keeps it after checking that its manifest matches
    ``fingerprint`` (raises :class:`~tgear.config.ConfigError` naming what differs).
    """

    def __init__(self, folder, fingerprint: dict | None = None, *, resume: bool = False,
                 force: bool = False, attach: bool = False):
        self.folder = Path(folder)
        self.fingerprint = fingerprint
        if attach:  # a worker writing into a store its parent opened
            return
        manifest = self.folder / MANIFEST
        if self.folder.exists() and not resume:
            if not force:
                raise FileExistsError(
                    f"{self.folder} holds the speeds of an earlier sweep (perhaps interrupted): "
                    "pass --resume to compute only the missing speeds, or --force to start over")
            shutil.rmtree(self.folder)
        if resume and manifest.exists():
            self._check_manifest(manifest)
        else:
            self.folder.mkdir(parents=True, exist_ok=True)
            _atomic_write(manifest, json.dumps(fingerprint, indent=1).encode(), force=True)

    def child(self, label: str, fingerprint: dict) -> "SweepStore":
        """The store of one value of a grid sweep's second parameter (a subfolder)."""
        return SweepStore(self.folder / label, fingerprint, resume=True)

    def _check_manifest(self, manifest: Path) -> None:
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError) as exc:
            raise ResultsError(f"{manifest} is damaged ({exc}); pass --force to start over") from exc
        diff = [k for k in sorted(set(old) | set(self.fingerprint or {}))
                if old.get(k) != (self.fingerprint or {}).get(k)]
        if diff:
            raise ConfigError(
                f"cannot resume {self.folder}: its speeds were computed with a different "
                f"{', '.join(diff)}; pass --force to start over (or use another --out)")

    def done(self) -> dict[float, Path]:
        """Finished speeds (rpm) → file."""
        out = {}
        for path in self.folder.glob(f"{_PREFIX}*.nc"):  # temporaries start with "."
            try:
                out[float(path.name[len(_PREFIX):-3])] = path
            except ValueError:
                continue
        return out

    def put(self, speed: float, summary: xr.Dataset | None, status: str = "ok",
            message: str = "") -> Path:
        """Store one speed's summary (``None`` for a failed speed) atomically."""
        ds = summary.copy() if summary is not None else xr.Dataset()
        ds.attrs = dict(ds.attrs) | {"speed_rpm": float(speed), "status": status,
                                     "message": message}
        return save_results(ds, self.folder / _speed_name(speed), force=True)

    def get(self, speed: float) -> tuple[xr.Dataset | None, str, str]:
        """(summary or None, status, message) of a stored speed."""
        ds = load_results(self.folder / _speed_name(speed))
        status, message = str(ds.attrs.pop("status")), str(ds.attrs.pop("message"))
        ds.attrs.pop("speed_rpm", None)
        return (ds if status == "ok" else None), status, message


def load_partial_sweep(folder) -> xr.Dataset:
    """The speeds stored in ``folder`` (a :class:`SweepStore`), stacked as a sweep
    Dataset in speed order — what an interrupted sweep had finished."""
    from tgear.config import loads_config
    from tgear.model.assembly import build_model
    from tgear.runs.stack import stack_runs
    folder = Path(folder)
    manifest = folder / MANIFEST
    if not manifest.exists():
        raise ResultsError(f"{folder} is not a sweep store (no {MANIFEST})")
    store = SweepStore(folder, attach=True)
    info = json.loads(manifest.read_text())
    model = build_model(loads_config(info["config_toml"]))
    speeds = sorted(store.done())
    parts = [store.get(s) for s in speeds]
    return stack_runs(model, speeds, [p[0] for p in parts], [p[1] for p in parts],
                      [p[2] for p in parts], info["bearing_model"], info["options"])
