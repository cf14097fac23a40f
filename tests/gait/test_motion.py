"""Motion files (gait/motion.py, gait/motion_file.py): a gait as 8 ms joint targets,
written and read as Tekkotsu writes and reads them, checked as the real robot needs,
played back in the simulator as the gait itself walks."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.errors import ParameterError
from zmpgait.gait.io import dump_gait
from zmpgait.gait.motion import (
    FRAME,
    OUTPUTS,
    SONY_MAX_SPEED,
    Motion,
    MotionPlayer,
    check_motion,
    motion_of_gait,
    published_joint_speeds,
    standing_pose,
)
from zmpgait.gait.motion_file import (
    embedded_gait,
    read_csv_motion,
    read_tekkotsu,
    write_csv,
    write_tekkotsu,
)
from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import preset
from zmpgait.robot.ers7 import ers7
from zmpgait.robot.kinematics import body_fk

runner = CliRunner()
ROBOT = ers7()


@pytest.fixture(scope="module")
def trot_motion():
    return motion_of_gait(preset("zmp-trot"), ROBOT, cycles=3, ramp=0.4)


def test_the_motion_ramps_from_the_standing_pose_and_back(trot_motion):
    g = preset("zmp-trot")
    stand = make_planner(g, ROBOT).joint_targets(np.zeros(1), np.zeros(1))[0]
    f = trot_motion.frames
    assert f.shape == (round((0.8 + 3 * g.timing.period) / FRAME) + 1, 12)
    np.testing.assert_allclose(f[0], stand, atol=1e-12)
    # at the end the amplitude is back to 0: the standing pose at the gait clock's end
    end = make_planner(g, ROBOT).joint_targets(np.array([(len(f) - 1) * FRAME]), np.zeros(1))
    np.testing.assert_allclose(f[-1], end[0], atol=1e-12)
    mid = len(f) // 2
    full = make_planner(g, ROBOT).joint_targets(np.array([mid * FRAME]), np.ones(1))
    np.testing.assert_allclose(f[mid], full[0], atol=1e-12)


def test_both_formats_give_back_the_same_targets(trot_motion):
    g = preset("zmp-trot")
    mot = write_tekkotsu(trot_motion, ["a comment"], g)
    lines = mot.splitlines()
    assert lines[0] == "#MSq" and lines[-1] == "#END" and "radians" in lines
    names = {ln.split("\t")[0] for ln in lines if "\t" in ln and not ln.startswith("#")}
    assert names == set(OUTPUTS) | {"setTime", "advanceTime"}
    assert {ln for ln in lines if ln.startswith("advanceTime")} == {"advanceTime\t8"}
    for text, read in ((mot, read_tekkotsu), (write_csv(trot_motion, [], g), read_csv_motion)):
        back = read(text)
        np.testing.assert_allclose(back.frames, trot_motion.frames, rtol=0, atol=1e-8)
        assert back.number("ramp_in_s") == 0.4 and back.number("cycles") == 3
        assert embedded_gait(back) == g


def test_a_motion_sequence_is_read_as_tekkotsu_reads_it():
    text = "\n".join([
        "#MSq",
        "# a comment, then the mode",
        "degrees",
        "LFr:rotor 10",              # exact name
        "LFr:elvtr~ 20",             # a trailing ~
        "LFr:kn 30",                 # a prefix, as getOutputIndex matches it
        "Fr:rotor 40 0.5",           # the left-right pair, with a weight: both fore J1
        "RFr:elvtr 0",
        "RFr:knee 0",
        "LBk:rotor 0", "LBk:elvtr 0", "LBk:knee 0", "RBk:rotor 0", "RBk:elvtr 0",
        "RBk:knee 0",
        "NECK:tilt 5",               # an ERS-7 output the model has not: left out
        "radians",
        "delay 16",                  # two frames later
        "LFr:rotor 1.0",
        "advanceTime 0x10",          # strtol base 0: 16 ms
        "RBk:knee 2.0 0",            # weight 0: the output left as it is
        "setTime 8",                 # back in time: a keyframe between
        "LFr:knee 0.0",
        "#END",
        "after the end: not read"])
    m = read_tekkotsu(text)
    assert m.frames.shape == (3, 12) and m.ignored == ("NECK:tilt",)
    deg = math.pi / 180
    np.testing.assert_allclose(m.frames[:, 0], [40 * deg, (40 * deg + 1.0) / 2, 1.0])
    np.testing.assert_allclose(m.frames[:, 1], 20 * deg)
    np.testing.assert_allclose(m.frames[:, 2], [30 * deg, 0.0, 0.0])  # held after its last
    np.testing.assert_allclose(m.frames[:, 3], 40 * deg)  # RFr:rotor, by the pair too
    np.testing.assert_allclose(m.frames[:, 11], 0.0)  # the weight-0 key changed nothing


@pytest.mark.parametrize(("text", "where", "what"), [
    ("#POS\n", ":1:1", "starts with '#MSq'"),
    ("#MSq\nradians\nLFr:rotr 0.1\n#END\n", ":3:1", "'LFr:rotr' is no ERS-7 output"),
    ("#MSq\nLFr:rotor 0.1 x\n#END\n", ":2:15", "'x'; allowed: a number"),
    ("#MSq\ndelay -8\n#END\n", ":2:7", "allowed: a delay of 0 ms or more"),
    ("#MSq\ndelay 8.5\n#END\n", ":2:7", "allowed: a whole number of milliseconds"),
    ("#MSq\nload stand.pos\n#END\n", ":2:1", "reads another file"),
    ("#MSq\nLFr:rotor 0.1\n", ":3:1", "no '#END' line"),
    ("#MSq\nLFr:rotor 0.1\n#END\n", "", "no keyframe for LFr:elvtr"),
])
def test_what_cannot_be_read_is_refused_with_its_line_and_column(text, where, what):
    with pytest.raises(ParameterError, match="m.mot" + where) as e:
        read_tekkotsu(text, "m.mot")
    assert what in str(e.value)


def test_a_table_with_a_bad_cell_is_refused_with_its_line_and_column(trot_motion):
    text = write_csv(trot_motion).splitlines()
    head = next(i for i, ln in enumerate(text) if ln.startswith("time_s"))
    row = text[head + 2].split(",")
    row[3] = "nan"
    text[head + 2] = ",".join(row)
    col = 1 + sum(len(c) + 1 for c in row[:3])
    with pytest.raises(ParameterError, match=rf"t\.csv:{head + 3}:{col}: 'nan'"):
        read_csv_motion("\n".join(text), "t.csv")
    text[head + 2] = "0.5," + ",".join(["0"] * 12)
    with pytest.raises(ParameterError, match=r"time_s 0\.5; allowed: 0\.008"):
        read_csv_motion("\n".join(text), "t.csv")


def test_the_check_finds_a_joint_limit_and_a_step_too_fast(trot_motion):
    ok = check_motion(trot_motion, ROBOT)
    assert ok.ok() and not ok.limits and not ok.fast
    f = trot_motion.frames.copy()
    f[10, 2] = 2.2  # LFr:knee past 122 degrees
    f[20, 6] += 0.5  # LBk:rotor: 0.5 rad in 8 ms = 62.5 rad/s
    c = check_motion(Motion(f), ROBOT)
    assert [x.output for x in c.limits] == ["LFr:knee"] and c.limits[0].frame == 10
    assert "2.2000 rad (126.1°) is past its limit 2.1293 rad (122.0°)" in str(c.limits[0])
    fast = {x.output: x for x in c.fast}
    assert fast["LBk:rotor"].frame in (20, 21) and fast["LBk:rotor"].value > 60
    assert not c.ok() and not c.ok(allow_fast=True)
    # the limit is the fastest step of the published walks (numpy's diff over a cycle)
    lim = published_joint_speeds()
    assert lim[0] > SONY_MAX_SPEED[0] and lim == check_motion(trot_motion, ROBOT).speed_limit


def test_the_player_is_linear_between_frames_and_stands_the_paws_level(trot_motion):
    p = MotionPlayer.of(Motion(trot_motion.frames), ROBOT)  # no header: pose from FK
    t = np.array([0.0, 0.5 * FRAME, 3 * FRAME, 1e3])
    q = p.joint_targets(t, np.ones(4))
    f = trot_motion.frames
    np.testing.assert_allclose(q, [f[0], (f[0] + f[1]) / 2, f[3], f[-1]], atol=1e-12)
    pose = standing_pose(ROBOT, f[0])
    paws = body_fk(ROBOT, f[0])
    c, s = math.cos(pose.pitch), math.sin(pose.pitch)
    z = pose.height - s * paws[:, 0] + c * paws[:, 2]
    assert z.min() == pytest.approx(0.0, abs=1e-12)
    assert (z[0] + z[1]) / 2 == pytest.approx((z[2] + z[3]) / 2, abs=1e-12)
    # the exporter's own pose: the gait's
    g = make_planner(preset("zmp-trot"), ROBOT).pose
    assert MotionPlayer.of(trot_motion, ROBOT).pose.height == pytest.approx(g.height)


@pytest.mark.e2e
def test_an_exported_gait_walks_as_the_gait(tmp_path):
    mot, csv_ = tmp_path / "g.mot", tmp_path / "g.csv"
    r = runner.invoke(app, ["export", "--preset", "zmp-trot", "--out", str(mot)])
    assert r.exit_code == 0, r.output
    assert mot.read_text().startswith("#MSq") and "wrote" in r.output
    r = runner.invoke(app, ["export", "--preset", "zmp-trot", "--format", "csv",
                            "--out", str(csv_)])
    assert r.exit_code == 0, r.output
    ref = runner.invoke(app, ["walk", "--preset", "zmp-trot", "--json"])
    want = json.loads(ref.stdout.strip().splitlines()[-1])
    for f in (mot, csv_):
        r = runner.invoke(app, ["walk", "--motion", str(f), "--json"])
        assert r.exit_code == 0, r.output
        got = json.loads(r.stdout.strip().splitlines()[-1])
        assert got["speed_mm_s"] == pytest.approx(want["speed_mm_s"], rel=0.01)
        assert got["fell"] == want["fell"] and got["valid"] == want["valid"]
        assert got["planner"] == "motion"


def test_a_gait_past_the_speed_limit_is_refused_unless_allowed(tmp_path):
    g = preset("runswift-skelliptical").replace(**{"timing.period": 0.28})
    gf = tmp_path / "fast.toml"
    gf.write_text(dump_gait(g))
    out = tmp_path / "fast.mot"
    r = runner.invoke(app, ["export", str(gf), "--out", str(out), "--cycles", "4"])
    assert r.exit_code == 2 and not out.exists()
    assert "LBk:rotor from frame" in r.output and "times the 21.9 rad/s allowed" in r.output
    assert "Traceback" not in r.output
    r = runner.invoke(app, ["export", str(gf), "--out", str(out), "--cycles", "4",
                            "--allow-fast"])
    assert r.exit_code == 0, r.output
    assert "warning: LBk:rotor" in r.output and "written with --allow-fast" in out.read_text()


@pytest.mark.parametrize(("args", "message"), [
    (["--preset", "trot"], "--out FILE is needed"),
    (["--out", "x.mot"], "give a gait file or --preset NAME"),
    (["--preset", "trot", "--out", "x.mot", "--format", "xml"], "--format = 'xml'; allowed"),
    (["--preset", "trot", "--out", "x.mot", "--cycles", "0"], "--cycles = 0; allowed"),
])
def test_export_refuses_bad_options_on_one_line(tmp_path, args, message):
    r = runner.invoke(app, ["export", *args], catch_exceptions=False)
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output
