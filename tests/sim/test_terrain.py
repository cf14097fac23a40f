"""Stick fields: layouts, models, per-trial worlds, flat controls, lane rules, intervals."""

import dataclasses

import numpy as np
import pytest

from tests.measure.test_metrics import synthetic
from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import trot
from zmpgait.sim.terrain import (
    PARK_X,
    RULES,
    StickField,
    TrunkPath,
    crossing,
    deviation,
    offsets,
    stick_layout,
    wilson_interval,
)
from zmpgait.sim.trial import Simulator, TrialConfig
from zmpgait.sim.world import World, build_model


def test_layouts_are_seeded_inside_the_field_and_fixed_in_size():
    field = StickField()
    a, b, c = stick_layout(field, 1), stick_layout(field, 1), stick_layout(field, 2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.shape == (field.max_sticks, 5)
    used = a[:, 0] != PARK_X
    assert used.sum() > 5
    assert np.all((a[used, 0] >= field.start * 1e-3) & (a[used, 0] <= field.end * 1e-3))
    assert np.all(np.abs(a[used, 2]) <= np.radians(field.yaw) + 1e-12)
    assert np.all(np.abs(a[used, 1]) <= field.lateral * 1e-3 + 1e-12)


def test_sparse_to_dense_gets_denser():
    field = StickField(mode="sparse-to-dense", spacing_jitter=0.0)
    x = stick_layout(field, 0)[:, 0]
    gaps = np.diff(np.sort(x[x != PARK_X]))
    assert gaps[0] > 3 * gaps[-1]  # from 2x down to 0.5x the mean spacing


def test_bad_field_values_are_refused():
    with pytest.raises(ValueError, match=r"sticks\.diameter = 100"):
        StickField(diameter=100.0)
    with pytest.raises(ValueError, match="max_sticks = 5 is too few"):
        StickField(max_sticks=5)
    with pytest.raises(ValueError, match=r"sticks\.mode"):
        StickField(mode="random")


def test_per_trial_worlds_equal_their_own_simulator():
    base = World(sticks=StickField())
    w3 = dataclasses.replace(base, terrain_seed=3)
    assert build_model(world=w3).ngeom == build_model(world=base).ngeom
    cfg = TrialConfig(duration=3.0)
    with Simulator(world=base, nthread=0) as sim:
        batch = sim.run([make_planner(trot(), sim.robot)], cfg, [0], worlds=[w3])[0]
    with Simulator(world=w3, nthread=0) as own:
        alone = own.run_one(make_planner(trot(), own.robot), cfg)
    assert np.array_equal(batch.qpos, alone.qpos)
    with Simulator(world=World(), nthread=0) as flat:
        assert not np.array_equal(flat.run_one(make_planner(trot(), flat.robot), cfg).qpos,
                                  alone.qpos)
        with pytest.raises(ValueError, match="same max_sticks"):
            flat.run([make_planner(trot(), flat.robot)], cfg, [0], worlds=[w3])


def test_crossing_outcomes_on_known_paths():
    field = StickField(start=600.0, extent=1000.0)
    across = crossing(synthetic(v=0.3, total=8.0, walk_start=0.5), field)
    assert across.full and across.progress == 1.0 and across.stopped_by == ""
    # drifting sideways at 20 degrees leaves a 0.25 m lane near x = 0.69 m
    drift = crossing(synthetic(v=0.3, angle_deg=20.0, total=8.0, walk_start=0.5), field)
    assert drift.stopped_by == "left the lane" and not drift.full
    assert drift.progress == pytest.approx((0.25 / np.tan(np.radians(20)) - 0.6) / 1.0, abs=0.01)
    # falls at 4.5 s, having reached x = 0.3 * (4.5 - 0.5) = 1.2 m: 60 % across
    half = crossing(synthetic(v=0.3, total=6.0, walk_start=0.5), field, fall_time=4.5)
    assert half.partial and half.stopped_by == "fell"
    assert half.progress == pytest.approx(0.6, abs=0.005)
    early = crossing(synthetic(v=0.3, total=8.0, walk_start=0.5), field, fall_time=2.0)
    assert early.stopped_by == "fell" and not early.full and not early.partial


def test_wilson_interval_matches_the_textbook_formula():
    k, n, z = 16, 30, 1.959964
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    np.testing.assert_allclose(wilson_interval(k, n), (centre - half, centre + half), atol=1e-6)
    assert wilson_interval(0, 30)[0] == 0.0 and wilson_interval(30, 30)[1] == 1.0


# -- flat-ground controls and the lane rules ------------------------------------

def _path(x, y, yaw=None, dt=0.008):
    """A TrunkPath through the points (x, y) [m], heading ``yaw`` [rad] (default 0)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    return TrunkPath(t=np.arange(1, len(x) + 1) * dt,
                     trunk_pos=np.column_stack([x, y, np.full(len(x), 0.11)]),
                     yaw=np.zeros(len(x)) if yaw is None else np.asarray(yaw, float))


def test_flat_control_is_the_plain_carpet_in_the_fields_model():
    cfg = TrialConfig(duration=2.0, start_yaw_deg=1.0, start_joint_deg=0.5)
    field = StickField(extent=400.0)
    runs = {}
    for name, world in (("plain", World()),
                        ("fixed", World(sticks=field, sticks_parked=True)),
                        ("loose", World(sticks=dataclasses.replace(field, loose=True),
                                        sticks_parked=True))):
        with Simulator(world=world, nthread=0) as sim:
            runs[name] = sim.run([make_planner(trot(), sim.robot)], cfg, [7])[0]
    plain = runs["plain"].trunk_pos
    # parked fixed sticks are static geoms far away: the very same trajectory
    assert np.array_equal(runs["fixed"].trunk_pos, plain)
    assert np.array_equal(runs["fixed"].qpos, runs["plain"].qpos)
    # parked loose sticks sleep, but their free joints change the solver's
    # sizes (nv) and so its stopping point: equal to well under a micrometre
    np.testing.assert_allclose(runs["loose"].trunk_pos, plain, rtol=0, atol=1e-6)
    assert runs["loose"].qpos.shape == runs["plain"].qpos.shape  # the robot's 19 only
    # every seed gets the same control world
    parked = stick_layout(field, 1, parked=True)
    assert np.array_equal(parked, stick_layout(field, 2, parked=True))
    assert np.all(parked[:, 0] == PARK_X)


def test_relative_lane_forgives_the_gaits_own_drift():
    field = StickField(start=600.0, extent=1000.0)
    x = np.linspace(0.0, 2.0, 1000)
    drift = np.tan(np.radians(20.0)) * x  # 20 degrees off the line, like its control
    trial, control = _path(x, drift + 0.01), _path(x, drift)
    assert crossing(trial, field).stopped_by == "left the lane"
    rel = crossing(trial, field, rule="relative", reference=control)
    assert rel.full and rel.stopped_by == ""
    # a trial that walks straight while its control drifts leaves the relative lane
    # where the two are 0.25 m apart: x = 0.25 / tan(20 deg) = 0.687 m
    straight = crossing(_path(x, np.zeros_like(x)), field, rule="relative", reference=control)
    assert straight.stopped_by == "left the lane"
    assert straight.progress == pytest.approx((0.687 - 0.6) / 1.0, abs=0.01)
    # a fall fails every rule
    for rule in RULES:
        c = crossing(trial, field, fall_time=2.0, rule=rule, reference=control)
        assert c.stopped_by == "fell" and not c.full
    with pytest.raises(ValueError, match="needs the flat-ground control"):
        crossing(trial, field, rule="relative")
    with pytest.raises(ValueError, match="allowed: absolute, relative, heading"):
        crossing(trial, field, rule="sideways", reference=control)


def test_the_control_is_looked_up_by_how_far_along_it_is():
    field = StickField(start=600.0, extent=1000.0)
    # the control steps back 5 cm at x = 1 m and comes forward again, 0.1 m to the left
    xc = np.concatenate([np.linspace(0, 1.0, 500), np.linspace(1.0, 0.95, 20),
                         np.linspace(0.95, 2.0, 500)])
    control = _path(xc, np.full_like(xc, 0.1))
    x = np.linspace(0, 2.0, 800)
    off = offsets(_path(x, np.zeros_like(x)), control, field)
    np.testing.assert_allclose(off.lateral, -0.1, atol=1e-12)
    lateral, heading = deviation(_path(x, np.zeros_like(x)), control, field)
    assert lateral == pytest.approx(0.1) and heading == pytest.approx(0.0)


def test_heading_rule_counts_the_turn_over_the_field_beyond_the_controls():
    field = StickField(start=600.0, extent=1000.0)
    x = np.linspace(0.0, 2.0, 1000)
    swing = np.radians(5.0) * np.sin(2 * np.pi * x / 0.1)  # the stride's yaw swing
    control = _path(x, np.zeros_like(x), yaw=np.radians(10.0) * x + swing)
    # turns 30 degrees more than its control over the field, linearly in x
    extra = np.radians(30.0) * np.clip((x - 0.6) / 1.0, 0.0, 1.0)
    turner = _path(x, np.zeros_like(x), yaw=np.radians(10.0) * x + extra)
    c = crossing(turner, field, rule="heading", reference=control, heading_bound_deg=20.0,
                 window=0.1 / (x[1] - x[0]) * 0.008)
    assert c.stopped_by == "turned"
    assert c.progress == pytest.approx(20.0 / 30.0, abs=0.03)
    assert crossing(turner, field, rule="heading", reference=control,
                    heading_bound_deg=35.0).full
    _, heading = deviation(turner, control, field, window=0.1 / (x[1] - x[0]) * 0.008)
    # averaging over the window (±5 cm of path here) rounds the turn's two kinks
    # off by 30° x 0.05 / 4 each
    assert heading == pytest.approx(30.0 - 2 * 30.0 * 0.05 / 4, abs=0.05)
    # before the field, no heading counts
    assert np.all(offsets(turner, control, field).heading[x < 0.6] == 0.0)


def test_crossings_with_controls_on_fixed_and_loose_sticks():
    from zmpgait.experiments.terrain import TerrainConfig, cross_field
    from zmpgait.experiments.terrain_format import format_tables

    cfg = TerrainConfig(trials=2)
    field = StickField(extent=300.0)
    controls = {}
    rows = {}
    for kind in ("fixed", "loose"):
        f = dataclasses.replace(field, loose=kind == "loose")
        with Simulator(world=World(sticks=f)) as sim:
            rows[kind] = cross_field(sim, trot(), f, 300.0, 2, cfg, controls=controls)
        assert len(controls) == 2  # run once, with the fixed sticks, and kept
    for kind, row in rows.items():
        assert row["trials"] == 2 and set(row["rules"]) == set(RULES)
        assert row["full"] == row["rules"]["absolute"]["full"]
        assert row["controls"]["trials"] == 2 and 0 <= row["controls"]["left_lane"] <= 2
        for o in row["outcomes"]:
            assert set(o["rules"]) == set(RULES)
            assert o["lateral_from_control_m"] >= 0.0
            assert abs(o["heading_from_control_deg"]) < 90.0
            assert ("sticks_moved" in o) == (kind == "loose")
    assert rows["fixed"]["controls"] == rows["loose"]["controls"]
    result = {"config": dataclasses.asdict(cfg), "gaits": {"kinematic": {
        "table1": [{"speed_mm_s": 300.0, "measured_on_flat_mm_s": 301.0, "sticks": k, **r}
                   for k, r in rows.items()], "sparse_to_dense": []}}}
    md = format_tables(result)
    assert "| kinematic | 300 mm/s (flat: 301) | loose | 2 |" in md
    assert "relative lane" in md and "flat controls out of lane" in md
    assert "12/16 | 40.0 %" in md


def test_bad_terrain_settings_are_refused():
    from typer.testing import CliRunner

    from zmpgait.cli import app
    from zmpgait.experiments.terrain import TerrainConfig

    with pytest.raises(ValueError, match=r"'wooden' is not a stick kind; allowed: fixed, loose"):
        TerrainConfig(sticks=("fixed", "wooden"))
    with pytest.raises(ValueError, match=r"terrain\.sticks is empty"):
        TerrainConfig(sticks=())
    with pytest.raises(ValueError, match=r"terrain\.heading_bound_deg = 0"):
        TerrainConfig(heading_bound_deg=0.0)
    with pytest.raises(ValueError, match=r"sticks\.density = 50"):
        StickField(density=50.0)
    res = CliRunner().invoke(app, ["experiment", "terrain", "--sticks", "fixed,wooden"])
    assert res.exit_code == 2
    assert "--sticks: 'wooden' is not a stick kind; allowed: fixed, loose" in res.output
    assert "Traceback" not in res.output


def test_loose_sticks_are_table_1s_main_rows_and_fixed_a_sensitivity_row(tmp_path):
    from zmpgait.experiments.terrain import TerrainConfig, run_terrain
    from zmpgait.experiments.verdicts import terrain_claim
    from zmpgait.gait.presets import zmp_trot

    assert TerrainConfig().sticks == ("loose", "fixed")
    cfg = TerrainConfig(speeds=(300.0,), trials=1, diameters=(), sparse_to_dense=False,
                        sticks=("fixed", "loose"), field=StickField(extent=300.0),
                        matched_clearance=True, clearance_duration=3.0, clearance_search=2)
    r = run_terrain({"zmp": zmp_trot(), "kinematic": trot()}, cfg, tmp_path)
    for g in r["gaits"].values():
        assert [(row["sticks"], row["role"]) for row in g["table1"]] == [
            ("loose", "main"), ("fixed", "sensitivity")]
        (c,) = g["clearance"]
        # both trots lift 20 mm; the swinging forearm clears the carpet by millimetres
        assert c["front_lift_mm"] == 20.0 and c["forearm"]["frames"] > 50
        assert 0.5 < c["forearm"]["mean_mm"] < 20.0 < c["paw_fore"]["peak_mean_mm"] + 10.0
        (m,) = g["matched_clearance"]
        assert m["sticks"] == "loose" and m["role"] == "matched clearance" and m["trials"] == 1
    (s,) = r["matched_clearance"]
    low = s["raised"]
    # raised from the trots' 20 mm, or already matched there
    assert s["front_lift_mm"][low] >= 20.0 and len(s["search"]) <= 3
    # the gait left as it was keeps its own loose row
    high = next(n for n in r["gaits"] if n != low)
    assert (r["gaits"][high]["matched_clearance"][0]["outcomes"]
            == r["gaits"][high]["table1"][0]["outcomes"])
    md = (tmp_path / "terrain.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith(("| zmp |", "| kinematic |"))]
    labels = [line.split(" | ")[2] for line in rows[:6]]
    assert labels[:4] == ["loose", "loose", "fixed sticks (sensitivity)",
                          "fixed sticks (sensitivity)"]
    lifts = s["front_lift_mm"]
    assert labels[4] == (f"loose, at matched forearm clearance, front lift "
                         f"{lifts['zmp']:.0f} vs {lifts['kinematic']:.0f} mm")
    assert "## Swing clearance on flat carpet" in md
    claim = terrain_claim(r)
    assert "loose" in claim.ours and "fixed" not in claim.ours
    assert "fixed sticks (sensitivity)" in claim.why and "matched forearm clearance" in claim.why


def test_table_1_verdict_reads_the_loose_rows():
    from zmpgait.experiments.verdicts import terrain_claim

    def rows(cells):
        out = {"zmp": [], "kinematic": []}
        for sticks, (z, k) in cells:
            for g, full in (("zmp", z), ("kinematic", k)):
                out[g].append({"speed_mm_s": 300.0, "sticks": sticks, "trials": 30,
                               "rules": {r: {"full": full, "partial": 0}
                                         for r in ("absolute", "relative")}})
        return {"gaits": {g: {"table1": r} for g, r in out.items()}}

    # the paper's 300 mm/s figures cannot separate the gaits with 30 trials each
    c = terrain_claim(rows([("loose", (16, 12)), ("fixed", (5, 25))]))
    assert c.verdict == "undecided" and "fixed sticks (sensitivity): disagrees" in c.why
    c = terrain_claim(rows([("fixed", (5, 25)), ("loose", (25, 5))]))
    assert c.verdict == "agrees" and "300 mm/s loose absolute: +67 pts" in c.ours
    # an old file with fixed rows only is judged on them, and says so
    c = terrain_claim(rows([("fixed", (5, 25))]))
    assert c.verdict == "disagrees" and "no loose rows" in c.why
