"""The run schedule of every engine: from the static state (or a given one) through
the transient — or the shooting of the periodic state — to the record, for one
speed or a batch of speeds in lock step (:class:`RunTracker`).

Each speed is in one :class:`Phase`. SHOOTING: period maps of the periodic
steady state (:mod:`tgear.dynamics.periodic`), fed one map at a time; a map the
steps cannot complete restarts from the best iterate at the next period
boundary; converged, the speed records, otherwise its transient goes on from
the best state. TRANSIENT: windows of one pinion revolution; a window's R
and RMS bearing reactions are compared with those of the window ``lag``
forcing periods earlier (:func:`run_schedule`) and the speed records when they
change by less than the steady tolerance, or when the transient budget is
spent. RECORDING: ``record_revolutions``; when the record started from a shot
state and spans whole periods it must repeat that state
(:meth:`tgear.dynamics.periodic.Shooting.verify`), or the transient goes on and
the record is taken again. FINISHED.

The steps are either engine's (:class:`tgear.dynamics.stepper.OneSpeedSteps`:
the Python step of one speed; :class:`tgear.dynamics.march.CompiledSteps`: the
compiled steps of a batch): the tracker advances all stepping speeds in chunks
up to the next decision of any of them and reads the steps' output rows
(:func:`tgear.dynamics.march.out_layout`). :func:`run_dynamics` and
:func:`run_batch` are the two entry points.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from tgear.analysis.signals import rms, steady_state_reached
from tgear.blas import one_blas_thread
from tgear.dynamics.setup import SimulationError

__all__ = ["Phase", "RunTracker", "Trajectory", "DivergenceMonitor", "run_batch",
           "run_dynamics", "run_schedule", "vibration_energy"]


class Phase(IntEnum):
    """Where a speed's run is."""

    SHOOTING = 0
    TRANSIENT = 1
    RECORDING = 2
    FINISHED = 3


@dataclass
class Trajectory:
    """Recorded time series of one run (the last ``record`` steps)."""

    time: np.ndarray
    mesh_force: np.ndarray
    transmission_error: np.ndarray
    bearing_force: np.ndarray      # film force on the journals (n_t, nb, 2)
    journal_position: np.ndarray   # (n_t, nb, 2)
    contact_loss: np.ndarray
    line_force: np.ndarray         # (n_t, n_lines) force per potential contact line (N)
    mesh_force_peak: float         # max F_mesh over the record, contact-event instants included
    transient_revolutions: float
    steps: int
    newton_iterations: int         # force evaluations of the Newton iterations (restarts not counted)
    mesh_separation_time: float = float("nan")   # first instant all contact points are open (s)
    mesh_separated_steps: int = 0                # steps of the record with every contact open
    final_state: tuple = None                    # (U, V) at the end (continuation)
    periodic: object = None                      # tgear.dynamics.periodic.PeriodicResult when shot


#: Divergence: the vibration energy, sampled once per revolution window, grows by
#: at least DIVERGENCE_GROWTH per window for DIVERGENCE_WINDOWS windows in a row
#: (after DIVERGENCE_SKIP start-up windows, while the response builds up).
DIVERGENCE_GROWTH = 2.0


DIVERGENCE_WINDOWS = 4


DIVERGENCE_SKIP = 2


def vibration_energy(s, U, V) -> float:
    """E = ½ VᵀMV + ½ ΔUᵀ K ΔU about the static state (J): kinetic plus the strain
    energy of the linear structure (and of the linearised films)."""
    dU = U - s.U0
    return 0.5 * float(V @ (s.M @ V)) + 0.5 * float(dU @ (s.K @ dU))


class DivergenceMonitor:
    """Detects a diverging response from the energy at the end of each window.

    A stable, damped system under periodic forcing settles to a periodic state,
    so its energy sampled once per revolution converges; sustained exponential
    growth (×``growth`` per window for ``windows`` windows after ``skip``) means an
    unstable operating point (e.g. linearised films above the stability
    threshold) or a numerical divergence. Raises :class:`SimulationError`."""

    def __init__(self, speed_rpm, growth=DIVERGENCE_GROWTH, windows=DIVERGENCE_WINDOWS,
                 skip=DIVERGENCE_SKIP):
        self.speed, self.growth, self.windows, self.skip = speed_rpm, growth, windows, skip
        self.energies = []

    def check(self, energy: float, t: float) -> None:
        e = self.energies
        e.append(energy)
        if not np.isfinite(energy):
            raise SimulationError(f"diverging response at {self.speed:.6g} rpm, t = {t:.6g} s: "
                                  "the state is no longer finite", self.speed, t)
        tail = e[self.skip:]
        if len(tail) <= self.windows:
            return
        last = tail[-self.windows - 1:]
        ratios = [b / a if a > 0 else np.inf for a, b in zip(last[:-1], last[1:])]
        if min(ratios) >= self.growth:
            rate = (last[-1] / last[0]) ** (1.0 / self.windows) if last[0] > 0 else np.inf
            raise SimulationError(
                f"diverging response at {self.speed:.6g} rpm, t = {t:.6g} s: the vibration "
                f"energy grew ×{rate:.3g} per revolution for {self.windows} revolutions "
                f"({last[0]:.3g} J → {last[-1]:.3g} J): an unstable operating point (e.g. "
                "linearised films above the stability threshold) or a time step too coarse",
                self.speed, t)


def run_schedule(s, record_revolutions=None, max_transient_revolutions=None,
                 steady_tolerance=None, steady_state=None) -> tuple:
    """(steps per revolution, recorded steps, maximum transient revolutions, steady
    tolerance, lag in windows, steps per shooting period or None) of a run, from
    the arguments or the config (the last: :func:`tgear.dynamics.periodic.periodic_steps`
    of ``steady_state``, default ``solver.steady_state``).

    The lag: a window's R and RMS are compared with the window one forcing period
    earlier — one revolution, or the gear's revolution (≈ Z2/Z1 pinion
    revolutions) when the gear carries an imbalance, whose slow rotating force
    otherwise modulates the gear bearings."""
    cfg = s.model.config.solver
    rec_rev = float(record_revolutions or cfg.record_revolutions)
    max_rev = float(cfg.max_transient_revolutions if max_transient_revolutions is None
                    else max_transient_revolutions)
    tol = float(steady_tolerance or cfg.steady_tolerance)
    z1 = s.model.gear_pair.z1
    per_rev = z1 * s.steps_per_mesh
    lag = 1
    nonlinear_mesh = s.mesh_model == "nonlinear"
    if ((s.imbalance and s.model.config.operating.imbalance_gear > 0)
            or (nonlinear_mesh and (s.model.config.gear.runout_gear > 0
                                    or np.ptp(s.model.mesh.e2) > 0))):
        lag = max(1, int(round(s.model.gear_pair.z2 / z1)))
    from tgear.dynamics.periodic import periodic_steps
    n_period = periodic_steps(s, steady_state or cfg.steady_state, max_rev)
    return per_rev, int(round(rec_rev * per_rev)), max_rev, tol, lag, n_period


class Records:
    """Per-speed buffers: the current transient window (R and RMS of the steady
    criterion) and the recorded revolutions (the Trajectory)."""

    def __init__(self, setups, per_rev, n_rec, lay):
        s0 = setups[0]
        model = s0.model
        B, nb = len(setups), len(model.bearings)
        self.bd = s0.bearing_dofs
        pair = model.gear_pair
        self.win_fm = np.zeros((B, per_rev))
        self.win_fb = np.zeros((B, per_rev, nb, 2))
        self.n_rec = n_rec
        nl = lay["peak"] - lay["lines"]
        self.rec = dict(t=np.zeros((B, n_rec)), fm=np.zeros((B, n_rec)), te=np.zeros((B, n_rec)),
                        fb=np.zeros((B, n_rec, nb, 2)), pos=np.zeros((B, n_rec, nb, 2)),
                        loss=np.zeros((B, n_rec)), lines=np.zeros((B, n_rec, nl)))
        self.lay = lay
        self.linear_bearings = s0.bearing_model != "nonlinear"
        if self.linear_bearings:
            self.load = np.array([[bs.load for bs in s.static.bearings] for s in setups])
            self.Kb = np.array([[bs.K for bs in s.static.bearings] for s in setups])
            self.Cb = np.array([[bs.C for bs in s.static.bearings] for s in setups])
            self.U0b = np.array([s.U0[self.bd] for s in setups])
        self.linear_mesh = s0.mesh_model != "nonlinear"
        if self.linear_mesh:
            self.F0 = np.array([s.static.mesh_force for s in setups])
            self.kbar = np.array([float(np.mean(s.static.mesh_stiffness_curve)) for s in setups]
                                 ) * np.cos(pair.base_helix_angle)
            self.te0 = np.array([s.transmission_error(s.U0) for s in setups])

    def film(self, idx, rows):
        """Film forces (m, N, nb, 2) of output rows (m, N, n_out): the short
        bearings', or the linearised films' about the static state."""
        lay, nb = self.lay, len(self.bd)
        m, N = rows.shape[:2]
        if not self.linear_bearings:
            return rows[:, :, lay["film"]:lay["pos"]].reshape(m, N, nb, 2)
        pos = rows[:, :, lay["pos"]:lay["vel"]].reshape(m, N, nb, 2) - self.U0b[idx, None]
        vel = rows[:, :, lay["vel"]:lay["vel"] + 2 * nb].reshape(m, N, nb, 2)
        return (-self.load[idx, None] - np.einsum("bkij,bnkj->bnki", self.Kb[idx], pos)
                - np.einsum("bkij,bnkj->bnki", self.Cb[idx], vel))

    def mesh_force(self, idx, rows):
        """F_mesh (m, N) of output rows: the contact's, or the constant stiffness's."""
        if not self.linear_mesh:
            return rows[:, :, self.lay["fm"]]
        return self.F0[idx, None] + self.kbar[idx, None] * (rows[:, :, self.lay["te"]]
                                                            - self.te0[idx, None])

    def window(self, idx, k, rows):
        """Rows (m, N) into the transient windows at positions k (m, N)."""
        self.win_fm[idx[:, None], k] = self.mesh_force(idx, rows)
        self.win_fb[idx[:, None], k] = self.film(idx, rows)

    def record(self, idx, k, rows):
        """Rows (m, N) into the records at positions k (m, N)."""
        r, lay, nb = self.rec, self.lay, len(self.bd)
        m, N = rows.shape[:2]
        i = idx[:, None]
        r["t"][i, k] = rows[:, :, lay["t"]]
        r["fm"][i, k] = self.mesh_force(idx, rows)
        r["te"][i, k] = rows[:, :, lay["te"]]
        r["fb"][i, k] = self.film(idx, rows)
        r["pos"][i, k] = rows[:, :, lay["pos"]:lay["vel"]].reshape(m, N, nb, 2)
        r["loss"][i, k] = rows[:, :, lay["loss"]]
        r["lines"][i, k] = rows[:, :, lay["lines"]:lay["peak"]]

class RunTracker:
    """The schedule of the speeds of ``steps`` (module docstring).

    ``schedule``: :func:`run_schedule`'s tuple; ``min_transient_revolutions``: the
    shortest transient; ``on_finished(i, trajectory)`` is called as each speed
    finishes; ``progress(revolutions)`` at the end of a transient window (and of
    the shooting); ``cancel`` (a ``threading.Event``) stops with a
    ``KeyboardInterrupt``. :meth:`run` returns (trajectories {i: Trajectory},
    failures {i: (rerun, message)}, errors {i: exception}): ``rerun`` is True
    where the steps could not step the speed (Newton, a bearing state), False
    for a diverging response."""

    def __init__(self, steps, schedule, *, min_transient_revolutions=1.0, on_finished=None,
                 cancel=None, progress=None):
        from tgear.dynamics.periodic import shooting_for
        self.steps, self.setups = steps, steps.setups
        B = len(self.setups)
        (self.per_rev, self.n_rec, max_rev, self.tol, self.lag,
         self.n_period) = schedule
        self.budget = max_rev * self.per_rev - 1e-9
        self.min_transient = min_transient_revolutions * self.per_rev
        self.on_finished, self.cancel, self.progress = on_finished, cancel, progress
        self.rec = Records(self.setups, self.per_rev, self.n_rec, steps.lay)
        self.static_force = np.array([s.static.mesh_force for s in self.setups])
        self.phase = np.full(B, Phase.TRANSIENT)
        self.win_start = np.zeros(B, int)
        self.rec_start = np.zeros(B, int)
        self.history = [[] for _ in range(B)]
        self.peak = np.full(B, -np.inf)
        self.first_sep = np.full(B, np.nan)
        self.sep_steps = np.zeros(B, int)
        self.waiting = {}      # b -> the state a shooting speed restarts from at the next period
        self.monitors = [DivergenceMonitor(s.speed_rpm) for s in self.setups]
        self.out, self.failures, self.errors = {}, {}, {}
        self.shooters, self.iterates, self.shot = {}, {}, {}
        if self.n_period:
            self.phase[:] = Phase.SHOOTING
            for b, s in enumerate(self.setups):
                self.shooters[b] = shooting_for(s, self.n_period, max_rev * self.per_rev,
                                                self.tol)
                self.iterates[b] = np.concatenate(steps.state(b))
                steps.set_state(b, self.iterates[b], 0)
        else:
            for b in range(B):
                self.start_transient(b, 0)

    # ---------------------------------------------------------------- phases
    def start_transient(self, b, n):
        """The transient windows of speed b from step n (none once the budget is spent)."""
        if n >= self.budget:
            self.start_record(b, n)
            return
        self.phase[b], self.win_start[b] = Phase.TRANSIENT, n
        self.history[b] = []

    def start_record(self, b, n):
        self.phase[b], self.rec_start[b], self.peak[b], self.sep_steps[b] = \
            Phase.RECORDING, n, -np.inf, 0
        if self.n_rec == 0:
            self.finish(b, n)

    def leave(self, b, rerun, exc):
        """Speed b stops with a failure."""
        self.phase[b] = Phase.FINISHED
        self.steps.alive[b] = False
        self.failures[b] = (rerun, str(exc))
        self.errors[b] = exc

    def check(self, b, t) -> bool:
        """The divergence test of speed b at t; False (and the speed stopped) when it diverges."""
        U, V = self.steps.state(b)
        try:
            self.monitors[b].check(vibration_energy(self.setups[b], U, V), t)
            return True
        except SimulationError as exc:
            self.leave(b, False, exc)
            return False

    def finish(self, b, n):
        """Speed b's record is complete at step n: its Trajectory (or, when a shot
        state does not repeat, the transient goes on)."""
        shooter = self.shooters.get(b)
        if (shooter is not None and shooter.converged and self.n_rec
                and self.n_rec % self.n_period == 0):
            # the record integrated the shot state over whole periods: it must repeat
            ok = shooter.verify(np.concatenate(self.steps.state(b)), self.tol)
            self.shot[b] = shooter.result
            if not ok:
                self.start_transient(b, n)
                return
        s, r = self.setups[b], self.rec.rec
        fm = r["fm"][b]
        pk = max(float(np.max(fm)), float(self.peak[b])) if self.n_rec else 0.0
        U, V = self.steps.state(b)
        traj = Trajectory(r["t"][b].copy(), fm.copy(), r["te"][b].copy(), r["fb"][b].copy(),
                          r["pos"][b].copy(), r["loss"][b].copy(), r["lines"][b].copy(), pk,
                          self.rec_start[b] / self.per_rev, n, int(self.steps.iterations[b]),
                          float(self.first_sep[b]), int(self.sep_steps[b]),
                          (s.full(U), s.full(V)), self.shot.get(b))
        self.phase[b] = Phase.FINISHED
        self.out[b] = traj
        if self.on_finished is not None:
            self.on_finished(b, traj)

    def shoot(self, b, n, failure=None):
        """Speed b's period map ended at step n (``failure``: the reason it could
        not be completed): the next iterate, or the end of the shooting."""
        sh = self.shooters[b]
        if failure is not None:
            if sh.best is None:        # the first map: nothing to go on from (a failure)
                self.phase[b] = Phase.FINISHED
                return
            sh.failure = f"a period map failed: {failure}"
            self.steps.revive(b)
            px = None
        else:
            px = np.concatenate(self.steps.state(b))
        nxt = sh.next(self.iterates[b], px)
        if nxt is not None:
            self.iterates[b] = nxt
            self.restart(b, nxt, n)
            return
        self.shot[b] = res = sh.result
        if res.state is not None:
            self.restart(b, res.state, n)
        if self.progress is not None:
            self.progress(n / self.per_rev)
        if res.converged:
            self.start_record(b, n)
        else:
            self.start_transient(b, n)

    def restart(self, b, x, n):
        """Speed b from the state x at step n, or at the next period boundary."""
        if n % self.n_period:
            self.waiting[b] = x
        else:
            self.steps.set_state(b, x, n)

    def window_end(self, b, n, t):
        """Speed b's transient window ended at step n."""
        if not self.check(b, t):
            return
        rec, h = self.rec, self.history[b]
        h.append({"R": np.max(rec.win_fm[b]) / self.static_force[b], "rms": rms(rec.win_fb[b])})
        steady = (len(h) > self.lag and n >= self.min_transient
                  and steady_state_reached(h[-1 - self.lag], h[-1], self.tol))
        if steady or n >= self.budget:
            self.start_record(b, n)
        else:
            self.win_start[b] = n

    # ---------------------------------------------------------------- the loop
    def chunk(self, idx, n) -> int:
        """Steps to the next decision of any of the speeds ``idx`` (at most a revolution)."""
        N = self.per_rev
        ph = self.phase[idx]
        tr = ph == Phase.TRANSIENT
        if tr.any():
            N = min(N, int(np.min(self.win_start[idx[tr]] + self.per_rev - n)))
        rc = ph == Phase.RECORDING
        if rc.any():
            N = min(N, int(np.min(self.rec_start[idx[rc]] + self.n_rec - n)))
        if (ph == Phase.SHOOTING).any() or self.waiting:
            N = min(N, self.n_period - n % self.n_period)
        return N

    def run(self) -> tuple:
        """Every speed to its end (class docstring), BLAS on one thread
        (:func:`tgear.blas.one_blas_thread`)."""
        with one_blas_thread():
            return self._run()

    def _run(self) -> tuple:
        steps, lay = self.steps, self.rec.lay
        n = 0
        while True:
            idx = np.flatnonzero(steps.alive & (self.phase != Phase.FINISHED))
            idx = np.array([b for b in idx if b not in self.waiting], int)
            if not len(idx) and not self.waiting:
                break
            if self.cancel is not None and self.cancel.is_set():
                raise KeyboardInterrupt("cancelled")
            N = self.chunk(idx, n)
            if len(idx):
                rows = steps.advance(idx, n, N)
                dropped = idx[~steps.alive[idx]]
                keep = steps.alive[idx]
                idx, rows = idx[keep], rows[keep]
            else:
                dropped, rows = idx, np.zeros((0, N, lay["size"]))
            n += N
            for b in dropped:
                if self.phase[b] == Phase.SHOOTING:
                    self.shoot(b, n, failure=steps.failed[b])
            self.record_rows(idx, rows, n, N)
            if self.n_period and n % self.n_period == 0:
                for b in list(self.waiting):
                    self.steps.set_state(b, self.waiting.pop(b), n)
            t = rows[:, -1, lay["t"]]
            ends = False
            for j, b in enumerate(idx):
                ph = self.phase[b]
                if ph == Phase.RECORDING and n - self.rec_start[b] >= self.n_rec:
                    if self.check(b, t[j]):
                        self.finish(b, n)
                elif ph == Phase.SHOOTING and n % self.n_period == 0:
                    self.shoot(b, n)
                elif ph == Phase.TRANSIENT and n - self.win_start[b] >= self.per_rev:
                    ends = True
                    self.window_end(b, n, t[j])
            if ends and self.progress is not None:
                self.progress(n / self.per_rev)
        for b, reason in steps.failed.items():
            if b not in self.failures:
                s = self.setups[b]
                self.failures[b] = (True, f"at {s.speed_rpm:.1f} rpm: {reason}")
                self.errors[b] = steps.errors.get(b, SimulationError(self.failures[b][1]))
        return self.out, self.failures, self.errors

    def record_rows(self, idx, rows, n, N):
        """The rows of the steps n − N … n − 1 into the windows and the records."""
        rec, lay = self.rec, self.rec.lay
        steps = n - N + np.arange(N)          # the steps' indices (each ends at (step + 1) Δt)
        ph = self.phase[idx]
        lost = rows[:, :, lay["loss"]] >= 1.0
        lost &= (ph != Phase.SHOOTING)[:, None]   # not while shooting
        has = lost.any(axis=1) & np.isnan(self.first_sep[idx])
        self.first_sep[idx[has]] = rows[has, np.argmax(lost[has], axis=1), lay["t"]]
        tr, rc = ph == Phase.TRANSIENT, ph == Phase.RECORDING
        self.sep_steps[idx[rc]] += lost[rc].sum(axis=1)
        if tr.any():
            rec.window(idx[tr], steps[None, :] - self.win_start[idx[tr], None], rows[tr])
        if rc.any():
            rec.record(idx[rc], steps[None, :] - self.rec_start[idx[rc], None], rows[rc])
            self.peak[idx[rc]] = np.maximum(self.peak[idx[rc]],
                                            rows[rc, :, lay["peak"]].max(axis=1))


def run_dynamics(s, *, record_revolutions=None, max_transient_revolutions=None,
                 steady_tolerance=None, min_transient_revolutions=1.0, progress=None,
                 cancel=None, initial=None, steady_state=None) -> Trajectory:
    """Integrate one speed (the setup ``s``) with the Python step from the static
    state (or ``initial`` (U, V), see :func:`tgear.dynamics.setup.continued_state`)
    until steady, then record; the final state is in ``Trajectory.final_state``.

    ``steady_state`` (default: the config's ``solver.steady_state``): "transient",
    the transient windows; "periodic", the periodic state by shooting over one
    forcing period (:mod:`tgear.dynamics.periodic`); "auto", periodic where the
    forcing period is the mesh period (:func:`tgear.dynamics.periodic.periodic_steps`).
    The schedule is :class:`RunTracker`'s; a failure raises the
    :class:`~tgear.dynamics.setup.SimulationError` that says where."""
    from tgear.dynamics.stepper import OneSpeedSteps
    steps = OneSpeedSteps(s, initial, cancel)
    schedule = run_schedule(s, record_revolutions, max_transient_revolutions, steady_tolerance,
                            steady_state)
    out, _, errors = RunTracker(steps, schedule, progress=progress, cancel=cancel,
                                min_transient_revolutions=min_transient_revolutions).run()
    if 0 in errors:
        raise errors[0]
    return out[0]


def run_batch(setups, *, record_revolutions=None, max_transient_revolutions=None,
              steady_tolerance=None, min_transient_revolutions=1.0, initial=None,
              on_finished=None, cancel=None, steady_state=None, progress=None):
    """Integrate the speeds of ``setups`` in lock step on the compiled steps
    (:class:`tgear.dynamics.march.CompiledSteps`: the Taichi kernel, or its NumPy
    twin for setups with ``backend="numpy"``), each until its own steady state,
    then record it, with the schedule of :func:`run_dynamics`.

    ``setups``: :class:`tgear.dynamics.setup.DynamicSetup` with one
    :func:`tgear.dynamics.batch.batch_key`, batchable
    (:func:`tgear.dynamics.batch.batchable`). ``initial``: per speed (U, V) or
    None. Returns (trajectories {i: Trajectory}, failures {i: (rerun, message)}):
    ``rerun`` is True where the compiled steps could not step the speed (Newton,
    a bearing state) and the one-speed steps, which halve steps, should run it;
    False for a diverging response (the message says where)."""
    from tgear.dynamics.batch import batch_key, batchable
    from tgear.dynamics.march import CompiledSteps
    if not setups:
        return {}, {}
    if len({batch_key(s) for s in setups}) != 1:
        raise ValueError("run_batch: the setups differ in model, steps per mesh period, bearing "
                         "or mesh model, imbalance or backend; group them by batch_key")
    s0 = setups[0]
    why = batchable(s0.model, s0.bearing_model, s0.mesh_model)
    if why:
        raise ValueError(f"run_batch: {why}")
    schedule = run_schedule(s0, record_revolutions, max_transient_revolutions, steady_tolerance,
                            steady_state)
    if initial is not None and all(i is None for i in initial):
        initial = None
    if initial is not None:
        initial = [i if i is not None else (s.U0, np.zeros_like(s.U0))
                   for i, s in zip(initial, setups)]
    steps = CompiledSteps(setups, schedule[0], initial=initial)
    out, failures, _ = RunTracker(steps, schedule, on_finished=on_finished, cancel=cancel,
                                  progress=progress,
                                  min_transient_revolutions=min_transient_revolutions).run()
    return out, failures
