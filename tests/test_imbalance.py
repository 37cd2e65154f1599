"""The imbalance as engineers give it: the mass it offsets (the body or the whole
rotor), an ISO 21940-11 balance grade, and what ``tgear info`` prints."""

import math

import numpy as np
import pytest

from tgear import ConfigError, build_model, load_config
from tgear.model.loads import Imbalance, body_center_node
from tgear.app.summary import excitation_lines

SPEED = 5013.38


def _force(model, shaft, speed=SPEED):
    rows = Imbalance(model, speed * math.pi / 30).rows
    node = body_center_node(model, shaft)
    return next(a for ix, _, a, _, _ in rows if ix == node)


def test_rotor_mass_is_shaft_plus_body():
    """'rotor': the whole rotating assembly's mass (1ᵀ M 1 on the shaft's u_x, which
    counts the lumped body once), larger than the body's; the force scales with it."""
    body = build_model(load_config("paper_spur", overrides={"operating.imbalance_mass": "body"}))
    rotor = build_model(load_config("paper_spur", overrides={"operating.imbalance_mass": "rotor"}))
    for shaft in ("pinion_shaft", "gear_shaft"):
        r = np.zeros(rotor.n_dof)
        o, n = rotor.offsets[shaft], rotor.shafts[shaft].n_nodes
        r[o: o + 6 * n: 6] = 1.0
        assert rotor.imbalance_mass(shaft) == pytest.approx(r @ (rotor.M @ r), rel=1e-12)
        assert rotor.imbalance_mass(shaft) > body.imbalance_mass(shaft)
        assert _force(rotor, shaft) / _force(body, shaft) == pytest.approx(
            rotor.imbalance_mass(shaft) / body.imbalance_mass(shaft), rel=1e-12)
    w = SPEED * math.pi / 30
    assert _force(body, "pinion_shaft") == pytest.approx(
        body.body_mass("pinion_shaft") * 0.2e-3 * w * w, rel=1e-12)


def test_balance_grade_gives_e_at_the_operating_speed():
    """G 2.5 (mm/s): e = G/Ω1 for the pinion, G/Ω2 for the gear (ISO 21940-11)."""
    cfg = load_config("paper_spur", overrides={
        "operating.imbalance_pinion_mm": 0.0, "operating.imbalance_gear_mm": 0.0,
        "operating.balance_grade_pinion_mm_s": 2.5, "operating.balance_grade_gear_mm_s": 6.3})
    w1 = cfg.operating.speed * math.pi / 30
    assert cfg.operating.imbalance_pinion == pytest.approx(2.5e-3 / w1, rel=1e-12)
    assert cfg.operating.imbalance_gear == pytest.approx(6.3e-3 / (w1 * 26 / 157), rel=1e-12)
    with pytest.raises(ConfigError, match="balance_grade_pinion_mm_s = 2.5 and "
                                          "operating.imbalance_pinion_mm = 0.2"):
        load_config("paper_spur", overrides={"operating.balance_grade_pinion_mm_s": 2.5})
    # the balance speed fixes e whatever operating.speed_rpm (a run's speed) is
    for speed in (1000.0, 7000.0):
        other = cfg.with_overrides({"operating.speed_rpm": speed,
                                    "operating.balance_speed_rpm": cfg.operating.speed})
        assert other.operating.imbalance_pinion == pytest.approx(2.5e-3 / w1, rel=1e-12)
    with pytest.raises(ConfigError, match="gives e = .* mm: allowed <= 1000 mm"):
        cfg.with_overrides({"operating.balance_grade_pinion_mm_s": 4000.0,
                            "operating.balance_speed_rpm": 10.0})


def test_info_prints_each_imbalance_force():
    """The printed forces are m e Ω² by hand (the rotor masses of the paper config)."""
    model = build_model(load_config("paper_spur", overrides={"gear.runout_pinion_um": 2.0}))
    assert model.config.operating.imbalance_mass == "rotor"
    text = "\n".join(excitation_lines(model))
    w1 = SPEED * math.pi / 30
    for shaft, w in (("pinion_shaft", w1), ("gear_shaft", w1 * 26 / 157)):
        force = float(model.masses[shaft]) * 0.2e-3 * w * w
        assert f"m e Ω² = {force:.1f} N" in text
    assert "pinion run-out: e = 2 µm" in text
