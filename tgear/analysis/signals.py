"""Signal processing of the dynamic response: dynamic coefficient, RMS, spectra,
harmonics, sidebands and modulation indices (the paper's §3, Figs. 4-7).

All functions are pure, over NumPy arrays sampled at a constant time step.
Spectra are taken over an integer number of pinion revolutions, so that every
mesh harmonic n·f_m = n·Z1·f_r and every sideband n·f_m ± k·f_r falls on a bin
and there is no leakage (no window is needed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["dynamic_coefficient", "rms", "amplitude_spectrum", "harmonic_lines",
           "modulation_index", "defined_modulation_index", "modulation_lines",
           "steady_state_reached", "Lines", "Modulation", "HARMONIC_FLOOR"]

#: A mesh harmonic below this fraction of the largest harmonic of its signal has
#: no modulation index (NaN): the ratio of two rounding-level lines means nothing.
HARMONIC_FLOOR = 1e-6


def dynamic_coefficient(mesh_force: np.ndarray, static_mesh_force: float) -> float:
    """R = max F_mesh(t) / F_mesh,0 over the record (the paper's nomenclature)."""
    if not static_mesh_force > 0:
        raise ValueError(f"static mesh force must be positive, got {static_mesh_force}")
    return float(np.max(mesh_force) / static_mesh_force)


def rms(signal: np.ndarray, fluctuating: bool = False, axis: int = 0) -> np.ndarray:
    """RMS along ``axis``; vectors (last axis) are combined as magnitudes.

    ``fluctuating=True`` removes the mean first (RMS of the dynamic part).
    For a (n_t, 2) reaction: sqrt(mean(|F|²)) or sqrt(mean(|F − F̄|²)).
    """
    x = np.asarray(signal, dtype=float)
    if fluctuating:
        x = x - x.mean(axis=axis, keepdims=True)
    sq = x ** 2
    if sq.ndim > 1:
        sq = sq.sum(axis=-1) if axis != sq.ndim - 1 else sq
    return np.sqrt(sq.mean(axis=axis))


def amplitude_spectrum(signal: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum: (frequencies Hz, amplitudes in signal units).

    A component a·cos(2π f t + φ) on a bin gives amplitude a; the mean gives
    its value at f = 0.
    """
    x = np.asarray(signal, dtype=float)
    n = x.shape[0]
    X = np.fft.rfft(x, axis=0) / n
    amp = np.abs(X)
    amp[1:] *= 2.0
    if n % 2 == 0:
        amp[-1] /= 2.0
    return np.fft.rfftfreq(n, dt), amp


@dataclass(frozen=True)
class Lines:
    """Harmonic and sideband amplitudes read off a spectrum.

    ``harmonics[i-1]`` is the amplitude at i·f_m; ``sidebands[i-1, k + K]`` at
    i·f_m + k·f_r for k = −K..K (k = 0 repeats the harmonic); ``rotation[k-1]``
    at k·f_r (imbalance lines).
    """

    harmonics: np.ndarray
    sidebands: np.ndarray
    rotation: np.ndarray
    mesh_frequency: float
    rotation_frequency: float


def harmonic_lines(freq: np.ndarray, amp: np.ndarray, rotation_frequency: float, z1: int,
                   n_harmonics: int = 5, n_sidebands: int = 2) -> Lines:
    """Amplitudes at n·f_m ± k·f_r and k·f_r for a spectrum over whole revolutions."""
    df = freq[1] - freq[0]
    per_rev = rotation_frequency / df
    n_rev = int(round(per_rev))
    if abs(per_rev - n_rev) > 1e-6 * max(per_rev, 1):
        raise ValueError("the record does not span an integer number of pinion revolutions "
                         f"(f_r / Δf = {per_rev:.6f})")

    def at(order):
        i = order * n_rev
        return amp[i] if 0 <= i < len(amp) else np.nan

    K = n_sidebands
    sb = np.array([[at(n * z1 + k) for k in range(-K, K + 1)] for n in range(1, n_harmonics + 1)])
    rot = np.array([at(k) for k in range(1, K + 2)])
    return Lines(sb[:, K].copy(), sb, rot, z1 * rotation_frequency, rotation_frequency)


def modulation_index(lines: Lines) -> np.ndarray:
    """m_i = (A(i f_m − f_r) + A(i f_m + f_r)) / A(i f_m), first-order sidebands.

    For an amplitude-modulated line A (1 + m cos Ω_r t) cos ω_i t the two
    sidebands are A m / 2 each, so this returns m.
    """
    K = (lines.sidebands.shape[1] - 1) // 2
    if K < 1:
        raise ValueError("need at least one sideband on each side")
    with np.errstate(divide="ignore", invalid="ignore"):
        return (lines.sidebands[:, K - 1] + lines.sidebands[:, K + 1]) / lines.harmonics


def defined_modulation_index(lines: Lines, floor: float = HARMONIC_FLOOR) -> np.ndarray:
    """:func:`modulation_index`, NaN where the harmonic A(i f_m) is at most
    ``floor`` × the largest harmonic of the signal (or is itself NaN)."""
    top = np.nanmax(lines.harmonics) if np.any(np.isfinite(lines.harmonics)) else 0.0
    with np.errstate(invalid="ignore"):
        keep = lines.harmonics > floor * max(top, 1e-300)
    return np.where(keep, modulation_index(lines), np.nan)


@dataclass(frozen=True)
class Modulation:
    """Spectrum, lines and modulation indices of a signal with channels (bearing, axis…).

    For a signal of shape (n_t, *channels): ``frequencies`` (n_f,) Hz;
    ``spectrum`` (*channels, n_f), amplitudes in signal units
    (:func:`amplitude_spectrum`); ``harmonics`` (*channels, n_h), the amplitude
    A(i f_m) at i = 1..n_h; ``sidebands`` (*channels, n_h, 2K+1), A(i f_m + k f_r)
    for k = −K..K; ``index`` (*channels, n_h), m_i = (A(i f_m − f_r) +
    A(i f_m + f_r)) / A(i f_m), NaN where A(i f_m) is under ``HARMONIC_FLOOR`` of
    the channel's largest harmonic.
    """

    frequencies: np.ndarray
    spectrum: np.ndarray
    harmonics: np.ndarray
    sidebands: np.ndarray
    index: np.ndarray


def modulation_lines(signal: np.ndarray, dt: float, rotation_frequency: float, z1: int,
                     n_harmonics: int = 5, n_sidebands: int = 2) -> Modulation:
    """Spectrum → harmonic and sideband lines → modulation indices of every channel.

    ``signal``: time along axis 0 (a record of whole pinion revolutions), any
    channels after it. For each channel m_i = (A(i f_m − f_r) + A(i f_m + f_r)) /
    A(i f_m), f_m = z1 f_r; an amplitude-modulated line A (1 + m cos Ω_r t) cos ω_i t
    (ω_i = 2π i f_m, Ω_r = 2π f_r) has sidebands A m / 2 each, so m_i = m.
    """
    x = np.asarray(signal, dtype=float)
    _check_record(x, dt, rotation_frequency, z1, n_harmonics, n_sidebands)
    counts = int(z1), int(n_harmonics), int(n_sidebands)
    freq, amp = amplitude_spectrum(x, dt)
    spectrum = np.moveaxis(amp, 0, -1)
    channels = spectrum.shape[:-1]
    per = [harmonic_lines(freq, a, rotation_frequency, *counts)
           for a in spectrum.reshape(-1, spectrum.shape[-1])]

    def stacked(get):
        parts = [np.asarray(get(lines)) for lines in per]
        return np.stack(parts).reshape(channels + parts[0].shape)
    return Modulation(freq, spectrum, stacked(lambda l: l.harmonics),
                      stacked(lambda l: l.sidebands), stacked(defined_modulation_index))


def _check_record(x, dt, rotation_frequency, z1, n_harmonics, n_sidebands):
    """ValueError naming the first argument of :func:`modulation_lines` that is wrong."""
    if x.ndim < 1 or x.shape[0] < 2:
        raise ValueError(f"signal: need at least 2 time samples along axis 0, got shape {x.shape}")
    checks = (("dt", dt, False, "a finite time step > 0 (s)"),
              ("rotation_frequency", rotation_frequency, False, "a finite frequency > 0 (Hz)"),
              ("z1", z1, True, "a whole number of pinion teeth >= 1"),
              ("n_harmonics", n_harmonics, True, "a whole number >= 1"),
              ("n_sidebands", n_sidebands, True, "a whole number >= 1 (m_i needs the first "
                                                 "sidebands)"))
    for name, value, whole, what in checks:
        if not _positive(value, whole):
            raise ValueError(f"{name} = {value!r}: must be {what}")


def _positive(value, whole: bool) -> bool:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return False
    return bool(np.isfinite(v) and v > 0 and (not whole or v == int(v)))


def steady_state_reached(previous: dict, current: dict, tolerance: float) -> bool:
    """True when every scalar of ``current`` changed by less than ``tolerance``
    (relative) from ``previous`` (e.g. R and the bearing RMS of two windows)."""
    for key, value in current.items():
        a, b = np.asarray(previous[key], float), np.asarray(value, float)
        if np.any(np.abs(b - a) > tolerance * np.maximum(np.abs(b), 1e-300)):
            return False
    return True
