"""MJCF of the ERS-7, generated from a :class:`~zmpgait.robot.ers7.RobotDescription`.

The robot is one ``<mujoco>`` document (``robot.xml``); the world it stands in
(floor, lights) is added by :mod:`zmpgait.world`. Names the rest of the code
relies on:

- bodies ``trunk``, ``head``, ``{leg}_rotator``, ``{leg}_thigh``, ``{leg}_shank``;
- joints ``root`` (free), ``{leg}_j1``, ``{leg}_j2``, ``{leg}_j3``;
- actuators ``{leg}_j1`` ... in :data:`~zmpgait.robot.ers7.LEGS` x ``JOINTS`` order;
- sites ``{leg}_paw`` (paw-ball centre), ``{leg}_knee``, ``accelerometer``,
  ``camera``, ``trunk_origin``;
- sensors ``body_accel``, ``body_gyro``, ``trunk_pos``, ``trunk_quat``,
  ``head_gyro``, ``robot_com`` (whole-robot CoM, world frame),
  ``{leg}_contact`` (found, net force, centre of pressure).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np

from zmpgait.robot.ers7 import JOINTS, LEGS, LegGeometry, RobotDescription, leg_side

ROBOT_CONTYPE = 2
"""Collision bit of robot geoms: they touch the world, never each other."""
WORLD_CONTYPE = 1
"""Collision bit of world geoms (floor, obstacles)."""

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


def _leg(parent: ET.Element, robot: RobotDescription, leg: str) -> None:
    geom: LegGeometry = robot.leg(leg)
    side = leg_side(leg)
    mirror = np.array([1.0, side, 1.0])
    hip = np.asarray(geom.hip) * mirror
    knee = np.asarray(geom.knee) * mirror
    paw = np.asarray(geom.paw) * mirror
    lower = paw - knee
    lim = geom.limits.as_tuple()
    c = robot.contact

    rot = _sub(parent, "body", name=f"{leg}_rotator", pos=_v(hip))
    _sub(rot, "inertial", pos="0 0 0", mass=f"{geom.rotator_mass:.12g}",
         diaginertia=_v(_rod_inertia(geom.rotator_mass, 0.02, 0.012)))
    _sub(rot, "joint", name=f"{leg}_j1", axis=_v((0, -geom.j1_sign, 0)),
         range=_v(lim[0]))
    _sub(rot, "geom", type="sphere", size="0.014", contype=0, conaffinity=0,
         rgba=_DARK_RGBA, mass=0)

    thigh = _sub(rot, "body", name=f"{leg}_thigh", pos="0 0 0")
    _link_inertial(thigh, np.zeros(3), knee, geom.thigh_mass, 0.012)
    _sub(thigh, "joint", name=f"{leg}_j2", axis=_v((side, 0, 0)), range=_v(lim[1]))
    _sub(thigh, "geom", name=f"{leg}_thigh", type="capsule", size="0.013",
         fromto=_v(np.concatenate([np.zeros(3), knee])), contype=ROBOT_CONTYPE,
         conaffinity=WORLD_CONTYPE, rgba=_ROBOT_RGBA, mass=0)

    shank = _sub(thigh, "body", name=f"{leg}_shank", pos=_v(knee))
    _link_inertial(shank, np.zeros(3), lower, geom.shank_mass, 0.010)
    _sub(shank, "joint", name=f"{leg}_j3", axis=_v((0, -geom.j3_sign, 0)), range=_v(lim[2]))
    _sub(shank, "site", name=f"{leg}_knee", pos="0 0 0", size="0.004")
    # Lower leg: a capsule knee->paw. On the fore legs it collides, so the
    # forearm underside can touch the ground (the paper's point F0').
    shank_contact = ROBOT_CONTYPE if geom.forearm_contact else 0
    _sub(shank, "geom", name=f"{leg}_forearm" if geom.forearm_contact else f"{leg}_shin",
         type="capsule", size=f"{c.forearm_radius:.12g}",
         fromto=_v(np.concatenate([0.15 * lower, 0.75 * lower])),
         contype=shank_contact, conaffinity=WORLD_CONTYPE if shank_contact else 0,
         rgba=_ROBOT_RGBA, mass=0)
    _sub(shank, "geom", name=f"{leg}_paw", type="sphere", size=f"{c.paw_radius:.12g}",
         pos=_v(lower), contype=ROBOT_CONTYPE, conaffinity=WORLD_CONTYPE,
         rgba=_DARK_RGBA, mass=0)
    _sub(shank, "site", name=f"{leg}_paw", pos=_v(lower), size="0.004")


def robot_mjcf(robot: RobotDescription, timestep: float = 0.002) -> ET.Element:
    """The robot as a complete ``<mujoco>`` element (no floor, no lights).

    Args:
        robot: the description.
        timestep: physics step [s]; must divide the 8 ms motion frame.
    """
    n_sub = robot.motion_frame / timestep
    if abs(n_sub - round(n_sub)) > 1e-9 or round(n_sub) < 1:
        raise ValueError(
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
    _sub(default, "geom", solref=_v(c.solref), solimp=_v(c.solimp), condim=3)
    _sub(default, "position", kp=f"{s.kp:.12g}",
         forcerange=_v((-s.torque_limit, s.torque_limit)))

    world = _sub(root, "worldbody")
    trunk = _sub(world, "body", name="trunk", pos="0 0 0.2")
    _sub(trunk, "freejoint", name="root")
    hx, hy, hz = t.half_size
    _sub(trunk, "inertial", pos=_v(t.com), mass=f"{t.mass:.12g}",
         diaginertia=_v((t.mass * (hy**2 + hz**2) / 3, t.mass * (hx**2 + hz**2) / 3,
                         t.mass * (hx**2 + hy**2) / 3)))  # solid box [shape]
    _sub(trunk, "geom", name="trunk", type="box", size=_v(t.half_size), pos=_v(t.com),
         contype=ROBOT_CONTYPE, conaffinity=WORLD_CONTYPE, rgba=_ROBOT_RGBA, mass=0)
    _sub(trunk, "site", name="trunk_origin", pos="0 0 0", size="0.005")
    _sub(trunk, "site", name="accelerometer", pos=_v(t.accelerometer), size="0.005")

    head = _sub(trunk, "body", name="head", pos=_v(t.neck_pivot))
    # Neck straight up (tilt 0, held); head box around the second tilt axis.
    top = np.array([0.0, 0.0, t.neck_length])
    _sub(head, "inertial", pos=_v(top + np.array([0.03, 0, 0])),
         mass=f"{t.head_mass + t.neck_mass:.12g}",
         diaginertia="2e-4 2e-4 2e-4")  # ~0.2 kg in a 70 mm box [shape]
    _sub(head, "geom", name="neck", type="capsule", size="0.012",
         fromto=_v([0, 0, 0, *top]), contype=0, conaffinity=0, rgba=_ROBOT_RGBA, mass=0)
    _sub(head, "geom", name="head", type="box", size="0.045 0.04 0.035",
         pos=_v(top + np.array([0.035, 0, 0])), contype=ROBOT_CONTYPE, conaffinity=WORLD_CONTYPE,
         rgba=_ROBOT_RGBA, mass=0)
    _sub(head, "site", name="camera", pos=_v(top + np.asarray(t.camera)), size="0.005")
    _sub(trunk, "geom", name="tail", type="capsule", size="0.006",
         fromto=_v([*t.tail_pivot, t.tail_pivot[0] - 0.05, 0, t.tail_pivot[2] + 0.03]),
         contype=0, conaffinity=0, rgba=_DARK_RGBA, mass=0)
    for leg in LEGS:
        _leg(trunk, robot, leg)

    act = _sub(root, "actuator")
    for name in ACTUATOR_NAMES:
        _sub(act, "position", name=name, joint=name, inheritrange=1)

    sens = _sub(root, "sensor")
    _sub(sens, "accelerometer", name="body_accel", site="accelerometer")
    _sub(sens, "gyro", name="body_gyro", site="accelerometer")
    _sub(sens, "framepos", name="trunk_pos", objtype="site", objname="trunk_origin")
    _sub(sens, "framequat", name="trunk_quat", objtype="site", objname="trunk_origin")
    _sub(sens, "gyro", name="head_gyro", site="camera")
    _sub(sens, "subtreecom", name="robot_com", body="trunk")
    for leg in LEGS:
        _sub(sens, "contact", name=f"{leg}_contact", subtree1=f"{leg}_rotator",
             body2="world", data="found force pos", reduce="netforce")
    return root


def to_xml(root: ET.Element) -> str:
    """Pretty-printed XML text of an MJCF element."""
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
