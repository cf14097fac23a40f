"""Swing clearance of the forearm casing and the paws, and the matched-clearance search."""

import mujoco
import numpy as np
import pytest

from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import trot
from zmpgait.measure.clearance import heights, swing_clearance, swing_phases
from zmpgait.robot.ers7 import LEGS
from zmpgait.sim.trial import Simulator, TrialConfig


@pytest.fixture(scope="module")
def walked():
    with Simulator(nthread=0) as sim:
        tr = sim.run_one(make_planner(trot(), sim.robot), TrialConfig(duration=3.0))
        yield sim, tr


def _geom(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def test_heights_match_mujocos_own_geoms(walked):
    sim, tr = walked
    h = heights(tr, sim.robot)
    m, d = sim.model, mujoco.MjData(sim.model)
    frames = [40, 190, 260, 333, 401]
    for f in frames:
        d.qpos[:tr.qpos.shape[1]] = tr.qpos[f]
        mujoco.mj_kinematics(m, d)
        for j, leg in enumerate(("lf", "rf")):
            # lowest point of an ellipsoid of semi-axes a, rotation R: c_z - |R_z. * a|
            g = _geom(m, f"{leg}_forearm")
            rz = d.geom_xmat[g].reshape(3, 3)[2]
            low = d.geom_xpos[g][2] - np.linalg.norm(rz * m.geom_size[g])
            assert h["forearm"][f, j] == pytest.approx(low, abs=1e-9)
        for i, leg in enumerate(LEGS):
            g = _geom(m, f"{leg}_paw")
            paw = d.geom_xpos[g][2] - m.geom_size[g][0]
            assert h["paw"][f, i] == pytest.approx(paw, abs=1e-9)
            foot = paw
            if leg.endswith("h"):
                t = _geom(m, f"{leg}_toes")
                foot = min(paw, d.geom_xpos[t][2] - m.geom_size[t][0])
            assert h["foot"][f, i] == pytest.approx(foot, abs=1e-9)
    # the frames differ: a swinging leg is clear of the carpet, a standing one on it
    assert np.ptp(h["forearm"][frames]) > 5e-3


def test_swing_clearance_is_the_plain_loop_over_swing_phases(walked):
    sim, tr = walked
    c = swing_clearance(tr, sim.robot, skip=0.5)
    h = heights(tr, sim.robot)
    steady = tr.t >= tr.walk_start + 0.5
    vals, peaks = [], []
    for leg in (0, 1):  # LF, RF
        run = []
        for k in range(tr.t.size + 1):
            if k < tr.t.size and steady[k] and not tr.contact[k, leg]:
                run.append(h["forearm"][k, leg])
                continue
            if len(run) >= 5:
                vals += run
                peaks.append(max(run))
            run = []
    f = c["forearm"]
    assert f["frames"] == len(vals) > 100 and f["phases"] == len(peaks) >= 8
    assert f["min_mm"] == pytest.approx(1e3 * min(vals))
    assert f["mean_mm"] == pytest.approx(1e3 * np.mean(vals))
    assert f["peak_mean_mm"] == pytest.approx(1e3 * np.mean(peaks))
    assert f["peak_min_mm"] == pytest.approx(1e3 * min(peaks))
    # the kinematic trot lifts its forearm about 14 mm per swing, its paws higher
    assert 10.0 < f["peak_mean_mm"] < 20.0
    assert c["paw_fore"]["peak_mean_mm"] > f["peak_mean_mm"]
    assert c["paw_hind"]["frames"] > 100 and c["foot_hind"]["mean_mm"] <= c["paw_hind"]["mean_mm"]


def test_swing_phases_drop_a_stance_legs_bounce():
    s = np.zeros((20, 2), bool)
    s[2:3, 0] = True  # one frame: a bounce
    s[5:12, 0] = True  # a swing
    s[15:20, 1] = True  # a swing cut by the end
    s[0:4, 1] = True
    kept = swing_phases(s, min_frames=5)
    want = np.zeros_like(s)
    want[5:12, 0] = True
    want[15:20, 1] = True
    assert np.array_equal(kept, want)
    assert np.array_equal(swing_phases(s, 1), s)


def test_matched_clearance_search_meets_the_other_gaits_clearance():
    from zmpgait.experiments.terrain_clearance import (
        _front_lift,
        flat_clearance,
        match_clearance,
    )

    tol = 0.3
    with Simulator(nthread=0) as sim:
        r = match_clearance(sim, {"low": trot(), "high": _front_lift(trot(), 23.5)},
                            tolerance=tol, max_search=6, duration=4.0)
        assert r["raised"] == "low" and r["matched"], r["search"]
        target = r["target_mm"]
        assert r["forearm_mean_mm"]["high"] == target
        assert abs(r["forearm_mean_mm"]["low"] - target) <= tol
        assert r["front_lift_mm"]["high"] == 23.5 and 20.0 < r["front_lift_mm"]["low"] <= 60.0
        assert len(r["search"]) <= 7
        # the reported clearance is that of the returned gait (deterministic trials)
        again = flat_clearance(sim, r["gaits"]["low"], 4.0)
        assert again["forearm"]["mean_mm"] == pytest.approx(r["forearm_mean_mm"]["low"])
        assert again["front_lift_mm"] == r["front_lift_mm"]["low"]
