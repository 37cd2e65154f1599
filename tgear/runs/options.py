"""The options of a run or a sweep, typed and checked once (:class:`RunOptions`).

:func:`tgear.simulate` and :func:`tgear.sweep` take them as keywords
(``steps_per_mesh=16``) or as a ``RunOptions`` (``options=``); both end here,
where every value is checked and a bad one raises a
:class:`~tgear.config.ConfigError` naming the option, the value and what is
allowed.

One ``engine`` chooses how the time steps are taken:

* ``"python"``: the one-speed steps in Python (NumPy around the Taichi force
  kernels);
* ``"compiled"``: the compiled steps, every step of a revolution in one Taichi
  kernel launch — for one speed, or ``batch`` speeds in lock step;
* ``"numpy"``: the NumPy twins of the kernels (the reference the kernels are
  tested against): the one-speed steps on the force kernels' twins, or for a
  batch the compiled steps' twin.

None takes the config's ``solver.engine`` where it applies (a batched sweep:
the compiled steps). The older ``backend="numpy"`` and ``batch_engine="python"``
still work for this release, with a ``DeprecationWarning``: both mean
``engine="numpy"``.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field, fields

from tgear.config import ConfigError

__all__ = ["RunOptions", "ENGINES"]

#: the engines of :class:`RunOptions` (module docstring)
ENGINES = ("python", "compiled", "numpy")

#: old option names → the engine they mean, kept for one release
DEPRECATED = {("backend", "taichi"): None, ("backend", "numpy"): "numpy",
              ("batch_engine", "auto"): None, ("batch_engine", "python"): "numpy"}


@dataclass(frozen=True, kw_only=True)
class RunOptions:
    """How to run one speed, or each speed of a sweep.

    ``mesh_model``: "nonlinear" (the contact grid) or "linear" (its mean stiffness);
    ``steps_per_mesh``: time steps per mesh period (None: the config's
    ``solver.steps_per_mesh``, raised by ``solver.max_time_step_us``);
    ``record_revolutions``, ``max_transient_revolutions``, ``steady_tolerance``,
    ``steady_state``: the run schedule (None: the config's ``solver`` values);
    ``imbalance``: the rotating imbalance forces on or off;
    ``engine``: module docstring; ``static``: a static solution to start from
    (:func:`tgear.solve_static` at the run's speed); ``resolve_contact_events``:
    split the steps at the instants a whole contact line enters or leaves;
    ``batch`` (sweeps): speeds integrated in lock step; ``continuation``
    (sweeps): each speed starts from the previous one's final state.
    """

    mesh_model: str = "nonlinear"
    steps_per_mesh: int | None = None
    record_revolutions: float | None = None
    max_transient_revolutions: float | None = None
    steady_tolerance: float | None = None
    steady_state: str | None = None
    imbalance: bool = True
    engine: str | None = None
    static: object = field(default=None, compare=False, repr=False)
    resolve_contact_events: bool = True
    batch: int = 0
    continuation: bool = False

    def __post_init__(self):
        _choice("mesh_model", self.mesh_model, ("nonlinear", "linear"))
        _choice("engine", self.engine, ENGINES + (None,))
        _choice("steady_state", self.steady_state, ("auto", "transient", "periodic", None))
        if self.steps_per_mesh is not None:
            _number("steps_per_mesh", self.steps_per_mesh, lo=8, integer=True)
        for name in ("record_revolutions", "steady_tolerance"):
            if getattr(self, name) is not None:
                _number(name, getattr(self, name), lo=0.0, open_lo=True)
        if self.max_transient_revolutions is not None:
            _number("max_transient_revolutions", self.max_transient_revolutions, lo=0.0)
        _number("batch", self.batch, lo=0, integer=True)
        for name in ("imbalance", "resolve_contact_events", "continuation"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} = {getattr(self, name)!r}: allowed True or False")
        if self.batch > 1 and self.continuation:
            raise ConfigError("batch and continuation cannot be combined: the speeds of a batch "
                              "start together")
        if self.batch > 1 and self.engine == "python":
            raise ConfigError("engine = 'python' with batch = "
                              f"{self.batch}: the speeds of a batch are stepped by the compiled "
                              "steps; allowed engine 'compiled', 'numpy' or None")

    @classmethod
    def of(cls, options: "RunOptions | None" = None, **kwargs) -> "RunOptions":
        """``options`` (or the defaults) with the keywords ``kwargs`` replacing
        fields; the deprecated ``backend`` and ``batch_engine`` are translated
        (module docstring). An unknown keyword is a ConfigError listing the
        allowed ones."""
        base = options if options is not None else cls()
        if not isinstance(base, RunOptions):
            raise ConfigError(f"options = {base!r}: allowed a tgear.runs.options.RunOptions")
        for old in ("backend", "batch_engine"):
            if old in kwargs:
                value = kwargs.pop(old)
                if (old, value) not in DEPRECATED:
                    allowed = ", ".join(repr(v) for (k, v) in DEPRECATED if k == old)
                    raise ConfigError(f"{old} = {value!r}: allowed {allowed} (deprecated: use "
                                      f"engine = one of {', '.join(map(repr, ENGINES))})")
                engine = DEPRECATED[(old, value)]
                warnings.warn(f"{old} = {value!r} is deprecated: use engine = "
                              f"{engine!r}" if engine else f"{old} = {value!r} is deprecated: "
                              "leave it out", DeprecationWarning, stacklevel=3)
                if engine is not None:
                    kwargs.setdefault("engine", engine)
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise ConfigError(f"run options {unknown}: unknown; allowed: {', '.join(sorted(names))}")
        return dataclasses.replace(base, **kwargs)

    @property
    def kernels(self) -> str:
        """The force kernels' implementation: "numpy" (the twins) or "taichi"."""
        return "numpy" if self.engine == "numpy" else "taichi"

    def setup_kwargs(self) -> dict:
        """The keywords of :func:`tgear.dynamics.setup.setup_dynamics`."""
        return dict(mesh_model=self.mesh_model, steps_per_mesh=self.steps_per_mesh,
                    imbalance=self.imbalance, backend=self.kernels, static=self.static,
                    resolve_contact_events=self.resolve_contact_events)

    def schedule_kwargs(self) -> dict:
        """The keywords of :func:`tgear.dynamics.run.run_dynamics` and ``run_batch``."""
        return dict(record_revolutions=self.record_revolutions,
                    max_transient_revolutions=self.max_transient_revolutions,
                    steady_tolerance=self.steady_tolerance, steady_state=self.steady_state)

    def as_dict(self) -> dict:
        """The options that differ from the defaults (a sweep's attributes and its
        store's fingerprint)."""
        default = RunOptions()
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name != "static" and getattr(self, f.name) != getattr(default, f.name)}


def _choice(name, value, allowed):
    if value not in allowed:
        shown = ", ".join(repr(a) for a in allowed)
        raise ConfigError(f"{name} = {value!r}: allowed {shown}")


def _number(name, value, lo, open_lo=False, integer=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok and integer:
        ok = float(value).is_integer()
    if not ok or not math.isfinite(value) or value < lo or (open_lo and value == lo):
        kind = "an integer" if integer else "a number"
        bound = f"> {lo:g}" if open_lo else f">= {lo:g}"
        raise ConfigError(f"{name} = {value!r}: allowed {kind} {bound}")
