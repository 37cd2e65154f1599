"""The ``tgear`` command line.

Errors: bad input prints one line on stderr and exits 2; a numerical failure
exits 1 with where it happened; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tgear.version import __version__
from tgear.config import ConfigError, load_config, parse_override

EXIT_BAD_INPUT = 2
# speeds per lock-step batch of `tgear demo`: 1, one at a time per worker. The compiled
# batch steps step the full model faster than two workers one speed at a time, but
# load their kernel first (from Taichi's cache, or compiled where there is none), and
# the demo's speeds settle after different numbers of revolutions (docs/benchmarks.md).
DEMO_BATCH = 1
EXIT_NUMERICAL = 1


def _load(args):
    overrides = dict(parse_override(s) for s in (args.set or []))
    return load_config(args.config, overrides=overrides or None)


def _add_config(p):
    p.add_argument("config", nargs="?", default=None,
                   help="TOML config file or embedded name (default: paper_spur)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config key, e.g. --set gear.helix_angle_deg=10")


def cmd_info(args) -> int:
    from tgear.app.summary import model_summary
    print(model_summary(_load(args), speed_rpm=args.speed_rpm))
    return 0


def _speed(args, config):
    return args.speed_rpm if args.speed_rpm is not None else config.operating.speed


def cmd_static(args) -> int:
    from tgear.model.assembly import build_model
    from tgear.analysis.static import solve_static
    from tgear.app.summary import static_summary
    config = _load(args)
    model = build_model(config)
    print(static_summary(model, solve_static(model, _speed(args, config))))
    return 0


def cmd_modes(args) -> int:
    from tgear.analysis.modal import modal
    from tgear.model.assembly import build_model
    from tgear.app.summary import modes_summary
    config = _load(args)
    model = build_model(config)
    rng = None
    if args.stability_max_rpm:
        rng = np.linspace(args.stability_max_rpm / 20, args.stability_max_rpm, 20)
    print(modes_summary(modal(model, _speed(args, config), stability_range_rpm=rng)))
    return 0


def _progress(args, total, desc):
    """A tqdm bar (quiet with --quiet or when stderr is not a terminal)."""
    from tqdm.auto import tqdm
    quiet = getattr(args, "quiet", False) or not sys.stderr.isatty()
    return tqdm(total=total, desc=desc, disable=quiet, unit="speed", leave=False)


def _sweep_dataset(args, config, speeds, param, store=None, cancel=None):
    from tgear.model.assembly import build_model
    from tgear.runs.sweep import parameter_sweep, sweep
    bm, opts = _sweep_options(args, config)
    if param:
        name, values = param
        total = len(values) * len(speeds)
        with _progress(args, total, "sweep") as bar:
            return parameter_sweep(config, name, values, speeds, bm, progress=_bar_update(bar),
                                   store=store, cancel=cancel, **opts)
    model = build_model(config)
    with _progress(args, len(speeds), "sweep") as bar:
        workers = getattr(args, "workers", None) or 1
        if getattr(args, "scheduler", None):
            from tgear.runs.sweep import dask_executor
            client, ex = dask_executor(args.scheduler)
            with client:
                return sweep(model, speeds, bm, progress=_bar_update(bar), executor=ex,
                             store=store, cancel=cancel, **opts)
        if workers > 1:
            from tgear.runs.sweep import process_executor
            with process_executor(workers) as ex:
                return sweep(model, speeds, bm, progress=_bar_update(bar), executor=ex,
                             store=store, cancel=cancel, **opts)
        return sweep(model, speeds, bm, progress=_bar_update(bar), store=store, cancel=cancel,
                     **opts)


def _bar_update(bar):
    def prog(done, n, speed):
        bar.n = done
        bar.set_postfix_str(f"{speed:.0f} rpm")
        bar.refresh()
    return prog


def _sweep_speeds(args, config):
    from tgear.viz.report import parse_speeds
    if args.speeds_rpm:
        return parse_speeds(args.speeds_rpm)
    sw = config.sweep
    return np.linspace(sw.speed_min, sw.speed_max, sw.n_speeds)


def _sweep_options(args, config):
    bm = args.bearing_model or config.solver.bearing_model
    opts = {}
    if getattr(args, "steps_per_mesh", None):
        opts["steps_per_mesh"] = args.steps_per_mesh
    if getattr(args, "continuation", False):
        opts["continuation"] = True
    batch = getattr(args, "batch", None)
    if batch is None and getattr(args, "func", None) is cmd_demo and "continuation" not in opts:
        batch = DEMO_BATCH
    if batch is not None:
        if batch < 0:
            raise ConfigError(f"--batch {batch}: must be ≥ 0 (0 or 1: one speed at a time)")
        if batch > 1:
            opts["batch"] = batch
    return bm, opts


def _sweep_param(args):
    if not args.param:
        return None
    name, _, vals = args.param.partition("=")
    values = [v.strip() for v in vals.split(",") if v.strip()]
    if not name or not values:
        raise ConfigError(f"--param {args.param!r}: expected NAME=v1,v2,...")
    if name != "bearing_model":
        try:
            values = [float(v) for v in values]
        except ValueError:
            raise ConfigError(f"--param {args.param!r}: the values of {name} must be "
                              "numbers") from None
    return name, values


def _sweep_store(args, config, out: Path, stem: str):
    """The folder that keeps every finished speed (``OUT/STEM.parts``)."""
    from tgear.runs.store import SweepStore, fingerprint
    resume = getattr(args, "resume", False)
    if not (args.force or resume):
        for p in (out / f"{stem}.nc", out / f"{stem}.csv"):
            if p.exists():  # say it now, not after the whole sweep
                raise FileExistsError(f"{p} exists: pass --force to overwrite it, or --resume "
                                      "to complete an interrupted sweep")
    bm, opts = _sweep_options(args, config)
    fp = fingerprint(config.to_toml(), bm, opts)
    fp["param"] = args.param
    return SweepStore(out / f"{stem}.parts", fp, resume=resume, force=args.force)


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def cmd_sweep(args) -> int:
    import signal
    import threading
    import time
    from tgear.viz.report import write_sweep
    t0 = time.time()
    config = _load(args)
    out = Path(args.out)
    speeds, param = _sweep_speeds(args, config), _sweep_param(args)  # bad input: before any file
    store = _sweep_store(args, config, out, "sweep")
    cancel = threading.Event()
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        ds = _sweep_dataset(args, config, speeds, param, store, cancel)
    except KeyboardInterrupt:  # Ctrl-C outside a speed, or in a parallel sweep
        cancel.set()
        if args.param:
            raise
        from tgear.runs.store import load_partial_sweep
        ds = load_partial_sweep(store.folder)
    finally:
        signal.signal(signal.SIGTERM, previous)
    n_asked = len(speeds) * (len(param[1]) if param else 1)
    n_done = int(ds.status.size)
    files = write_sweep(ds, out, force=True, formats=tuple(args.format.split(",")))
    failed = int((ds.status.values != "ok").sum())
    if cancel.is_set() or n_done < n_asked:
        print(f"tgear: interrupted after {n_done} of {n_asked} speeds ({time.time() - t0:.1f} s); "
              f"the partial results are in {out}/ and every finished speed is kept in "
              f"{store.folder}/: rerun with --resume to compute only the missing speeds",
              file=sys.stderr)
        return 130
    print(f"swept {n_done} speeds ({failed} failed) in {time.time() - t0:.1f} s; "
          f"wrote {len(files)} files to {out}/ (finished speeds kept in {store.folder}/)")
    return 0


def cmd_run(args) -> int:
    import time
    from tgear.model.assembly import build_model
    from tgear.runs.sweep import simulate
    t0 = time.time()
    config = _load(args)
    model = build_model(config)
    speed = _speed(args, config)
    ds = simulate(model, speed, args.bearing_model or config.solver.bearing_model,
                  engine=getattr(args, "engine", None),
                  **({"steps_per_mesh": args.steps_per_mesh} if args.steps_per_mesh else {}))
    from tgear.viz.report import write_run   # matplotlib: loaded once the run is computed
    files = write_run(ds, args.out, force=args.force, formats=tuple(args.format.split(",")))
    rms = ", ".join(f"{b} {v:.1f} N" for b, v in zip(ds.bearing.values, ds.bearing_reaction_rms.values))
    print(f"{speed:.1f} rpm ({ds.attrs['bearing_model']} bearings): R = {float(ds.dynamic_coefficient):.4f}; "
          f"RMS bearing reactions {rms}; {ds.attrs['transient_revolutions']:.0f} transient revolutions")
    first = ds.attrs.get("first_mesh_separation_s", float("nan"))
    if first == first:
        print(f"note: loss of mesh (every contact point open) first at t = {first:.6g} s, "
              f"{100 * float(ds.mesh_separation_fraction):.2f} % of the recorded steps",
              file=sys.stderr)
    print(f"wrote {len(files)} files to {args.out}/ in {time.time() - t0:.1f} s")
    return 0


def cmd_plot(args) -> int:
    from tgear.viz.report import _save_figs
    from tgear.io.results import load_results
    from pathlib import Path
    ds = load_results(args.results)
    out = Path(args.out or Path(args.results).with_suffix(""))
    out.mkdir(parents=True, exist_ok=True)
    files = _save_figs(ds, out, tuple(args.format.split(",")))
    print(f"wrote {len(files)} figures to {out}/")
    return 0


def cmd_demo(args) -> int:
    from tgear.app.summary import model_summary
    config = _load(args)
    print(model_summary(config))
    print()
    args.speeds_rpm = args.speeds_rpm or None
    args.force = True  # the demo is meant to be rerun: it refreshes results/
    return cmd_sweep(args)


def cmd_paper(args) -> int:
    import time
    if args.report:
        return _paper_report(args)
    from tgear.studies.paper import paper_studies
    t0 = time.time()
    bars = {}

    def prog(stage, done, total):
        if args.quiet:
            return
        if stage not in bars:
            for b in bars.values():
                b.close()
            bars[stage] = _progress(args, total, stage)
            if bars[stage].disable:
                print(f"tgear paper: {stage} ...", file=sys.stderr, flush=True)
        bars[stage].n = done
        bars[stage].refresh()

    try:
        res = paper_studies(args.out, quick=args.quick, workers=args.workers, progress=prog,
                            force=args.force)
    finally:
        for b in bars.values():
            b.close()
    print(res.summary, end="")
    print(f"wrote {len(res.files)} files to {args.out}/ in {time.time() - t0:.1f} s")
    return 0


def _paper_report(args) -> int:
    """``tgear paper --report DIR [--md FILE]``: docs/paper.md from a full run's files."""
    from tgear.studies.paper_report import paper_markdown
    src = Path(args.report)
    if not (src / "study.json").is_file():
        print(f"tgear paper: {src} holds no study (study.json missing): run tgear paper "
              f"--out {src} first", file=sys.stderr)
        return 2
    text = paper_markdown(src)
    if args.md:
        Path(args.md).write_text(text)
        print(f"wrote {args.md} from {src}/")
    else:
        print(text, end="")
    return 0


def cmd_config_doc(args) -> int:
    from tgear.config import schema_markdown
    print(schema_markdown())
    return 0


def cmd_bench(args) -> int:
    from tgear.bench.suite import SECTIONS, format_report, run_bench, write_json
    if args.report:
        return _bench_report(args)
    only = tuple(x.strip() for x in args.only.split(",") if x.strip()) if args.only else SECTIONS
    bad = sorted(set(only) - set(SECTIONS))
    if bad:
        raise ConfigError(f"--only {args.only!r}: unknown section(s) {', '.join(bad)}; "
                          f"allowed {','.join(SECTIONS)}")
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    result = run_bench(only, quick=args.quick, repeats=args.repeats, log=log)
    print(format_report(result))
    if args.json:
        write_json(result, args.json)
        print(f"wrote {args.json}")
    return 0


BENCH_MARKER = "<!-- below: generated by tgear bench --report -->"


def _bench_report(args) -> int:
    """``tgear bench --report FILE.json [--md PAGE]``: the tables of a saved bench run,
    printed or written into PAGE below its marker line (the text above is kept)."""
    import json
    from tgear.bench.suite import format_report
    src = Path(args.report)
    try:
        result = json.loads(src.read_text())
    except (OSError, ValueError) as err:
        print(f"tgear bench: --report {src}: not a bench JSON file ({err})", file=sys.stderr)
        return 2
    tables = format_report(result)
    if not args.md:
        print(tables)
        return 0
    page = Path(args.md)
    head = page.read_text().split(BENCH_MARKER)[0].rstrip() if page.exists() else "# Benchmarks"
    page.write_text(f"{head}\n\n{BENCH_MARKER}\n\n## Latest run (`{src.name}`)\n\n{tables}\n")
    print(f"wrote {page} from {src}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tgear", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"tgear {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True)
    sp = sub.add_parser("info", help="print the model summary of a config")
    _add_config(sp)
    sp.add_argument("--speed-rpm", type=float, default=None,
                    help="pinion speed of the ISO 6336-1 K_v line (default: the config's)")
    sp.set_defaults(func=cmd_info)
    for name, fn, text in (("sweep", cmd_sweep, "R, RMS bearing reactions and spectra over speeds"),
                           ("demo", cmd_demo, "the paper's spur sweep on the embedded default config")):
        sp = sub.add_parser(name, help=text)
        _add_config(sp)
        sp.add_argument("--speeds-rpm", default=None,
                        help="START:STOP:STEP or a,b,c (default: the config's [sweep])")
        sp.add_argument("--param", default=None, metavar="NAME=v1,v2",
                        help="second sweep parameter: helix_angle_deg, torque_Nm, imbalance_mm, "
                             "clearance_um, viscosity_Pa_s, bearing_model or a dotted config key")
        sp.add_argument("--bearing-model", choices=("linear", "nonlinear"), default=None)
        sp.add_argument("--steps-per-mesh", type=int, default=None)
        sp.add_argument("--out", default="results", help="output folder (default: results)")
        sp.add_argument("--force", action="store_true", help="overwrite existing files")
        sp.add_argument("--resume", action="store_true",
                        help="complete an interrupted sweep in --out: compute only the speeds "
                             "missing from OUT/sweep.parts/")
        sp.add_argument("--quiet", action="store_true", help="no progress bar")
        sp.add_argument("--continuation", action="store_true",
                        help="start each speed from the previous one's final state")
        sp.add_argument("--batch", type=int, default=None, metavar="B",
                        help="integrate B speeds at a time in lock step (their steps "
                             "compiled: one kernel launch per revolution for all of them); "
                             "0 or 1: one at a time"
                             + (f" (default {DEMO_BATCH}; 1 with --continuation)"
                                if name == "demo" else ""))
        sp.add_argument("--format", default="png", help="figure formats, e.g. png,svg")
        sp.add_argument("--workers", type=int, default=2 if name == "demo" else 1,
                        help="local worker processes (spawn)")
        sp.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the speeds on a Dask distributed cluster, e.g. "
                             "tcp://host:8786 (chunks of speeds per task)")
        sp.set_defaults(func=fn)
    sp = sub.add_parser("run", help="one speed: time series, spectra, R, RMS")
    _add_config(sp)
    sp.add_argument("--speed-rpm", type=float, default=None)
    sp.add_argument("--bearing-model", choices=("linear", "nonlinear"), default=None)
    sp.add_argument("--steps-per-mesh", type=int, default=None)
    sp.add_argument("--out", default="results")
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--quiet", action="store_true")
    sp.add_argument("--format", default="png", help="figure formats, e.g. png,svg")
    sp.add_argument("--engine", choices=("python", "compiled", "numpy"), default=None,
                    help="python: the one-speed steps; compiled: the compiled steps, faster "
                         "per step after their kernel's first launch in the process (long "
                         "runs); numpy: the one-speed steps on the kernels' NumPy twins; "
                         "default: the config's solver.engine (python)")
    sp.set_defaults(func=cmd_run)
    sp = sub.add_parser("plot", help="re-plot saved results (.nc)")
    sp.add_argument("results")
    sp.add_argument("--out", default=None)
    sp.add_argument("--format", default="png", help="png,svg")
    sp.set_defaults(func=cmd_plot)
    for name, fn, text in (("static", cmd_static, "rigid-body position, static shape, bearing states, TE"),
                           ("modes", cmd_modes, "natural frequencies, mesh energy, critical speeds")):
        sp = sub.add_parser(name, help=text)
        _add_config(sp)
        sp.add_argument("--speed-rpm", type=float, default=None, help="pinion speed (default: the config's)")
        if name == "modes":
            sp.add_argument("--stability-max-rpm", type=float, default=None,
                            help="search the oil-film stability threshold up to this speed")
        sp.set_defaults(func=fn)
    sp = sub.add_parser("bench", help="headless benchmarks: kernels vs NumPy twins, time step, sweep")
    sp.add_argument("--quick", action="store_true", help="small sizes, few repeats: a quick check")
    sp.add_argument("--only", default=None, metavar="mesh,bearing,step,sweep,profile",
                    help="comma-separated sections (default: all)")
    sp.add_argument("--repeats", type=int, default=None, help="repeats per timing (default 5, quick 1)")
    sp.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    sp.add_argument("--report", default=None, metavar="FILE.json",
                    help="measure nothing: print the tables of a saved run (with --md, write "
                         "them into that page below its marker line)")
    sp.add_argument("--md", default=None, metavar="PAGE", help="with --report: the page to update")
    sp.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    sp.set_defaults(func=cmd_bench)
    sp = sub.add_parser("paper", help="the paper's Figs. 4-7 analogues (R, RMS, spectra)")
    sp.add_argument("--out", default="results/paper", help="output folder (default: results/paper)")
    sp.add_argument("--quick", action="store_true",
                    help="4 speeds, short transients: a smoke test")
    sp.add_argument("--workers", type=int, default=1, help="local worker processes (spawn)")
    sp.add_argument("--force", action="store_true", help="overwrite existing files")
    sp.add_argument("--quiet", action="store_true", help="no progress output")
    sp.add_argument("--report", default=None, metavar="DIR",
                    help="compute nothing: write the Markdown report (docs/paper.md) of the "
                         "full run in DIR")
    sp.add_argument("--md", default=None, metavar="FILE",
                    help="with --report: write to FILE instead of standard output")
    sp.set_defaults(func=cmd_paper)
    sp = sub.add_parser("config-doc", help="print the config reference (Markdown)")
    sp.set_defaults(func=cmd_config_doc)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, FileExistsError, FileNotFoundError, IsADirectoryError,
            PermissionError) as exc:
        if args.debug:
            raise
        print(f"tgear: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # numerical failures: say where, exit 1
        from tgear.elements.bearing import BearingError
        from tgear.dynamics.setup import SimulationError
        from tgear.io.results import ResultsError
        from tgear.analysis.static import StaticError
        if args.debug:
            raise
        if isinstance(exc, ResultsError):
            print(f"tgear: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if isinstance(exc, (SimulationError, StaticError, BearingError)):
            print(f"tgear: numerical failure: {exc}", file=sys.stderr)
            return EXIT_NUMERICAL
        raise
    except KeyboardInterrupt:
        print("tgear: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
