"""The paper's four claims against the experiments' data: agrees, disagrees, depends.

Each claim gets the paper's number, ours with its 95 % interval, and a
verdict from a rule fixed here, before any data is read:

- **Fig. 4** (learning): *the ZMP genome evolves to a better gait than the
  kinematic one under the same GA and budget* (the paper's reason for the
  method). Per fitness weighting (the weight study; the learning experiment
  alone is the default weighting) the winner is
  :func:`zmpgait.experiments.weights.verdict`'s (bootstrap interval of the
  difference of medians and a Mann-Whitney test). ``agrees``: the ZMP genome
  wins under the default weighting and loses under none; ``disagrees``: the
  kinematic genome wins under the default and the ZMP genome under none;
  ``depends on the fitness weighting``: the winners differ between
  weightings; ``undecided``: no weighting separates the genomes.
- **Fig. 5** (spectra at 310 mm/s): *the ZMP gait vibrates clearly less*.
  The ratio ZMP / kinematic of the mean 1-15 Hz band power of the
  accelerometer's magnitude with a bootstrap 95 % interval over the trials;
  ``agrees`` if the interval lies below 1, ``disagrees`` above 1, else
  ``undecided``; ``depends on the cadence`` when the comparison at each
  gait's own period reaches the other verdict. Beside the verdict (not part
  of the rule): the same ratio below and above 1.5 f0 (f0 = 1 / period, the
  stride frequency) and over the period sweep, in numbers and plain words.
- **Table 1** (sticks): *the ZMP gait crosses the stick field more often, at
  every speed*. Per speed and lane rule, on loose sticks (the paper's), the
  difference of full success rates with Newcombe's interval (from the two
  Wilson intervals); a cell is a ZMP win (interval above 0), a loss (below 0)
  or a tie. ``agrees``: a win at some speed and no loss anywhere;
  ``disagrees``: a loss and no win; ``depends on the lane rule``: wins and
  losses under different rules; ``depends on the speed``: otherwise;
  ``undecided``: ties only. Fixed sticks (sensitivity) and the rows at
  matched forearm clearance get the same rule, reported beside.
- **Top speed** (455 mm/s): the evolved gait's check at the fitted servo
  constants (mean with a normal 95 % interval over the check trials) where it
  passes the run's stability criterion (default the paper's: no fall, mean
  δ ≤ 10°, in the lane to the stick field's end in ≥ 80 % of the trials),
  else the band search's top stable step at the fit, and the top stable speed
  on each edge of the constants' band. ``agrees`` if
  455 mm/s lies in the fit's interval; ``depends on the servo constants`` if
  it lies only inside the band's range; ``disagrees`` if the whole range
  lies above or below it.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.experiments.stats import ratio_interval

PAPER_TOP_SPEED = 455.0
"""The paper's top stable speed [mm/s]."""


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what the simulation says.

    Attributes:
        claim: the claim, in words.
        paper: the paper's number, in words.
        ours: our number with its 95 % interval, in words.
        verdict: ``agrees``, ``disagrees``, ``depends on ...`` or ``undecided``.
        why: the evidence behind the verdict.
    """

    claim: str
    paper: str
    ours: str
    verdict: str
    why: str


def learning_claim(learning: dict[str, Any], weights: dict[str, Any] | None = None
                   ) -> Claim:
    """Fig. 4 from ``learning.json`` and, if given, ``weights.json``."""
    from zmpgait.experiments.weights import verdict

    rows = []
    if weights is not None:
        rows = [(r["weighting"], r["verdict"]) for r in weights["weightings"]]
    g = learning["genomes"]
    z = [r["best_fitness"] for r in g["zmp"]["runs"]]
    k = [r["best_fitness"] for r in g["kinematic"]["runs"]]
    default = verdict(z, k)
    by_name = {name: v["winner"] for name, v in rows} or {"default": default["winner"]}
    winners = set(by_name.values())
    lo, hi = default["interval"]
    ours = (f"ZMP − kinematic best fitness, median over {len(z)} seeds: "
            f"{default['median_difference']:+.1f} [{lo:+.1f}, {hi:+.1f}], "
            f"Mann-Whitney p = {default['p_value']:.2f}; these seeds resolve a difference "
            f"of {default['resolvable_difference']:.1f} or more (80 % power)")
    if winners == {"undecided"}:
        v = "undecided"
    elif "zmp" in winners and "kinematic" in winners:
        v = "depends on the fitness weighting"
    elif default["winner"] == "zmp" and "kinematic" not in winners:
        v = "agrees"
    elif default["winner"] == "kinematic" and "zmp" not in winners:
        v = "disagrees"
    else:
        v = "depends on the fitness weighting"
    return Claim("Fig. 4: the ZMP genome evolves to a better gait than the kinematic one",
                 "one ZMP run on the robot; the ZMP gait is the better one",
                 ours, v, "winner per weighting: "
                 + ", ".join(f"{n}: {w}" for n, w in by_name.items()))


def _psd_verdict(gaits: dict[str, Any]) -> tuple[str, float, float, float]:
    a, b = (np.array([t["band"][3] for t in gaits[n]["trials"]]) for n in ("zmp", "kinematic"))
    r, lo, hi = ratio_interval(a, b)
    v = "agrees" if hi < 1 else "disagrees" if lo > 1 else "undecided"
    return v, r, lo, hi


def psd_claim(psd: dict[str, Any]) -> Claim:
    """Fig. 5 from ``psd.json``."""
    v, r, lo, hi = _psd_verdict(psd["gaits"])
    speed = psd["config"]["speed"]
    cad = (f"at one period, {psd['period_s']:.3f} s" if psd.get("cadence") == "matched"
           else "each at its own period" + (f" ({psd['note']})" if psd.get("note") else ""))
    ours = (f"band power ratio ZMP / kinematic at {speed:.0f} mm/s, {cad}: {r:.2f} "
            f"[{lo:.2f}, {hi:.2f}]")
    why = f"{len(psd['gaits']['zmp']['trials'])} trials per gait"
    if "own_cadence" in psd:
        v_own, r2, lo2, hi2 = _psd_verdict(psd["own_cadence"]["gaits"])
        ours += f"; at their own periods: {r2:.2f} [{lo2:.2f}, {hi2:.2f}]"
        if v_own != v:
            why += f"; matched cadence: {v}, own periods: {v_own}"
            v = "depends on the cadence"
    split = _psd_split_words(psd)
    if split:
        ours += "; " + split[0]
        why += "; " + split[1]
    return Claim(f"Fig. 5: the ZMP gait vibrates clearly less at {speed:.0f} mm/s",
                 "clearly lower spectrum (no number given)", ours, v, why)


def _side(lo: float | None, hi: float | None) -> str:
    """Where a ratio's interval lies: ``less`` (below 1), ``more`` (above 1) or ``same``."""
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return "same"
    return "less" if hi < 1 else "more" if lo > 1 else "same"


def _split_sentence(below: str, above: str, subject: str) -> str:
    """Plain words for where ``subject``'s ratio lies below and above 1.5 f0."""
    text = {"more": "more", "less": "less", "same": "not clearly different"}
    if below == "more" and above != "more":
        return (f"{subject}'s extra power is at the stride frequency (below 1.5 f0); "
                + ("above 1.5 f0 it vibrates less" if above == "less"
                   else "above 1.5 f0 the two do not clearly differ"))
    if below == above == "same":
        return f"{subject}'s power is not clearly different below or above 1.5 f0"
    if below == above:
        return f"{subject} has {below} power both below and above 1.5 f0"
    return f"below 1.5 f0 {subject}'s power is {text[below]}, above 1.5 f0 {text[above]}"


def _psd_split_words(psd: dict[str, Any]) -> tuple[str, str] | None:
    """The magnitude's band power below and above 1.5 f0 (and over the period
    sweep) in numbers and in plain words, the lateral axis's where it differs;
    None for data without the split. Beside the Fig. 5 rule, not part of it."""
    g = psd["gaits"]
    parts = ("below_1p5f0", "above_1p5f0")
    if not all(k in t for n in ("zmp", "kinematic") for t in g[n]["trials"] for k in parts):
        return None

    def ratios(axis: int) -> dict[str, tuple[float, float, float]]:
        out = {}
        for k in parts:
            a, b = (np.array([t[k][axis] for t in g[n]["trials"]]) for n in ("zmp", "kinematic"))
            out[k] = ratio_interval(a, b)
        return out

    found, lateral = ratios(3), ratios(1)
    split = psd.get("split_hz") or g["zmp"].get("split_hz")
    at = f" ({split:.2f} Hz)" if split else ""
    nums = ("below / above 1.5 f0" + at + ": "
            + ", ".join(f"{r:.2f} [{lo:.2f}, {hi:.2f}]" for r, lo, hi in found.values()))
    sides = tuple(_side(*found[k][1:]) for k in parts)
    words = _split_sentence(*sides, "the ZMP gait")
    lat = tuple(_side(*lateral[k][1:]) for k in parts)
    if lat != sides:
        words += ("; laterally (y: " + ", ".join(f"{r:.2f}" for r, _, _ in lateral.values())
                  + ") " + _split_sentence(*lat, "the ZMP gait"))
    rows = psd.get("periods") or []
    done = [r for r in rows if r.get("reached") and r.get("magnitude")]
    if rows:
        count = {k: [_side(*r["magnitude"][k][1:]) for r in done] for k in parts}
        words += (f"; over the period sweep ({len(done)} of {len(rows)} periods reached"
                  + "".join(f", {r['period_s']:.2f} s not: {r['reason']}"
                            for r in rows if not r.get("reached")) + ")")
        if done:
            words += ", ZMP/kinematic " + "; ".join(
                f"{lab}: less at {c.count('less')}, more at {c.count('more')}, "
                f"not clearly different at {c.count('same')}"
                for lab, c in (("below 1.5 f0", count["below_1p5f0"]),
                               ("above 1.5 f0", count["above_1p5f0"])))
    return nums, words


def newcombe_interval(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """95 % interval of p1 - p2 from the two Wilson intervals (Newcombe 1998, method 10)."""
    from zmpgait.sim.terrain import wilson_interval

    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson_interval(k1, n1)
    l2, u2 = wilson_interval(k2, n2)
    d = p1 - p2
    return (d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
            d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2))


def terrain_cells(terrain: dict[str, Any], rules: tuple[str, ...] = ("absolute", "relative"),
                  table: str = "table1") -> list[dict[str, Any]]:
    """Per speed, stick kind and rule: ZMP minus kinematic full-success rate, its
    Newcombe interval and the cell's outcome (``win``, ``loss``, ``tie``), from
    each gait's rows ``table`` (``table1``, or ``matched_clearance``)."""
    g = terrain["gaits"]
    if not {"zmp", "kinematic"} <= set(g):
        return []
    index = {(r["speed_mm_s"], r.get("sticks")): r for r in g["kinematic"].get(table, [])
             if "unreachable" not in r}
    cells = []
    for z in g["zmp"].get(table, []):
        k = index.get((z["speed_mm_s"], z.get("sticks")))
        if "unreachable" in z or k is None:
            continue
        for rule in rules:
            a, b = z["rules"][rule], k["rules"][rule]
            n1, n2 = z["trials"], k["trials"]
            lo, hi = newcombe_interval(a["full"], n1, b["full"], n2)
            cells.append({"speed_mm_s": z["speed_mm_s"], "sticks": z.get("sticks", "fixed"),
                          "rule": rule, "difference": a["full"] / n1 - b["full"] / n2,
                          "interval": [lo, hi],
                          "outcome": "win" if lo > 0 else "loss" if hi < 0 else "tie"})
    return cells


def _terrain_verdict(cells: list[dict[str, Any]]) -> str:
    """``agrees`` / ``disagrees`` / ``depends on ...`` / ``undecided`` of some cells."""
    outcomes = {c["outcome"] for c in cells}
    if outcomes == {"tie"}:
        return "undecided"
    if "win" in outcomes and "loss" not in outcomes:
        return "agrees"
    if "loss" in outcomes and "win" not in outcomes:
        return "disagrees"
    groups: dict[str, set[str]] = {}
    for c in cells:
        groups.setdefault(c["rule"], set()).add(c["outcome"])
    if all(not {"win", "loss"} <= o for o in groups.values()):
        return "depends on the lane rule"
    return "depends on the speed"


def _wlt(cells: list[dict[str, Any]]) -> str:
    return "/".join(str(sum(c["outcome"] == o for c in cells)) for o in ("win", "loss", "tie"))


def terrain_claim(terrain: dict[str, Any]) -> Claim | None:
    """Table 1 from ``terrain.json``.

    The verdict is that of the loose-stick rows (the paper's sticks lay loose
    on the carpet); the fixed-stick rows (sensitivity) and the rows at matched
    forearm clearance are reported beside it, each with its own verdict. A
    file without loose rows (older runs) is judged on its fixed rows, and says so.
    """
    every = terrain_cells(terrain)
    if not every:
        return None
    main = [c for c in every if c["sticks"] == "loose"]
    fixed = [c for c in every if c["sticks"] != "loose"]
    judged = main or fixed
    v = _terrain_verdict(judged)
    parts = []
    for c in judged:
        lo, hi = c["interval"]
        parts.append(f"{c['speed_mm_s']:.0f} mm/s {c['sticks']} {c['rule']}: "
                     f"{100 * c['difference']:+.0f} pts [{100 * lo:+.0f}, {100 * hi:+.0f}]")
    wins = sum(c["outcome"] == "win" for c in judged)
    losses = sum(c["outcome"] == "loss" for c in judged)
    kind = "loose sticks" if main else "fixed sticks (no loose rows)"
    why = (f"{kind}: {wins} wins, {losses} losses, {len(judged) - wins - losses} ties "
           f"of {len(judged)}")
    if main and fixed:
        why += (f"; fixed sticks (sensitivity): {_terrain_verdict(fixed)}, "
                f"{_wlt(fixed)} wins/losses/ties")
    matched = terrain_cells(terrain, table="matched_clearance")
    if matched:
        lifts = {}
        for r in terrain["gaits"]["zmp"].get("matched_clearance", []):
            if "front_lift_mm" in r:
                lf = r["front_lift_mm"]
                lifts[r["speed_mm_s"]] = f"{lf['zmp']:.0f} vs {lf['kinematic']:.0f} mm"
        why += ("; loose sticks at matched forearm clearance (front lift ZMP vs kinematic "
                + ", ".join(f"{sp:.0f} mm/s: {t}" for sp, t in lifts.items())
                + f"): {_terrain_verdict(matched)}, {_wlt(matched)} wins/losses/ties")
    unreachable = sorted({f"{n} {r['speed_mm_s']:.0f} mm/s" for n, gd in
                          terrain["gaits"].items() for r in gd["table1"] if "unreachable" in r})
    if unreachable:
        why += "; not reachable on flat carpet: " + ", ".join(unreachable)
    return Claim("Table 1: the ZMP gait crosses the stick field more often",
                 "ZMP 53 / 53 / 67 %, kinematic 27 / 40 / 30 % at 200 / 300 / 400 mm/s",
                 "ZMP − kinematic full-success rate: " + "; ".join(parts), v, why)


def topspeed_claim(top: dict[str, Any]) -> Claim:
    """Top speed from ``topspeed.json`` (its check and, if measured, its band).

    The top stable speed is that of the evolved gait where it passes the check
    by the run's criterion (``criterion.name``; ``paper`` unless the file says
    otherwise, a former run's without one is ``sigma-mu-310``), else the
    fastest stable version of it found at the fitted constants by the band
    search; the band's edges widen the range. The fastest preset passing the
    same check is quoted beside it.
    """
    title = "Top stable speed 455 mm/s"
    crit = (top.get("criterion") or {}).get("name") or (
        "sigma-mu-310" if "limits" in top else "paper")
    best, band, presets = top.get("best"), top.get("band"), top.get("presets")
    fastest = (presets or {}).get("fastest_stable")
    preset_note = ("" if presets is None else "; fastest preset passing: " + (
        "none" if not fastest else f"{fastest['preset']} {fastest['speed_mm_s']:.0f} mm/s"))
    if best is None:
        return Claim(title, "455 mm/s", "no evolved gait in topspeed.json", "undecided",
                     f"criterion {crit}" + preset_note)
    stable = best.get("stable", best.get("stable_in_check", True))
    mean, std, n = best.get("speed_mm_s_mean"), best.get("speed_mm_s_std"), best["trials"]
    why = f"criterion {crit}, {n} check trials"
    fit = band.get("variants", [{}])[0] if band else {}
    if stable and mean is not None:
        half = 1.96 * (std or 0.0) / math.sqrt(max(n, 1))
        ours = f"{mean:.0f} mm/s [{mean - half:.0f}, {mean + half:.0f}] at the fitted constants"
    elif band and band.get("fit_mm_s") is not None:
        mean, std = band["fit_mm_s"], fit.get("top_speed_mm_s_std")
        half = 1.96 * (std or 0.0) / math.sqrt(max(n, 1))
        ours = (f"{mean:.0f} mm/s [{mean - half:.0f}, {mean + half:.0f}] at the fitted "
                "constants (the evolved gait's step searched down to a stable one)")
        why += f"; the evolved gait failed the check ({best.get('reason') or 'unstable'})"
    else:
        return Claim(title, "455 mm/s", "no gait stable by the criterion", "undecided",
                     why + f"; the evolved gait failed the check "
                     f"({best.get('reason') or 'unstable'})" + preset_note)
    lo, hi = mean - half, mean + half
    if band and band.get("low_mm_s") is not None:
        lo, hi = min(lo, band["low_mm_s"]), max(hi, band["high_mm_s"])
        from zmpgait.experiments.topspeed_band import censored_text, range_text

        ours += f"; over the servo constants' joint posterior {range_text(band)}"
        why += f", {len(band['variants'])} robots of the posterior"
        if band.get("censored"):
            why += f" ({censored_text(band)})"
    why += preset_note
    if lo <= PAPER_TOP_SPEED <= hi:
        v = "agrees" if not band else "depends on the servo constants (455 is inside the band)"
        if band and (mean - half <= PAPER_TOP_SPEED <= mean + half):
            v = "agrees"
    else:
        v = "disagrees"
        why += "; the whole range lies " + ("above" if lo > PAPER_TOP_SPEED else "below")
    return Claim(title, "455 mm/s (real ERS-7)", ours, v, why)


def gather(folders: list[Path]) -> dict[str, dict[str, Any]]:
    """The experiments' data files found in ``folders``, by kind, each read as its
    folder's own file (:func:`~zmpgait.io.readers.read_json`: no link followed, no
    FIFO waited on, a JSON object), with its path under ``__file__`` (for messages)."""
    from zmpgait.io.readers import read_json

    kinds = ("learning", "weights", "psd", "terrain", "topspeed", "start")
    out: dict[str, dict[str, Any]] = {}
    for d in folders:
        for k in kinds:
            f = Path(d) / f"{k}.json"
            if os.path.lexists(f):
                out[k] = read_json(f, "experiment file", follow=False,
                                   expected=f"the {k} experiment's record (an object)")
                out[k]["__file__"] = str(f)
    return out


def _claim(data: dict[str, dict[str, Any]], kind: str, make: Any, *args: Any) -> Any:
    """``make(data[kind], *args)``; a record whose fields are not those this zmpgait's
    experiments write is one line naming its file and the field, not a traceback."""
    try:
        return make(data[kind], *args)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        where = data[kind].get("__file__", f"{kind}.json")
        why = f"no field {exc}" if isinstance(exc, KeyError) else str(exc)
        raise ParameterError(f"experiment file {where}: not a record this zmpgait's {kind} "
                             f"experiment writes ({why[:120]}); its verdict cannot be "
                             "drawn") from None


def claims(data: dict[str, dict[str, Any]]) -> list[Claim]:
    """Every claim whose data is present.

    Raises:
        ParameterError: a data file lacks a field a verdict reads, or holds one of
            another kind (one line naming the file).
    """
    out = []
    if "learning" in data:
        out.append(_claim(data, "learning", learning_claim, data.get("weights")))
    psd = data.get("psd", {}).get("gaits")
    if isinstance(psd, dict) and {"zmp", "kinematic"} <= set(psd):
        out.append(_claim(data, "psd", psd_claim))
    if "terrain" in data:
        c = _claim(data, "terrain", terrain_claim)
        if c is not None:
            out.append(c)
    if "topspeed" in data:
        out.append(_claim(data, "topspeed", topspeed_claim))
    return out


def format_claims(items: list[Claim], smoke: bool = False) -> str:
    """Markdown table of the claims; with ``smoke``, each verdict says it is a smoke run's."""
    def esc(text: str) -> str:
        return text.replace("|", "\\|")

    mark = " (smoke run, not a result)" if smoke else ""
    lines = ["| claim | paper | ours [95 % interval] | verdict |", "|---|---|---|---|"]
    lines += [f"| {esc(c.claim)} | {esc(c.paper)} | {esc(c.ours)} | **{esc(c.verdict)}**{mark} "
              f"({esc(c.why)}) |" for c in items]
    return "\n".join(lines) + "\n"


def claims_json(items: list[Claim]) -> list[dict[str, str]]:
    return [asdict(c) for c in items]
