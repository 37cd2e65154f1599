"""The reference runs (tests/reference_runs.py) reproduce the stored numbers.

The set guards the solver's results against changes of its code that must
leave them as they are: the same engine must give the same numbers to 1e-11 of
each quantity's largest magnitude (the bound between the engines,
tests/test_batch.py, is 1e-9 over longer runs).
"""

import numpy as np
import pytest

import reference_runs

REL = 1e-11


@pytest.fixture(scope="module")
def stored():
    with np.load(reference_runs.FILE) as f:
        return dict(f)


@pytest.fixture(scope="module")
def computed():
    return reference_runs.compute()


def test_the_set_is_complete(stored, computed):
    assert sorted(stored) == sorted(computed)


def test_every_quantity_matches(stored, computed):
    worst = {}
    for name, ref in stored.items():
        got = computed[name]
        assert got.shape == ref.shape, name
        scale = np.max(np.abs(ref[np.isfinite(ref)]), initial=0.0) or 1.0
        assert np.array_equal(np.isfinite(got), np.isfinite(ref)), name
        ok = np.isfinite(ref)
        worst[name] = float(np.max(np.abs(got[ok] - ref[ok]), initial=0.0) / scale)
    bad = {k: v for k, v in worst.items() if v > REL}
    assert not bad, bad
