"""The robust-fitness experiment's summaries as text (:mod:`zmpgait.experiments.robust`)."""

from __future__ import annotations

from typing import Any

EVOLVE_STREAM, TEST_STREAM, STICK_SEED0 = 1, 2, 1_000_000


def _fmt(v: float | None, spec: str = ".1f") -> str:
    return "-" if v is None else format(v, spec)


def format_robust(result: dict[str, Any]) -> str:
    """robust.md: the tables of :func:`~zmpgait.experiments.robust.run_robust`'s result."""
    c, ev, test, cmp_ = result["config"], result["evolution"], result["test"], \
        result["comparison"]
    r = c["rand"]
    lines = [
        "# Robust fitness against the plain one", "",
        f"Genome {c['genome']}, population {c['population']}, trial "
        f"{c['trial']['duration']:g} s; robust fitness: {r['aggregate']}"
        + (f" (q = {r['quantile']:g})" if r["aggregate"] == "quantile" else "")
        + f" over K = {r['trials']} randomised trials. Randomisation: carpet friction "
        f"±{100 * r['friction']:g} %, casing ±{100 * r['casing_friction']:g} %, link masses "
        f"±{100 * r['mass']:g} %, CoM ±{r['com_mm']:g} mm, servo constants in "
        f"{100 * r['servo_band']:g} % of their calibration bands"
        + (" per servo" if r["servo_per_joint"] else "")
        + f", accelerometer noise {r['accel_noise']:g} m/s², gyro noise {r['gyro_noise']:g} "
        f"rad/s, start push up to {r['push_speed']:g} m/s.", "",
        "| evolution | trials | generations | best (own objective) |",
        "|---|---:|---:|---:|"]
    for name in ("plain", "robust"):
        e = ev[name]
        lines.append(f"| {name} | {e['trials']} | {e['generations']} | {_fmt(e['fitness'])} |")
    lines += ["", f"Test on {c['test_trials']} unseen randomisations (same robots for both "
              "gaits; seeds never used in evolution"
              + ("" if result["test_seeds_unseen"] else " NOT: overlap found") + "):", "",
              "| gait | median fitness [q25, q75] | range | invalid | median speed mm/s "
              "| nominal fitness |", "|---|---|---|---:|---:|---:|"]
    for name in ("plain", "robust"):
        t = test[name]["randomized"]
        f, s = t["fitness"], t["speed_mm_s"]
        lines.append(f"| {name} | {_fmt(f['median'])} [{_fmt(f['q25'])}, {_fmt(f['q75'])}] | "
                     f"{_fmt(f['min'])} .. {_fmt(f['max'])} | {t['invalid']}/{t['trials']} | "
                     f"{_fmt(s['median'])} | {_fmt(test[name]['nominal']['fitness']['median'])} |")
    m = cmp_["randomized_fitness_mwu"]
    lines += ["", f"Mann-Whitney U (two-sided, falls rank lowest): U = {_fmt(m['U'], '.0f')}, "
              f"p = {_fmt(m['p'], '.3g')}; robust better on {cmp_['paired_robust_wins']} of "
              f"{c['test_trials']} paired robots."]
    if "stick_progress_mwu" in cmp_:
        lines += ["", f"Stick field ({c['sticks']['diameter']:g} mm "
                  f"{'loose' if c['sticks']['loose'] else 'fixed'} sticks, "
                  f"{c['stick_trials']} trials each, absolute lane):", "",
                  "| gait | full | partial | rate [Wilson 95 %] | median progress |",
                  "|---|---:|---:|---|---:|"]
        for name in ("plain", "robust"):
            s = test[name]["sticks"]
            lines.append(f"| {name} | {s['full']} | {s['partial']} | {s['rate']:.2f} "
                         f"[{s['wilson95'][0]:.2f}, {s['wilson95'][1]:.2f}] | "
                         f"{s['progress_median']:.2f} |")
        m = cmp_["stick_progress_mwu"]
        lines += ["", f"Mann-Whitney U of progress: U = {_fmt(m['U'], '.0f')}, "
                  f"p = {_fmt(m['p'], '.3g')}."]
    sens = result.get("sensitivity")
    if sens:
        n = c.get("sensitivity_trials")
        lines += ["", f"Sensitivity: each randomised component alone, {n} test robots per "
                  "component (the first test seeds); median fitness, and the median paired drop "
                  "from the same seed's nominal trial:", "",
                  "| component | plain: median | drop | falls | robust: median | drop | falls |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for comp, d in sens.items():
            a, b = d["plain"], d["robust"]
            lines.append(f"| {comp} | {_fmt(a['median_fitness'])} | {_fmt(a['median_drop'])} | "
                         f"{a['falls']} | {_fmt(b['median_fitness'])} | "
                         f"{_fmt(b['median_drop'])} | {b['falls']} |")
    w = result["wall_s"]
    lines += ["", "Wall time: " + ", ".join(f"{k} {v:.0f} s" for k, v in w.items()) + "."]
    return "\n".join(lines) + "\n"


def format_robust_seeds(result: dict[str, Any]) -> str:
    """robust_seeds.md: the table of the result of
    :func:`~zmpgait.experiments.robust.run_robust_seeds`."""
    c, a = result["config"], result["across_seeds"]
    r = c["rand"]
    lines = ["# Robust fitness against the plain one, over GA seeds", "",
             f"Genome {c['genome']}, population {c['population']}, {c['budget']} trials per "
             f"evolution, {c['trial']['duration']:g}-s trials; robust fitness: "
             f"{r['aggregate']}" + (f" (q = {r['quantile']:g})" if r["aggregate"] == "quantile"
                                    else "")
             + f" over K = {r['trials']} randomised trials; each pair tested on "
             f"{c['test_trials']} unseen robots of its seed and {c['stick_trials']} stick-field "
             "crossings.", "",
             "| seed | plain: median test fitness | falls | robust: median test fitness | falls "
             "| robust better on robots | Mann-Whitney p | sticks full: plain, robust |",
             "|---:|---:|---:|---:|---:|---:|---:|---|"]
    for row in result["per_seed"]:
        p, q = row["plain"], row["robust"]
        sticks = ("-" if p["sticks_full"] is None else
                  f"{p['sticks_full']}/{p['stick_trials']}, {q['sticks_full']}/{q['stick_trials']}")
        lines.append(f"| {row['seed']} | {_fmt(p['median_fitness'])} | {p['falls']}/{p['trials']}"
                     f" | {_fmt(q['median_fitness'])} | {q['falls']}/{q['trials']} | "
                     f"{row['robust_wins_paired']}/{p['trials']} | "
                     f"{_fmt(row['mannwhitney_p'], '.3g')} | {sticks} |")
    w, m = a["wilcoxon"], a["pooled_mannwhitney"]
    lines += ["", f"Across the {len(result['seeds'])} seeds: robust better on "
              f"{a['robust_better_seeds']}; median difference (robust − plain) "
              f"{_fmt(a['median_difference'])}; Wilcoxon signed-rank p = {_fmt(w['p'], '.3g')}; "
              f"every test trial pooled, Mann-Whitney p = {_fmt(m.get('p'), '.3g')}."]
    sens = a.get("sensitivity_median_drop") or {}
    if sens:
        lines += ["", "Sensitivity (each component alone; per seed the median paired drop from "
                  "the nominal trial, here the median over seeds):", "",
                  "| component | plain: drop | robust: drop |", "|---|---:|---:|"]
        for comp, d in sens.items():
            lines.append(f"| {comp} | {_fmt(d['plain'])} | {_fmt(d['robust'])} |")
    return "\n".join(lines) + "\n"
