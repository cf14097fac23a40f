"""The ERS-7's visual meshes: well formed, where the robot is, visual only, and
without any effect on the physics (bit for bit) or on the cost of a step."""

import dataclasses
import time
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import preset
from zmpgait.measure.metrics import measure
from zmpgait.robot import meshes
from zmpgait.robot.ers7 import FOREARM, MM, ers7
from zmpgait.robot.mjcf import HIDDEN_GROUP, VISUAL_GROUP
from zmpgait.sim import trial
from zmpgait.sim.trial import Simulator, TrialConfig
from zmpgait.sim.world import build_model, scene_xml


def _without_meshes(xml: str) -> mujoco.MjModel:
    """The model of ``xml`` with every mesh geom, mesh and material of the robot taken out."""
    root = ET.fromstring(xml)
    for parent in root.iter():
        for child in list(parent):
            if (child.tag == "geom" and child.get("type") == "mesh") or (
                    parent.tag == "asset" and child.get("name") in meshes.MATERIALS) or (
                    parent.tag == "asset" and child.tag == "mesh"):
                parent.remove(child)
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def test_meshes_are_closed_outward_on_the_grid_and_deterministic(robot):
    got = meshes.ers7_meshes(robot)
    assert set(got) == {p.mesh for p in meshes.visual_parts(robot)}
    again = meshes.ers7_meshes.__wrapped__(robot)  # computed afresh, not the cached one
    for name, m in got.items():
        assert m.is_closed(), name
        assert m.volume() > 0, name  # faces wind outward
        np.testing.assert_array_equal(np.round(m.vertices / meshes.GRID) * meshes.GRID,
                                      m.vertices)
        np.testing.assert_array_equal(again[name].vertices, m.vertices)
        np.testing.assert_array_equal(again[name].faces, m.faces)
    # a mesh with a face turned inward is caught
    bad = got["tail"]
    flipped = dataclasses.replace(bad, faces=np.concatenate([bad.faces[:1, ::-1], bad.faces[1:]]))
    assert not flipped.is_closed()


def test_meshes_follow_the_published_shapes(robot):
    """Against the numbers the meshes are drawn from: the trunk spans the Webots
    body mesh's extent, the forearm reaches down as far as its collision ellipsoid
    (so that the visible forearm touches the carpet when the collision shape does)."""
    got = meshes.ers7_meshes(robot)
    lo, hi = got["trunk"].vertices.min(axis=0), got["trunk"].vertices.max(axis=0)
    np.testing.assert_allclose(lo, np.array([-117, -50, -53]) * MM, atol=0.5 * MM)
    np.testing.assert_allclose(hi, np.array([114, 50, 60]) * MM, atol=0.5 * MM)
    v = got["fore_shank"].vertices
    bottom = FOREARM.pos[2] - FOREARM.size[2]  # the ellipsoid's lowest point [m]
    assert abs(v[:, 2].min() - bottom) < 1 * MM
    back = FOREARM.pos[0] - FOREARM.size[0]  # its rear, rUNSWift's cowl
    assert 0 < back - v[:, 0].min() < 2 * MM  # covers it, by under 2 mm


def test_inline_and_obj_meshes_compile_to_the_same_arrays(tmp_path, robot):
    paths = meshes.write_meshes(tmp_path, robot)
    got = meshes.ers7_meshes(robot)
    texts = meshes.mesh_texts(robot)
    inline = "".join(f'<mesh name="{n}" vertex="{v}" face="{f}"/>' for n, (v, f) in texts.items())
    files = "".join(f'<mesh name="{n}" file="{meshes.mesh_file(n)}"/>' for n in got)
    body = "".join(f'<geom type="mesh" mesh="{n}"/>' for n in got)
    a, b = (mujoco.MjModel.from_xml_string(
        f'<mujoco><compiler meshdir="{tmp_path}"/><asset>{x}</asset>'
        f'<worldbody><body>{body}</body></worldbody></mujoco>') for x in (inline, files))
    assert len(paths) == a.nmesh == len(got)
    for k in ("mesh_vert", "mesh_face", "mesh_normal", "mesh_pos", "mesh_quat", "geom_aabb"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert a.nmeshvert == sum(len(m.vertices) for m in got.values())


def test_meshes_are_visual_only():
    m = build_model()
    mesh = m.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    assert mesh.sum() == 23  # 7 on the trunk and head, 4 per leg
    assert (m.geom_contype[mesh] == 0).all() and (m.geom_conaffinity[mesh] == 0).all()
    assert (m.geom_group[mesh] == VISUAL_GROUP).all()
    robot = (m.body_rootid[m.geom_bodyid] == m.body("trunk").id)
    # every other robot geom collides and is hidden; renders draw the meshes only
    assert (m.geom_group[robot & ~mesh] == HIDDEN_GROUP).all()
    assert (m.geom_contype[robot & ~mesh] != 0).all()
    assert (m.site_group == HIDDEN_GROUP).all()
    # no mass from the meshes: the bodies' masses and inertias are the description's
    bare = _without_meshes(scene_xml())
    np.testing.assert_array_equal(m.body_mass, bare.body_mass)
    np.testing.assert_array_equal(m.body_inertia, bare.body_inertia)
    np.testing.assert_array_equal(m.body_ipos, bare.body_ipos)


def test_trials_are_bit_identical_without_the_meshes(monkeypatch):
    """The same trials on the model and on the model stripped of its meshes (and
    materials): every trace array and every metric equal to the last bit."""
    bare = _without_meshes(scene_xml())
    cfg = TrialConfig(settle=0.3, ramp=0.2, duration=0.8, start_yaw_deg=2.0, start_joint_deg=1.0)
    gaits = [preset(n) for n in ("trot", "runswift-fastforward-f82")]  # paws; forearms
    with Simulator(nthread=0) as with_meshes:
        a = [with_meshes.run_one(make_planner(g, with_meshes.robot), cfg) for g in gaits]
    monkeypatch.setattr(trial, "build_model", lambda robot, world: bare)
    with Simulator(nthread=0) as without:
        assert without.model.ngeom == with_meshes.model.ngeom - 23
        b = [without.run_one(make_planner(g, without.robot), cfg) for g in gaits]
    for g, x, y in zip(gaits, a, b, strict=True):
        for f in dataclasses.fields(x):
            u, v = getattr(x, f.name), getattr(y, f.name)
            if isinstance(u, np.ndarray):
                assert np.array_equal(u, v), (g.name, f.name)
        # every metric and fitness term: repr round-trips floats, and a term the
        # short trial cannot measure (NaN) reads the same on both
        assert repr(measure(x, g.timing.period)) == repr(measure(y, g.timing.period))


def step_times(models: list[mujoco.MjModel], steps: int = 1000,
               repeats: int = 15) -> np.ndarray:
    """Wall time of one mj_step [s], ``(repeats, len(models))``: each model dropped
    from 0.15 m and stepped ``steps`` times, the models taking turns."""
    datas = [mujoco.MjData(m) for m in models]
    out = np.empty((repeats, len(models)))
    for r in range(repeats):
        for i, (m, d) in enumerate(zip(models, datas, strict=True)):
            mujoco.mj_resetData(m, d)
            d.qpos[2] = 0.15
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, steps)
            out[r, i] = (time.perf_counter() - t0) / steps
    return out


@pytest.mark.slow
def test_meshes_cost_a_step_what_any_visual_geom_does():
    """A step pays for a visual geom's pose (about 45 ns each), not for its mesh:
    the model with its 23 mesh geoms steps as fast as the same model with 23
    small visual spheres in their place (within 3 %), and within 8 % of the model
    with no visual geom at all (the fastest of interleaved repeats: other load on
    the machine only slows)."""
    xml = scene_xml()
    root = ET.fromstring(xml)
    for g in root.iter("geom"):
        if g.get("type") == "mesh":
            del g.attrib["mesh"], g.attrib["material"]
            g.set("type", "sphere")
            g.set("size", "0.01")
    spheres = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    t = step_times([mujoco.MjModel.from_xml_string(xml), spheres, _without_meshes(xml)])
    fastest = t.min(axis=0)
    assert fastest[0] / fastest[1] < 1.03, fastest
    assert fastest[0] / fastest[2] < 1.08, fastest


def test_meshes_are_made_once_per_description(robot):
    assert meshes.ers7_meshes(robot) is meshes.ers7_meshes(ers7())  # cached per description
