"""Fig. 5's band power split at 1.5 f0 and its period sweep."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from tests.measure.test_metrics import synthetic
from zmpgait.errors import ParameterError
from zmpgait.experiments.psd import (
    PsdConfig,
    accel_psd,
    band_power,
    format_psd,
    period_sweep,
    run_psd,
    split_bands,
)
from zmpgait.experiments.verdicts import psd_claim
from zmpgait.gait.presets import trot, zmp_trot


def _two_tones(period=0.4, a1=0.6, a3=0.3, total=80.0):
    """Lateral sway at f0 = 1 / period (amplitude a1) and its third harmonic (a3)."""
    tr = synthetic(total=total, walk_start=0.0)
    f0 = 1.0 / period
    a = np.zeros((tr.t.size, 3))
    a[:, 1] = a1 * np.sin(2 * np.pi * f0 * tr.t) + a3 * np.sin(2 * np.pi * 3 * f0 * tr.t + 0.3)
    a[:, 2] = 9.81
    return synthetic(total=total, walk_start=0.0, accel=a)


def test_band_power_integrates_the_piecewise_linear_psd_exactly():
    f = np.linspace(0.0, 10.0, 11)
    p = np.vstack([2.0 + f, f ** 2])
    # row 0 is linear: its integral over [1.3, 7.7] is exact
    want = (7.7 - 1.3) * 2.0 + (7.7 ** 2 - 1.3 ** 2) / 2
    got = band_power(f, p, (1.3, 7.7))
    assert got[0] == pytest.approx(want, rel=1e-12)
    # row 1 against scipy's quad of the linear interpolant
    ref = quad(lambda x: np.interp(x, f, p[1]), 1.3, 7.7, points=list(f[1:8]))[0]
    assert got[1] == pytest.approx(ref, rel=1e-9)
    assert band_power(f, p, (20.0, 30.0)).tolist() == [0.0, 0.0]  # outside f


def test_split_at_1p5_f0_adds_up_and_finds_the_known_tone_powers():
    period, a1, a3 = 0.4, 0.6, 0.3
    tr = _two_tones(period, a1, a3)
    f, p = accel_psd(tr, 0.0, 512)
    f0, split, bands = split_bands((1.0, 15.0), period)
    assert f0 == pytest.approx(2.5) and split == pytest.approx(3.75)
    assert bands["below_1p5f0"] == (1.0, 3.75) and bands["above_1p5f0"] == (3.75, 15.0)
    whole, below, above = (band_power(f, p, bands[k]) for k in
                           ("band", "below_1p5f0", "above_1p5f0"))
    np.testing.assert_allclose(below + above, whole, rtol=1e-12, atol=1e-15)  # they tile it
    # a sine of amplitude A has variance A²/2: 0.18 at f0 and 0.045 at 3 f0
    assert below[1] == pytest.approx(a1 ** 2 / 2, rel=0.03)
    assert above[1] == pytest.approx(a3 ** 2 / 2, rel=0.03)
    # and against numpy: the signal's variance is all in the band
    assert whole[1] == pytest.approx(np.var(tr.accel[:, 1]), rel=0.03)
    assert whole[0] < 1e-12 and whole[2] < 1e-12  # no x motion, constant gravity
    # the split moves with the period: at 0.28 s the 3.57 Hz tone lies below 5.36 Hz
    tr = _two_tones(0.28, a1, a3)
    f, p = accel_psd(tr, 0.0, 512)
    _, split, bands = split_bands((1.0, 15.0), 0.28)
    assert split == pytest.approx(1.5 / 0.28)
    assert band_power(f, p, bands["below_1p5f0"])[1] == pytest.approx(0.18, rel=0.03)
    assert band_power(f, p, bands["above_1p5f0"])[1] == pytest.approx(0.045, rel=0.03)


def test_split_is_kept_inside_the_band():
    _, split, bands = split_bands((1.0, 15.0), 1.2)  # 1.5 f0 = 1.25 Hz
    assert split == pytest.approx(1.25)
    _, split, bands = split_bands((2.0, 15.0), 1.2)
    assert split == 2.0 and bands["below_1p5f0"] == (2.0, 2.0)


def test_psd_config_checks_its_periods():
    assert PsdConfig(periods=[0.3, 0.4]).periods == (0.3, 0.4)
    with pytest.raises(ParameterError, match="outside"):
        PsdConfig(periods=(0.2,))
    with pytest.raises(ParameterError, match="twice"):
        PsdConfig(periods=(0.4, 0.4))


def test_period_sweep_gives_one_row_per_period_and_a_reason_where_not_reached(sim):
    # 450 mm/s: at 0.28 s a 126 mm step; at 0.45 s a 202 mm step the ZMP gait's
    # paws cannot reach (at 500 mm/s its full lateral sway takes a fore paw out
    # of its workspace at 0.28 s as well)
    cfg = PsdConfig(speed=450.0, trials=2, duration=2.5, max_search=4, periods=(0.28, 0.45))
    rows = period_sweep(sim, {"zmp": zmp_trot(), "kinematic": trot()}, cfg)
    assert [r["period_s"] for r in rows] == [0.28, 0.45]
    ok, bad = rows
    assert ok["reached"] and ok["reason"] == ""
    assert ok["f0_hz"] == pytest.approx(1 / 0.28) and ok["split_hz"] == pytest.approx(1.5 / 0.28)
    for g in ok["gaits"].values():
        assert g["period_s"] == 0.28 and abs(g["matched_speed_mm_s"] - 450.0) <= 22.5
        for t in g["trials"]:  # per trial and axis the parts tile the band
            np.testing.assert_allclose(np.add(t["below_1p5f0"], t["above_1p5f0"]), t["band"],
                                       rtol=1e-9)
    z, k = ok["gaits"]["zmp"], ok["gaits"]["kinematic"]
    for part, key in (("below_1p5f0", "band_power_below_1p5f0"),
                      ("above_1p5f0", "band_power_above_1p5f0")):
        r, lo, hi = ok["magnitude"][part]
        assert r == pytest.approx(z[key]["mean"][3] / k[key]["mean"][3])
        assert lo <= r <= hi and lo > 0
    assert ok["magnitude"]["band"][0] == pytest.approx(z["band_mean"][3] / k["band_mean"][3])
    assert not bad["reached"] and bad["reason"].startswith("zmp: ")
    assert "gaits" not in bad and "magnitude" not in bad


def _trials(band, below, above):
    """Trials whose lateral (y) and magnitude band powers are the values given."""
    return [{"band": [0, w, 0, w], "below_1p5f0": [0, b, 0, b], "above_1p5f0": [0, a, 0, a]}
            for w, b, a in zip(band, below, above, strict=True)]


def test_psd_verdict_keeps_its_rule_and_reads_the_split():
    # ZMP: more power below 1.5 f0 (at the stride frequency), less above
    zb, za = [1.3, 1.4, 1.35, 1.3, 1.4], [0.85, 0.9, 0.8, 0.88, 0.86]
    kb, ka = [0.55, 0.6, 0.58, 0.6, 0.57], [1.5, 1.45, 1.5, 1.52, 1.48]
    psd = {"config": {"speed": 310.0}, "cadence": "matched", "period_s": 0.4,
           "split_hz": 3.75,
           "gaits": {"zmp": {"trials": _trials(np.add(zb, za), zb, za)},
                     "kinematic": {"trials": _trials(np.add(kb, ka), kb, ka)}},
           "periods": [{"period_s": 0.32, "reached": True,
                        "magnitude": {"band": [1.1, 0.9, 1.3], "below_1p5f0": [2.0, 1.5, 2.5],
                                      "above_1p5f0": [0.6, 0.5, 0.7]}},
                       {"period_s": 0.45, "reached": False, "reason": "kinematic: falls"}]}
    c = psd_claim(psd)
    whole = (np.mean(np.add(zb, za)) / np.mean(np.add(kb, ka)))
    assert f"{whole:.2f}" in c.ours  # the whole-band ratio stays the rule's number
    assert c.verdict == "undecided" or c.verdict == ("agrees" if whole < 1 else "disagrees")
    below = np.mean(zb) / np.mean(kb)
    above = np.mean(za) / np.mean(ka)
    assert f"{below:.2f}" in c.ours and f"{above:.2f}" in c.ours and "3.75 Hz" in c.ours
    assert "extra power is at the stride frequency" in c.why
    assert "above 1.5 f0 it vibrates less" in c.why and "laterally" not in c.why
    assert "1 of 2 periods reached" in c.why and "0.45 s not: kinematic: falls" in c.why
    assert "above 1.5 f0: less at 1, more at 0" in c.why
    # data without the split: the old claim, unchanged
    old = {"config": {"speed": 310.0}, "cadence": "matched", "period_s": 0.4,
           "gaits": {n: {"trials": [{"band": t["band"]} for t in g["trials"]]}
                     for n, g in psd["gaits"].items()}}
    assert psd_claim(old).why == "5 trials per gait"


@pytest.mark.e2e
def test_psd_experiment_writes_the_split_and_the_sweep(tmp_path):
    cfg = PsdConfig(speed=300.0, trials=2, duration=3.0, max_search=4, periods=(0.32, 0.40))
    r = run_psd({"zmp": zmp_trot(), "kinematic": trot()}, cfg, tmp_path)
    data = json.loads((tmp_path / "psd.json").read_text())
    assert data["cadence"] == "matched"
    assert data["f0_hz"] == pytest.approx(1 / data["period_s"])
    assert data["split_hz"] == pytest.approx(1.5 / data["period_s"])
    for g in data["gaits"].values():
        below, above = g["band_power_below_1p5f0"], g["band_power_above_1p5f0"]
        assert below["band_hz"] == [1.0, data["split_hz"]]
        assert above["band_hz"] == [data["split_hz"], 15.0]
        np.testing.assert_allclose(np.add(below["mean"], above["mean"]), g["band_mean"],
                                   rtol=1e-9)
        assert all(s > 0 for s in below["std"])  # the trials differ
    ratio = data["ratio"]
    for key in ("band_power", "band_power_below_1p5f0", "band_power_above_1p5f0"):
        assert len(ratio[key]["of_means"]) == 4
        for m, (lo, hi) in zip(ratio[key]["of_means"], ratio[key]["interval95"], strict=True):
            assert lo <= m <= hi
    np.testing.assert_allclose(ratio["band_power"]["of_means"], ratio["band_of_means"])
    assert [row["period_s"] for row in data["periods"]] == [0.32, 0.40]
    md = (tmp_path / "psd.md").read_text()
    assert md == format_psd(data)
    assert md.count("| above 1.5 f0 3.75-15.00 |") == 4 and "| 0.32 | 3.12 |" in md
    assert (tmp_path / "psd_periods.png").stat().st_size > 15_000
    assert r["periods"][1]["reached"] == data["periods"][1]["reached"]
    assert math.isclose(data["periods"][1]["f0_hz"], 2.5)
