"""The top-speed experiment's markdown: ``topspeed.md`` from a ``topspeed.json``
(:func:`format_topspeed`, with its presets' and band's sections)."""

from __future__ import annotations

from typing import Any

from zmpgait.experiments.topspeed_criterion import PUBLISHED


def _num(v: float | None, fmt: str = ".0f") -> str:
    return "–" if v is None else format(v, fmt)


def _unit(units: dict[str, str] | None, key: str) -> str:
    u = (units or {}).get(key, "")
    return f" [{u}]" if u and u != "1" else ""


def format_presets(p: dict[str, Any], words: bool = True) -> list[str]:
    """Markdown lines of the ``presets`` section: a row per preset (``words``:
    with the criterion in words)."""
    units = p.get("units")
    lines = [
        "### Presets under the criterion", "",
        f"Criterion {p['criterion']}" + (f": {p['words']}." if words else ".")
        + ("" if not p.get("limits") else
           f" Limits: σ ≤ {p['limits']['accel_change']:.3g}, "
           f"μ ≤ {p['limits']['frame_loss']:.3g}."), "",
        f"| preset | speed [mm/s] | falls | δ mean [°] | in lane | σ{_unit(units, 'accel_change')}"
        f" | μ{_unit(units, 'frame_loss')} | stable |", "|---|---|---|---|---|---|---|---|"]
    for r in p["rows"]:
        verdict = "pass" if r["stable"] else f"fail: {r['reason']}"
        lines.append(
            f"| {r['preset']} | {_num(r['speed_mm_s_mean'])} ± {_num(r['speed_mm_s_std'])} | "
            f"{r['falls']}/{r['trials']} | {_num(r['direction_deviation_deg_mean'], '.1f')} | "
            f"{100 * r['in_lane_fraction']:.0f} % | {_num(r['accel_change_mean'], '.3g')} | "
            f"{_num(r['frame_loss_mean'], '.3g')} | {verdict} |")
    f = p.get("fastest_stable")
    lines += ["", "Fastest preset passing: "
              + ("none" if f is None else f"{f['preset']}, {f['speed_mm_s']:.0f} mm/s") + "."]
    return lines


def format_topspeed(r: dict[str, Any]) -> str:
    """Markdown table of the top speed beside the published ones."""
    lines = ["## Top speed"]
    crit = r.get("criterion")
    if crit is not None:
        lines += ["", f"Stable means, by criterion {crit['name']}: {crit['words']}."]
    show_limits = crit is None or crit["name"] != "paper"
    if show_limits and "reference" in r and "limits" in r:
        ref, lim = r["reference"], r["limits"]
        lines += ["", f"Limits from the kinematic gait at {ref['measured_speed_mm_s']:.0f} mm/s "
                  f"({ref['trials']} trials): σ ≤ {lim['accel_change']:.3g}, "
                  f"μ ≤ {lim['frame_loss']:.3g}, no fall."]
    elif show_limits and r.get("limits"):
        lim = r["limits"]
        lines += ["", f"Limits from {lim.get('from', 'the FastForward walk')}: "
                  f"σ ≤ {lim['accel_change']:.3g}, μ ≤ {lim['frame_loss']:.3g}."]
    b = r.get("best")
    if b is not None:
        units = b.get("units")
        lines += [
            "",
            f"| gait | speed [mm/s] | falls | δ mean [°] | in lane | "
            f"σ{_unit(units, 'accel_change')} | μ{_unit(units, 'frame_loss')} |",
            "|---|---|---|---|---|---|---|",
            f"| evolved for speed (this simulation, {b['trials']} check trials) | "
            f"{_num(b['speed_mm_s_mean'])} ± {_num(b['speed_mm_s_std'])} | {b['falls']} | "
            f"{_num(b.get('direction_deviation_deg_mean'), '.1f')} | "
            + ("–" if b.get("in_lane_fraction") is None
               else f"{100 * b['in_lane_fraction']:.0f} %")
            + f" | {_num(b['accel_change_mean'], '.3g')} | {_num(b['frame_loss_mean'], '.3g')} |",
        ]
        lines += [f"| {name} | {v:.0f} | | | | | |"
                  for name, v in r.get("published_mm_s", PUBLISHED).items()]
        ok = b.get("stable", b.get("stable_in_check"))
        lines += ["", "Stable in the check: " + ("yes." if ok else
                                                f"no ({b.get('reason') or 'unstable'}).")]
    if "presets" in r:
        same = crit is not None and crit.get("words") == r["presets"].get("words")
        lines += ["", *format_presets(r["presets"], words=not same)]
    if "band" in r:
        lines += ["", *format_band(r["band"], _num)]
    return "\n".join(lines) + "\n"


CENSORED = {"step_bound": "stable at the step bound: the top is higher",
            "no_stable_step": "no step tried was stable: the top is lower"}


def format_band(band: dict[str, Any], num: Any) -> list[str]:
    """Markdown lines of the ``band`` section: a row per robot, the band line."""
    s = band["search"]
    crit = band.get("criterion", "sigma-mu-310")
    limits = ("" if band.get("limits") is None else
              ", with the experiment's σ and μ limits (measured on the fit robot)"
              if band["limits"] == "fit" else
              ", with σ and μ limits re-measured on each robot")
    lines = [
        "### Top speed over the calibrated servo constants' joint posterior", "",
        f"The best gait's step length searched (from {s['start_step_mm']:.1f} mm, "
        f"factor {s['step_factor']:g}, to {100 * s['resolution']:g} %, at most "
        f"{s['max_evals']} evaluations of {s['trials']} trials, the check's seeds) on "
        f"the fit and on joint draws of the calibration's posterior (the servo constants "
        f"together, as the data allow them); stable by criterion {crit}"
        f"{limits}. Calibration: {band['calibration']}.", "",
        "| robot | constants | top stable speed [mm/s] | step [mm] | δ mean [°] "
        "| in lane | σ | μ | limits σ / μ | search |", "|---" * 10 + "|"]
    for v in band["variants"]:
        value = ("the fit" if not v["constants"] else ", ".join(
            f"{k} {x:.3g}" for k, x in v["constants"].items()))
        hi = v["bracket_mm"][1]
        lim = v.get("limits") or {}
        note = CENSORED.get(v["censored"] or "", "")
        if not note:
            note = (f"unstable at {hi:.1f} mm" if hi is not None else "")
            if not v["resolved"]:
                note += " (not resolved)"
        lim_cell = ("–" if not lim else
                    f"{lim['accel_change']:.3g} / {lim['frame_loss']:.3g}"
                    + (" (the fit's: the limits' gait cannot walk here)"
                       if "error" in lim else ""))
        lane = v.get("in_lane_fraction")
        lines.append(
            f"| {v['robot']} | {value} | {num(v['top_speed_mm_s_mean'])} ± "
            f"{num(v['top_speed_mm_s_std'])} | {num(v['step_length_mm'], '.1f')} | "
            f"{num(v.get('direction_deviation_deg_mean'), '.1f')} | "
            f"{'–' if lane is None else f'{100 * lane:.0f} %'} | "
            f"{num(v['accel_change_mean'], '.3g')} | {num(v['frame_loss_mean'], '.3g')} | "
            f"{lim_cell} | {v['evaluations']} evaluations, {note.strip('; ')} |")
    from zmpgait.experiments.topspeed_band import censored_text, range_text

    cens = f"; {censored_text(band)}" if band["censored"] else ""
    lines += ["", f"Top stable speed over the robots: {range_text(band)} (at the fit "
              f"{num(band['fit_mm_s'])} mm/s; paper {band['paper_mm_s']:.0f} mm/s){cens}."]
    return lines
