"""The assembled linear structure of the paper's transmission.

Tolerances: masses against hand calculations to 1e-12 relative; rigid-body mode
counts exact; frequency convergence with element length < 0.1 %.
"""

import numpy as np
import pytest

import tgear
from tgear.model.assembly import build_model


@pytest.fixture(scope="module")
def spur():
    return build_model(tgear.load_config("paper_spur"))


def test_masses_against_hand_calculation(spur):
    rho, L = 7800.0, 0.64
    tube = lambda do, di: rho * np.pi / 4 * (do ** 2 - di ** 2)
    pair = spur.gear_pair
    # pinion: 70/30 tube over 640 mm + annulus 70 mm -> pitch circle over its 50 mm face
    m1 = tube(0.07, 0.03) * L + rho * np.pi * (pair.pitch_radius1 ** 2 - 0.035 ** 2) * 0.05
    m2 = tube(0.09, 0.03) * L + rho * np.pi * (pair.pitch_radius2 ** 2 - 0.045 ** 2) * 0.04
    assert spur.masses["pinion_shaft"] == pytest.approx(m1, rel=1e-12)
    assert spur.masses["gear_shaft"] == pytest.approx(m2, rel=1e-12)


def test_polar_inertia_of_pinion(spur):
    """θ_z-θ_z block of M summed = polar inertia of tube + body annulus."""
    sh = spur.shafts["pinion_shaft"]
    M = sh.M().toarray()
    J = M[5::6, 5::6].sum()
    rho, pair = 7800.0, spur.gear_pair
    tube = rho * np.pi / 32 * (0.07 ** 4 - 0.03 ** 4) * 0.64
    r2, r1 = pair.pitch_radius1, 0.035
    body = rho * np.pi * (r2 ** 2 - r1 ** 2) * 0.05 * (r2 ** 2 + r1 ** 2) / 2
    assert J == pytest.approx(tube + body, rel=1e-12)


def test_dof_map_and_matrices(spur):
    assert spur.n_dof == spur.M.shape[0] == spur.K.shape[0] == sum(s.n_dof for s in spur.shafts.values())
    i = spur.dof("gear_shaft", 0.48, "u_y")
    sh = spur.shafts["gear_shaft"]
    assert i == spur.offsets["gear_shaft"] + 6 * sh.node_at(0.48) + 1
    assert abs(spur.K - spur.K.T).max() < 1e-6 * abs(spur.K).max()
    assert abs(spur.G + spur.G.T).max() < 1e-12
    with pytest.raises(ValueError, match="no node at z = 123"):
        spur.dof("pinion_shaft", 0.123, "u_x")
    # bearings, couplings, body edges are nodes
    for z in (0.0, 0.16, 0.295, 0.32, 0.345, 0.48, 0.64):
        spur.shafts["pinion_shaft"].node_at(z)
    # the gear's gyroscopic matrix carries its opposite spin -Z1/Z2
    assert sh.spin == pytest.approx(-26 / 157)


def test_rigid_modes_free_and_supported(spur):
    for s in ("pinion_shaft", "gear_shaft"):
        free = spur.shaft_frequencies(s)
        assert np.sum(free < 1.0) == 6
        sup = spur.shaft_frequencies(s, bearing_stiffness=1e8)
        assert np.sum(sup < 1.0) == 2  # axial translation and torsion stay free
        # isotropic supports: bending frequencies come in equal pairs
        bend = sup[sup > 1.0]
        assert bend[0] == pytest.approx(bend[1], rel=1e-8)


def test_bodies_lower_the_frequencies_of_the_gear_shaft(spur):
    with_b = spur.shaft_frequencies("gear_shaft", 1e8)
    without = spur.shaft_frequencies("gear_shaft", 1e8, with_bodies=False)
    assert with_b[2] < 0.8 * without[2]  # the 100 kg wheel dominates the first bending pair


def test_frequencies_converge_with_element_length():
    base = tgear.load_config("paper_spur")
    fine = base.with_overrides({"pinion_shaft.element_length_mm": 5.0,
                                "pinion_shaft.body_elements": 10})
    f0 = build_model(base).shaft_frequencies("pinion_shaft", 1e8)
    f1 = build_model(fine).shaft_frequencies("pinion_shaft", 1e8)
    f0, f1 = f0[f0 > 1][:6], f1[f1 > 1][:6]
    assert np.abs(f0 / f1 - 1).max() < 1e-3
