"""Writing a run's or a sweep's files: the Dataset, the CSV summary and the figures.

Used by the CLI and the demo; physics modules never import this.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tgear.viz import plots
from tgear.io.results import save_results, write_summary_csv

__all__ = ["write_run", "write_sweep", "figures_for"]


def figures_for(ds) -> dict:
    """The figures of a run (dim ``time``) or a sweep (dim ``speed_rpm``)."""
    if "speed_rpm" in ds.dims:
        figs = {"dynamic_coefficient": plots.plot_dynamic_coefficient(ds),
                "bearing_rms": plots.plot_bearing_rms(ds),
                "bearing_rms_dynamic": plots.plot_bearing_rms(ds, dynamic=True)}
        if ds.sizes["speed_rpm"] >= 2 and "bearing_spectrum" in ds:
            extra = [d for d in ds["dynamic_coefficient"].dims if d != "speed_rpm"]
            selections = [{}] if not extra else [{extra[0]: v} for v in ds[extra[0]].values]
            for sel in selections:
                tag = "".join(f"_{k}_{v}" for k, v in sel.items())
                figs[f"waterfall_B1{tag}"] = plots.plot_waterfall(
                    ds, bearing=str(ds.bearing.values[0]), select=sel or None)
                figs[f"waterfall_mesh{tag}"] = plots.plot_waterfall(ds, bearing=None,
                                                                    select=sel or None)
        return figs
    return {"time_spectrum_B1": plots.plot_time_and_spectrum(ds, bearing=str(ds.bearing.values[0])),
            "orbits": plots.plot_orbits(ds),
            "mesh_force": plots.plot_mesh_force(ds)}


def _save_figs(ds, out: Path, formats) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg", force=False)
    written = []
    for name, fig in figures_for(ds).items():
        for fmt in formats:
            p = out / f"{name}.{fmt}"
            plots.save_figure(fig, p, formats=(fmt,))
            written.append(p)
    return written


def write_run(ds, out, *, stem="run", formats=("png",), force=False) -> list[Path]:
    """Save a single-speed Dataset and its figures under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem}_{ds.attrs['speed_rpm']:.0f}rpm.nc"
    save_results(ds, path, force=force)
    return [path] + _save_figs(ds, out, formats)


def write_sweep(ds, out, *, stem="sweep", formats=("png",), force=False) -> list[Path]:
    """Save a sweep Dataset, its CSV summary and figures under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    nc = out / f"{stem}.nc"
    save_results(ds, nc, force=force)
    csv = out / f"{stem}.csv"
    if csv.exists() and not force:
        raise FileExistsError(f"{csv} exists: pass --force to overwrite")
    write_summary_csv(ds, csv)
    return [nc, csv] + _save_figs(ds, out, formats)


def parse_speeds(text: str) -> np.ndarray:
    """``START:STOP:STEP`` (inclusive of STOP when it falls on the grid) or ``a,b,c``."""
    from tgear.config import ConfigError
    try:
        if ":" in text:
            a, b, c = (float(v) for v in text.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            return np.arange(a, b + 1e-9 * max(abs(b), 1.0), c)
        return np.array([float(v) for v in text.split(",") if v.strip()])
    except ValueError:
        raise ConfigError(f"--speeds-rpm {text!r}: expected START:STOP:STEP with STEP > 0 and "
                          "STOP >= START, or a comma-separated list of speeds") from None


def render_gallery(sweep_file, img_dir, *, speed_rpm: float = 525.0 * 30.0 / np.pi,
                   dpi: int = 80) -> list[Path]:
    """The README gallery: ``img_dir/demo_*.png`` from a ``make demo`` sweep file
    (R, RMS reactions, the B1 waterfall) and from runs of the embedded configs at
    ``speed_rpm`` (default the paper's Fig. 7 speed): the B1 trace and spectrum and
    the orbits (``paper_spur``), the quasi-static TE (``paper_spur``) and the
    loaded contact lines (``paper_helical``)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from tgear.config import load_config
    from tgear.model.assembly import build_model
    from tgear.viz.plots_linear import plot_load_distribution, plot_transmission_error
    from tgear.io.results import load_results
    from tgear.analysis.static import solve_static
    from tgear.runs.sweep import simulate
    sweep = load_results(sweep_file)
    spur = build_model(load_config("paper_spur"))
    run = simulate(spur, speed_rpm, "nonlinear")
    helical = build_model(load_config("paper_helical"))
    figs = {"demo_dynamic_coefficient": plots.plot_dynamic_coefficient(sweep),
            "demo_bearing_rms": plots.plot_bearing_rms(sweep),
            "demo_waterfall_B1": plots.plot_waterfall(sweep, bearing="B1"),
            "demo_time_spectrum_B1": plots.plot_time_and_spectrum(run, bearing="B1", log=True),
            "demo_orbits": plots.plot_orbits(run),
            "demo_te": plot_transmission_error(solve_static(spur, speed_rpm), "paper_spur"),
            "demo_load_helical": plot_load_distribution(solve_static(helical, speed_rpm),
                                                        helical)}
    img = Path(img_dir)
    return [p for name, fig in figs.items()
            for p in plots.save_figure(fig, img / name, formats=("png",), dpi=dpi)]
