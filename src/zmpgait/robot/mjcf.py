"""MJCF of the ERS-7, generated from a :class:`~zmpgait.robot.ers7.RobotDescription`.

The robot is one ``<mujoco>`` document (``ers7.xml`` in the model folder); the
world it stands in (floor, lights) is added by :mod:`zmpgait.sim.world`. Names
the rest of the code relies on:

- bodies ``trunk``, ``head``, ``{leg}_rotator``, ``{leg}_thigh``, ``{leg}_shank``;
- joints ``root`` (free), ``{leg}_j1``, ``{leg}_j2``, ``{leg}_j3``;
- actuators ``{leg}_j1`` ... in :data:`~zmpgait.robot.ers7.LEGS` x ``JOINTS`` order;
- geoms ``{leg}_paw``, ``{leg}_forearm`` (fore) / ``{leg}_shin`` (hind),
  ``trunk``, ``chest``, ``rump``, ``head``, ``{leg}_thigh``; all collision
  shapes are in group 3, hidden in renders;
- visual meshes (:mod:`zmpgait.robot.meshes`, group 1, no collision, no mass):
  ``trunk_shell``, ``tail``, ``neck``, ``head_shell``, ``visor``, ``muzzle``,
  ``ears``, ``{leg}_shoulder``, ``{leg}_thigh_shell``, ``{leg}_shank_shell``,
  ``{leg}_pad``; their meshes and materials are inline in ``<asset>``;
- sites (group 3, hidden in renders) ``{leg}_paw`` (the paw pad's tip),
  ``{leg}_forearm`` (fore legs: the forearm casing's underside), ``{leg}_knee``,
  ``accelerometer``, ``camera``, ``trunk_origin``;
- sensors ``body_accel``, ``body_gyro``, ``trunk_pos``, ``trunk_quat``,
  ``head_gyro``, ``robot_com`` (whole-robot CoM, world frame),
  ``{leg}_contact`` (found, net force, centre of pressure of the whole leg),
  ``{leg}_shank_contact`` (found, net force, centre of pressure of the lower-leg
  casing alone), ``{leg}_thigh_ground`` / ``{leg}_shank_ground`` (the same for
  each leg link's own shapes), ``{leg}_thigh_pos`` / ``_linvel`` / ``_angvel``
  and ``{leg}_shank_...`` (the link's frame origin and its velocities, world
  frame), ``{leg}_j1_torque`` ... (each actuator's torque).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.robot.ers7 import JOINTS, LEGS, LegGeometry, RobotDescription, Shape, leg_side
from zmpgait.robot.meshes import MATERIALS, mesh_texts, visual_parts
from zmpgait.robot.sensors import ACCELEROMETER

ROBOT_CONTYPE = 2
"""Collision bit of robot geoms: they touch the world, never each other."""
WORLD_CONTYPE = 1
"""Collision bit of world geoms (floor, obstacles)."""
VISUAL_GROUP = 1
"""Geom group of the visual meshes (no collision, no mass)."""
CASING_CLASS = "casing"
"""Default class of the robot's collision shapes other than the paws."""
HIDDEN_GROUP = 3
"""Geom group of the collision shapes: renders leave them out (MuJoCo draws 0-2) and
show the visual meshes instead; the viewer shows them with its group-3 toggle."""

SLIP_LINKS = ("thigh", "shank")
"""The leg links with collision shapes (the rotator has none)."""
ACTUATOR_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS)

_ROBOT_RGBA = "0.85 0.85 0.88 1"
_DARK_RGBA = "0.2 0.2 0.22 1"


def _v(values: Iterable[float]) -> str:
    return " ".join(f"{float(x):.12g}" for x in values)


def _sub(parent: ET.Element, tag: str, **attrib: object) -> ET.Element:
    return ET.SubElement(parent, tag, {k: str(v) for k, v in attrib.items()})


def _rod_inertia(mass: float, length: float, radius: float) -> tuple[float, float, float]:
    """Diagonal inertia of a solid rod along z [kg·m²] (shape-derived)."""
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    return (transverse, transverse, axial)


def _link_inertial(body: ET.Element, start: np.ndarray, end: np.ndarray, mass: float,
                   radius: float) -> None:
    """Inertial of a link from ``start`` to ``end``, CoM 40 mm down it [Wb]."""
    axis = end - start
    length = float(np.linalg.norm(axis))
    com = start + axis / length * min(0.040, length)  # CoMs 40 down the link [Wb]
    # Rod inertia about its own axis frame; the link is close to vertical, so the
    # frame is aligned with z (tilt of a few degrees ignored).
    _sub(body, "inertial", pos=_v(com), mass=f"{mass:.12g}",
         diaginertia=_v(_rod_inertia(mass, length, radius)))


def _shape(body: ET.Element, shape: Shape, prefix: str, mirror: np.ndarray) -> ET.Element:
    """A ``<geom>`` of ``shape`` (mirrored in y for right legs), mass 0."""
    attrib: dict[str, object] = {"type": shape.kind, "size": _v(shape.size), "mass": 0,
                                 "rgba": _DARK_RGBA if shape.dark else _ROBOT_RGBA}
    if shape.name:
        attrib["name"] = f"{prefix}{shape.name}"
    if shape.fromto is not None:
        ends = np.asarray(shape.fromto, float).reshape(2, 3) * mirror
        attrib["fromto"] = _v(ends.ravel())
    else:
        attrib["pos"] = _v(np.asarray(shape.pos) * mirror)
    if shape.axisangle is not None:
        x, y, z, angle = shape.axisangle
        attrib["axisangle"] = _v((x * mirror[0], y, z * mirror[0], angle * mirror[1]))
    attrib.update(contype=ROBOT_CONTYPE, conaffinity=WORLD_CONTYPE, group=HIDDEN_GROUP)
    attrib["class"] = CASING_CLASS
    return _sub(body, "geom", **attrib)


def _shapes(body: ET.Element, shapes: Iterable[Shape], prefix: str, mirror: np.ndarray) -> None:
    """The collision shapes among ``shapes`` (visual ones are drawn by the meshes)."""
    for shape in shapes:
        if shape.collides:
            _shape(body, shape, prefix, mirror)


def _mesh_assets(robot: RobotDescription) -> ET.Element:
    """``<asset>``: the visual materials and meshes, the meshes inline (vertex, face)."""
    asset = ET.Element("asset")
    for name, attrib in MATERIALS.items():
        _sub(asset, "material", name=name, **attrib)
    for name, (vertex, face) in mesh_texts(robot).items():
        _sub(asset, "mesh", name=name, vertex=vertex, face=face)
    return asset


def _visual(body: ET.Element, name: str, mesh: str, material: str, pos: np.ndarray) -> None:
    _sub(body, "geom", name=name, type="mesh", mesh=mesh, material=material, pos=_v(pos),
         contype=0, conaffinity=0, group=VISUAL_GROUP, mass=0)


def _visuals(robot: RobotDescription, bodies: dict[str, ET.Element]) -> None:
    """The visual meshes on ``bodies`` (trunk, head, head_top, {leg}_rotator ...),
    after each body's collision shapes, so that those keep their order."""
    for part in visual_parts(robot):
        kind, _, suffix = part.name.rpartition(":")
        if not kind:
            _visual(bodies[part.body], part.name, part.mesh, part.material,
                    np.asarray(part.pos))
            continue
        for leg in LEGS:
            if (kind == "fore") == (leg[1] == "f"):
                mirror = np.array([1.0, leg_side(leg), 1.0])
                _visual(bodies[f"{leg}_{part.body}"], f"{leg}_{suffix}", part.mesh,
                        part.material, np.asarray(part.pos) * mirror)


def _leg(parent: ET.Element, robot: RobotDescription, leg: str) -> dict[str, ET.Element]:
    geom: LegGeometry = robot.leg(leg)
    side = leg_side(leg)
    mirror = np.array([1.0, side, 1.0])
    hip = np.asarray(geom.hip) * mirror
    knee = np.asarray(geom.knee) * mirror
    paw = np.asarray(geom.paw) * mirror
    lower = paw - knee
    lim = geom.limits.as_tuple()
    c = robot.contact
    servo = robot.servo

    def damping(j: int) -> dict[str, str]:  # a joint type's own back-EMF damping
        return ({} if servo.speed_ratio[j] == 1.0
                else {"damping": f"{servo.damping_of(j):.12g}"})

    rot = _sub(parent, "body", name=f"{leg}_rotator", pos=_v(hip))
    _sub(rot, "inertial", pos="0 0 0", mass=f"{geom.rotator_mass:.12g}",
         diaginertia=_v(_rod_inertia(geom.rotator_mass, 0.02, 0.012)))
    _sub(rot, "joint", name=f"{leg}_j1", axis=_v((0, -geom.j1_sign, 0)),
         range=_v(lim[0]), **damping(0))

    thigh = _sub(rot, "body", name=f"{leg}_thigh", pos="0 0 0")
    _link_inertial(thigh, np.zeros(3), knee, geom.thigh_mass, 0.012)
    _sub(thigh, "joint", name=f"{leg}_j2", axis=_v((side, 0, 0)), range=_v(lim[1]),
         **damping(1))
    # Thigh: Webots' box is 33 x 28 mm across [Wb BXFORELEG_J2]: a capsule of radius 14 mm.
    _sub(thigh, "geom", name=f"{leg}_thigh", type="capsule", size="0.014",
         fromto=_v(np.concatenate([np.zeros(3), knee])), contype=ROBOT_CONTYPE,
         conaffinity=WORLD_CONTYPE, group=HIDDEN_GROUP, rgba=_ROBOT_RGBA, mass=0,
         **{"class": CASING_CLASS})

    shank = _sub(thigh, "body", name=f"{leg}_shank", pos=_v(knee))
    _link_inertial(shank, np.zeros(3), lower, geom.shank_mass, 0.010)
    _sub(shank, "joint", name=f"{leg}_j3", axis=_v((0, -geom.j3_sign, 0)), range=_v(lim[2]),
         **damping(2))
    _sub(shank, "site", name=f"{leg}_knee", pos="0 0 0", size="0.004",
             group=HIDDEN_GROUP)
    # Lower-leg casing (the forearm of the fore legs can rest on the ground,
    # the paper's point F0'), then the paw ball.
    _shapes(shank, geom.casing, f"{leg}_", mirror)
    _sub(shank, "geom", name=f"{leg}_paw", type="sphere", size=f"{c.paw_radius:.12g}",
         pos=_v(lower), contype=ROBOT_CONTYPE, conaffinity=WORLD_CONTYPE,
         group=HIDDEN_GROUP, rgba=_DARK_RGBA, mass=0)
    for name, point, _ in geom.contact_points:  # the points stance legs stand on
        _sub(shank, "site", name=f"{leg}_{name}", pos=_v(np.asarray(point) * mirror),
             size="0.004", group=HIDDEN_GROUP)
    return {f"{leg}_rotator": rot, f"{leg}_thigh": thigh, f"{leg}_shank": shank}


def robot_mjcf(robot: RobotDescription, timestep: float = 0.002) -> ET.Element:
    """The robot as a complete ``<mujoco>`` element (no floor, no lights).

    Args:
        robot: the description.
        timestep: physics step [s]; must divide the 8 ms motion frame.
    """
    n_sub = robot.motion_frame / timestep
    if abs(n_sub - round(n_sub)) > 1e-9 or round(n_sub) < 1:
        raise ParameterError(
            f"timestep {timestep} s must divide the motion frame {robot.motion_frame} s"
        )
    s, c, t = robot.servo, robot.contact, robot.trunk
    root = ET.Element("mujoco", model=robot.name)
    _sub(root, "compiler", angle="radian", autolimits="true")
    # implicitfast: servo damping integrated implicitly, stable at 2 ms.
    _sub(root, "option", timestep=f"{timestep:.12g}", integrator="implicitfast")
    default = _sub(root, "default")
    _sub(default, "joint", damping=f"{s.damping:.12g}", armature=f"{s.armature:.12g}",
         frictionloss=f"{s.frictionloss:.12g}")
    _sub(default, "geom", solref=_v(c.solref), solimp=_v(c.solimp), condim=c.condim)
    _sub(default, "position", forcerange=_v((-s.torque_limit, s.torque_limit)))
    # The robot's plastic casing (every collision shape but the rubber paws)
    # meets the floor with its own friction, set by the world: priority over
    # the floor, whose friction is the paws' [see zmpgait.sim.world].
    casing = _sub(default, "default", **{"class": CASING_CLASS})
    _sub(casing, "geom", priority=2)
    # The meshes and materials right after <compiler>: ahead of any asset a world
    # adds, as in a scene that includes this document first (zmpgait model).
    root.insert(1, _mesh_assets(robot))

    world = _sub(root, "worldbody")
    trunk = _sub(world, "body", name="trunk", pos="0 0 0.2")
    _sub(trunk, "freejoint", name="root")
    hx, hy, hz = t.inertia_half_size
    _sub(trunk, "inertial", pos=_v(t.com), mass=f"{t.mass:.12g}",
         diaginertia=_v((t.mass * (hy**2 + hz**2) / 3, t.mass * (hx**2 + hz**2) / 3,
                         t.mass * (hx**2 + hy**2) / 3)))  # solid box [shape]
    _shapes(trunk, t.shapes, "", np.ones(3))
    _sub(trunk, "site", name="trunk_origin", pos="0 0 0", size="0.005", group=HIDDEN_GROUP)
    _sub(trunk, "site", name="accelerometer", pos=_v(t.accelerometer), size="0.005",
         group=HIDDEN_GROUP)

    head = _sub(trunk, "body", name="head", pos=_v(t.neck_pivot))
    # Neck straight up (tilt 0, held); the head's shapes around the second tilt axis.
    top = np.array([0.0, 0.0, t.neck_length])
    _sub(head, "inertial", pos=_v(top + np.array([0.03, 0, 0])),
         mass=f"{t.head_mass + t.neck_mass:.12g}",
         diaginertia="2e-4 2e-4 2e-4")  # ~0.2 kg in a 70 mm box [shape]
    head_frame = _sub(head, "frame", pos=_v(top))
    _shapes(head_frame, t.head_shapes, "", np.ones(3))
    _sub(head, "site", name="camera", pos=_v(top + np.asarray(t.camera)), size="0.005",
         group=HIDDEN_GROUP)
    bodies = {"trunk": trunk, "head": head, "head_top": head_frame}
    for leg in LEGS:
        bodies.update(_leg(trunk, robot, leg))
    _visuals(robot, bodies)

    act = _sub(root, "actuator")
    for name in ACTUATOR_NAMES:
        j = JOINTS.index(name.split("_")[1])
        _sub(act, "position", name=name, joint=name, inheritrange=1,
             kp=f"{s.kp(j):.12g}", kv=f"{s.kv(j):.12g}")

    sens = _sub(root, "sensor")
    # saturates at the ERS-7's range, as the real sensor does (robot/sensors.py)
    _sub(sens, "accelerometer", name="body_accel", site="accelerometer",
         cutoff=f"{ACCELEROMETER.range:.12g}")
    _sub(sens, "gyro", name="body_gyro", site="accelerometer")
    _sub(sens, "framepos", name="trunk_pos", objtype="site", objname="trunk_origin")
    _sub(sens, "framequat", name="trunk_quat", objtype="site", objname="trunk_origin")
    _sub(sens, "gyro", name="head_gyro", site="camera")
    _sub(sens, "subtreecom", name="robot_com", body="trunk")
    for leg in LEGS:
        _sub(sens, "contact", name=f"{leg}_contact", subtree1=f"{leg}_rotator",
             body2="world", data="found force pos", reduce="netforce")
    for leg in LEGS:  # the forearm (fore) or shin (hind) casing alone
        _sub(sens, "contact", name=f"{leg}_shank_contact",
             geom1=f"{leg}_{robot.leg(leg).casing_name}", body2="world",
             data="found force pos", reduce="netforce")
    # each leg link that can touch the ground (thigh: the elbow or knee; shank:
    # casing and paw): its own contacts and its motion, for their slip (sim/steps.py)
    for link in SLIP_LINKS:
        for leg in LEGS:
            _sub(sens, "contact", name=f"{leg}_{link}_ground", body1=f"{leg}_{link}",
                 body2="world", data="found force pos", reduce="netforce")
        for quantity in ("framepos", "framelinvel", "frameangvel"):
            for leg in LEGS:
                _sub(sens, quantity, name=f"{leg}_{link}_{quantity[5:]}", objtype="xbody",
                     objname=f"{leg}_{link}")
    for name in ACTUATOR_NAMES:  # the joint torque, for the servo at full duty
        _sub(sens, "actuatorfrc", name=f"{name}_torque", actuator=name)
    return root


def to_xml(root: ET.Element) -> str:
    """Pretty-printed XML text of an MJCF element."""
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
