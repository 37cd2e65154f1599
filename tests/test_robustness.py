"""Robustness to bad input, property-based (hypothesis): configs, results files and
bearing states either work or fail with tgear's own error, never with a crash.

Properties, each over generated input:

* configs (``loads_config``, ``load_config``, ``build_model``, the CLI): loading
  succeeds or raises :class:`tgear.ConfigError` whose one-line message names the
  offending key path (or says "malformed TOML"); never another exception type;
* results files (``load_results``): random bytes, truncated or damaged real files,
  pickles, empty files raise :class:`tgear.io.results.ResultsError` naming the file and
  nothing is ever unpickled;
* bearing forces (``ShortBearing.force``, both backends): finite arrays or
  :class:`tgear.BearingError`, never NaN/inf.

Example counts are kept small (``settings`` per test) so the file stays quick;
hypothesis' database replays any failure it found first.
"""

import copy
import json
import math
import pathlib
import pickle
import re
import subprocess
import sys
import tomllib
import warnings

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

import tgear
from synthetic import synthetic_run
from tgear.elements.bearing import BearingError, ShortBearing
from tgear.config import SCHEMA, ConfigError, default_config_path, loads_config
from tgear.io.results import ResultsError, load_results, save_results

TEXT = default_config_path("paper_spur").read_text()
RAW = tomllib.loads(TEXT)
FAST = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])

SECTIONS = [s for s in SCHEMA if s != "bearing"]
#: every (section path, Key) of the paper config, bearings by index
KEY_PATHS = ([(s, k) for s in SECTIONS for k in SCHEMA[s]]
             + [(f"bearing[{i}]", k) for i in range(len(RAW["bearing"])) for k in SCHEMA["bearing"]])
NAMES = sorted({k.name for _, k in KEY_PATHS} | set(SCHEMA) | {"title"})
NUMERIC = [(s, k) for s, k in KEY_PATHS if k.kind in (int, float)]


def _override_key(section: str, name: str) -> str:
    """Dotted override key of a key path: bearing[2] -> bearing.2."""
    return re.sub(r"\[(\d+)\]", r".\1", section) + "." + name


def _names_something(msg: str) -> bool:
    """The message names a key path, a section, or says the TOML is malformed."""
    return ("malformed TOML" in msg or "not a UTF-8" in msg
            or any(re.search(rf"\b{re.escape(n)}\b", msg) for n in NAMES))


def check_config_error(exc: ConfigError, path: str | None = None) -> None:
    msg = str(exc)
    assert "\n" not in msg, f"multi-line message: {msg!r}"
    assert len(msg) < 2000, f"message too long ({len(msg)} characters)"
    if path is None:
        assert _names_something(msg), f"message names no key: {msg!r}"
    else:
        assert path in msg, f"message does not name {path!r}: {msg!r}"


def outcome(fn, path: str | None = None):
    """fn() -> the Config, or None after a ConfigError (checked); anything else escapes."""
    try:
        return fn()
    except ConfigError as exc:
        check_config_error(exc, path)
        return None


# --------------------------------------------------------------------------- TOML writer

def _tstr(v) -> str:
    """A TOML basic string (JSON's escapes, without surrogate pairs; DEL escaped)."""
    return json.dumps(str(v), ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml(v) -> str:
    """Any value as a TOML value (inline tables for dicts, nan/inf allowed)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _tstr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_tstr(k)} = {_toml(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def dumps(raw: dict) -> str:
    """A config mapping of any shape as TOML text (tables, arrays of tables, values)."""
    def is_table(v):
        return isinstance(v, dict)

    def is_aot(v):
        return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)

    key = _tstr
    lines = [f"{key(k)} = {_toml(v)}" for k, v in raw.items() if not (is_table(v) or is_aot(v))]
    for k, v in raw.items():
        if is_table(v):
            lines += [f"[{key(k)}]"] + [f"{key(kk)} = {_toml(vv)}" for kk, vv in v.items()]
        elif is_aot(v):
            for entry in v:
                lines += [f"[[{key(k)}]]"] + [f"{key(kk)} = {_toml(vv)}" for kk, vv in entry.items()]
    return "\n".join(lines) + "\n"


def set_raw(raw: dict, section: str, name: str, value) -> dict:
    raw = copy.deepcopy(raw)
    m = re.fullmatch(r"bearing\[(\d+)\]", section)
    node = raw["bearing"][int(m.group(1))] if m else raw.setdefault(section, {})
    node[name] = value
    return raw


def test_writer_round_trips_the_paper_config():
    assert tomllib.loads(dumps(RAW)) == RAW
    assert loads_config(dumps(RAW)).gear.teeth_pinion == 26


# --------------------------------------------------------------------------- strategies

finite = st.floats(allow_nan=False, allow_infinity=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)
scalars = st.one_of(st.none(), st.booleans(), st.integers(), any_float, st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)
toml_scalars = st.one_of(st.booleans(), st.integers(), any_float, st.text(max_size=12))
toml_values = st.recursive(toml_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)
not_number = st.one_of(st.text(max_size=10), st.booleans(), st.lists(finite, max_size=3),
                       st.dictionaries(st.text(max_size=5), finite, max_size=2))
not_string = st.one_of(st.integers(), finite, st.booleans(), st.lists(st.text(max_size=4), max_size=2),
                       st.dictionaries(st.text(max_size=5), st.text(max_size=5), max_size=2))


def wrong_type_for(key):
    if key.kind in (int, float):
        return not_number
    if key.kind is str:
        return not_string
    if key.kind is bool:
        return st.one_of(st.integers(), finite, st.text(max_size=5), st.lists(st.booleans(), max_size=2))
    if key.kind == "vec3":
        return st.one_of(st.lists(finite, max_size=2), st.lists(finite, min_size=4, max_size=5),
                         finite, st.text(max_size=5), st.lists(st.text(max_size=3), min_size=3, max_size=3),
                         st.lists(st.booleans(), min_size=3, max_size=3))
    assert key.kind == "floatlist", key
    return st.one_of(finite, st.text(max_size=5), st.lists(st.text(max_size=3), min_size=1, max_size=3),
                     st.lists(st.booleans(), min_size=1, max_size=3))


def out_of_range_for(key):
    """Numbers just outside a key's range (exclusive bounds included)."""
    options = []
    if key.kind is int:
        if key.lo is not None:
            options.append(st.integers(max_value=math.ceil(key.lo) - (0 if key.lo_open else 1)))
        if key.hi is not None:
            options.append(st.integers(min_value=math.floor(key.hi) + (0 if key.hi_open else 1)))
        return st.one_of(options)
    if key.lo is not None:
        options.append(st.floats(max_value=key.lo, exclude_max=not key.lo_open,
                                 allow_nan=False, allow_infinity=False))
    if key.hi is not None:
        options.append(st.floats(min_value=key.hi, exclude_min=not key.hi_open,
                                 allow_nan=False, allow_infinity=False))
    return st.one_of(options)


RANGED = [(s, k) for s, k in NUMERIC if k.lo is not None or k.hi is not None]


# --------------------------------------------------------------------------- configs: TOML text

EDIT_CHARS = st.sampled_from(list("[]{}=\"'#.,\n\t -_+e0123456789aZé\x00\x7f\u2028\ufeff"))


@FAST
@given(edits=st.lists(st.tuples(st.integers(0, len(TEXT)), st.sampled_from(["del", "ins", "rep"]),
                                EDIT_CHARS), min_size=1, max_size=6))
def test_corrupted_toml_text(edits):
    text = TEXT
    for pos, op, ch in edits:
        pos = min(pos, len(text))
        if op == "del":
            text = text[:pos] + text[pos + 1:]
        elif op == "ins":
            text = text[:pos] + ch + text[pos:]
        else:
            text = text[:pos] + ch + text[pos + 1:]
    outcome(lambda: loads_config(text))


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("robustness")


@FAST
@given(flips=st.lists(st.tuples(st.integers(0, len(TEXT.encode()) - 1), st.integers(0, 255)),
                      min_size=1, max_size=8))
def test_corrupted_toml_bytes(workdir, flips):
    data = bytearray(TEXT.encode())
    for pos, byte in flips:
        data[pos] = byte
    path = workdir / "corrupt.toml"
    path.write_bytes(bytes(data))
    outcome(lambda: tgear.load_config(path))


def test_huge_integer_literal_is_malformed_toml():
    """tomllib raises a plain ValueError for an integer beyond Python's digit limit."""
    text = TEXT.replace("teeth_pinion = 26", "teeth_pinion = " + "9" * 5000)
    with pytest.raises(ConfigError, match="malformed TOML"):
        loads_config(text)


# --------------------------------------------------------------------------- configs: types

@FAST
@given(data=st.data(), via=st.sampled_from(["text", "override"]))
def test_wrong_types_name_the_key(data, via):
    section, key = data.draw(st.sampled_from(KEY_PATHS), label="key")
    value = data.draw(wrong_type_for(key), label="value")
    path = f"{section}.{key.name}"
    if via == "text":
        text = dumps(set_raw(RAW, section, key.name, value))
        fn = lambda: loads_config(text)  # noqa: E731
    else:
        fn = lambda: loads_config(TEXT, overrides={_override_key(section, key.name): value})  # noqa: E731
    with pytest.raises(ConfigError) as info:
        fn()
    check_config_error(info.value, path)


@FAST
@given(data=st.data())
def test_any_value_for_any_key(data):
    """Whatever a key gets (TOML-representable), loading works or names a key."""
    section, key = data.draw(st.sampled_from(KEY_PATHS), label="key")
    value = data.draw(toml_values, label="value")
    config = outcome(lambda: loads_config(dumps(set_raw(RAW, section, key.name, value))))
    if config is not None and key.kind is float and isinstance(value, (int, float)):
        sec = config.bearings[int(section[8:-1])] if section.startswith("bearing[") else getattr(
            config, section)
        si = sec[key.attr]
        assert math.isfinite(si) and si == pytest.approx(float(value) * key.scale)


# --------------------------------------------------------------------------- configs: structure

ITEMS = [(s, None) for s in RAW if isinstance(RAW[s], dict)] + [
    (s, k) for s in RAW if isinstance(RAW[s], dict) for k in RAW[s]] + [
    ("bearing", i) for i in range(len(RAW["bearing"]))] + [
    (f"bearing[{i}]", k) for i, b in enumerate(RAW["bearing"]) for k in b]


def _remove(raw, items):
    raw = copy.deepcopy(raw)
    for sec, k in sorted(items, key=lambda it: (it[0], str(it[1])), reverse=True):
        m = re.fullmatch(r"bearing\[(\d+)\]", sec)
        if m:
            raw["bearing"][int(m.group(1))].pop(k, None)
        elif sec == "bearing":
            raw["bearing"][k] = None
        elif k is None:
            raw.pop(sec, None)
        elif sec in raw:
            raw[sec].pop(k, None)
    if "bearing" in raw:
        raw["bearing"] = [b for b in raw["bearing"] if b is not None]
        if not raw["bearing"]:
            del raw["bearing"]
    return raw


@FAST
@given(items=st.lists(st.sampled_from(ITEMS), min_size=1, max_size=5, unique=True))
def test_missing_sections_and_keys(items):
    raw = _remove(RAW, items)
    try:
        config = loads_config(dumps(raw))
    except ConfigError as exc:
        check_config_error(exc)
        config = None
        removed = {"bearing" if s.startswith("bearing") else s for s, _ in items} | {
            k for _, k in items if isinstance(k, str)}
        assert any(re.search(rf"\b{n}\b", str(exc)) for n in removed), (items, str(exc))
    removed_required = any(
        (k is None and s not in tgear.config.OPTIONAL_SECTIONS)
        or (s == "bearing")
        or (isinstance(k, str) and next(
            (key for key in SCHEMA["bearing" if s.startswith("bearing[") else s]
             if key.name == k)).default is tgear.config.REQUIRED)
        for s, k in items)
    if removed_required:
        assert config is None, f"loaded without {items}"


@FAST
@given(where=st.sampled_from(["top"] + SECTIONS + ["bearing[0]", "bearing[3]"]),
       name=st.from_regex(r"[A-Za-z_][A-Za-z0-9_-]{0,15}", fullmatch=True))
def test_unknown_keys_are_named(where, name):
    valid = {"top": set(SCHEMA) | {"title"}}.get(where) or {
        k.name for k in SCHEMA["bearing" if where.startswith("bearing") else where]}
    assume(name not in valid)
    raw = copy.deepcopy(RAW)
    node = raw if where == "top" else (raw["bearing"][int(where[8:-1])] if where.startswith("bearing")
                                       else raw.setdefault(where, {}))
    node[name] = 1
    with pytest.raises(ConfigError, match="unknown key") as info:
        loads_config(dumps(raw))
    check_config_error(info.value, repr(name))


# --------------------------------------------------------------------------- configs: values

@FAST
@given(data=st.data())
def test_out_of_range_values_name_the_key(data):
    section, key = data.draw(st.sampled_from(RANGED), label="key")
    value = data.draw(out_of_range_for(key), label="value")
    with pytest.raises(ConfigError, match="out of range") as info:
        loads_config(TEXT, overrides={_override_key(section, key.name): value})
    check_config_error(info.value, f"{section}.{key.name}")


@FAST
@given(key=st.sampled_from(NUMERIC), value=st.sampled_from([math.nan, math.inf, -math.inf, 10**400]),
       via=st.sampled_from(["text", "override"]))
def test_non_finite_numbers_are_refused(key, value, via):
    section, k = key
    if via == "text":
        fn = lambda: loads_config(dumps(set_raw(RAW, section, k.name, value)))  # noqa: E731
    else:
        fn = lambda: loads_config(TEXT, overrides={_override_key(section, k.name): value})  # noqa: E731
    with pytest.raises(ConfigError) as info:
        fn()
    check_config_error(info.value, f"{section}.{k.name}")


@FAST
@given(key=st.sampled_from(NUMERIC), value=st.one_of(any_float, st.integers()))
def test_random_numbers_load_or_name_a_key(key, value):
    section, k = key
    config = outcome(lambda: loads_config(TEXT, overrides={_override_key(section, k.name): value}))
    if config is not None:
        assert math.isfinite(value)


SHAFT_LEN, CLEAR = 640.0, 75.0
INCONSISTENT = [
    ({"bearing.0.clearance_um": 0.0}, "bearing[0].clearance_um"),
    ({"bearing.1.clearance_um": -5.0}, "bearing[1].clearance_um"),
    ({"bearing.2.clearance_um": 45001.0}, "bearing[2].clearance_um"),   # >= the radius
    ({"bearing.0.position_mm": 641.0}, "bearing[0].position_mm"),
    ({"bearing.3.position_mm": -1.0}, "bearing[3].position_mm"),
    ({"gear.helix_angle_deg": 45}, "gear.helix_angle_deg"),
    ({"gear.helix_angle_deg": 45.0}, "gear.helix_angle_deg"),
    ({"gear.base_helix_angle_deg": 45.0}, "gear.base_helix_angle_deg"),
    ({"gear.base_helix_angle_deg": 89.0}, "gear.base_helix_angle_deg"),
    ({"operating.speed_rpm": 0.0}, "operating.speed_rpm"),
    ({"operating.speed_rpm": -100.0}, "operating.speed_rpm"),
    ({"sweep.speed_min_rpm": 0}, "sweep.speed_min_rpm"),
    ({"sweep.speed_max_rpm": 500.0}, "sweep.speed_max_rpm"),            # < speed_min
    ({"solver.steps_per_mesh": 7}, "solver.steps_per_mesh"),
    ({"solver.steps_per_mesh": 16.5}, "solver.steps_per_mesh"),
    ({"operating.input_torque_Nm": math.nan}, "operating.input_torque_Nm"),
    ({"material.youngs_modulus_MPa": math.inf}, "material.youngs_modulus_MPa"),
    ({"material.youngs_modulus_MPa": 1e305}, "material.youngs_modulus_MPa"),  # inf in SI
    ({"gear.teeth_pinion": 5}, "gear.teeth_pinion"),
    ({"gear.teeth_gear": 0}, "gear.teeth_gear"),
    ({"gear.face_width_pinion_mm": 0.0}, "gear.face_width_pinion_mm"),
    ({"gear.face_width_gear_mm": -40.0}, "gear.face_width_gear_mm"),
    ({"pinion_shaft.inner_diameter_mm": 70.0}, "pinion_shaft.inner_diameter_mm"),
    ({"gear_shaft.inner_diameter_mm": 120.0}, "gear_shaft.inner_diameter_mm"),
    ({"gear.teeth_pinion.x": 1}, "gear.teeth_pinion"),           # descends into a number
    ({"bearing.0.name.first": "B"}, "bearing.0.name"),
    ({"bearing.9.clearance_um": 50.0}, "bearing"),
]


@pytest.mark.parametrize("overrides, path", INCONSISTENT, ids=[p for _, p in INCONSISTENT])
def test_inconsistent_values_are_refused(overrides, path):
    with pytest.raises(ConfigError) as info:
        loads_config(TEXT, overrides=overrides)
    check_config_error(info.value, path)


@FAST
@given(data=st.data())
def test_inconsistent_families(data):
    case = data.draw(st.sampled_from(["clearance", "position", "helix", "steps", "teeth",
                                      "face", "bore", "speed"]))
    i = data.draw(st.integers(0, 3))
    if case == "clearance":
        key, v = f"bearing.{i}.clearance_um", data.draw(st.floats(max_value=0.0, allow_nan=False))
    elif case == "position":
        key, v = f"bearing.{i}.position_mm", data.draw(st.one_of(
            st.floats(max_value=0.0, exclude_max=True, allow_nan=False),
            st.floats(min_value=SHAFT_LEN, exclude_min=True, allow_nan=False)))
    elif case == "helix":
        key = data.draw(st.sampled_from(["gear.helix_angle_deg", "gear.base_helix_angle_deg"]))
        v = data.draw(st.floats(min_value=45.0, allow_nan=False))
    elif case == "steps":
        key, v = "solver.steps_per_mesh", data.draw(st.integers(max_value=7))
    elif case == "teeth":
        key = data.draw(st.sampled_from(["gear.teeth_pinion", "gear.teeth_gear"]))
        v = data.draw(st.integers(max_value=5))
    elif case == "face":
        key = data.draw(st.sampled_from(["gear.face_width_pinion_mm", "gear.face_width_gear_mm"]))
        v = data.draw(st.floats(max_value=0.0, allow_nan=False))
    elif case == "bore":
        shaft = data.draw(st.sampled_from(["pinion_shaft", "gear_shaft"]))
        key = f"{shaft}.inner_diameter_mm"
        v = data.draw(st.floats(min_value=RAW[shaft]["outer_diameter_mm"], allow_nan=False))
    else:
        key = data.draw(st.sampled_from(["operating.speed_rpm", "sweep.speed_min_rpm",
                                         "sweep.speed_max_rpm"]))
        v = data.draw(st.floats(max_value=0.0, allow_nan=False))
    path = re.sub(r"^bearing\.(\d)\.", r"bearing[\1].", key)
    with pytest.raises(ConfigError) as info:
        loads_config(TEXT, overrides={key: v})
    check_config_error(info.value, path)


# --------------------------------------------------------------------------- configs: overrides

SEGMENTS = st.one_of(st.sampled_from(NAMES + ["bearings", "0", "3", "4", "-1", "x", ""]),
                     st.text(alphabet="abc_.0[]", max_size=6))
#: junk paths, and real key paths with an index or an extra segment (descending into a value)
DOTTED = st.one_of(
    st.lists(SEGMENTS, min_size=1, max_size=4).map(".".join),
    st.tuples(st.sampled_from([_override_key(s, k.name) for s, k in KEY_PATHS]
                              + [f"bearing.{k.name}" for k in SCHEMA["bearing"]]),
              st.lists(SEGMENTS, max_size=1)).map(lambda t: ".".join([t[0], *t[1]])))


@FAST
@example(overrides={"gear.teeth_pinion.x": 1})
@example(overrides={"bearing.0.name.first": "B"})
@example(overrides={"bearing": [1, 2], "bearing.clearance_um": 50.0})
@example(overrides={"title.x": 1})
@given(overrides=st.dictionaries(DOTTED, values, min_size=1, max_size=3))
def test_random_overrides_of_load_config(overrides):
    outcome(lambda: tgear.load_config("paper_spur", overrides=overrides))


@FAST
@example(overrides={"gear.helix_angle_deg": 10.0})
@given(overrides=st.dictionaries(DOTTED, values, min_size=1, max_size=3))
def test_with_overrides_of_a_loaded_config(overrides):
    base = tgear.load_config("paper_spur")
    outcome(lambda: base.with_overrides(overrides))
    assert base.gear.helix_angle == 0.0  # the base config is untouched


# --------------------------------------------------------------------------- configs: the model

def test_contact_ratio_below_one_is_a_config_error_at_build():
    config = tgear.load_config("paper_spur", overrides={"gear.addendum_coef": 0.5})
    with pytest.raises(ConfigError, match="contact ratio"):
        tgear.build_model(config)


@settings(max_examples=40, deadline=None)
@given(z1=st.integers(6, 40), z2=st.integers(6, 200), ha=st.floats(0.5, 1.5),
       x1=st.floats(-1.0, 1.0), x2=st.floats(-1.0, 1.0),
       beta=st.floats(0.0, 45.0, exclude_max=True))
def test_gear_geometry_builds_or_raises_config_error(z1, z2, ha, x1, x2, beta):
    """Any in-range gear geometry gives a GearPair or a ConfigError (interference,
    pointed teeth, contact ratio < 1), never another exception."""
    overrides = {"gear.teeth_pinion": z1, "gear.teeth_gear": z2, "gear.addendum_coef": ha,
                 "gear.profile_shift_pinion": x1, "gear.profile_shift_gear": x2,
                 "gear.helix_angle_deg": beta}
    config = outcome(lambda: tgear.load_config("paper_spur", overrides=overrides))
    assert config is not None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # undercut warnings
        try:
            pair = tgear.GearPair.from_config(config.gear)
        except ConfigError as exc:
            check_config_error(exc)
        else:
            assert pair.contact_ratio_profile >= 1.0



def test_tip_circle_inside_the_base_circle_is_a_config_error():
    """Six teeth, a short addendum and a negative shift put the tip circle inside the
    base circle (found by the property test above): a ConfigError naming the shift,
    not a math domain error from ξ_A."""
    overrides = {"gear.teeth_pinion": 6, "gear.teeth_gear": 6, "gear.addendum_coef": 0.5,
                 "gear.profile_shift_pinion": 1.0, "gear.profile_shift_gear": -1.0,
                 "gear.helix_angle_deg": 0.0}
    config = tgear.load_config("paper_spur", overrides=overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ConfigError, match="x2.*inside its base circle") as exc:
            tgear.GearPair.from_config(config.gear)
    check_config_error(exc.value)


# --------------------------------------------------------------------------- configs: CLI

CLI_FILES = {
    "malformed": TEXT.replace("[gear]", "[gear", 1),
    "wrong_type": TEXT.replace("teeth_pinion = 26", 'teeth_pinion = "26"', 1),
    "helix_45": TEXT.replace("helix_angle_deg = 0.0", "helix_angle_deg = 45.0", 1),
    "unknown_key": TEXT.replace("[solver]", "[solver]\nsteps_per_msh = 32", 1),
    "not_utf8": None,
}


@pytest.mark.parametrize("name", list(CLI_FILES))
def test_cli_bad_file_exits_2_with_one_line(tmp_path, name):
    path = tmp_path / f"{name}.toml"
    if CLI_FILES[name] is None:
        path.write_bytes(TEXT.encode().replace(b"B1", b"B\xff\xfe", 1))
    else:
        path.write_text(CLI_FILES[name])
    proc = subprocess.run([sys.executable, "-m", "tgear.app.cli", "info", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tgear: error:"), proc.stderr
    assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------- results files

@pytest.fixture(scope="module")
def real_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("results") / "run.nc"
    save_results(synthetic_run(n_rev=1, steps_per_mesh=8), path)
    return path.read_bytes()


def _results_error(path):
    with pytest.raises(ResultsError) as info:
        load_results(path)
    assert isinstance(info.value, ValueError)
    assert path.name in str(info.value)
    return info.value


@FAST
@given(data=st.one_of(st.binary(max_size=300),
                      st.binary(max_size=300).map(lambda b: b"CDF\x01" + b),
                      st.binary(max_size=300).map(lambda b: b"CDF\x02" + b)))
def test_random_bytes_are_refused(workdir, data):
    path = workdir / "random.nc"
    path.write_bytes(data)
    _results_error(path)


def test_empty_file_is_refused(tmp_path):
    path = tmp_path / "empty.nc"
    path.write_bytes(b"")
    assert "empty" in str(_results_error(path))


@FAST
@given(frac=st.floats(0.0, 1.0, exclude_max=True))
def test_truncated_real_file_is_refused(workdir, real_file, frac):
    path = workdir / "truncated.nc"
    path.write_bytes(real_file[:int(frac * len(real_file))])
    _results_error(path)


@FAST
@given(flips=st.lists(st.tuples(st.integers(0, 2000), st.integers(0, 255)), min_size=1, max_size=6))
def test_damaged_real_file_loads_or_is_refused(workdir, real_file, flips):
    """Flipped bytes (mostly in the header, where they matter): a Dataset or ResultsError."""
    data = bytearray(real_file)
    for pos, byte in flips:
        data[pos % len(data)] = byte
    path = workdir / "damaged.nc"
    path.write_bytes(bytes(data))
    try:
        ds = load_results(path)
    except ResultsError as exc:
        assert path.name in str(exc)
    else:
        assert isinstance(ds, xr.Dataset)


json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=6)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.sampled_from(["format", "dtypes", "attr_types",
                                                             "coords", "data_vars", "x", "a"]),
                                            inner, max_size=4)), max_leaves=10)


@FAST
@example(encoding='{"format": Infinity}')
@example(encoding='{"format": 1, "dtypes": {"a": "nonsense"}}')
@example(encoding='{"format": 1, "dtypes": []}')
@given(encoding=st.one_of(st.text(alphabet=st.characters(max_codepoint=126), max_size=30),
                          json_values.map(json.dumps)))
def test_damaged_encoding_attribute(workdir, encoding):
    path = workdir / "encoding.nc"
    ds = xr.Dataset({"a": ("x", np.arange(3.0))}, attrs={"tgear_encoding": encoding})
    path.write_bytes(bytes(ds.to_netcdf(None, engine="scipy")))
    try:
        out = load_results(path)
    except ResultsError as exc:
        assert path.name in str(exc)
    else:
        assert isinstance(out, xr.Dataset)


class _Touch:
    """Unpickling this creates the marker file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (pathlib.Path.touch, (pathlib.Path(self.marker),))


@pytest.mark.parametrize("prefix", [b"", b"CDF\x01", b"CDF\x02\x00\x00\x00\x00"])
def test_pickle_is_never_unpickled(tmp_path, prefix):
    marker = tmp_path / "unpickled"
    payload = pickle.dumps(_Touch(marker))
    pickle.loads(payload)  # the payload is live ...
    assert marker.exists()
    marker.unlink()
    path = tmp_path / "evil.nc"
    path.write_bytes(prefix + payload)
    _results_error(path)
    assert not marker.exists()  # ... and loading did not run it


# --------------------------------------------------------------------------- bearing forces

BEARING = ShortBearing(0.07, 0.05, 75e-6, 0.01, "B1")
C = BEARING.clearance
positions = st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2 * math.pi)).map(
    lambda rt: (C * rt[0] * math.cos(rt[1]), C * rt[0] * math.sin(rt[1])))
near_wall = st.tuples(st.floats(0.99, 1.0), st.floats(0.0, 2 * math.pi)).map(
    lambda rt: (C * rt[0] * math.cos(rt[1]), C * rt[0] * math.sin(rt[1])))


def _off_the_wall(xy):
    """Not within rounding of ε = 1 (see test_eccentricity_rounding_to_one)."""
    return not abs(math.hypot(*xy) / C - 1.0) < 1e-12


odd = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324])
#: physically meaningful magnitudes (see test_overflowing_finite_states_are_not_caught)
speed = st.one_of(st.floats(-1e4, 1e4), odd)
omega = st.one_of(st.floats(-1e5, 1e5), odd)
coordinate = st.one_of(st.floats(-3 * C, 3 * C), odd)


def _force_or_bearing_error(backend, *state):
    with np.errstate(all="ignore"):
        try:
            F, J = BEARING.force(*state, backend=backend)
        except BearingError as exc:
            assert "B1" in str(exc)
            return None
    assert np.isfinite(F).all() and np.isfinite(J).all(), (state, F, J)
    return F, J


@pytest.mark.parametrize("backend", ["numpy", "taichi"])
@settings(max_examples=150, deadline=None)
@given(xy=st.one_of(positions, near_wall, st.tuples(coordinate, coordinate)).filter(_off_the_wall),
       vx=speed, vy=speed, om=omega)
def test_bearing_force_is_finite_or_raises(backend, xy, vx, vy, om):
    result = _force_or_bearing_error(backend, xy[0], xy[1], vx, vy, om)
    state = np.array([*xy, vx, vy, om])
    if not np.isfinite(state).all() or math.hypot(*xy) >= C:
        assert result is None, f"no BearingError for {state.tolist()}"


@pytest.mark.parametrize("backend", ["numpy", "taichi"])
@settings(max_examples=40, deadline=None)
@given(states=st.lists(st.tuples(positions.filter(_off_the_wall), speed, speed, omega),
                      min_size=1, max_size=6))
def test_bearing_force_on_arrays(backend, states):
    """One bad state among good ones raises; otherwise every force is finite."""
    x = np.array([s[0][0] for s in states])
    y = np.array([s[0][1] for s in states])
    vx, vy, om = (np.array([s[i] for s in states]) for i in (1, 2, 3))
    result = _force_or_bearing_error(backend, x, y, vx, vy, om)
    bad = ~np.isfinite(np.stack([x, y, vx, vy, om])).all(axis=0) | (np.hypot(x, y) >= C)
    if bad.any():
        assert result is None
    else:
        assert result is not None and result[0].shape == (len(states), 2)


@pytest.mark.parametrize("backend", ["numpy", "taichi"])
def test_overflowing_finite_states_raise(backend):
    """Finite but overflowing states (|v| ~ 1e308 m/s) raise a BearingError, never
    give NaN forces."""
    with np.errstate(all="ignore"), pytest.raises(BearingError, match="overflowed"):
        BEARING.force(0.5 * C, 0.0, 1e308, 0.0, 500.0, backend=backend)


#: x² + y² < C² in floating point, but √(x² + y²)/C rounds to 1 (found by hypothesis)
AT_THE_WALL = (-4.902327156477089e-05, -5.676018714809461e-05, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("backend", ["numpy", "taichi"])
def test_eccentricity_rounding_to_one(backend):
    """Here x² + y² < C² while ε = √(x² + y²)/C rounds to 1 (1 − ε² = 0): the
    kernel tests ε itself, not x² + y² ≥ C², so the forces are never NaN."""
    _force_or_bearing_error(backend, *AT_THE_WALL)


# ------------------------------------------------------------------ loss of mesh, divergence

def _run_with_pitch_error(amplitude_um):
    errors = [0.0] * 26
    errors[5] = amplitude_um
    model = tgear.build_model(tgear.load_config(
        "paper_spur", overrides={"mesh.pitch_error_pinion_um": errors}))
    return tgear.simulate(model, 2000.0, "linear", steps_per_mesh=16,
                          max_transient_revolutions=1, record_revolutions=1)


def test_loss_of_mesh_is_detected_and_reported():
    """A pinion tooth 30 µm thin (pitch error) leaves no tooth in contact for a moment
    each revolution: every contact point of the zone opens and F_mesh = 0. The run
    reports the first instant and the share of recorded steps; that share equals
    the share of recorded samples with F_mesh = 0 (an independent count). Without the
    error nothing separates."""
    ds = _run_with_pitch_error(30.0)
    first = ds.attrs["first_mesh_separation_s"]
    assert 0.0 < first < float(ds.time[-1])
    frac = float(ds.mesh_separation_fraction)
    assert 0.0 < frac < 0.05
    assert frac == pytest.approx(float(np.mean(ds.mesh_force.values == 0.0)))
    clean = _run_with_pitch_error(0.0)
    assert float(clean.mesh_separation_fraction) == 0.0
    assert math.isnan(clean.attrs["first_mesh_separation_s"])


def test_diverging_response_is_reported_with_speed_and_time():
    """Negative damping (C → −C) makes every mode grow: the energy monitor stops the run
    with a SimulationError that names the speed and the time, long before overflow."""
    from tgear.dynamics.setup import SimulationError, setup_dynamics
    from tgear.dynamics.run import run_dynamics
    model = tgear.build_model(tgear.load_config("paper_spur"))
    s = setup_dynamics(model, 3000.0, bearing_model="linear", mesh_model="linear",
                       steps_per_mesh=8)
    s.C = -s.C
    with pytest.raises(SimulationError, match=r"diverging response at 3000 rpm, t = ") as exc:
        run_dynamics(s, max_transient_revolutions=12, record_revolutions=1)
    assert exc.value.speed_rpm == 3000.0 and 0 < exc.value.time < 12 * 0.02 + 1e-9


def test_stable_run_is_not_flagged_as_diverging():
    """The monitor's criterion on a settled response: energies that converge never trip it."""
    from tgear.dynamics.run import DivergenceMonitor
    mon = DivergenceMonitor(1000.0)
    for k in range(30):  # build-up, then a periodic state
        mon.check(1.0 - 0.5 ** k, 0.01 * k)
    growing = DivergenceMonitor(1000.0)
    with pytest.raises(tgear.SimulationError, match="diverging"):
        for k in range(30):
            growing.check(3.0 ** k, 0.01 * k)
