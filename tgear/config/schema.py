"""The config schema: every key of every section, once, with its unit, default,
allowed range and meaning (:data:`SCHEMA`); ``docs/config.md`` is generated
from it (:func:`schema_markdown`, ``python -m tgear.config``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["ConfigError", "Key", "K", "REQUIRED", "UNITS", "SCHEMA", "OPTIONAL_SECTIONS",
           "TOP_KEYS", "schema_markdown"]


class ConfigError(ValueError):
    """Bad configuration input: names the key, the value and what is allowed."""


REQUIRED = object()

# unit label -> factor to SI
UNITS = {
    "mm": 1e-3, "um": 1e-6, "us": 1e-6, "m": 1.0, "deg": 1.0, "MPa": 1e6, "GPa": 1e9,
    "kg_m3": 1.0, "N_m": 1.0, "Nm": 1.0, "kg": 1.0, "kg_m2": 1.0, "Pa_s": 1.0,
    "rpm": 1.0, "m_s2": 1.0, "": 1.0, "N": 1.0, "kHz": 1e3, "mm_s": 1e-3,
}


@dataclass(frozen=True)
class Key:
    """One config key: its TOML name, SI attribute, unit, type, default, range."""

    name: str
    attr: str
    unit: str = ""
    kind: type | str = float
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple | None = None
    doc: str = ""
    hi_open: bool = False

    @property
    def scale(self) -> float:
        return UNITS[self.unit]


def K(name, attr=None, unit="", kind=float, default=REQUIRED, lo=None, hi=None,
      lo_open=False, choices=None, doc="", hi_open=False):
    return Key(name, attr or _strip_unit(name, unit), unit, kind, default, lo, hi,
               lo_open, choices, doc, hi_open)


def _strip_unit(name: str, unit: str) -> str:
    if unit and name.endswith("_" + unit):
        return name[: -len(unit) - 1]
    return name


SCHEMA: dict[str, tuple[Key, ...]] = {
    "gear": (
        K("teeth_pinion", kind=int, lo=6, doc="pinion tooth number Z1"),
        K("teeth_gear", kind=int, lo=6, doc="gear (wheel) tooth number Z2"),
        K("normal_module_mm", unit="mm", lo=0.0, lo_open=True, doc="normal module m_n"),
        K("normal_pressure_angle_deg", unit="deg", lo=10.0, hi=35.0,
          doc="normal pressure angle α_n"),
        K("helix_angle_deg", unit="deg", default=0.0, lo=0.0, hi=45.0, hi_open=True,
          doc="reference helix angle β (ignored when base_helix_angle_deg is given)"),
        K("base_helix_angle_deg", unit="deg", default=None, lo=0.0, hi=45.0, hi_open=True,
          doc="base helix angle β_b; when given it defines β (the paper's parameter)"),
        K("helix_hand", kind=str, default="right", choices=("right", "left"),
          doc="hand of the pinion helix (h = +1 right, -1 left)"),
        K("face_width_pinion_mm", unit="mm", lo=0.0, lo_open=True, doc="pinion face width"),
        K("face_width_gear_mm", unit="mm", lo=0.0, lo_open=True, doc="gear face width"),
        K("addendum_coef", default=1.0, lo=0.5, hi=1.5, doc="addendum / m_n"),
        K("dedendum_coef", default=1.25, lo=0.8, hi=1.6, doc="dedendum / m_n"),
        K("profile_shift_pinion", default=0.0, lo=-1.0, hi=1.0, doc="profile shift x1"),
        K("profile_shift_gear", default=0.0, lo=-1.0, hi=1.0, doc="profile shift x2"),
        K("center_distance_mm", unit="mm", default=None, lo=0.0, lo_open=True,
          doc="operating centre distance (default: from the profile shifts)"),
        K("arrangement", kind=str, default="single", choices=("single", "double_helical"),
          doc="single helical/spur mesh, or two half-meshes of opposite hand"),
        K("double_helical_gap_mm", unit="mm", default=0.0, lo=0.0,
          doc="axial gap between the two halves of a double-helical gear"),
        K("runout_pinion_um", unit="um", default=0.0, lo=0.0, hi=1000.0,
          doc="geometric eccentricity e of the pinion teeth about the pinion axis (half "
              "the radial run-out F_r of ISO 1328-2): a separation −e cos β_b sin(θ1 + "
              "φ1 + α_wt) on every contact point, once per pinion revolution"),
        K("runout_gear_um", unit="um", default=0.0, lo=0.0, hi=1000.0,
          doc="geometric eccentricity e of the gear teeth about the gear axis: a "
              "separation e cos β_b sin(−θ2 + φ2 + α_wt), once per gear revolution"),
        K("runout_phase_pinion_deg", unit="deg", default=0.0,
          doc="angle φ1 of the pinion's eccentricity at θ1 = 0, from +x"),
        K("runout_phase_gear_deg", unit="deg", default=0.0,
          doc="angle φ2 of the gear's eccentricity at θ1 = 0, from +x"),
    ),
    "mesh": (
        K("stiffness_model", kind=str, default="iso",
          choices=("iso", "potential_energy", "weber"),
          doc="elemental stiffness per unit contact length: 'iso' (ISO 6336-1 method B: "
              "c′ per pair in single contact, 0.875 c′ in double contact, mean c_γα), or "
              "position-dependent tooth-pair stiffness applied slice "
              "by slice: 'potential_energy' (Yang & Lin / Tian, Sainsot 2004 foundation) or "
              "'weber' (the paper's model: Weber-Banaschek tooth and foundation, Weber "
              "line contact at the nominal load F_bt/b)"),
        K("n_slices", kind=int, default=40, lo=2, hi=2000,
          doc="slices across the common face width (contact points per line); for a "
              "double-helical gear, slices per half (see docs/mesh.md, convergence)"),
        K("rim_bore_diameter_pinion_mm", unit="mm", default=None, lo=0.0, lo_open=True,
          doc="inner diameter r_int of the pinion body for the Sainsot foundation term "
              "(default: the pinion body section of the shaft model, body_outer_diameter_mm "
              "or the root circle: the beam carries the body inside it); h_f = r_f/r_int is "
              "clipped to [1.4, 7]"),
        K("rim_bore_diameter_gear_mm", unit="mm", default=None, lo=0.0, lo_open=True,
          doc="inner diameter r_int of the gear body for the Sainsot foundation term "
              "(default: the gear body section of the shaft model, body_outer_diameter_mm "
              "or the root circle: the beam carries the body inside it); h_f = r_f/r_int is "
              "clipped to [1.4, 7]"),
        K("tooth_plane_strain", kind=bool, default=True,
          doc="potential_energy model: E/(1-ν²) in tooth bending, compression and "
              "foundation (wide faces, Cornell 1981); false: E (plane stress)"),
        K("iso_CM", default=0.8, lo=0.1, hi=1.5, doc="ISO 6336-1 C_M correction"),
        K("iso_CR", default=1.0, lo=0.1, hi=1.5, doc="ISO 6336-1 C_R gear-blank factor"),
        K("iso_CB", default=None, lo=0.1, hi=1.5,
          doc="ISO 6336-1 C_B basic-rack factor (default: from the basic rack, "
              "[1 + 0.5 (1.2 − h_fP/m_n)] [1 − 0.02 (20° − α_Pn)], 0.975 for h_fP = 1.25 m_n)"),
        K("tip_relief_pinion_um", unit="um", default=0.0, lo=0.0,
          doc="pinion tip relief amount at the pinion tip (ξ_E), along the tooth normal"),
        K("tip_relief_gear_um", unit="um", default=0.0, lo=0.0,
          doc="gear tip relief amount at the gear tip (ξ_A), along the tooth normal"),
        K("tip_relief_length_pinion_mm", unit="mm", default=0.0, lo=0.0,
          doc="extent of the pinion relief along the line of action, from its tip"),
        K("tip_relief_length_gear_mm", unit="mm", default=0.0, lo=0.0,
          doc="extent of the gear relief along the line of action, from its tip"),
        K("tip_relief_shape", kind=str, default="linear", choices=("linear", "parabolic"),
          doc="profile of the tip relief"),
        K("crowning_um", unit="um", default=0.0, lo=0.0,
          doc="lead crowning C_c at the face ends, separation C_c (2η/b)² (per half for "
              "a double-helical gear)"),
        K("helix_slope_deviation_um", unit="um", default=0.0,
          doc="helix slope deviation f_Hβ over the face width (separation f_Hβ η/b, η from the "
              "(half-)mesh centre; may be negative)"),
        K("pitch_error_pinion_um", unit="um", kind="floatlist", default=(),
          doc="position deviation of each pinion tooth flank along the tooth normal, positive = "
              "material removed (index i = tooth number 0..Z1-1; empty: none)"),
        K("pitch_error_gear_um", unit="um", kind="floatlist", default=(),
          doc="position deviation of each gear tooth flank along the tooth normal, positive = "
              "material removed (index i = tooth number 0..Z2-1; empty: none)"),
        K("random_pitch_error_um", unit="um", default=0.0, lo=0.0,
          doc="standard deviation of random per-tooth position errors (both gears, normal "
              "distribution), added to the arrays"),
        K("random_seed", kind=int, default=0, lo=0, doc="seed of the random pitch errors"),
    ),
    "material": (
        K("youngs_modulus_MPa", unit="MPa", lo=0.0, lo_open=True, doc="Young's modulus E"),
        K("poisson_ratio", lo=0.0, hi=0.49, doc="Poisson's ratio ν"),
        K("density_kg_m3", unit="kg_m3", lo=0.0, lo_open=True, doc="density ρ"),
    ),
    "pinion_shaft": (),  # filled below (same keys for both shafts)
    "gear_shaft": (),
    "bearing": (
        K("name", kind=str, doc="bearing name (B1, B2, ...)"),
        K("shaft", kind=str, choices=("pinion", "gear"), doc="shaft that carries it"),
        K("position_mm", unit="mm", lo=0.0, doc="axial position on the shaft"),
        K("diameter_mm", unit="mm", lo=0.0, lo_open=True,
          doc="bearing (journal) diameter D; must equal the shaft outer diameter there"),
        K("length_mm", unit="mm", lo=0.0, lo_open=True, doc="bearing length L"),
        K("clearance_um", unit="um", lo=0.0, lo_open=True, doc="radial clearance C"),
        K("viscosity_Pa_s", unit="Pa_s", lo=0.0, lo_open=True, doc="lubricant dynamic viscosity μ"),
        K("model", kind=str, default="short", choices=("short", "finite"),
          doc="bearing model: short-bearing Reynolds, or the finite-length Reynolds "
              "equation on a (θ, z) grid (through its force database)"),
        K("finite_n_theta", kind=int, default=96, lo=16, hi=1024,
          doc="finite bearing: grid points around the circumference"),
        K("finite_n_z", kind=int, default=12, lo=4, hi=256,
          doc="finite bearing: grid points along the half length"),
        K("cavitation", kind=str, default="swift_stieber", choices=("swift_stieber", "gumbel", "jfo"),
          doc="finite bearing: cavitation condition"),
        K("film_start", kind=str, default="free", choices=("free", "max_film"),
          doc="finite bearing: film start free, or p = 0 on the line of maximum film"),
        K("tilt", kind=bool, default=False,
          doc="account for journal tilt (forces and moments on a (θ, z) grid)"),
    ),
    "couplings": (
        K("motor_position_mm", unit="mm", default=0.0, lo=0.0,
          doc="position of the motor coupling on the pinion shaft"),
        K("brake_position_mm", unit="mm", default=None, lo=0.0,
          doc="position of the brake coupling on the gear shaft (default: its end)"),
        K("motor_radial_stiffness_N_m", unit="N_m", default=5e7, lo=0.0,
          doc="radial stiffness of the motor coupling (x and y)"),
        K("brake_radial_stiffness_N_m", unit="N_m", default=5e7, lo=0.0,
          doc="radial stiffness of the brake coupling (x and y)"),
        K("thrust_stiffness_N_m", unit="N_m", default=5e8, lo=0.0, lo_open=True,
          doc="axial stiffness of each shaft's thrust bearing"),
        K("motor_inertia_kg_m2", unit="kg_m2", default=0.0, lo=0.0,
          doc="extra polar inertia lumped at the motor node"),
        K("brake_inertia_kg_m2", unit="kg_m2", default=0.0, lo=0.0,
          doc="extra polar inertia lumped at the brake node"),
    ),
    "operating": (
        K("input_torque_Nm", unit="Nm", lo=0.0, lo_open=True, doc="input torque C_m on the pinion"),
        K("speed_rpm", unit="rpm", default=5013.38, lo=0.0, lo_open=True,
          doc="pinion speed for single runs (5013.38 rpm = 525 rad/s)"),
        K("gravity_m_s2", unit="m_s2", kind="vec3", default=(0.0, -9.81, 0.0),
          doc="gravity vector in the global frame (x: O1→O2)"),
        K("imbalance_pinion_mm", unit="mm", default=0.0, lo=0.0, hi=1000.0,
          doc="mass-centre eccentricity e of the pinion (of its body, or of the whole "
              "rotor: imbalance_mass); force m e Ω²"),
        K("imbalance_gear_mm", unit="mm", default=0.0, lo=0.0, hi=1000.0,
          doc="mass-centre eccentricity e of the gear (of its body, or of the whole "
              "rotor: imbalance_mass); force m e Ω²"),
        K("imbalance_mass", kind=str, default="body", choices=("body", "rotor"),
          doc="which mass m the eccentricity e offsets: 'body' the gear body (its shaft "
              "segments across the face and the lumped body), 'rotor' the whole rotating "
              "assembly (body plus shaft); the force acts at the body centre"),
        K("balance_grade_pinion_mm_s", unit="mm_s", default=None, lo=0.0, hi=4000.0,
          doc="ISO 21940-11 balance quality grade G of the pinion (e Ω in mm/s, e.g. 2.5 "
              "for G 2.5): e = G/Ω1 at balance_speed_rpm, instead of imbalance_pinion_mm"),
        K("balance_grade_gear_mm_s", unit="mm_s", default=None, lo=0.0, hi=4000.0,
          doc="ISO 21940-11 balance quality grade G of the gear: e = G/Ω2 at the gear speed "
              "of balance_speed_rpm, instead of imbalance_gear_mm"),
        K("balance_speed_rpm", unit="rpm", default=None, lo=0.0, lo_open=True,
          doc="pinion speed the balance grades refer to (ISO 21940-11: the maximum service "
              "speed); default operating.speed_rpm. e is fixed by it, whatever the speed "
              "of a run"),
        K("imbalance_phase_pinion_deg", unit="deg", default=0.0,
          doc="angle of the pinion imbalance at t = 0, from +x"),
        K("imbalance_phase_gear_deg", unit="deg", default=0.0,
          doc="angle of the gear imbalance at t = 0, from +x"),
    ),
    "solver": (
        K("damping_ratio", default=0.03, lo=0.0, hi=0.5, doc="modal damping ratio ζ"),
        K("steps_per_mesh", kind=int, default=128, lo=8, hi=4096,
          doc="time steps per mesh period (128: R and RMS within 1 % of 256 at the "
              "spur contact-loss resonance, docs/dynamics.md)"),
        K("max_time_step_us", unit="us", default=None, lo=0.0, lo_open=True,
          doc="upper bound on the time step: at low speed the steps per mesh period are "
              "raised so that Δt stays below it (the ringing of the tooth modes after a "
              "spur line's entry must stay resolved; docs/dynamics.md); empty: no bound"),
        K("reduction_cutoff_kHz", unit="kHz", default=None, lo=0.0, lo_open=True,
          doc="Craig-Bampton reduction of the linear structure for the time integration: "
              "keep the fixed-interface modes below this frequency (the mesh and journal "
              "DOFs stay physical; 24 kHz: modes below 10 kHz within 0.5 %, R and RMS "
              "within 0.5 %, docs/dynamics.md); empty: the full model"),
        K("bearing_model", kind=str, default="nonlinear", choices=("linear", "nonlinear"),
          doc="linearised (P6) or nonlinear (P4) bearing forces"),
        K("steady_state", kind=str, default="auto", choices=("auto", "periodic", "transient"),
          doc="how the steady state is reached: 'transient' integrates revolutions until R "
              "and RMS settle; 'periodic' solves the periodic state by shooting over one "
              "forcing period (the mesh period; Z1 or Z2 mesh periods with a pinion or gear "
              "imbalance or pitch errors, the hunting period with both; docs/dynamics.md); "
              "'auto': periodic where that period is the mesh period, else transient"),
        K("engine", kind=str, default="python", choices=("python", "compiled", "numpy"),
          doc="time stepping of a speed run on its own (simulate, tgear run, a sweep without "
              "--batch): 'python' the one-speed steps; 'compiled' the compiled steps "
              "(tgear.dynamics.march), faster per step after their kernel's first launch in a "
              "process (docs/benchmarks.md), the same results to rounding; 'numpy' the "
              "one-speed steps on the NumPy twins of the kernels (the reference). Where the "
              "compiled steps do not apply (docs/dynamics.md) the one-speed steps run, and the "
              "results' engine attribute says why. Batched sweeps use the compiled steps"),
        K("max_transient_revolutions", default=20.0, lo=0.0, doc="transient cap"),
        K("steady_tolerance", default=0.005, lo=0.0, lo_open=True,
          doc="relative change of R and RMS between windows that means steady"),
        K("record_revolutions", default=2.0, lo=0.0, lo_open=True,
          doc="pinion revolutions recorded after the transient"),
    ),
    "sweep": (
        K("speed_min_rpm", unit="rpm", default=1000.0, lo=0.0, lo_open=True,
          doc="first pinion speed of the sweep"),
        K("speed_max_rpm", unit="rpm", default=8000.0, lo=0.0, lo_open=True,
          doc="last pinion speed of the sweep"),
        K("n_speeds", kind=int, default=50, lo=1, doc="number of speeds"),
    ),
}

_SHAFT_KEYS = (
    K("length_mm", unit="mm", lo=0.0, lo_open=True, doc="shaft length (from z = 0)"),
    K("outer_diameter_mm", unit="mm", lo=0.0, lo_open=True, doc="shaft outer diameter"),
    K("inner_diameter_mm", unit="mm", default=0.0, lo=0.0, doc="shaft bore diameter"),
    K("body_center_mm", unit="mm", lo=0.0, doc="axial position of the gear-body centre"),
    K("body_outer_diameter_mm", unit="mm", default=None, lo=0.0, lo_open=True,
      doc="diameter of the equivalent section of the gear-body shaft segments "
          "(default: the root circle)"),
    K("body_mass_kg", unit="kg", default=None, lo=0.0,
      doc="mass of the gear body beyond the shaft section (default: an annulus from "
          "the shaft outer diameter to the pitch circle over the face width)"),
    K("body_elements", kind=int, default=4, lo=1, hi=64,
      doc="shaft elements across the face width of the body"),
    K("element_length_mm", unit="mm", default=20.0, lo=0.0, lo_open=True,
      doc="target element length of the shaft mesh"),
    K("shear_deformation", kind=bool, default=True,
      doc="Timoshenko shear (False: Euler-Bernoulli)"),
)
SCHEMA["pinion_shaft"] = _SHAFT_KEYS
SCHEMA["gear_shaft"] = _SHAFT_KEYS

OPTIONAL_SECTIONS = ("mesh", "couplings", "solver", "sweep")
TOP_KEYS = ("title",)

def _allowed_text(key: Key) -> str:
    if key.choices:
        return "one of " + ", ".join(map(repr, key.choices))
    lo = "" if key.lo is None else (f"> {key.lo:g}" if key.lo_open else f">= {key.lo:g}")
    hi = "" if key.hi is None else (f"< {key.hi:g}" if key.hi_open else f"<= {key.hi:g}")
    rng = " and ".join(t for t in (lo, hi) if t) or "any value"
    unit = f" {key.unit}" if key.unit else ""
    return rng + unit

def schema_markdown() -> str:
    """The config reference (``docs/config.md``), generated from :data:`SCHEMA`."""
    lines = ["# Configuration reference", "",
             "Generated from `tgear.config.SCHEMA` (`python -m tgear.config > docs/config.md`).",
             "Every dimensional key carries its unit in its name; values are converted to SI",
             "on loading. `[[bearing]]` is an array of tables, one per bearing.", ""]
    for sec, keys in SCHEMA.items():
        title = "[[bearing]]" if sec == "bearing" else f"[{sec}]"
        opt = " (optional section)" if sec in OPTIONAL_SECTIONS else ""
        lines += [f"## {title}{opt}", "", "| key | unit | default | allowed | meaning |",
                  "|---|---|---|---|---|"]
        for k in keys:
            d = ("required" if k.default is REQUIRED else
                 "computed" if k.default is None else repr(k.default).replace("|", "/"))
            lines.append(f"| `{k.name}` | {k.unit or '-'} | {d} | {_allowed_text(k)} | {k.doc} |")
        lines.append("")
    return "\n".join(lines)
