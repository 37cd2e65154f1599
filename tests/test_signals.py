"""Signal processing against synthetic signals with known content (exact to 1e-12)."""

import numpy as np
import pytest

from tgear.analysis.signals import (amplitude_spectrum, dynamic_coefficient, harmonic_lines,
                           modulation_index, rms, steady_state_reached)

Z1, FR = 26, 80.0  # pinion teeth, rotation frequency (Hz)
FM = Z1 * FR


def record(n_rev=2, per_mesh=32):
    n = n_rev * Z1 * per_mesh
    dt = 1.0 / (FM * per_mesh)
    return np.arange(n) * dt, dt


def test_dynamic_coefficient_and_errors():
    assert dynamic_coefficient(np.array([900.0, 1100.0, 1000.0]), 1000.0) == pytest.approx(1.1)
    with pytest.raises(ValueError):
        dynamic_coefficient(np.ones(3), 0.0)


def test_rms_of_vector_signal_total_and_fluctuating():
    t, _ = record()
    F = np.column_stack([100 + 3 * np.cos(2 * np.pi * FM * t), np.full_like(t, -40.0)])
    assert rms(F) == pytest.approx(np.sqrt(100 ** 2 + 4.5 + 40 ** 2), rel=1e-12)
    assert rms(F, fluctuating=True) == pytest.approx(3 / np.sqrt(2), rel=1e-12)


def test_am_signal_modulation_index_and_lines():
    t, dt = record()
    m1, m2, a1, a2 = 0.2, 0.15, 5.0, 2.0
    wr = 2 * np.pi * FR
    x = (a1 * (1 + m1 * np.cos(wr * t)) * np.cos(2 * np.pi * FM * t)
         + a2 * (1 + m2 * np.cos(wr * t + 0.3)) * np.sin(4 * np.pi * FM * t)
         + 0.7 * np.cos(wr * t) + 10.0)
    f, A = amplitude_spectrum(x, dt)
    assert A[0] == pytest.approx(10.0, rel=1e-12)
    lines = harmonic_lines(f, A, FR, Z1, n_harmonics=3, n_sidebands=2)
    assert lines.harmonics[:2] == pytest.approx([a1, a2], rel=1e-12)
    assert lines.harmonics[2] == pytest.approx(0.0, abs=1e-12)
    assert lines.rotation[0] == pytest.approx(0.7, rel=1e-12)
    mi = modulation_index(lines)
    assert mi[:2] == pytest.approx([m1, m2], rel=1e-12)
    assert lines.sidebands[0, 0] == pytest.approx(0.0, abs=1e-12)  # no second-order band


def test_lines_need_whole_revolutions():
    t, dt = record()
    x = np.cos(2 * np.pi * FM * t[:-5])
    f, A = amplitude_spectrum(x, dt)
    with pytest.raises(ValueError, match="integer number of pinion revolutions"):
        harmonic_lines(f, A, FR, Z1)


def test_steady_state_criterion():
    assert steady_state_reached({"R": 1.2, "rms": [10, 20]}, {"R": 1.2005, "rms": [10.01, 20]}, 2e-3)
    assert not steady_state_reached({"R": 1.2, "rms": [10, 20]}, {"R": 1.25, "rms": [10, 20]}, 2e-3)
