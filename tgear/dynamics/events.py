"""Contact events in the step grid: where a whole contact line enters or leaves
the zone, how a time step is split there, and where a restarted state takes its
acceleration. One schedule serves every engine: the one-speed steps iterate
:func:`substeps`, the compiled steps read the same sub-steps of a mesh period as
a table (:func:`mesh_period_schedule`).

A spur line switches all its slices at once, a stiffness jump of a whole line;
ending a sub-step at that instant makes R independent of where the jump falls
inside a step (docs/dynamics.md). A sub-step ends at the event with the forces
seen just before it (the entering line not yet in contact); the acceleration
restarts there from the equation of motion with the new contact set. A split
step ends with the acceleration of the equation of motion too, so the shorter
sub-step's amplification of the Newton tolerance (δ/h² in a) is not carried on.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

__all__ = ["EVENT_SNAP", "EVENT_EPS", "SubStep", "SubStepKind", "contact_event_phases",
           "event_offsets", "substeps", "mesh_period_schedule", "restart_offset",
           "restart_time"]

# A resolved contact event closer than this fraction of a step to a step boundary
# is moved onto the boundary, and events closer than this to each other are merged:
# a Newmark sub-step of length h turns an error δ in x (the Newton tolerance) into
# 2δ/h in the velocity, so near-zero sub-steps must not exist.
EVENT_SNAP = 1e-3


# Offset (in steps) of the forces' time just before / after an event instant.
EVENT_EPS = 1e-7


def contact_event_phases(mesh, threshold: float = 0.05) -> np.ndarray:
    """Mesh-period fractions at which contact points enter (ξ = ξ_A) or leave
    (ξ = ξ_E) the active zone, kept where the total stiffness that switches at
    that instant exceeds ``threshold`` of the mean mesh stiffness.

    ξ_kj = ξ_A + p_bt (φ + k) − shift_j, so slice j enters at φ = frac(shift_j/p_bt)
    and leaves at φ = frac((ξ_E − ξ_A + shift_j)/p_bt) for every line k. A spur
    line switches all its slices at once (a jump of k_line); a helical line
    enters slice by slice (jumps of k_line / n_slices), which needs no resolution.
    """
    p = mesh.base_pitch
    kA = float(mesh.k_len(np.array([mesh.xi_A]))[0])
    kE = float(mesh.k_len(np.array([mesh.xi_E]))[0])
    phases = np.concatenate([(mesh.shift / p) % 1.0, ((mesh.xi_E - mesh.xi_A + mesh.shift) / p) % 1.0])
    jumps = np.concatenate([kA * mesh.weight, kE * mesh.weight])
    key = np.round(phases, 9) % 1.0
    uniq = np.unique(key)
    total = np.array([jumps[key == u].sum() for u in uniq])
    return uniq[total > threshold * mesh.mean_stiffness()]


def event_offsets(phases, steps_per_mesh: int, snap: float = EVENT_SNAP) -> dict:
    """Where the events at mesh-period fractions ``phases`` fall in the step grid.

    An event at phase φ lies at p = φ N steps into the mesh period (N =
    ``steps_per_mesh``): in step i = ⌊p⌋ at offset u = p − i. An offset within
    ``snap`` of a boundary moves onto it: u < snap becomes the end (u = 1) of step
    i − 1, u > 1 − snap the end of step i; the exact offset (relative to the step
    that holds the event) still times the force evaluations just before and just
    after it. Events in one step closer than ``snap`` are merged.
    Returns {step index in the period: sorted [(u, u_before, u_after)]}: the
    sub-step ends at u; the forces see u_before − ε before and u_after + ε after.
    """
    out: dict = {}
    for ph in np.asarray(phases, float):
        p = (ph % 1.0) * steps_per_mesh
        i = int(np.floor(p))
        u = p - i
        if u < snap:
            i, u_true, u = i - 1, 1.0 + u, 1.0
        else:
            u_true = u
            if u > 1.0 - snap:
                u = 1.0
        out.setdefault(i % steps_per_mesh, []).append((u, u_true, u_true))
    for i, evs in out.items():
        evs.sort()
        merged = [evs[0]]
        for ev in evs[1:]:
            if ev[0] - merged[-1][0] < snap:
                merged[-1] = (merged[-1][0], merged[-1][1], ev[2])
            else:
                merged.append(ev)
        out[i] = merged
    return out


class SubStepKind(IntEnum):
    """What follows a sub-step: nothing (a whole step), a restart at a contact
    event, a restart at the end of a split step."""

    WHOLE = 0
    EVENT = 1
    END = 2


class SubStep(NamedTuple):
    """One sub-step of a time step, in units of Δt from the step's start.

    ``length``: its length rounded to 1e-9 (the key of its Newmark matrices);
    ``start``, ``end``: its bounds; ``force_shift``: the offset of the time the
    forces see at its end (just before an event's exact instant); ``restart``:
    where the acceleration restarts after it (just after the event, or 1.0);
    ``kind``: :class:`SubStepKind`."""

    length: float
    start: float
    end: float
    force_shift: float
    restart: float
    kind: SubStepKind


def substeps(s, n: int) -> list:
    """The sub-steps of step n (from n Δt to (n + 1) Δt) of the setup ``s``: the
    whole step, or the step split at its resolved contact events
    (:meth:`tgear.dynamics.setup.DynamicSetup.step_events`). Sub-steps are never
    shorter than ``EVENT_SNAP`` Δt (:func:`event_offsets`)."""
    events = s.step_events(n)
    if not events:
        return [SubStep(1.0, 0.0, 1.0, 0.0, 0.0, SubStepKind.WHOLE)]
    out, u0 = [], 0.0
    for u, u_before, u_after in events:
        out.append(SubStep(round(u - u0, 9), u0, u, u_before - u - EVENT_EPS, u_after + EVENT_EPS,
                           SubStepKind.EVENT))
        u0 = u
    if u0 < 1.0:
        out.append(SubStep(round(1.0 - u0, 9), u0, 1.0, 0.0, 1.0, SubStepKind.END))
    return out


def mesh_period_schedule(s) -> tuple:
    """(table (spm, 1 + 6 E), step lengths [1.0, …]): :func:`substeps` of every step
    of a mesh period as the compiled steps read them — per step, the number of
    sub-steps, then (index of its length, start, end, force shift, restart,
    kind) of each."""
    spm = s.steps_per_mesh
    rows = [substeps(s, p) for p in range(spm)]
    keys = [1.0]
    for subs in rows:
        for sub in subs:
            if sub.length not in keys:
                keys.append(sub.length)
    E = max(len(r) for r in rows)
    table = np.zeros((spm, 1 + 6 * E))
    for p, subs in enumerate(rows):
        table[p, 0] = len(subs)
        for e, sub in enumerate(subs):
            table[p, 1 + 6 * e:7 + 6 * e] = (keys.index(sub.length), sub.start, sub.end,
                                            sub.force_shift, sub.restart, int(sub.kind))
    return table, keys


def restart_offset(s, n: int) -> float:
    """Where (in steps after n Δt) the equation of motion gives the acceleration of
    a state restarted at the start of step n: 0, or just after n Δt when a
    resolved contact event lies on that step boundary (the entering line counted
    in, as the split step before it ends, :func:`substeps`) — at the
    event instant itself the contact set is decided by rounding."""
    events = s.step_events(n - 1)
    if events and events[-1][0] == 1.0:
        return events[-1][2] - 1.0 + EVENT_EPS
    return 0.0


def restart_time(s, n: int, dt=None):
    """n Δt + :func:`restart_offset` Δt (``dt``: the step, or steps of a batch)."""
    dt = s.dt if dt is None else dt
    return n * dt + restart_offset(s, n) * dt
