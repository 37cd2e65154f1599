"""The one Taichi initialisation of tgear (the package's only global state).

Taichi is initialised lazily, on the CPU backend, in double precision, with the
network version check off and the start-up banner silenced. Facts of Taichi 1.7
on the CPU backend that shape it (docs/architecture.md §7):

* the first kernel launch must happen on the thread that called ``ti.init``:
  :func:`ensure_taichi` calls ``ti.sync()`` right after the init;
* forking a process after ``ti.init`` hangs: a forked child that tries to use the
  kernels gets a :class:`TaichiRuntimeError` telling it to use the spawn start
  method instead;
* 64-bit default integers (``default_ip=ti.i64``) make the kernels' first launch
  in a process much shorter. Taichi 1.7's offline cache keeps each kernel's LLVM
  IR, and every process runs LLVM's optimisation and code generation on it again
  at the first launch; with 32-bit integers most of that time goes to LLVM's
  ScalarEvolution proving that the kernels' i32 index arithmetic does not
  overflow (a profile of the start-up shows it in SCEV and ConstantRange).
  With integer literals of 64 bits the index sums are formed in i64 and there is
  nothing to prove; the results are bit-identical (start-up times:
  docs/benchmarks.md; the mesh kernel's flat loops: :mod:`tgear.kernels.mesh`).
  Range-for loops stay i32 in Taichi, which warns at every literal bound
  ("Casting range_for boundary values from i64 to i32"): :func:`ensure_taichi`
  filters exactly that warning, the only one this choice causes (tgear's bounds
  are far below 2³¹). Kernels of the user's own, compiled after tgear
  initialised Taichi, get i64 literals too.
* Taichi 1.7 turns every kernel's Python source into its IR again in every
  process (the offline cache is keyed on that IR), and for each of the ~27 000
  AST nodes of tgear's kernels it formats a source excerpt for error messages
  with :class:`textwrap.TextWrapper`: a sizeable share of tgear's start-up, for
  2 200 distinct lines. :func:`ensure_taichi` gives Taichi's AST module a wrapper
  that remembers each line's wrapping (:func:`_remember_source_excerpts`, on Taichi
  1.7 only); the messages are unchanged.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import textwrap
import threading
import warnings

__all__ = ["ensure_taichi", "TaichiRuntimeError", "is_initialised", "debug_enabled",
           "check_finite", "KernelOutputError", "prepared_launch", "plain_launches",
           "lazy_build"]

_lock = threading.Lock()
_init_pid: int | None = None

#: Taichi's warning at a range-for bound of 64 bits, which every literal bound is
#: under ``default_ip=ti.i64`` (module docstring); the bound is cast to i32
RANGE_FOR_I64_WARNING = "Casting range_for boundary values from i64 to i32"


class TaichiRuntimeError(RuntimeError):
    """Taichi cannot be used as tgear needs it (wrong precision, forked process)."""


class KernelOutputError(FloatingPointError):
    """Debug mode (``TI_DEBUG=1``): a kernel returned NaN or Inf."""


def debug_enabled() -> bool:
    """``TI_DEBUG=1`` in the environment: Taichi's debug mode (bounds checks) and a
    NaN/Inf check of every kernel output (:func:`check_finite`)."""
    return os.environ.get("TI_DEBUG", "").strip().lower() not in ("", "0", "false", "off")


def check_finite(kernel: str, out, inputs) -> None:
    """Raise :class:`KernelOutputError` naming ``kernel`` if ``out`` (rows = batch)
    holds NaN or Inf; says which row and whether its input row was finite."""
    import numpy as np
    out = np.asarray(out)
    bad = ~np.isfinite(out)
    if not bad.any():
        return
    row = int(np.argwhere(bad)[0][0]) if out.ndim > 1 else 0
    inp = np.asarray(inputs)
    inp_row = inp[row] if inp.ndim > 1 and row < len(inp) else inp
    finite_in = bool(np.isfinite(inp_row).all())
    raise KernelOutputError(
        f"TI_DEBUG: the {kernel} kernel returned {int(np.isnan(out).sum())} NaN and "
        f"{int(np.isinf(out).sum())} Inf values (first in batch row {row}); its input row "
        f"was {'finite' if finite_in else 'NOT finite'} (first values "
        f"{np.ravel(inp_row)[:4].tolist()})")


def _import_taichi():
    """Import Taichi quietly. Its banner is switched off by the environment, not by
    redirecting stdout: Taichi inspects sys.stdout at import and, finding a
    replaced stream (Jupyter, pytest, a redirect), wraps every kernel launch in a
    print and a log line; TI_ENABLE_PYBUF=0 turns that off (tgear kernels never print)."""
    os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
    os.environ.setdefault("TI_ENABLE_PYBUF", "0")
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
    import taichi as ti
    return ti


@functools.lru_cache(maxsize=1 << 16)
def _wrapped_lines(text: str, width: int) -> tuple:
    """``textwrap.TextWrapper(width=width).wrap(text)``, remembered."""
    return tuple(textwrap.TextWrapper(width=width).wrap(text))


class _RememberingTextWrapper(textwrap.TextWrapper):
    """A :class:`textwrap.TextWrapper` whose :meth:`wrap` remembers its answers
    when only ``width`` was set (how Taichi's AST transformer makes its wrappers:
    one per node, for the node's source line and its caret line). ``wrap`` is a pure
    function of the text and the options, so the answers are the same."""

    def __init__(self, width: int = 70, **options):
        super().__init__(width=width, **options)
        self._remember = not options

    def wrap(self, text):
        if self._remember and isinstance(text, str):
            return list(_wrapped_lines(text, self.width))
        return super().wrap(text)


#: the Taichi release (major, minor) whose private AST module
#: :func:`_remember_source_excerpts` was written for and tested with
EXCERPT_PATCH_TAICHI = (1, 7)


def _remember_source_excerpts(ti) -> bool:
    """Make Taichi's AST transformer wrap source excerpts with
    :class:`_RememberingTextWrapper` instead of :class:`textwrap.TextWrapper`;
    True when it does.

    Why: Taichi 1.7 re-parses every kernel in every process and, for each AST
    node, wraps its source line and caret line for a possible error message,
    making a new ``TextWrapper`` per node: a sizeable share of tgear's start-up,
    for 2 200 distinct lines (module docstring). Remembering each line's wrapping
    removes that share; the messages stay the same
    (tests/test_runtime.py).

    How: the module attribute ``TextWrapper`` of Taichi's private module
    ``taichi.lang.ast.ast_transformer_utils`` is replaced, the only change to
    Taichi. Only on Taichi ``EXCERPT_PATCH_TAICHI`` and only where that attribute
    is still :class:`textwrap.TextWrapper`: on another version, or without the
    module or the attribute, Taichi is left unpatched (a longer start-up,
    nothing else changes) with a one-line warning."""
    try:
        from taichi.lang.ast import ast_transformer_utils as utils
    except ImportError:
        utils = None
    current = getattr(utils, "TextWrapper", None)
    if current is _RememberingTextWrapper:
        return True
    version = tuple(getattr(ti, "__version__", ()))[:2]
    if version == EXCERPT_PATCH_TAICHI and current is textwrap.TextWrapper:
        utils.TextWrapper = _RememberingTextWrapper
        return True
    found = "no ast_transformer_utils.TextWrapper" if current is None else f"its {current!r}"
    warnings.warn(f"tgear: Taichi {'.'.join(map(str, version)) or '?'} ({found}): source excerpts "
                  f"not remembered (written for Taichi {EXCERPT_PATCH_TAICHI[0]}."
                  f"{EXCERPT_PATCH_TAICHI[1]}); kernels compile more slowly",
                  RuntimeWarning, stacklevel=2)
    return False


def _already_initialised(ti) -> bool:
    prog = getattr(ti.lang.impl.get_runtime(), "prog", None)
    return prog is not None


def is_initialised() -> bool:
    """True when this process has initialised Taichi through tgear."""
    return _init_pid == os.getpid()


def ensure_taichi(num_threads: int | None = None):
    """Initialise Taichi once (CPU, f64) and return the ``taichi`` module.

    Raises
    ------
    TaichiRuntimeError
        if this process was forked from one that had initialised Taichi, or if
        Taichi was initialised elsewhere without ``default_fp=ti.f64``.
    """
    global _init_pid
    pid = os.getpid()
    if _init_pid == pid:
        return _import_taichi()
    with _lock:
        if _init_pid == pid:
            return _import_taichi()
        if _init_pid is not None:
            raise TaichiRuntimeError(
                "tgear's Taichi runtime was initialised in a parent process and this "
                "process was forked from it: forked Taichi runtimes hang. Start worker "
                "processes with the 'spawn' method (multiprocessing.get_context('spawn'))."
            )
        ti = _import_taichi()
        _remember_source_excerpts(ti)
        if _already_initialised(ti):
            fp = ti.lang.impl.get_runtime().default_fp
            if fp != ti.f64:
                raise TaichiRuntimeError(
                    f"Taichi was already initialised with default_fp={fp}; tgear needs "
                    "ti.init(arch=ti.cpu, default_fp=ti.f64). Remove the other ti.init "
                    "call or make it use f64."
                )
        else:
            kwargs = dict(arch=ti.cpu, default_fp=ti.f64, default_ip=ti.i64,
                          log_level=ti.WARN, offline_cache=True, debug=debug_enabled())
            if num_threads is not None:
                kwargs["cpu_max_num_threads"] = int(num_threads)
            with contextlib.redirect_stdout(io.StringIO()):
                ti.init(**kwargs)
            warnings.filterwarnings("ignore", RANGE_FOR_I64_WARNING, Warning)
        ti.sync()
        _init_pid = pid
        return ti


def plain_launches() -> bool:
    """``TGEAR_PLAIN_LAUNCH=1`` (or debug mode): kernel launches prepared from now
    on go through Taichi's ordinary call path instead (:func:`prepared_launch`;
    read when a launch is prepared, i.e. at a workspace's first launch)."""
    flag = os.environ.get("TGEAR_PLAIN_LAUNCH", "").strip().lower()
    return debug_enabled() or flag not in ("", "0", "false", "off")


def prepared_launch(kernel, *args, ordinary=None):
    """A zero-argument callable that launches the Taichi kernel ``kernel(*args)``
    (``ordinary``: the callable of the ordinary path, default ``kernel``, e.g. a
    wrapper with debug checks); its ``__name__`` says which path it takes
    ("prepared" or "plain").

    Taichi's ordinary call re-inspects and re-packs every argument at every
    launch: for a one-array kernel that Python work costs several times the launch
    itself, and it shows in a time step's profile (``tgear bench --only profile``:
    ``kernel_impl.py``; docs/benchmarks.md). The solver's kernels are called with
    the same arguments every time — one persistent work array whose contents
    change, and fixed scalars — so the launch context is built once here (the arguments set
    as Taichi's ``Kernel.launch_kernel`` sets them, taichi 1.7) and each call is
    the compiled kernel's launch alone. The arrays must stay allocated and
    C-contiguous (they are kept referenced here); writes into them are seen by
    the next launch. Only plain arguments are prepared — f64 ndarrays of the
    declared ndim, integer and real scalars of the declared kind, templates —
    anything else, other Taichi internals, or :func:`plain_launches` give the
    ordinary call; tests/test_runtime.py checks both paths give identical
    results."""
    import numpy as np

    def plain():
        return (ordinary or kernel)(*args)

    if plain_launches():
        return plain
    try:
        ti = ensure_taichi()
        from taichi.lang import impl
        from taichi.types import ndarray_type, primitive_types
        primal = kernel._primal
        if len(args) != len(primal.arguments) or primal.return_type is not None \
                or getattr(primal, "has_print", False):
            return plain
        t_kernel = primal.compiled_kernels[primal.ensure_compiled(*args)]
        ctx = t_kernel.make_launch_context()
        slot = 0
        for spec, value in zip(primal.arguments, args):
            ann = spec.annotation
            if isinstance(ann, ti.template):
                continue
            if isinstance(ann, ndarray_type.NdarrayType):
                if not (isinstance(value, np.ndarray) and value.dtype == np.float64
                        and value.flags.c_contiguous and ann.dtype in (None, ti.f64)
                        and ann.ndim in (None, value.ndim)):
                    return plain
                ctx.set_arg_external_array_with_shape((slot,), int(value.ctypes.data),
                                                      value.nbytes, value.shape, 0)
            elif id(ann) in primitive_types.integer_type_ids and isinstance(value, (int, np.integer)):
                ctx.set_arg_int((slot,), int(value))
            elif id(ann) in primitive_types.real_type_ids and isinstance(
                    value, (int, float, np.integer, np.floating)):
                ctx.set_arg_float((slot,), float(value))
            else:
                return plain
            slot += 1
        prog = impl.get_runtime().prog
        compiled = prog.compile_kernel(prog.config(), prog.get_device_caps(), t_kernel)
        launch = prog.launch_kernel
    except Exception:   # other Taichi internals: the ordinary path still works
        return plain

    def prepared(_keep=args):
        launch(compiled, ctx)
    return prepared


def lazy_build(build):
    """A function returning ``build()``, called once, after :func:`ensure_taichi`
    (a kernel module's kernels are defined at their first use, never at import)."""
    built = []

    def get():
        if not built:
            ensure_taichi()
            built.append(build())
        return built[0]
    return get
