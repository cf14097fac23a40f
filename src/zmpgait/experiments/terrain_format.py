"""The terrain experiment's markdown: ``terrain.md`` from a ``terrain.json``
(:func:`format_tables`: Table 1 beside the paper's, the swing clearances, the
sparse-to-dense table), and the table's definitions that the runs record with
their rows (the paper's Table 1, each stick kind's role, the moved-stick bound)."""

from __future__ import annotations

from typing import Any

from zmpgait.sim.terrain import RULES

PAPER_TABLE1 = {  # docs/method.md section 4.3, Table 1: (speed, full, partial, trials)
    "zmp": [(200, 16, 9, 30), (300, 16, 6, 30), (400, 20, 9, 30)],
    "kinematic": [(200, 8, 9, 30), (300, 12, 16, 30), (400, 9, 15, 30)],
}
MOVED_MM = 1.0  # [mm] a loose stick that shifted more than this was moved
ROLE = {"loose": "main", "fixed": "sensitivity"}
"""What each stick kind's rows are in Table 1."""
LABEL = {"loose": "loose", "fixed": "fixed sticks (sensitivity)"}
"""How terrain.md names each stick kind's rows."""


def _cell(r: dict[str, Any]) -> str:
    lo, hi = r["wilson95"]
    return f"{r['full']}/{r['partial']}, {100 * r['rate']:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _rule_cells(r: dict[str, Any]) -> str:
    """A row's rule columns: each rule's full/partial and rate, the flat controls'
    lane exits, the loose sticks moved."""
    c = r["controls"]
    ctrl = f"{c['left_lane']}/{c['trials']}" + (f" ({c['fell']} fell)" if c["fell"] else "")
    moved = f"{r['sticks_moved_mean']:.1f}" if "sticks_moved_mean" in r else "–"
    return " | ".join([*(_cell(r["rules"][rule]) for rule in RULES), ctrl, moved])


def _sticks_label(r: dict[str, Any]) -> str:
    if r.get("role") == "matched clearance":
        lifts = r["front_lift_mm"]
        a, b = (lifts[n] for n in ("zmp", "kinematic")) if {"zmp", "kinematic"} <= set(
            lifts) else list(lifts.values())
        return f"loose, at matched forearm clearance, front lift {a:.0f} vs {b:.0f} mm"
    return LABEL.get(r.get("sticks", "fixed"), r.get("sticks", "fixed"))


def _table_rows(result: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(gait, row) of Table 1 in the order of terrain.md: the main rows (loose
    sticks), the sensitivity rows (fixed), the rows at matched clearance."""
    order = {"main": 0, "sensitivity": 1, "matched clearance": 2}
    rows = [(name, r) for name, g in result["gaits"].items()
            for r in [*g["table1"], *g.get("matched_clearance", [])]]

    def key(item: tuple[str, dict[str, Any]]) -> int:
        r = item[1]
        return order.get(r.get("role", ROLE.get(r.get("sticks", "fixed"), "")), 3)

    return sorted(rows, key=key)  # stable: by gait, then speed within each group


def _clearance_lines(result: dict[str, Any]) -> list[str]:
    rows = [(name, c) for name, g in result["gaits"].items() for c in g.get("clearance", [])]
    if not rows:
        return []
    cols = (("forearm", "fore forearm casing"), ("paw_fore", "fore paw"),
            ("paw_hind", "hind paw"), ("foot_hind", "hind foot (paw or toes)"))
    lines = ["", "## Swing clearance on flat carpet", "",
             "Height above the carpet of each part's lowest point over the swing frames "
             "(no ground contact, runs of at least 5 frames) of the steady part of one "
             "flat trial at the matched command: min / mean, then the mean and least of "
             "each swing's highest point [mm].", "",
             "| gait | speed | front lift | " + " | ".join(c for _, c in cols) + " |",
             "|---" * (3 + len(cols)) + "|"]
    for name, c in rows:
        if "failed" in c:
            lines.append(f"| {name} | {c['speed_mm_s']:.0f} mm/s | – | {c['failed']} |"
                         + " |" * (len(cols) - 1))
            continue
        cells = [f"{c[k]['min_mm']:.1f} / {c[k]['mean_mm']:.1f}; peak {c[k]['peak_mean_mm']:.1f}"
                 f" (least {c[k]['peak_min_mm']:.1f})" for k, _ in cols]
        lines.append(f"| {name} | {c['speed_mm_s']:.0f} mm/s | {c['front_lift_mm']:.1f} mm | "
                     + " | ".join(cells) + " |")
    return lines


def _matched_lines(result: dict[str, Any]) -> list[str]:
    items = result.get("matched_clearance")
    if not items:
        return []
    lines = ["", "At matched forearm clearance: the gait whose swinging forearm passes lower "
             "has its front lift raised until its mean swing forearm clearance on flat "
             "carpet matches the other's, then both cross the loose sticks again (a gait "
             "left as it was keeps its loose rows). The rows' label gives the front lifts, "
             "ZMP vs kinematic."]
    for m in items:
        if "skipped" in m:
            lines.append(f"- {m['speed_mm_s']:.0f} mm/s: skipped, {m['skipped']}.")
            continue
        lifts = ", ".join(f"{n} {v:.1f} mm" for n, v in m["front_lift_mm"].items())
        clear = ", ".join(f"{n} {v:.1f} mm" for n, v in m["forearm_mean_mm"].items())
        state = "matched" if m["matched"] else f"not matched ({m['note']})"
        lines.append(f"- {m['speed_mm_s']:.0f} mm/s: raised {m['raised']}; front lift "
                     f"{lifts}; mean swing forearm clearance {clear}; {state}; "
                     f"{len(m['search']) - 1} search trials.")
    return lines


def format_tables(result: dict[str, Any]) -> str:
    """Markdown: Table 1 beside the paper's (loose sticks first, then fixed sticks
    as a sensitivity row and the rows at matched clearance), the swing
    clearances and the sparse-to-dense table."""
    cfg = result["config"]
    half, bound = cfg["lane_half_width"], cfg["heading_bound_deg"]
    rule_head = ("absolute lane | relative lane | heading | flat controls out of lane "
                 "| sticks moved")
    lines = ["## Uneven ground (Table 1)", "",
             "The main rows are loose sticks (the paper's: laid loose on the carpet, a new "
             "layout each trial); fixed (welded) sticks are a sensitivity row. "
             "Each rule's cell: full/partial crossings, full-success rate [Wilson 95 %]. "
             f"Absolute lane: |y| <= {half:g} m (the paper's). Relative lane: within "
             f"{half:g} m of the same gait's path on flat carpet (same seed and start) at "
             f"the same x. Heading: heading change over the field within {bound:g}° of the "
             "flat path's. A fall fails every rule. Flat controls out of lane: the flat "
             "controls that leave the absolute lane before the field's end with no stick "
             "(the gait's own drift). Sticks moved: mean number of loose sticks per trial "
             f"shifted more than {MOVED_MM:g} mm.", "",
             f"| gait | speed | sticks | trials | {rule_head} | paper: full/partial "
             "| paper rate |", "|---" * 11 + "|"]
    for name, r in _table_rows(result):
        paper = {row[0]: row for row in PAPER_TABLE1.get(name, [])}
        p = paper.get(int(r["speed_mm_s"]))
        ptxt = f"{p[1]}/{p[2]} | {100 * p[1] / p[3]:.1f} %" if p else "– | –"
        label = _sticks_label(r)
        if "unreachable" in r:
            lines.append(f"| {name} | {r['speed_mm_s']:.0f} mm/s | {label} | 0 | cannot reach "
                         f"this speed on flat carpet: {r['unreachable']} | | | | | "
                         f"{ptxt} |")
            continue
        period = (f", period {r['period_s_walked']:.3f} s" if "period_s_walked" in r
                  else "")
        lines.append(f"| {name} | {r['speed_mm_s']:.0f} mm/s (flat: "
                     f"{r['measured_on_flat_mm_s']:.0f}{period}) | {label} | "
                     f"{r['trials']} | "
                     f"{_rule_cells(r)} | {ptxt} |")
    cadence = {}
    for g in result["gaits"].values():
        for r in g["table1"]:
            if "cadence" in r:
                cadence[r["speed_mm_s"]] = (f"one period, {r['period_s']:.3f} s"
                                            if r["cadence"] == "matched" else r["note"])
    if cadence:
        lines += ["", "Both gaits are brought to each speed on flat carpet at the same "
                      "period where both can walk it: " + "; ".join(
                          f"{sp:.0f} mm/s: {c}" for sp, c in cadence.items()) + "."]
    lines += _matched_lines(result)
    lines += _clearance_lines(result)
    if any(g["sparse_to_dense"] for g in result["gaits"].values()):
        lines += ["", "## Sparse to dense", "",
                  f"| gait | speed | sticks | trials | {rule_head} |", "|---" * 9 + "|"]
        for name, g in result["gaits"].items():
            for r in g["sparse_to_dense"]:
                lines.append(f"| {name} | {r['speed_mm_s']:.0f} mm/s | {r['sticks']} | "
                             f"{r['trials']} | {_rule_cells(r)} |")
    return "\n".join(lines) + "\n"
