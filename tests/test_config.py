"""Config loading: SI conversion, the paper's values, and clear errors on bad input."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import tgear
from tgear.config import ConfigError, default_config_path, load_config, loads_config, schema_markdown

SPUR = default_config_path("paper_spur").read_text()


def spur_with(old, new):
    assert old in SPUR, old
    return loads_config(SPUR.replace(old, new, 1))


def test_paper_spur_values_in_si():
    c = load_config("paper_spur")
    assert (c.gear.teeth_pinion, c.gear.teeth_gear) == (26, 157)
    assert c.gear.normal_module == pytest.approx(4e-3, rel=1e-15)
    assert c.gear.face_width_pinion == pytest.approx(0.05) and c.gear.face_width_gear == pytest.approx(0.04)
    assert c.material.youngs_modulus == pytest.approx(210e9)
    assert [b.name for b in c.bearings] == ["B1", "B2", "B3", "B4"]
    b1, b3 = c.bearings[0], c.bearings[2]
    assert (b1.diameter, b1.length, b1.clearance) == pytest.approx((0.07, 0.05, 75e-6))
    assert (b3.diameter, b3.length, b3.clearance) == pytest.approx((0.09, 0.065, 55e-6))
    assert b1.viscosity == 0.01 and b1.position == pytest.approx(0.16)
    assert c.couplings.motor_radial_stiffness == 5e7
    assert c.couplings.thrust_stiffness == 5e8  # the paper's 5e3 read as a misprint
    assert c.operating.input_torque == 255.0 and c.operating.imbalance_pinion == pytest.approx(2e-4)
    assert c.solver.damping_ratio == 0.03


def test_helical_config_gives_base_helix_angle():
    c = load_config("paper_helical")
    assert c.gear.base_helix_angle == 10.0


def test_config_is_immutable():
    c = load_config()
    with pytest.raises(AttributeError):
        c.gear.normal_module = 1.0
    with pytest.raises(TypeError):
        c.raw["gear"]["teeth_pinion"] = 3


def test_overrides_are_validated_like_the_file():
    c = load_config("paper_spur", overrides={"gear.helix_angle_deg": 10, "bearing.clearance_um": 60})
    assert c.gear.helix_angle == 10.0
    assert all(b.clearance == pytest.approx(60e-6) for b in c.bearings)
    c2 = c.with_overrides({"bearing.0.clearance_um": 70})
    assert c2.bearings[0].clearance == pytest.approx(70e-6) and c2.bearings[1].clearance == pytest.approx(60e-6)
    with pytest.raises(ConfigError, match=r"gear\.helix_angle_deg = 60.*allowed"):
        load_config("paper_spur", overrides={"gear.helix_angle_deg": 60})


@pytest.mark.parametrize("old,new,pattern", [
    ("teeth_pinion = 26", "teeth_pinon = 26", r"unknown key gear\.'teeth_pinon'; did you mean 'teeth_pinion'"),
    ("teeth_pinion = 26\n", "", r"missing key gear\.teeth_pinion"),
    ("clearance_um = 75.0", "clearance_um = -75.0", r"bearing\[0\]\.clearance_um = -75.0: out of range, allowed > 0 um"),
    ("face_width_gear_mm = 40.0", "face_width_gear_mm = 0.0", r"gear\.face_width_gear_mm = 0.0: out of range"),
    ("teeth_pinion = 26", "teeth_pinion = 3", r"gear\.teeth_pinion = 3: out of range, allowed >= 6"),
    ("teeth_pinion = 26", "teeth_pinion = 26.5", r"expected a whole number"),
    ("teeth_pinion = 26", 'teeth_pinion = "26"', r"expected a number"),
    ("\ndiameter_mm = 70.0", "\ndiameter_mm = 72.0", r"bearing\[0\]\.diameter_mm = 72: must equal the pinion shaft outer diameter 70 mm"),
    ("position_mm = 160.0", "position_mm = 700.0", r"bearing\[0\]\.position_mm = 700: outside the pinion shaft, allowed 0\.\.640 mm"),
    ('helix_hand = "right"', 'helix_hand = "up"', r"gear\.helix_hand = 'up': allowed values are 'right', 'left'"),
    ("[couplings]", "[coupling]", r"unknown key config\.'coupling'; did you mean 'couplings'"),
    ("inner_diameter_mm = 30.0", "inner_diameter_mm = 80.0", r"pinion_shaft\.inner_diameter_mm = 80: must be smaller"),
    ("gravity_m_s2 = [0.0, -9.81, 0.0]", "gravity_m_s2 = [0.0, -9.81]", r"expected a list of 3 numbers"),
])
def test_bad_input_names_key_value_and_allowed(old, new, pattern):
    with pytest.raises(ConfigError, match=pattern):
        spur_with(old, new)


def test_malformed_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="malformed TOML"):
        loads_config("[gear\nteeth = 3")
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="missing section \\[material\\]"):
        loads_config(re.sub(r"\[material\][^\[]*", "", SPUR))


def test_schema_doc_lists_every_key():
    doc = schema_markdown()
    for key in ("normal_module_mm", "clearance_um", "viscosity_Pa_s", "thrust_stiffness_N_m"):
        assert f"`{key}`" in doc
    committed = Path(__file__).parents[1] / "docs" / "config.md"
    assert committed.read_text().strip() == doc.strip(), \
        "docs/config.md is stale: run `python -m tgear.config > docs/config.md`"


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SPUR.replace("clearance_um = 75.0", "clearance_um = 0.0", 1))
    r = subprocess.run([sys.executable, "-m", "tgear.app.cli", "info", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "clearance_um = 0.0" in lines[0] and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "tgear.app.cli", "info", "--set", "gear.helix_angle_deg=99"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "helix_angle_deg = 99" in r.stderr


def test_public_api_names():
    assert tgear.load_config is load_config and tgear.ConfigError is ConfigError
