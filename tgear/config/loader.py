"""Configuration: TOML files with the unit in every dimensional key, SI inside.

A config file has the sections ``[gear]``, ``[mesh]``, ``[material]``,
``[pinion_shaft]``, ``[gear_shaft]``, ``[[bearing]]`` (one table per bearing),
``[couplings]``, ``[operating]``, ``[solver]`` and ``[sweep]``. Every key is
described once, in :data:`SCHEMA`, with its unit, default and allowed range;
``docs/config.md`` is generated from it (:func:`schema_markdown`).

The loaded :class:`Config` is immutable and SI inside: ``normal_module_mm = 4``
becomes ``config.gear.normal_module == 0.004`` (m). Conversion happens by the
unit written in the schema, never guessed from a name. The raw TOML mapping is
kept (``config.raw``) so results can echo exactly what the user wrote.

Every bad input raises :class:`ConfigError` naming the key's path, the value and
what is allowed.
"""

from __future__ import annotations

import copy
import difflib
import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from tgear.config.schema import (OPTIONAL_SECTIONS, REQUIRED, SCHEMA, TOP_KEYS, ConfigError, Key,
                                 _allowed_text)

__all__ = ["Config", "Section", "load_config", "loads_config", "default_config_path",
           "dump_toml", "parse_override"]


class Section(Mapping):
    """An immutable section: SI values by attribute (``sec.normal_module``)."""

    def __init__(self, path: str, values: dict[str, Any]):
        object.__setattr__(self, "_path", path)
        object.__setattr__(self, "_values", MappingProxyType(dict(values)))

    def __getattr__(self, name):
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(
                f"config section [{self._path}] has no attribute {name!r}; "
                f"it has: {', '.join(self._values)}") from None

    def __setattr__(self, name, value):
        raise AttributeError("config sections are immutable")

    def __getitem__(self, k):
        return self._values[k]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def __repr__(self):
        return f"Section[{self._path}]({dict(self._values)})"


@dataclass(frozen=True)
class Config:
    """A validated configuration (SI inside). Build it with :func:`load_config`."""

    title: str
    gear: Section
    mesh: Section
    material: Section
    pinion_shaft: Section
    gear_shaft: Section
    bearings: tuple[Section, ...]
    couplings: Section
    operating: Section
    solver: Section
    sweep: Section
    raw: Mapping[str, Any] = field(repr=False, compare=False)
    source: str = ""

    def shaft(self, name: str) -> Section:
        """The shaft section for ``"pinion"``/``"pinion_shaft"`` or ``"gear"``/``"gear_shaft"``."""
        key = name if name.endswith("_shaft") else name + "_shaft"
        if key not in ("pinion_shaft", "gear_shaft"):
            raise ConfigError(f"shaft {name!r}: allowed are 'pinion_shaft', 'gear_shaft'")
        return getattr(self, key)

    def to_toml(self) -> str:
        """The config as TOML text (what the user wrote, overrides applied)."""
        return dump_toml(_thaw(self.raw))

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A new config with dotted-key overrides (``{"gear.helix_angle_deg": 10}``)."""
        raw = _apply_overrides(copy.deepcopy(_thaw(self.raw)), overrides)
        return _build(raw, self.source)


def default_config_path(name: str = "paper_spur") -> Path:
    """Path of an embedded config (``paper_spur``, ``paper_helical``, ...)."""
    p = resources.files("tgear.configs") / f"{name}.toml"
    if not p.is_file():
        avail = sorted(q.name[:-5] for q in resources.files("tgear.configs").iterdir()
                       if q.name.endswith(".toml"))
        raise ConfigError(f"embedded config {name!r} not found; available: {', '.join(avail)}")
    return Path(str(p))


def load_config(path=None, overrides: Mapping[str, Any] | None = None) -> Config:
    """Load and validate a TOML config file.

    ``path`` may be a file path, the name of an embedded config
    (``"paper_spur"``), or None for the default (``paper_spur``). ``overrides``
    maps dotted keys (``"gear.helix_angle_deg"``, ``"bearing.0.clearance_um"``)
    to values, applied before validation.
    """
    if path is None:
        path = default_config_path()
    p = Path(path)
    if not p.exists() and p.suffix == "" and "/" not in str(path):
        p = default_config_path(str(path))
    if not p.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except ValueError as exc:  # TOMLDecodeError, or an integer too long to convert
        raise ConfigError(f"{p}: malformed TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a UTF-8 text file ({exc.reason})") from None
    if overrides:
        raw = _apply_overrides(raw, overrides)
    return _build(raw, str(p))


def loads_config(text: str, overrides: Mapping[str, Any] | None = None) -> Config:
    """Like :func:`load_config` from a TOML string."""
    try:
        raw = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer too long to convert
        raise ConfigError(f"malformed TOML: {exc}") from None
    if overrides:
        raw = _apply_overrides(raw, overrides)
    return _build(raw, "<string>")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ConfigError(f"cannot write {v!r} as TOML")


def dump_toml(raw: Mapping[str, Any]) -> str:
    """Write a config mapping (scalars, lists, tables, arrays of tables) as TOML."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in raw.items() if not isinstance(v, (Mapping, list))
             or (isinstance(v, list) and not (v and isinstance(v[0], Mapping)))]
    for k, v in raw.items():
        if isinstance(v, Mapping):
            lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], Mapping):
            for entry in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in entry.items()]
    return "\n".join(lines) + "\n"


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``KEY=VALUE`` from the command line; VALUE is read as TOML."""
    if "=" not in text:
        raise ConfigError(f"override {text!r}: expected KEY=VALUE, e.g. gear.helix_angle_deg=10")
    key, value = text.split("=", 1)
    key = key.strip()
    try:
        val = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        val = value.strip()
    return key, val


# --------------------------------------------------------------------------- build

def _thaw(obj):
    if isinstance(obj, Mapping):
        return {k: _thaw(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_thaw(v) for v in obj]
    return obj


def _freeze(obj):
    if isinstance(obj, Mapping):
        return MappingProxyType({k: _freeze(v) for k, v in obj.items()})
    if isinstance(obj, list):
        return tuple(_freeze(v) for v in obj)
    return obj


def _apply_overrides(raw: dict, overrides: Mapping[str, Any]) -> dict:
    for dotted, value in overrides.items():
        parts = str(dotted).split(".")
        if parts[0] == "bearings":
            parts[0] = "bearing"
        node = raw
        for i, part in enumerate(parts[:-1]):
            _check_container(dotted, parts[:i], node)
            if isinstance(node, list):
                try:
                    node = node[int(part)]
                except (ValueError, IndexError):
                    raise ConfigError(
                        f"override {dotted!r}: {'.'.join(parts[:i])} has {len(node)} "
                        f"entries; use an index 0..{len(node) - 1}") from None
            else:
                if part == "bearing" and part in node:
                    node = node[part]
                    continue
                if part not in SCHEMA and i == 0:
                    _unknown(part, list(SCHEMA) + list(TOP_KEYS), "override section")
                node = node.setdefault(part, {})
        _check_container(dotted, parts[:-1], node)
        last = parts[-1]
        if isinstance(node, list):
            if last.isdigit():
                raise ConfigError(f"override {dotted!r}: give a key of the entry")
            for j, entry in enumerate(node):  # bearing.clearance_um = ... applies to all
                _check_container(dotted, parts[:-1] + [str(j)], entry, lists=False)
                entry[last] = value
        else:
            node[last] = value
    return raw


def _check_container(dotted, parts, node, lists=True) -> None:
    """An override can only descend into tables (and the list of bearings)."""
    if isinstance(node, dict) or (lists and isinstance(node, list)):
        return
    where = ".".join(parts)
    raise ConfigError(f"override {dotted!r}: {where} = {_show(node)} is a value, "
                      "not a table, so it has no keys")


def _unknown(key, valid, where):
    close = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ConfigError(f"unknown key {where}.{key!r}{hint} (valid: {', '.join(valid)})")


def _show(value: Any, limit: int = 80) -> str:
    """repr of a user value for a message: shortened, and safe for huge integers."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond sys.get_int_max_str_digits()
        return f"<integer of about {int(value.bit_length() * 0.30103)} digits>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _finite(v) -> bool:
    """A real number that fits a float and is finite (huge Python ints are not)."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _check_value(path: str, key: Key, value: Any) -> Any:
    allowed = _allowed_text(key)
    shown = _show(value)
    if key.kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} = {shown}: expected true or false")
        return value
    if key.kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} = {shown}: expected a string ({allowed})")
        if key.choices and value not in key.choices:
            raise ConfigError(f"{path} = {shown}: allowed values are "
                              f"{', '.join(map(repr, key.choices))}")
        return value
    if key.kind == "floatlist":
        if not isinstance(value, (list, tuple)) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise ConfigError(f"{path} = {shown}: expected a list of numbers")
        if not all(_finite(v) and _finite(float(v) * key.scale) for v in value):
            raise ConfigError(f"{path} = {shown}: values must be finite numbers")
        return tuple(float(v) * key.scale for v in value)
    if key.kind == "vec3":
        if (not isinstance(value, (list, tuple)) or len(value) != 3 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise ConfigError(f"{path} = {shown}: expected a list of 3 numbers [x, y, z]")
        if not all(_finite(v) and _finite(float(v) * key.scale) for v in value):
            raise ConfigError(f"{path} = {shown}: values must be finite numbers")
        return tuple(float(v) * key.scale for v in value)
    # numbers
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{path} = {shown}: expected a number ({allowed})")
    if key.kind is int and not (isinstance(value, int) or float(value).is_integer()):
        raise ConfigError(f"{path} = {shown}: expected a whole number ({allowed})")
    if not _finite(value):
        raise ConfigError(f"{path} = {shown}: must be a finite number ({allowed})")
    bad = ((key.lo is not None and (value < key.lo or (key.lo_open and value == key.lo)))
           or (key.hi is not None and (value > key.hi or (key.hi_open and value == key.hi))))
    if bad:
        raise ConfigError(f"{path} = {shown}: out of range, allowed {allowed}")
    if key.kind is int:
        return int(value)
    si = float(value) * key.scale
    if not math.isfinite(si):
        raise ConfigError(f"{path} = {shown}: too large ({allowed})")
    return si




def _section(path: str, raw: Any, keys: tuple[Key, ...]) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"[{path}] must be a table of keys, got {type(raw).__name__}")
    names = [k.name for k in keys]
    for k in raw:
        if k not in names:
            _unknown(k, names, path)
    out = {}
    for key in keys:
        if key.name in raw:
            out[key.attr] = _check_value(f"{path}.{key.name}", key, raw[key.name])
        elif key.default is REQUIRED:
            raise ConfigError(f"missing key {path}.{key.name} ({key.doc}; {_allowed_text(key)})")
        else:
            d = key.default
            out[key.attr] = (None if d is None else
                             _check_value(f"{path}.{key.name}", key, d))
    return out


def _build(raw: dict, source: str) -> Config:
    if not isinstance(raw, dict):
        raise ConfigError("a config must be a TOML table")
    sections = [s for s in SCHEMA if s != "bearing"] + ["bearing"]
    for k in raw:
        if k not in sections and k not in TOP_KEYS:
            _unknown(k, sections + list(TOP_KEYS), "config")
    for s in SCHEMA:
        if s not in raw and s not in OPTIONAL_SECTIONS:
            what = "[[bearing]] tables" if s == "bearing" else f"section [{s}]"
            raise ConfigError(f"missing {what}")
    values = {s: _section(s, raw.get(s, {}), SCHEMA[s])
              for s in SCHEMA if s != "bearing"}
    braw = raw["bearing"]
    if isinstance(braw, Mapping):
        braw = [braw]
    if not isinstance(braw, list) or not braw:
        raise ConfigError("[[bearing]] must be one or more tables")
    bearings = [_section(f"bearing[{i}]", b, SCHEMA["bearing"]) for i, b in enumerate(braw)]
    title = raw.get("title", "")
    if not isinstance(title, str):
        raise ConfigError(f"title = {title!r}: expected a string")
    _check_consistency(values, bearings)
    secs = {s: Section(s, v) for s, v in values.items()}
    return Config(title=title, bearings=tuple(Section(f"bearing[{i}]", b)
                                              for i, b in enumerate(bearings)),
                  raw=_freeze(raw), source=source, **secs)


def _check_consistency(v: dict, bearings: list[dict]) -> None:
    g = v["gear"]
    for sname in ("pinion_shaft", "gear_shaft"):
        s = v[sname]
        if s["inner_diameter"] >= s["outer_diameter"]:
            raise ConfigError(
                f"{sname}.inner_diameter_mm = {s['inner_diameter'] * 1e3:g}: must be smaller "
                f"than outer_diameter_mm = {s['outer_diameter'] * 1e3:g}")
        width = g["face_width_pinion"] if sname == "pinion_shaft" else g["face_width_gear"]
        if g["arrangement"] == "double_helical":
            width = width + g["double_helical_gap"]
        lo, hi = s["body_center"] - width / 2, s["body_center"] + width / 2
        if lo < -1e-12 or hi > s["length"] + 1e-12:
            raise ConfigError(
                f"{sname}.body_center_mm = {s['body_center'] * 1e3:g}: the gear body "
                f"({lo * 1e3:g}..{hi * 1e3:g} mm) must lie on the shaft (0..{s['length'] * 1e3:g} mm)")
        bd = s["body_outer_diameter"]
        if bd is not None and bd <= s["inner_diameter"]:
            raise ConfigError(f"{sname}.body_outer_diameter_mm = {bd * 1e3:g}: must exceed "
                              f"inner_diameter_mm = {s['inner_diameter'] * 1e3:g}")
    names = [b["name"] for b in bearings]
    if len(set(names)) != len(names):
        raise ConfigError(f"bearing names must be unique, got {names}")
    for i, b in enumerate(bearings):
        s = v[b["shaft"] + "_shaft"]
        if not 0.0 <= b["position"] <= s["length"]:
            raise ConfigError(
                f"bearing[{i}].position_mm = {b['position'] * 1e3:g}: outside the "
                f"{b['shaft']} shaft, allowed 0..{s['length'] * 1e3:g} mm")
        if abs(b["diameter"] - s["outer_diameter"]) > 1e-9:
            raise ConfigError(
                f"bearing[{i}].diameter_mm = {b['diameter'] * 1e3:g}: must equal the "
                f"{b['shaft']} shaft outer diameter {s['outer_diameter'] * 1e3:g} mm")
        if 2 * b["clearance"] >= b["diameter"]:
            raise ConfigError(f"bearing[{i}].clearance_um = {b['clearance'] * 1e6:g}: "
                              "must be much smaller than the radius")
    for i, b in enumerate(bearings):
        if b["model"] == "finite" and b["tilt"]:
            raise ConfigError(f"bearing[{i}].tilt = true: the finite bearing has no tilted "
                              "model; use model = \"short\" or tilt = false")
    for shaft in ("pinion", "gear"):
        n = sum(b["shaft"] == shaft for b in bearings)
        if n < 2:
            raise ConfigError(f"the {shaft} shaft needs at least two [[bearing]] tables "
                              f"(shaft = \"{shaft}\"), got {n}")
    c = v["couplings"]
    if c["motor_position"] > v["pinion_shaft"]["length"]:
        raise ConfigError(f"couplings.motor_position_mm = {c['motor_position'] * 1e3:g}: "
                          "outside the pinion shaft")
    bp = c["brake_position"]
    if bp is not None and bp > v["gear_shaft"]["length"]:
        raise ConfigError(f"couplings.brake_position_mm = {bp * 1e3:g}: outside the gear shaft")
    _balance_grades(v)
    sw = v["sweep"]
    if sw["speed_max"] < sw["speed_min"]:
        raise ConfigError(f"sweep.speed_max_rpm = {sw['speed_max']:g}: must be >= "
                          f"speed_min_rpm = {sw['speed_min']:g}")


def _balance_grades(v: dict) -> None:
    """A balance grade G gives the eccentricity e = G/Ω at the balance speed
    (``balance_speed_rpm``, default ``speed_rpm``; ISO 21940-11:2016, eq. (1):
    e_per Ω = G); the gear turns at Ω1 Z1/Z2."""
    op, g = v["operating"], v["gear"]
    speed = op["balance_speed"] if op["balance_speed"] is not None else op["speed"]
    omega1 = speed * math.pi / 30.0
    for who, omega in (("pinion", omega1), ("gear", omega1 * g["teeth_pinion"] / g["teeth_gear"])):
        grade = op[f"balance_grade_{who}"]
        if grade is None:
            continue
        if op[f"imbalance_{who}"] > 0.0:
            raise ConfigError(f"operating.balance_grade_{who}_mm_s = {grade * 1e3:g} and "
                              f"operating.imbalance_{who}_mm = {op[f'imbalance_{who}'] * 1e3:g}: "
                              "give one of them (the grade sets e = G/Ω)")
        e = grade / omega
        if e > 1.0:
            raise ConfigError(f"operating.balance_grade_{who}_mm_s = {grade * 1e3:g} at "
                              f"{speed:g} rpm gives e = {e * 1e3:.4g} mm: allowed <= 1000 mm "
                              "(imbalance_*_mm's range)")
        op[f"imbalance_{who}"] = e
