"""The world the robot walks in: a carpet floor, optional sticks, lights, cameras.

Kept apart from the robot (:mod:`zmpgait.robot.mjcf`): :func:`scene_mjcf`
adds a world to a robot document; :func:`build_model` compiles the pair.

Sticks (:mod:`zmpgait.sim.terrain`) are cylinder geoms named ``stick{i}``: fixed
ones in the world body, loose ones each in a free body ``stick{i}`` (free
joint ``stick{i}``, after the robot's in ``qpos``), resting on the carpet
through an explicit contact pair with the floor, asleep until touched.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco

from zmpgait.errors import ParameterError
from zmpgait.robot.ers7 import RobotDescription, ers7
from zmpgait.robot.mjcf import (
    CASING_CLASS,
    ROBOT_CONTYPE,
    WORLD_CONTYPE,
    _sub,
    robot_mjcf,
    to_xml,
)
from zmpgait.sim.terrain import PARK_X, PARK_Z, StickField, stick_layout


@dataclass(frozen=True)
class World:
    """A flat carpet.

    Attributes:
        name: preset name.
        friction: sliding friction of the carpet against the rubber paw pads
            (the floor has contact priority over the paws, so its friction is
            the contact's); not measured: 0.6-1.0 is the range for carpet, the
            paper calls the carpet "low friction"; identified by ``zmpgait
            calibrate``.
        casing_friction: sliding friction of the carpet against the robot's
            plastic casing (forearms, shins, trunk, head; those geoms have
            priority over the floor); not measured, identified likewise.
        torsional_friction: [m], MuJoCo's second friction coefficient, the
            diameter of the contact patch: a few mm for a 23 mm rubber ball
            pressed into carpet.
        rolling_friction: [m], MuJoCo's third friction coefficient, the depth
            of the deformation that dissipates rolling energy: 0.1 mm (the
            carpet's pile and the pad give little rolling resistance).
        timestep: physics step [s]; divides the 8 ms motion frame.
        sticks: a stick field on the carpet (:mod:`zmpgait.sim.terrain`), or None.
        terrain_seed: the seed its layout is drawn from.
        sticks_parked: every stick of ``sticks`` parked off the path: flat
            carpet in a model of the field's sizes (the flat-ground control,
            which runs in the same rollout batch as the field's trials).
    """

    name: str = "carpet"
    friction: float = 0.9  # [assumed] held: the walks do not depend on it (zmpgait calibrate)
    casing_friction: float = 0.475  # [id] zmpgait calibrate, given the held servo: 0.36-0.73
    torsional_friction: float = 0.005
    rolling_friction: float = 0.0001
    timestep: float = 0.002
    sticks: StickField | None = None
    terrain_seed: int = 0
    sticks_parked: bool = False

    def __post_init__(self) -> None:
        for name in ("friction", "casing_friction"):
            value = getattr(self, name)
            if not 0.05 <= value <= 3.0:
                raise ParameterError(f"world.{name} = {value} is outside [0.05, 3.0]")
        if not 0.0005 <= self.timestep <= 0.008:
            raise ParameterError(f"world.timestep = {self.timestep} s is outside [0.0005, 0.008]")


def carpet() -> World:
    """The default world: the RoboCup SPL carpet, flat, with the identified frictions."""
    return World()


def scene_mjcf(robot: RobotDescription, world: World) -> ET.Element:
    """Robot plus world as one ``<mujoco>`` element."""
    root = robot_mjcf(robot, timestep=world.timestep)
    # Render settings that are cheap in software (Mesa llvmpipe): no multisampling
    # (4 samples cost ~3x a frame), a 2048 shadow map. Videos override the shadow
    # map and the clipping planes in metres (zmpgait.outputs.render.look).
    visual = ET.Element("visual")
    _sub(visual, "headlight", ambient="0.35 0.35 0.35", diffuse="0.5 0.5 0.5")
    _sub(visual, "global", offwidth=1280, offheight=720)
    _sub(visual, "quality", shadowsize=2048, offsamples=0)
    root.insert(2, visual)
    asset = ET.Element("asset")
    _sub(asset, "texture", name="carpet", type="2d", builtin="checker", width=512,
         height=512, rgb1="0.16 0.45 0.2", rgb2="0.14 0.40 0.18", mark="edge",
         markrgb="0.9 0.9 0.9")
    _sub(asset, "material", name="carpet", texture="carpet", texrepeat="8 8",
         texuniform="true", reflectance="0")
    _sub(asset, "texture", name="sky", type="skybox", builtin="gradient",
         rgb1="0.75 0.82 0.9", rgb2="0.3 0.35 0.45", width=256, height=256)
    root.insert(3, asset)
    body = root.find("worldbody")
    assert body is not None
    # The sun, the one shadow-casting light: from behind the camera's left, so the
    # robot's shadow falls beside and behind its paws. Its position only places the
    # shadow box: the line through it along dir meets the carpet at x = 0.95 m.
    _sub(body, "light", name="sun", pos="0.2 -1.05 3", dir="0.25 0.35 -1",
         directional="true", castshadow="true", diffuse="0.6 0.6 0.6",
         specular="0.3 0.3 0.3")
    # 40 m of carpet; rendered in 1 m grid cells (the 3rd size: rendering only,
    # the plane is infinite for contacts): 5 cm cells cost a third of a frame.
    _sub(body, "geom", name="floor", type="plane", size="20 20 1", material="carpet",
         friction=f"{world.friction:.12g} {world.torsional_friction:.12g} "
         f"{world.rolling_friction:.12g}",
         contype=WORLD_CONTYPE, conaffinity=ROBOT_CONTYPE, priority=1)
    if world.sticks is not None:
        _sub(asset, "material", name="wood", rgba="0.62 0.45 0.27 1")
        _add_sticks(root, body, robot, world, world.sticks)
    else:
        # Flat carpet: one constraint island (the robot) and 18 collision geoms
        # against one plane, so the island decomposition and the midphase
        # (bounding-volume trees within a body pair) only cost time: off, they
        # change no trial by a bit (tests/sim/test_trial.py) and save 4-8 % of a step
        # (zmpgait bench). Stick worlds keep both: loose sticks sleep, which
        # needs islands, and a field's world body holds dozens of geoms.
        option = root.find("option")
        assert option is not None
        _sub(option, "flag", island="disable", midphase="disable")
    # The robot's plastic casing meets the carpet with its own friction: its
    # geoms (the casing class) take priority over the floor, the rubber paws do not.
    casing = root.find(f"default/default[@class='{CASING_CLASS}']/geom")
    assert casing is not None
    casing.set("friction", f"{world.casing_friction:.12g} {world.torsional_friction:.12g} "
                           f"{world.rolling_friction:.12g}")
    trunk = body.find("body")
    assert trunk is not None
    _sub(trunk, "camera", name="track", mode="trackcom", pos="0.25 -0.55 0.25",
         xyaxes="0.91 0.41 0 -0.15 0.33 0.93")
    return root


def _stick_quat(yaw: float) -> tuple[float, float, float, float]:
    """A cylinder's axis is its z: turn it onto the y axis, then by ``yaw`` about z."""
    c, s_ = math.cos(yaw / 2), math.sin(yaw / 2)
    return (c * math.cos(math.pi / 4), c * math.sin(math.pi / 4),
            s_ * math.sin(math.pi / 4), s_ * math.cos(math.pi / 4))


def _add_sticks(root: ET.Element, body: ET.Element, robot: RobotDescription, world: World,
                field: StickField) -> None:
    """The field's sticks: fixed geoms in the world body, or free bodies of wood.

    Paws and casing meet a stick, fixed or loose, as they meet the carpet
    (the stick geom has the floor's friction and priority). A loose stick
    meets the carpet through an explicit contact pair with the wood-on-carpet
    friction (``field.carpet_friction``, ``carpet_rolling``; the carpet's
    torsional friction; the robot's contact softness); loose sticks do not
    touch each other (a layout may cross two, which would then burst apart).

    Loose sticks start asleep (MuJoCo's sleeping islands: the world enables
    the ``sleep`` flag, each stick body is ``sleep="init"``): a stick resting
    where it lies costs nothing until the robot touches it, which wakes it,
    and it falls asleep again once at rest. The sleep state lives in mjData,
    so every trial needs a fresh one (:class:`zmpgait.sim.trial.Simulator`
    gives it). A parked loose stick floats at ``PARK_Z`` with gravity
    compensated and no collisions: it never wakes, never moves.
    """
    grip = (f"{world.friction:.12g} {world.torsional_friction:.12g} "
            f"{world.rolling_friction:.12g}")
    contact = root.find("contact")
    if field.loose:
        if contact is None:
            contact = _sub(root, "contact")
        option = root.find("option")
        assert option is not None
        _sub(option, "flag", sleep="enable")
    c = robot.contact
    for i, (x, y, yaw, r, half) in enumerate(stick_layout(field, world.terrain_seed,
                                                         parked=world.sticks_parked)):
        quat = " ".join(f"{v:.12g}" for v in _stick_quat(yaw))
        size = f"{r:.12g} {half:.12g}"
        if not field.loose:
            _sub(body, "geom", name=f"stick{i}", type="cylinder", size=size,
                 pos=f"{x:.12g} {y:.12g} {r:.12g}", quat=quat, material="wood", friction=grip,
                 contype=WORLD_CONTYPE, conaffinity=ROBOT_CONTYPE, priority=1)
            continue
        parked = x == PARK_X
        stick = _sub(body, "body", name=f"stick{i}",
                     pos=f"{x:.12g} {y:.12g} {PARK_Z if parked else r:.12g}", quat=quat,
                     sleep="init", **({"gravcomp": 1} if parked else {}))
        _sub(stick, "freejoint", name=f"stick{i}")
        _sub(stick, "geom", name=f"stick{i}", type="cylinder", size=size,
             density=f"{field.density:.12g}", material="wood", friction=grip,
             contype=0 if parked else WORLD_CONTYPE, conaffinity=0 if parked else ROBOT_CONTYPE,
             priority=1)
        assert contact is not None
        mu, roll = field.carpet_friction, field.carpet_rolling
        _sub(contact, "pair", geom1=f"stick{i}", geom2="floor", condim=6,
             friction=f"{mu:.12g} {mu:.12g} {world.torsional_friction:.12g} {roll:.12g} "
                      f"{roll:.12g}",
             solref=" ".join(f"{v:.12g}" for v in c.solref),
             solimp=" ".join(f"{v:.12g}" for v in c.solimp))


def scene_xml(robot: RobotDescription | None = None, world: World | None = None) -> str:
    """MJCF text of robot plus world (defaults: ERS-7 on the carpet)."""
    return to_xml(scene_mjcf(robot or ers7(), world or carpet()))


def build_model(robot: RobotDescription | None = None,
                world: World | None = None) -> mujoco.MjModel:
    """Compile robot plus world (defaults: ERS-7 on the carpet)."""
    return mujoco.MjModel.from_xml_string(scene_xml(robot, world))
