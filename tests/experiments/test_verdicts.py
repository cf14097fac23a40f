"""The verdicts on the paper's claims: fixed rules on known data."""

import pytest

from zmpgait.experiments.verdicts import learning_claim, newcombe_interval, psd_claim


def test_newcombe_interval_matches_the_published_example():
    # Newcombe (1998), Stat. Med. 17:873, Table II example (a): 56/70 vs 48/80,
    # method 10 (hybrid score): 0.0524 to 0.3339
    lo, hi = newcombe_interval(56, 70, 48, 80)
    assert lo == pytest.approx(0.0524, abs=5e-4) and hi == pytest.approx(0.3339, abs=5e-4)
    lo, hi = newcombe_interval(5, 10, 5, 10)
    assert lo < 0 < hi and lo == pytest.approx(-hi)


def _learning(z, k):
    return {"genomes": {"zmp": {"runs": [{"best_fitness": v} for v in z]},
                        "kinematic": {"runs": [{"best_fitness": v} for v in k]}}}


def _weights(rows):
    return {"weightings": [{"weighting": n, "verdict": {"winner": w}, "best_fitness": {}}
                           for n, w in rows]}


def test_learning_verdict_follows_the_winners_of_every_weighting():
    high, low = [10.0, 11.0, 12.0, 13.0, 14.0], [1.0, 2.0, 3.0, 4.0, 5.0]
    assert learning_claim(_learning(high, low)).verdict == "agrees"
    assert learning_claim(_learning(low, high)).verdict == "disagrees"
    mixed = _weights([("per-second-0.1", "kinematic"), ("robot", "zmp")])
    assert learning_claim(_learning(high, low), mixed).verdict.startswith("depends")
    tied = [1.0, 5.0, 3.0, 4.0, 2.0]
    none = _weights([("per-second-0.1", "undecided"), ("robot", "undecided")])
    assert learning_claim(_learning(tied, tied[::-1]), none).verdict == "undecided"


def test_the_resolvable_difference_is_the_rank_tests_detectable_shift():
    """For seeds spread as a normal distribution (its quantiles), the shift the
    Mann-Whitney test finds at 80 % power and 0.05 is the normal theory's
    (z_0.975 + z_0.8) s sqrt(2 / n) over the test's efficiency sqrt(3 / pi);
    three seeds can never reach p < 0.05; the figure ignores the location."""
    import numpy as np
    from scipy.stats import norm

    from zmpgait.experiments.weights import resolvable_difference

    n = 40
    q = 10.0 * norm.ppf((np.arange(n) + 0.5) / n)
    expected = ((norm.ppf(0.975) + norm.ppf(0.8)) * q.std() * np.sqrt(2 / n)
                / np.sqrt(3 / np.pi))
    got = resolvable_difference(q, q + 3.0)
    assert got == pytest.approx(expected, rel=0.1)
    assert resolvable_difference(q, q - 50.0) == got
    assert resolvable_difference(q[::4] * 2, q[::4] * 2) > 1.5 * got  # fewer seeds, wider
    assert resolvable_difference([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == float("inf")
    assert np.isnan(resolvable_difference([1.0], [1.0, 2.0]))


def _psd(z, k, own=None):
    d = {"config": {"speed": 310.0}, "cadence": "matched", "period_s": 0.4,
         "gaits": {"zmp": {"trials": [{"band": [0, 0, 0, v]} for v in z]},
                   "kinematic": {"trials": [{"band": [0, 0, 0, v]} for v in k]}}}
    if own is not None:
        d["own_cadence"] = {"gaits": _psd(*own)["gaits"]}
    return d


def test_psd_verdict_needs_the_whole_interval_on_one_side_of_1():
    quiet, loud = [1.0, 1.1, 0.9, 1.05, 0.95], [2.0, 2.2, 1.8, 2.1, 1.9]
    c = psd_claim(_psd(quiet, loud))
    assert c.verdict == "agrees" and "0.50" in c.ours
    assert psd_claim(_psd(loud, quiet)).verdict == "disagrees"
    assert psd_claim(_psd(quiet, [1.0, 0.5, 1.6, 0.8, 1.2])).verdict == "undecided"
    assert psd_claim(_psd(quiet, loud, own=(loud, quiet))).verdict == "depends on the cadence"


def _terrain(cells):
    """terrain.json rows from (speed, sticks, rule -> (zmp full, kinematic full)), 30 trials."""
    rows = {"zmp": [], "kinematic": []}
    for speed, sticks, by_rule in cells:
        for i, g in enumerate(("zmp", "kinematic")):
            rows[g].append({"speed_mm_s": speed, "sticks": sticks, "trials": 30,
                            "rules": {r: {"full": v[i], "partial": 0}
                                      for r, v in by_rule.items()}})
    return {"gaits": {g: {"table1": r} for g, r in rows.items()}}


def test_terrain_verdict_counts_wins_losses_and_what_separates_them():
    from zmpgait.experiments.verdicts import terrain_claim

    win = {"absolute": (25, 5), "relative": (25, 5)}
    tie = {"absolute": (15, 14), "relative": (15, 14)}
    loss = {"absolute": (5, 25), "relative": (5, 25)}
    assert terrain_claim(_terrain([(200, "fixed", win), (300, "fixed", tie)])).verdict == "agrees"
    assert terrain_claim(_terrain([(200, "fixed", loss)])).verdict == "disagrees"
    assert terrain_claim(_terrain([(200, "fixed", tie)])).verdict == "undecided"
    by_rule = {"absolute": (5, 25), "relative": (25, 5)}
    assert terrain_claim(_terrain([(200, "fixed", by_rule)])).verdict == \
        "depends on the lane rule"
    # loose sticks (the paper's) decide; fixed ones are a sensitivity row beside
    c = terrain_claim(_terrain([(200, "fixed", win), (200, "loose", loss)]))
    assert c.verdict == "disagrees"
