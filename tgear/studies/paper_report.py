"""docs/paper.md from the files of a full ``tgear paper`` run: every number on that
page is read from the run's files here, nothing is typed.

``tgear paper --report DIR --md docs/paper.md`` writes it; :func:`paper_markdown`
returns the text. The comparison with the paper's statements is decided by the
rules written next to each statement (:func:`comparisons`), so that a rerun with
other results gives other verdicts. Orchestration only, as :mod:`tgear.studies.paper`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from tgear.studies import paper as P
from tgear.analysis.iso_dynamic_factor import iso_dynamic_factor_for_config
from tgear.io.results import load_results

__all__ = ["paper_markdown", "comparisons", "closest_readings", "best_single_reading", "SIGNALS"]

#: the signals whose modulation indices the readings table compares (results' names)
SIGNALS = {"projection": "B1 along its static load", "modulus": "B1 modulus ‖F‖",
           "x": "B1, x", "y": "B1, y", "mesh_force": "mesh force",
           "transmission_error": "transmission error"}


def _f(v, fmt="{:.3f}"):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _pct(a, b):
    """(a/b − 1) as a signed percentage."""
    return f"{(a / b - 1) * 100:+.0f} %"


def _load(out: Path) -> dict:
    sweep, crit, runs = P._load_saved(out)
    study = json.loads((out / P.STUDY_FILE).read_text())
    data = dict(sweep=sweep, crit=crit, runs=runs, study=study,
                snums=P.sweep_numbers(sweep, crit), fnums=P.fig7_numbers(runs))
    for key, name in (("checks", P.CHECKS_FILE), ("driveline", P.DRIVELINE_FILE),
                      ("readings", P.READINGS_FILE), ("finite", f"{P.FINITE_FILE}.csv")):
        data[key] = P.read_csv_rows(out / name) if (out / name).exists() else []
    return data


# --------------------------------------------------------------------------- sections

def _header(d) -> list[str]:
    st = d["study"]
    plan = st["plan"]
    sp = plan["speeds_rpm"]
    return [
        "# The paper's §3 studies recomputed (Figs. 4–7)",
        "",
        "`tgear paper` recomputes the analogues of the paper's Figs. 4–7 on its gear",
        "sets (Tables 1–3, C_m = 255 N·m) and writes the Datasets, CSV tables, figures and a",
        "`summary.txt`. This page is generated from the files of one full run by",
        "`tgear paper --report DIR --md docs/paper.md` (its figures by",
        "`tgear.studies.paper.render_figures(DIR, \"docs/img\")`): every number below is read from",
        "those files. The comparison is with the statements of the paper's text, not with",
        "its curves.",
        "",
        "```",
        "tgear paper [--out results/paper] [--quick] [--workers N] [--force] [--quiet]",
        "tgear paper --report results/paper --md docs/paper.md",
        "```",
        "",
        f"**This run:** {len(sp)} speeds {sp[0]:.0f}–{sp[-1]:.0f} rpm, base helix angles "
        f"{', '.join(f'{b:g}°' for b in plan['helix_angles_deg'])}, "
        f"{P._steps_text(plan['sweep_steps_per_mesh'])}.",
        "",
        "* `--quick`: 4 speeds, 16 steps per mesh period, 2 transient + 1 recorded",
        "  revolutions, no checks: a smoke test of the pipeline (`tests/test_paper.py`),",
        "  **not results**.",
        "* `--workers N`: the sweep speeds and the Fig. 7 runs go to N spawned processes.",
        "* Every run takes the fastest engine that applies: the compiled steps for a",
        "  transient, the one-speed driver for the shooting steady state (Figs. 4–6).",
        "* Existing files are only replaced with `--force` (checked before computing).",
        "",
    ]


def _method(d) -> list[str]:
    sweep = d["sweep"]
    tr = sweep["transient_revolutions"].values
    shoot = sweep["shooting_periods"].values if "shooting_periods" in sweep else np.zeros(1)
    cfg = P.load_config(P.BASE_CONFIG)
    fig7 = d["fnums"]
    return [
        "## What was computed, and how",
        "",
        "**Gear sets.** `paper_spur` (Tables 1–3 and the choices marked in the config) with",
        "`gear.base_helix_angle_deg` = 0°, 5°, 10° (the paper quotes the *base* helix angle",
        f"β_b), C_m = {cfg.operating.input_torque:g} N·m, ζ = {cfg.solver.damping_ratio:g} modal "
        f"damping, the tooth stiffness law `{cfg.mesh.stiffness_model}` (the paper's Weber "
        "structural deflection with Weber's line contact, slice by slice).",
        "",
        "**Speeds.** The paper gives no speed range for Figs. 4–6; the config's `[sweep]`",
        f"({cfg.sweep.speed_min:.0f}–{cfg.sweep.speed_max:.0f} rpm, {cfg.sweep.n_speeds} speeds) "
        "contains Fig. 7's 525 rad/s and the predicted tooth critical speeds.",
        "",
        "**Steady state.** Figs. 4–6 have no imbalance, so their response is mesh-periodic and",
        "is solved by shooting over one mesh period (`solver.steady_state = \"auto\"`,",
        f"docs/dynamics.md): {_f(float(np.nanmin(shoot)), '{:.0f}')}–"
        f"{_f(float(np.nanmax(shoot)), '{:.0f}')} mesh periods per speed "
        f"({_f(float(np.nanmin(tr)), '{:.2g}')}–{_f(float(np.nanmax(tr)), '{:.2g}')} pinion "
        f"revolutions), then {cfg.solver.record_revolutions:g} pinion revolutions "
        "recorded. R is the largest F_mesh/F_mesh,0 over the record, the RMS reactions are over",
        "its last 5 mesh periods, the spectra over its whole revolutions. Fig. 7 (with the",
        "imbalance, whose period is a gear revolution) integrates the transient until R and the",
        "RMS settle to 0.5 % from one forcing period to the next: "
        + ", ".join(f"{_f(e['transient_revolutions'], '{:.0f}')}" for e in fig7.values())
        + " revolutions for its three cases.",
        "",
        "**Bearings and imbalance per figure.** Figs. 4–6: nonlinear bearings (P4), no",
        "imbalance (the text introduces the imbalance with Fig. 7 only). Fig. 7: 0.2 mm on the",
        f"pinion and the gear (`operating.imbalance_mass = \"{cfg.operating.imbalance_mass}\"`), in "
        "phase at t = 0, at Ω1 = 525 rad/s: (a) spur, linear bearings (P6); (b) spur, nonlinear",
        "bearings (P4); (c) β_b = 10°, nonlinear bearings.",
        "",
    ]


def _critical(d) -> list[str]:
    rows = ["| β_b | predicted tooth critical speeds, rpm (mode frequency, mesh harmonic n) |",
            "|---|---|"]
    for beta in d["study"]["plan"]["helix_angles_deg"]:
        cs = [c for c in d["crit"] if c["helix_angle_deg"] == beta]
        rows.append(f"| {beta:g}° | " + (", ".join(
            f"{c['speed_rpm']:.0f} ({c['frequency_hz']:.0f} Hz, n = {c['harmonic']})" for c in cs)
            or "none in range") + " |")
    return ["**Critical speeds.** `tgear.analysis.modal.modal` linearised at the middle of the sweep, "
            f"tooth modes with a mesh strain-energy share ≥ {P.SHARE_THRESHOLD}, mesh harmonics "
            f"n = {', '.join(map(str, P.CRITICAL_HARMONICS))}: Ω1 = 60 f_k / (n Z1).", ""] + rows + [""]


def _driveline(d) -> list[str]:
    rows = d["driveline"]
    if not rows:
        return []
    pairs = sorted({(r["motor_inertia_kg_m2"], r["brake_inertia_kg_m2"]) for r in rows})
    out = ["### The drive line's ends", "",
           "The paper gives no motor or brake/propeller inertia; the configs have none. The",
           "tooth critical speeds of the spur set with representative ones",
           f"(`driveline_critical_speeds.csv`):", "",
           "| motor / brake inertia (kg·m²) | tooth critical speeds, rpm (mode frequency, n) |",
           "|---|---|"]
    for m, b in pairs:
        sel = [r for r in rows if (r["motor_inertia_kg_m2"], r["brake_inertia_kg_m2"]) == (m, b)]
        out.append(f"| {m:g} / {b:g} | " + (", ".join(
            f"{r['speed_rpm']:.0f} ({r['frequency_hz']:.0f} Hz, n = {r['harmonic']:.0f})"
            for r in sel) or "none in range") + " |")
    base = [r for r in rows if (r["motor_inertia_kg_m2"], r["brake_inertia_kg_m2"]) == pairs[0]]
    last = [r for r in rows if (r["motor_inertia_kg_m2"], r["brake_inertia_kg_m2"]) == pairs[-1]]
    if base and last:
        top0 = max(base, key=lambda r: r["mesh_energy_share"])
        top1 = max(last, key=lambda r: r["mesh_energy_share"])
        out += ["", f"The most mesh-loaded tooth mode moves from {top0['frequency_hz']:.0f} Hz "
                f"({top0['speed_rpm']:.0f} rpm at n = {top0['harmonic']:.0f}) to "
                f"{top1['frequency_hz']:.0f} Hz ({top1['speed_rpm']:.0f} rpm, "
                f"{_pct(top1['speed_rpm'], top0['speed_rpm'])}): the peaks of Figs. 4–6 depend on "
                "the drive line's ends as much as on the gear stage, so a comparison with the",
                "paper's curves would need its inertias."]
    return out + [""]


def _fig45(d) -> list[str]:
    s = d["snums"]
    rows = ["| β_b | R max (speed) | mean R over the speeds | highest local peaks of R (rpm) |",
            "|---|---|---|---|"]
    spur = s["angles"].get(0.0)
    for beta, e in s["angles"].items():
        rel = "" if beta == 0.0 or spur is None else f" ({_pct(e['R_mean'], spur['R_mean'])})"
        pk = ", ".join(f"{p['R']:.2f} at {p['speed_rpm']:.0f}" for p in e["R_peaks"])
        rows.append(f"| {beta:g}° | {e['R_max']:.2f} ({e['R_max_speed_rpm']:.0f} rpm) | "
                    f"{e['R_mean']:.3f}{rel} | {pk} |")
    kv = _kv_rows(d)
    return (["## The figures", "", "### Fig. 4 — R vs pinion speed, spur", "",
             "![Fig. 4 analogue](img/paper_fig4_R_spur.png)", "",
             "The dashed line is ISO 6336-1's method-B dynamic factor K_v of the same pair",
             "(`tgear.analysis.iso_dynamic_factor`: one torsional mass-spring, error-free gears).", ""]
            + kv + ["### Fig. 5 — R vs speed for β_b = 0°, 5°, 10°", "",
                    "![Fig. 5 analogue](img/paper_fig5_R_helix.png)", "",
                    "The triangles on the top edge are each angle's predicted critical speeds.", ""]
            + rows + [""])


def _kv_rows(d) -> list[str]:
    """R of the spur sweep beside ISO's K_v at the lowest speed, the mid speed and the
    speed of the largest R."""
    if 0.0 not in d["sweep"]["helix_angle_deg"].values:
        return []
    spur = d["sweep"].sel(helix_angle_deg=0.0)
    speeds = spur["speed_rpm"].values
    R = spur["dynamic_coefficient"].values
    if not np.isfinite(R).any():
        return []
    cfg = P._config(0.0)
    pick = sorted({0, len(speeds) // 2, int(np.nanargmax(R))})
    out = ["| speed (rpm) | R (spur, tgear) | ISO 6336-1 K_v (N, range) |", "|---|---|---|"]
    for i in pick:
        k = iso_dynamic_factor_for_config(cfg, float(speeds[i]))
        out.append(f"| {speeds[i]:.0f} | {R[i]:.3f} | {k.dynamic_factor:.3f} "
                   f"(N = {k.resonance_ratio:.3f}, {k.speed_range}) |")
    return out + [""]


def _fig6(d) -> list[str]:
    s = d["snums"]
    spur = s["angles"].get(0.0)
    rows = ["| β_b | B1 total / fluctuating, mean (N) | B2 total / fluctuating, mean (N) | "
            "B1 vs B2 mean relative difference, total / fluctuating |", "|---|---|---|---|"]
    for beta, e in s["angles"].items():
        cells = []
        for b in ("B1", "B2"):
            x = e[b]
            rel = "" if beta == 0.0 or spur is None else (
                f" ({_pct(x['rms_mean_N'], spur[b]['rms_mean_N'])} / "
                                           f"{_pct(x['rms_dynamic_mean_N'], spur[b]['rms_dynamic_mean_N'])})")
            cells.append(f"{x['rms_mean_N']:.0f} / {x['rms_dynamic_mean_N']:.0f}{rel}")
        rows.append(f"| {beta:g}° | {cells[0]} | {cells[1]} | {e['B1_vs_B2_total']:.2f} / "
                    f"{e['B1_vs_B2_dynamic']:.2f} |")
    return ["### Fig. 6 — RMS reactions of bearings 1 and 2", "",
            "Total reaction (what the paper's Fig. 6 shows, as far as its text says), and its",
            "fluctuating part (mean removed), which shows the vibration level:", "",
            "![Fig. 6 analogue, total](img/paper_fig6_rms.png)", "",
            "![Fig. 6 analogue, fluctuating part](img/paper_fig6_rms_dynamic.png)", ""] + rows + [""]


def _fig7(d) -> list[str]:
    rows = ["| case | m_1 | m_2 | A(f_m), A(2f_m), A(3f_m), A(4f_m) (N) | A(f_r), A(2f_r), "
            "A(3f_r) (N) | R | B1 RMS total / fluct. (N) |", "|---|---|---|---|---|---|---|",
            "| paper, linear | ≈ 0.07 | ≈ 0.15 | | | | |",
            "| paper, nonlinear | ≈ 0.2 | ≈ 0.15 | | | | |"]
    for name, e in d["fnums"].items():
        rows.append(f"| {P._FIG7_TITLES.get(name, name)} | {e['m'][0]:.4f} | {e['m'][1]:.4f} | "
                    + ", ".join(f"{v:.0f}" for v in e["harmonics_N"][:4]) + " | "
                    + ", ".join(f"{v:.3g}" for v in e["rotation_lines_N"]) + f" | {e['R']:.3f} | "
                    f"{e['rms_N']:.0f} / {e['rms_dynamic_N']:.0f} |")
    return (["### Fig. 7 — bearing 1 at 525 rad/s with imbalance", "",
             "![Fig. 7 analogue](img/paper_fig7_B1.png)", "",
             "The spectra are on a log scale so that the sidebands and the rotation orders show.",
             "m_i = (A(i f_m − f_r) + A(i f_m + f_r)) / A(i f_m), here of the B1 reaction along its",
             "static load direction.", ""] + rows + [""] + _details(d) + _readings(d))


def _details(d) -> list[str]:
    out = ["The details of each case, with the zooms on f_r, f_m and 2 f_m:", ""]
    for name in d["fnums"]:
        out += [f"![Fig. 7 {name[0]} detail](img/paper_fig7{name[0]}_detail.png)", ""]
    return out


def closest_readings(rows: list[dict]) -> list[dict]:
    """For each of the paper's four Fig. 7 indices, the (reading, signal) whose value is
    closest to it in ratio: dicts with the paper's value, ours and the factor."""
    out = []
    for bm, (p1, p2) in P.PAPER_FIG7_INDICES.items():
        for i, target in ((1, p1), (2, p2)):
            best = None
            for r in rows:
                if r["bearing_model"] != bm:
                    continue
                for sig in SIGNALS:
                    v = r[f"{sig}_m{i}"]
                    f = _factor(v, target)
                    if not math.isfinite(f):
                        continue
                    if best is None or f < best["factor"]:
                        best = dict(bearing_model=bm, index=f"m{i}", paper=target, value=v,
                                    factor=f, reading=r["reading"], signal=sig)
            if best:
                out.append(best)
    return out


def best_single_reading(rows: list[dict]) -> dict | None:
    """The (reading, signal) whose four indices (m_1, m_2, linear and nonlinear) are
    all closest to the paper's: the smallest worst ratio over the four."""
    best = None
    for reading in dict.fromkeys(r["reading"] for r in rows):
        for sig in SIGNALS:
            f = []
            for bm, target in P.PAPER_FIG7_INDICES.items():
                r = next((x for x in rows if x["reading"] == reading and x["bearing_model"] == bm),
                         None)
                if r is None:
                    break
                for i, p in zip((1, 2), target):
                    f.append(_factor(r[f"{sig}_m{i}"], p))
            if len(f) == 4 and (best is None or max(f) < best["factor"]):
                best = dict(reading=reading, signal=sig, factor=max(f), factors=f)
    return best


def _factor(value, target) -> float:
    """max(v/p, p/v): how far ``value`` is from ``target`` as a ratio (inf where the
    value is not a positive number)."""
    if not (isinstance(value, float) and math.isfinite(value) and value > 0):
        return math.inf
    return max(value / target, target / value)


def _plain_factors(d) -> tuple[float, float]:
    """The smallest and largest ratio (:func:`_factor`) between the paper's Fig. 7
    indices and the plain reading's (m_1, m_2 of cases a and b)."""
    f = [_factor(float(v), p)
         for name, bm in (("a_spur_linear", "linear"), ("b_spur_nonlinear", "nonlinear"))
         if name in d["fnums"] for p, v in zip(P.PAPER_FIG7_INDICES[bm], d["fnums"][name]["m"][:2])]
    f = [x for x in f if math.isfinite(x)]
    return (min(f), max(f)) if f else (float("nan"), float("nan"))


def _readings(d) -> list[str]:
    rows = d["readings"]
    if not rows:
        return []
    head = " | ".join(f"{SIGNALS[s]} m_1 / m_2" for s in SIGNALS)
    lo, hi = _plain_factors(d)
    out = ["#### Which reading gives the paper's indices", "",
           f"The plain reading above gives indices within ×{_f(lo, '{:.2g}')}–×{_f(hi, '{:.2g}')} "
           "of the paper's. Three ordinary",
           "readings of its Fig. 7 were run for the spur set (`fig7_readings.csv`): the 0.2 mm",
           "imbalance on the gear bodies' mass or on the whole rotors' (shaft plus body,",
           "`operating.imbalance_mass`), and a 2 µm geometric eccentricity (run-out) of the",
           "pinion (`gear.runout_pinion_um`), each index on six signals:", "",
           f"| reading | bearings | {head} |", "|---|---|" + "---|" * len(SIGNALS)]
    for r in rows:
        cells = " | ".join(f"{r[f'{s}_m1']:.3g} / {r[f'{s}_m2']:.3g}" for s in SIGNALS)
        out.append(f"| {r['reading']} | {r['bearing_model']} | {cells} |")
    out += ["", "Closest to each of the paper's indices separately (ratio to the paper's value):", ""]
    for c in closest_readings(rows):
        out.append(f"* {c['bearing_model']} {c['index']} ≈ {c['paper']:g}: {c['value']:.3g} "
                   f"({SIGNALS[c['signal']]}, {c['reading']}; within ×{c['factor']:.2f})")
    one = best_single_reading(rows)
    if one:
        out += ["", f"One reading and one signal for all four indices: at best "
                f"\"{one['reading']}\" on the {SIGNALS[one['signal']]}, within ×{one['factor']:.1f} "
                "(linear m_1, m_2, nonlinear m_1, m_2: "
                + ", ".join(f"×{x:.1f}" for x in one["factors"]) + ")."]
    return out + [""]


# --------------------------------------------------------------------------- comparison

def comparisons(d) -> list[tuple[str, str, str]]:
    """(the paper's statement, tgear's numbers, verdict) with each verdict's rule."""
    s, f = d["snums"]["angles"], d["fnums"]
    betas = sorted(s)
    out = []
    if 0.0 not in s or len(betas) < 2:
        return out + _fig7_comparisons(d)
    means = [s[b]["R_mean"] for b in betas]
    maxes = [s[b]["R_max"] for b in betas]
    falling = all(a > b for a, b in zip(means, means[1:]))
    verdict = "yes" if falling and maxes[-1] < maxes[0] else ("partly" if falling else "no")
    out.append(("Fig. 5: increasing β_b globally reduces R",
                "mean R " + " → ".join(f"{m:.3f}" for m in means) + ", max R "
                + " → ".join(f"{m:.2f}" for m in maxes) + f" for β_b = "
                + ", ".join(f"{b:g}°" for b in betas), verdict))
    shifts = _critical_shifts(d)
    verdict = "yes" if shifts and max(abs(x) for x in shifts) < 5 else ("partly" if shifts else "–")
    out.append(("… and slightly modifies the critical speeds",
                "predicted critical speeds move by " + (", ".join(f"{x:+.1f} %" for x in shifts)
                                                       or "–") + f" at {betas[-1]:g}°", verdict))
    red = [1 - s[betas[-1]][b]["rms_dynamic_mean_N"] / s[0.0][b]["rms_dynamic_mean_N"]
           for b in ("B1", "B2")]
    verdict = "yes" if min(red) > 0.1 else ("partly" if max(red) > 0 else "no")
    out.append(("Fig. 6: a significant helix angle reduces the vibration level of the bearings",
                f"fluctuating RMS means at {betas[-1]:g}°: B1 {-red[0] * 100:+.0f} %, "
                f"B2 {-red[1] * 100:+.0f} %", verdict))
    diff0 = s[0.0]["B1_vs_B2_dynamic"]
    verdict = "yes" if diff0 < 0.1 else ("partly" if diff0 < 0.3 else "no")
    out.append(("for spur gears bearings 1 and 2 have very similar responses",
                f"the fluctuating RMS of B1 and B2 differ by {diff0 * 100:.0f} % on average "
                f"(total {s[0.0]['B1_vs_B2_total'] * 100:.0f} %: their static loads differ)",
                verdict))
    grow = [s[b]["B1_vs_B2_dynamic"] for b in betas]
    verdict = "yes" if all(a < b for a, b in zip(grow, grow[1:])) else (
        "partly" if grow[-1] > grow[0] else "no")
    out.append(("as β_b increases each bearing has its own behaviour",
                "B1/B2 fluctuating RMS difference " + " → ".join(f"{g:.2f}" for g in grow), verdict))
    return out + _fig7_comparisons(d)


def _ratio(a, b) -> float:
    return a / b if b else math.nan


def _fig7_comparisons(d) -> list[tuple[str, str, str]]:
    """The Fig. 7 rows of :func:`comparisons`."""
    f = d["fnums"]
    out = []
    spur_nl = f.get("b_spur_nonlinear")
    spur_lin = f.get("a_spur_linear")
    helix = f.get("c_helix10_nonlinear")
    if spur_nl and spur_lin:
        h = spur_nl["harmonics_N"]
        top2 = sorted(range(len(h)), key=lambda i: -h[i])[:2] == [0, 1]
        out.append(("Fig. 7: the bearings are excited at the mesh harmonics, the first two prevailing",
                    "A(i f_m), i = 1…5 (spur, nonlinear): " + ", ".join(f"{v:.0f}" for v in h) + " N",
                    "yes" if top2 else "partly"))
        more = all(a > b for a, b in zip(spur_nl["m"][:2], spur_lin["m"][:2]))
        out.append(("an amplitude modulation, smaller with the linear model",
                    f"m_1, m_2: {spur_lin['m'][0]:.4f}, {spur_lin['m'][1]:.4f} linear against "
                    f"{spur_nl['m'][0]:.4f}, {spur_nl['m'][1]:.4f} nonlinear", "yes" if more else "no"))
        best = closest_readings(d["readings"]) if d["readings"] else []
        worst = max((c["factor"] for c in best), default=float("nan"))
        plain = _plain_factors(d)[1]
        verdict = ("–" if not math.isfinite(plain) else "yes" if plain < 1.5
                   else "partly: by the readings below" if worst < 2.5 else "no")
        out.append(("m_1 ≈ 0.07, m_2 ≈ 0.15 linear; m_1 ≈ 0.2, m_2 ≈ 0.15 nonlinear",
                    f"the plain reading is within ×{_f(plain, '{:.2g}')} of the paper's; the closest "
                    f"of the readings (table above) within ×{_f(worst, '{:.2g}')} (rule: ×1.5 yes, "
                    "×2.5 partly)", verdict))
        rel = [abs(_ratio(a, b) - 1) for a, b in zip(spur_lin["harmonics_N"][:4],
                                                     spur_nl["harmonics_N"][:4])]
        top = np.nanmax(rel) if np.isfinite(rel).any() else math.nan
        verdict = ("–" if not math.isfinite(top) else "yes" if top > 0.2
                   else "partly" if top > 0.05 else "no")
        out.append(("the levels of each harmonic differ significantly between the two theories",
                    "A(i f_m) linear vs nonlinear differ by " + ", ".join(f"{x * 100:.0f} %" for x in rel),
                    verdict))
        r_nl, r_lin = spur_nl["rotation_lines_N"], spur_lin["rotation_lines_N"]
        visible = r_nl[1] > r_lin[1] and r_nl[1] > 1e-2 * r_nl[0]
        out.append(("the imbalance shows at Ω1/2π; the nonlinear model makes (1+k) Ω1/2π visible",
                    f"A(f_r, 2f_r, 3f_r) = {', '.join(f'{v:.3g}' for v in r_nl)} N nonlinear, "
                    f"{', '.join(f'{v:.3g}' for v in r_lin)} N linear",
                    "yes" if visible else ("partly: raised, not visible" if r_nl[1] > r_lin[1] else "no")))
    if helix and spur_nl:
        low = abs(_ratio(helix["rotation_lines_N"][0], spur_nl["rotation_lines_N"][0]) - 1)
        calm = _ratio(helix["rms_dynamic_N"], spur_nl["rms_dynamic_N"])
        out.append(("helical (7c): comparable low-frequency behaviour, very small dynamic perturbations",
                    f"A(f_r) {helix['rotation_lines_N'][0]:.0f} vs {spur_nl['rotation_lines_N'][0]:.0f} N "
                    f"(spur); fluctuating RMS {helix['rms_dynamic_N']:.0f} vs {spur_nl['rms_dynamic_N']:.0f} N",
                    "yes" if low < 0.2 and calm < 0.6 else "partly"))
    return out


def _critical_shifts(d) -> list[float]:
    """Per predicted critical speed of the smallest helix angle, the shift (%) of the
    critical speed of the same mesh harmonic whose mode frequency is nearest, at the
    largest angle (mode numbers change with the angle; frequencies move little)."""
    crit = d["crit"]
    betas = sorted({c["helix_angle_deg"] for c in crit})
    if len(betas) < 2:
        return []
    out = []
    for x in (c for c in crit if c["helix_angle_deg"] == betas[0]):
        same = [c for c in crit if c["helix_angle_deg"] == betas[-1] and c["harmonic"] == x["harmonic"]]
        if same:
            y = min(same, key=lambda c: abs(c["frequency_hz"] - x["frequency_hz"]))
            out.append((y["speed_rpm"] / x["speed_rpm"] - 1) * 100)
    return out


def _comparison(d) -> list[str]:
    out = ["## Comparison with the paper's statements", "",
           "Each verdict follows a rule written in `tgear.studies.paper_report.comparisons` (e.g. the R",
           "means fall with β_b; a relative difference below 10 % is \"very similar\").", "",
           "| the paper says | tgear's result | holds? |", "|---|---|---|"]
    out += [f"| {a} | {b} | {c} |" for a, b, c in comparisons(d)]
    return out + [""]


def _checks(d) -> list[str]:
    rows = d["checks"]
    if not rows:
        return []
    out = ["## Accuracy checks (`checks.csv`, spur, nonlinear bearings)", "",
           "| check | speed (rpm) | steps/mesh | imbalance | R | B1 / B2 fluct. RMS (N) |",
           "|---|---|---|---|---|---|"]
    for c in rows:
        out.append(f"| {c['check']} | {c['speed_rpm']:.0f} | {c['steps_per_mesh']:.0f} | "
                   f"{'on' if c['imbalance'] else 'off'} | {c['R']:.3f} | "
                   f"{c['B1_rms_dynamic_N']:.0f} / {c['B2_rms_dynamic_N']:.0f} |")
    return out + [""]


def _finite(d) -> list[str]:
    rows = d["finite"]
    if not rows:
        return []
    ratios = [r["R_ratio"] for r in rows]
    return ["## Finite-length bearings (the \"finite\" variant)", "",
            "The spur sweep at " + ", ".join(f"{r['speed_rpm']:.0f}" for r in rows)
            + " rpm with all four bearings `model = \"finite\"` (`finite_variant.csv`;",
            f"docs/finite_bearing.md): R changes by {min(ratios) - 1:+.1%} … {max(ratios) - 1:+.1%}.",
            ""]


def _limits() -> list[str]:
    return ["## Known model differences from the paper", "",
            "* **Short-bearing approximation at L/D ≈ 0.71–0.72**, beyond its usual range",
            "  (docs/bearing.md): the finite-length variant above measures what it changes.",
            "* **Contact on the theoretical path only**, as the paper computes: an unmodified",
            "  spur pair's stiffness jumps when a pair enters, so R stays above 1 at low speed",
            "  (docs/dynamics.md).",
            "* **Gear-body sections are the config's choice** (the paper gives none): they set the tooth",
            "  modes and so the critical speeds (`configs/paper_spur.toml`).",
            "* **The drive line's ends**: no motor or brake inertia (the paper gives none); the",
            "  table above shows how much the critical speeds depend on them.",
            "* Other config choices: the thrust stiffness read as 5·10⁸ N/m (the paper's",
            "  5·10³ N/m taken as a misprint), gravity along −y with x from the pinion to the",
            "  gear centre, the couplings at the free shaft ends, both imbalances in phase at",
            "  t = 0.", ""]


def paper_markdown(out_dir) -> str:
    """docs/paper.md from the files of a full run in ``out_dir``."""
    d = _load(Path(out_dir))
    parts = (_header(d) + _method(d) + _critical(d) + _driveline(d) + _fig45(d) + _fig6(d)
             + _fig7(d) + _comparison(d) + _checks(d) + _finite(d) + _limits())
    return "\n".join(parts).rstrip() + "\n"
