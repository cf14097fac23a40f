"""The model folder ``zmpgait model`` writes, laid out as in MuJoCo Menagerie.

- ``ers7.xml``: the robot alone (Menagerie's ``<robot>.xml``), with a
  ``home`` keyframe: the standing pose a trial settles in; its visual meshes
  are files in ``assets/`` (``<compiler meshdir="assets"/>``).
- ``scene.xml``: ``<include file="ers7.xml"/>`` and the world only (floor,
  light, sky, visual settings), with a ``<statistic>`` that frames the robot.
- ``assets/``: the visual meshes, OBJ (:mod:`zmpgait.robot.meshes`).
- ``ers7.png``: a thumbnail, the robot on white (:mod:`zmpgait.outputs.render.thumbnail`).
- ``README.md``: what the model is, where its numbers come from, how to view it;
- ``CHANGELOG.md``: the model's changes;
- ``LICENSE``: zmpgait's (Apache-2.0).

Both XML files are cut out of the one element the simulation compiles
(:func:`zmpgait.sim.world.scene_mjcf`): the parts :func:`zmpgait.robot.mjcf.robot_mjcf`
makes go to ``ers7.xml`` (as the world set them: the casing's friction on the
carpet, the tracking camera on the trunk), everything else to ``scene.xml``;
the meshes the simulation carries inline are written to files with the same
numbers; so the folder compiles to the simulation's model and cannot drift from it.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from zmpgait.gait.params import GaitParams, ParameterError
from zmpgait.io.safefs import check_folder, make_folder, write_bytes, write_text
from zmpgait.robot.ers7 import JOINTS, LEGS, RobotDescription, ers7
from zmpgait.robot.meshes import MESH_DIR, ers7_meshes, mesh_file
from zmpgait.robot.mjcf import robot_mjcf, to_xml
from zmpgait.sim.world import World, carpet, scene_mjcf

HOME_KEY = "home"
"""Name of the standing keyframe."""
ROBOT_FILE = "ers7.xml"
SCENE_FILE = "scene.xml"
README_FILE = "README.md"
LICENSE_FILE = "LICENSE"
CHANGELOG_FILE = "CHANGELOG.md"
THUMBNAIL_FILE = "ers7.png"


def package_license() -> str | None:
    """The text of zmpgait's LICENSE: from the installed package's metadata
    (``licenses/LICENSE``), or from the checkout it runs from; None if neither
    has it (the folder's README still names the license)."""
    import importlib.metadata

    import zmpgait

    try:
        text = importlib.metadata.distribution("zmpgait").read_text(f"licenses/{LICENSE_FILE}")
    except importlib.metadata.PackageNotFoundError:
        text = None
    if text:
        return text
    checkout = Path(zmpgait.__file__).resolve().parents[2] / LICENSE_FILE
    return checkout.read_text(encoding="utf-8") if checkout.is_file() else None


@dataclass(frozen=True)
class ModelFolder:
    """The documents of a model folder, as text; ``robot_inline`` is ``robot_xml``
    with its meshes inline (the thumbnail's)."""

    robot_xml: str
    scene_xml: str
    readme: str
    changelog: str
    robot_inline: str


def standing_pose(robot: RobotDescription | None = None, gait: GaitParams | None = None,
                  world: World | None = None) -> tuple[NDArray, NDArray]:
    """The pose a trial starts from, ``(qpos (nq_robot,), ctrl (nu,))``.

    Exactly what :meth:`zmpgait.sim.trial.Simulator.initial_state` sets for
    ``gait`` (default: the default preset of ``zmpgait walk``) with the default
    trial: trunk at the gait's height plus 1 mm, pitched by its trunk pitch,
    joints and servo targets at the first motion frame's targets (the settle
    phase holds them).
    """
    from zmpgait.gait.planners import make_planner
    from zmpgait.gait.presets import DEFAULT_PRESET, preset
    from zmpgait.sim.trial import Simulator, TrialConfig

    gait = gait or preset(DEFAULT_PRESET["kinematic"])
    with Simulator(robot, world, nthread=0) as sim:
        planner = make_planner(gait, sim.robot)
        cfg = TrialConfig()
        q_stand = sim.controls(planner, cfg)[0]
        state = sim.initial_state(planner, q_stand, cfg)
        d = mujoco.MjData(sim.model)
        mujoco.mj_setState(sim.model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        # The rollout's controls are the frame targets, not part of the state.
        return d.qpos[:sim.robot_nq].copy(), np.array(q_stand, dtype=float)


def statistic(model: mujoco.MjModel, qpos: NDArray) -> tuple[NDArray, float]:
    """``(center [m], extent [m])`` of the robot in pose ``qpos``: the centre of
    the box around its geoms' bounding spheres and that box's diagonal, rounded
    to millimetres. ``mujoco.viewer`` looks at ``center`` from 1.5 ``extent``.

    The robot is the tree of the ``trunk`` body (world geoms are left out);
    ``qpos`` may hold the robot's coordinates only (the first ones).
    """
    d = mujoco.MjData(model)
    d.qpos[:len(qpos)] = qpos
    mujoco.mj_kinematics(model, d)
    root = model.body_rootid[model.body("trunk").id]
    mine = model.body_rootid[model.geom_bodyid] == root
    r = model.geom_rbound[mine, None]
    pos = d.geom_xpos[mine]
    lo, hi = (pos - r).min(axis=0), (pos + r).max(axis=0)
    return np.round((lo + hi) / 2, 3), round(float(np.linalg.norm(hi - lo)), 3)


def _fmt(values: NDArray) -> str:
    return " ".join(f"{float(v):.8g}" for v in values)


def split_scene(scene: ET.Element, robot: RobotDescription) -> tuple[ET.Element, ET.Element]:
    """``(robot document, world document)`` of a scene element.

    The robot document holds the top-level sections :func:`robot_mjcf` makes
    (compiler, option, default, its asset of meshes and materials, actuator,
    sensor) and its bodies in the world body, as they are in ``scene``; the
    world document holds the rest (visual, the world's asset, lights, floor,
    ...), after an ``<include>`` of the robot file.
    """
    own = robot_mjcf(robot)
    own_tags = {child.tag for child in own}
    own_assets = {a.get("name") for a in own.iterfind("asset/*")}
    own_bodies = {b.get("name") for b in own.iterfind("worldbody/body")}
    robot_doc = ET.Element("mujoco", model=robot.name)
    world_doc = ET.Element("mujoco", model=f"{robot.name} scene")
    ET.SubElement(world_doc, "include", file=ROBOT_FILE)
    for child in scene:
        if child.tag == "worldbody":
            mine = ET.SubElement(robot_doc, "worldbody")
            theirs = ET.Element("worldbody")
            for item in child:
                is_robot = item.tag == "body" and item.get("name") in own_bodies
                (mine if is_robot else theirs).append(item)
            if len(theirs):
                world_doc.append(theirs)
        elif child.tag == "asset":
            ours = all(a.get("name") in own_assets for a in child)
            (robot_doc if ours else world_doc).append(child)
        elif child.tag in own_tags:
            robot_doc.append(child)
        else:
            world_doc.append(child)
    return robot_doc, world_doc


def model_folder(robot: RobotDescription | None = None, world: World | None = None,
                 gait: GaitParams | None = None) -> ModelFolder:
    """The texts of ``ers7.xml``, ``scene.xml``, ``README.md`` and ``CHANGELOG.md``.

    Raises:
        ParameterError: a world with sticks (the folder is the flat carpet).
    """
    robot = robot or ers7()
    world = world or carpet()
    if world.sticks is not None:
        raise ParameterError("the model folder holds the flat carpet; a world with sticks "
                             "is not exported")
    qpos, ctrl = standing_pose(robot, gait, world)
    robot_doc, world_doc = split_scene(scene_mjcf(robot, world), robot)
    keyframe = ET.SubElement(robot_doc, "keyframe")
    ET.SubElement(keyframe, "key", name=HOME_KEY, qpos=_fmt(qpos), ctrl=_fmt(ctrl))
    alone = mujoco.MjModel.from_xml_string(to_xml(robot_doc))
    center, extent = statistic(alone, qpos)
    world_doc.insert(1, ET.Element("statistic", center=_fmt(center), extent=f"{extent:g}"))
    from zmpgait import __version__

    note = (f" Generated by `zmpgait model` (zmpgait {__version__}) from "
            "src/zmpgait/robot/mjcf.py and src/zmpgait/sim/world.py; edit those, not this file. ")
    robot_doc.insert(0, ET.Comment(note))
    world_doc.insert(0, ET.Comment(note))
    inline = to_xml(robot_doc)
    compiler = robot_doc.find("compiler")
    assert compiler is not None
    compiler.set("meshdir", MESH_DIR)
    for mesh in robot_doc.iterfind("asset/mesh"):  # the same numbers, from files
        for key in ("vertex", "face"):
            del mesh.attrib[key]
        mesh.set("file", mesh_file(mesh.get("name", "")))
    robot_xml, scene_xml = to_xml(robot_doc) + "\n", to_xml(world_doc) + "\n"
    return ModelFolder(robot_xml, scene_xml, _readme(robot, world, alone, qpos, center, extent),
                       _changelog(), inline)


def write_model_folder(out: str | Path, robot: RobotDescription | None = None,
                       world: World | None = None, thumbnail: bool = True) -> list[Path]:
    """Write ``ers7.xml``, ``scene.xml``, ``assets/``, ``README.md``, ``CHANGELOG.md``,
    ``LICENSE`` and (``thumbnail``) ``ers7.png`` into the folder ``out``.

    The thumbnail needs an offscreen OpenGL backend; where none works the rest
    is written and a :class:`RuntimeWarning` says why the thumbnail is missing.

    ``out`` is a new or empty folder, or a model folder (recognised by its
    ``ers7.xml``, which says ``zmpgait model`` generated it: the folder, meant to be
    handed on as Menagerie's are, carries no marker file of its own).

    Raises:
        ParameterError: ``out`` is an existing file.
        UnsafeWrite: ``out`` holds files that are not a model folder's (named).
        OSError: the folder cannot be made or written (one-line message).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out} is a file; a folder is expected")
    check_folder(out, "model", older=_older_model)
    robot = robot or ers7()
    folder = model_folder(robot, world)
    files = [(out / ROBOT_FILE, folder.robot_xml), (out / SCENE_FILE, folder.scene_xml),
             (out / README_FILE, folder.readme), (out / CHANGELOG_FILE, folder.changelog)]
    files += [(out / MESH_DIR / mesh_file(name), mesh.obj_text())
              for name, mesh in ers7_meshes(robot).items()]
    license_text = package_license()
    if license_text is not None:
        files.append((out / LICENSE_FILE, license_text))
    try:
        make_folder(out)
        make_folder(out / MESH_DIR)
        for path, text in files:
            write_text(path, text)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise OSError(f"cannot write the model folder {out}: {reason}"
                      + (f" ({exc.filename})" if exc.filename else "")) from None
    written = [path for path, _ in files]
    if thumbnail:
        from zmpgait.outputs.render.thumbnail import render_thumbnail
        from zmpgait.outputs.render.video import VideoError

        try:
            png = render_thumbnail(ET.fromstring(folder.robot_inline))
        except VideoError as exc:
            warnings.warn(f"no thumbnail {out / THUMBNAIL_FILE}: {exc}", RuntimeWarning,
                          stacklevel=2)
        else:
            written.append(write_bytes(out / THUMBNAIL_FILE, png))
    return written


def _older_model(folder: Path) -> bool:
    """Whether ``folder`` is a model folder zmpgait wrote: its ``ers7.xml`` is a file
    of its own that says ``zmpgait model`` generated it."""
    from zmpgait.io.readers import TOML_MAX, read_text

    try:
        head = read_text(folder / ROBOT_FILE, "model file", 64 * TOML_MAX, follow=False)
    except ParameterError:
        return False
    return "Generated by `zmpgait model`" in head[:4096]


def _changelog() -> str:
    """The model folder's CHANGELOG.md (Menagerie keeps one per model)."""
    from zmpgait import __version__

    return f"""\
# Changelog

All notable changes to this model are documented here.

## zmpgait {__version__}

- Visual meshes (`assets/*.obj`), generated by zmpgait from the ERS-7's
  dimensions, replace the primitive visual shapes: rounded trunk, head with
  its dark visor, muzzle and ears, tail, leg casings and paw pads. Collision
  shapes, masses and every other physical property are unchanged.
- Collision shapes and sites are in geom/site group 3, hidden in renders.
- The folder is laid out as MuJoCo Menagerie lays one out: `{ROBOT_FILE}`
  (formerly `robot.xml`), `scene.xml`, `assets/`, `{THUMBNAIL_FILE}`, this file.
"""


def _deg(rad: float) -> str:
    return f"{math.degrees(rad):.1f}"


def _readme(robot: RobotDescription, world: World, m: mujoco.MjModel, qpos: NDArray,
            center: NDArray, extent: float) -> str:
    """Menagerie-style README of the folder, its tables read off the compiled robot."""
    from zmpgait import __version__

    s = robot.servo
    rows = []
    for leg in LEGS:
        for name in JOINTS:
            act = m.actuator(f"{leg}_{name}")
            jnt = m.joint(f"{leg}_{name}")
            lo, hi = m.jnt_range[jnt.id]
            rows.append(f"| `{leg}_{name}` | {_deg(lo)} .. {_deg(hi)} | "
                        f"{_deg(qpos[m.jnt_qposadr[jnt.id]])} | {act.gainprm[0]:.4g} | "
                        f"{-act.biasprm[2]:.4g} | ±{act.forcerange[1]:.4g} |")
    shown = ("trunk", "head", *(f"{leg}_{part}" for leg in ("lf", "lh")
                                for part in ("rotator", "thigh", "shank")))
    masses = ", ".join(f"`{b}` {1000 * m.body(b).mass[0]:.0f} g" for b in shown)
    total = float(m.body_subtreemass[m.body("trunk").id])
    sensors = ", ".join(f"`{m.sensor(i).name}`" for i in range(m.nsensor))
    height = float(qpos[2])
    return f"""\
# Sony AIBO ERS-7 Description (MJCF)

Requires MuJoCo 4.0.1 or later.

<p float="left">
  <img src="{THUMBNAIL_FILE}" width="400">
</p>

## Overview

This package contains a simplified robot description (MJCF) of the
[Sony AIBO ERS-7](https://en.wikipedia.org/wiki/AIBO) quadruped, as simulated
by zmpgait {__version__}. It is generated by `zmpgait model` from the typed
description in `src/zmpgait/robot/ers7.py` (every number with its source), by
the same code that builds the simulation's model: `scene.xml` compiles to the
model every zmpgait trial runs on.

- 19 generalised coordinates: free joint `root` (7) and 12 leg joints;
  12 position actuators; total mass {total:.3f} kg.
- Collision shapes are primitives (capsules, spheres, ellipsoids) in geom
  group 3, hidden in renders (the viewer shows them with its group-3 toggle),
  as are the sites. What renders show are visual meshes (group 1, no
  collision, no mass): smooth shapes generated by zmpgait from the robot's
  dimensions (`src/zmpgait/robot/meshes.py`), not Sony's or Webots' meshes.
- Head, neck, tail and ears are held fixed (no joints).

## Files

- `{ROBOT_FILE}`: the robot alone: bodies, joints, position actuators,
  sensors, the `track` camera on the trunk, the visual materials and meshes,
  and the `home` keyframe. Its `casing` default class carries the casing's
  friction on the carpet ({world.casing_friction:g}), a property of the scene.
- `assets/`: the visual meshes (OBJ, metres, each in the frame of the body it hangs on).
- `{THUMBNAIL_FILE}`: the robot in the `home` stand.
- `{CHANGELOG_FILE}`: the model's changes.
- `scene.xml`: includes `{ROBOT_FILE}` and adds the world: a carpet floor
  (sliding friction {world.friction:g} against the paws), a light, a sky, the
  visual settings, and `<statistic center="{_fmt(center)}" extent="{extent:g}"/>`
  so that the viewer frames the robot.

## Usage

```sh
python -m mujoco.viewer --mjcf=scene.xml
```

The viewer starts from the model's default pose (trunk 0.2 m up, legs
straight); *Simulation › Load key* with key 0 puts the robot in the `home`
stand.

In Python:

```python
import mujoco
model = mujoco.MjModel.from_xml_path("scene.xml")
data = mujoco.MjData(model)
mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
mujoco.mj_step(model, data, 500)  # 1 s: the robot stands
```

A walk is replayed in the viewer with `zmpgait view --preset trot` or
`zmpgait view --trace RUN/trace.npz` (a trace written by `zmpgait walk --out RUN`).

## Keyframe

`home`: the standing pose a zmpgait trial starts from (the settle phase of the
default gait, preset `trot`): trunk {1000 * height:.1f} mm above the floor
(paws 1 mm above it), joints at the first motion frame's targets, `ctrl` equal
to them. Reset to it and the servos hold the stand.

## Joints and actuators

Units: SI. Joint angles and actuator commands (`ctrl`, the servo's target
angle) in rad; torques in N·m. Each leg joint `{{leg}}_{{j}}` (legs `lf`, `rf`, `lh`,
`rh`: left/right fore/hind; `j1` rotator, `j2` abductor, `j3` knee) has a
position actuator of the same name, in that order. The actuator models Sony's
PD servo on a geared DC motor: `kp` [N·m/rad], `kv` [N·m·s/rad], force range
= stall torque ({s.stall_torque:g} N·m); the joint has back-EMF damping
{s.damping:.4g} N·m·s/rad, armature {s.armature:g} kg·m² and friction loss
{s.frictionloss:g} N·m. Control range = joint range. Physics step
{m.opt.timestep * 1000:g} ms, `implicitfast` integrator; the robot's motion
frame is {robot.motion_frame * 1000:g} ms.

| joint / actuator | range [deg] | home [deg] | kp [N·m/rad] | kv [N·m·s/rad] | force [N·m] |
|---|---|---|---|---|---|
{chr(10).join(rows)}

Masses: {masses} (the other legs alike).

Sensors: {sensors}.

## Source of the numbers

Kinematics, joint limits and servo gains come from Sony's OPEN-R "Model
Information for ERS-7" (2004), Tekkotsu (`ERS-7.kin`, `ERS7Info.h`) and
rUNSWift 2005 (`RobotDef.h`, `legsGeometry.cc`); masses and collision shapes
from Webots' `AiboErs7.proto`. The servo's stall torque, no-load speed and
gain scale, and the carpet's frictions, are not published: zmpgait identifies
them (`zmpgait calibrate`) against the speeds of published real-robot walks
(docs/calibration.md in zmpgait). Contact softness, armature and gear
friction are estimates. The comments in `src/zmpgait/robot/ers7.py` give the
source of each number.

## License

This model is released under the Apache License 2.0, as zmpgait is (its `LICENSE`).
"""
