"""Render settings of the videos, in metres: clipping planes and a sun that follows the robot.

MJCF gives the camera's clipping planes and the directional light's shadow
box (``<visual><map znear zfar shadowclip>``) as multiples of the model's
extent, which the world does not fix: the flat carpet's is 4 m, a stick
field's 52 m (its unused sticks are parked 50 m behind the start). At 52 m
the near plane (0.52 m) cuts away the carpet in front of the camera, a band
at the bottom of every frame, and one shadow map spread over 100 m draws
coarse, jagged shadows. :func:`tune` sets them in metres instead, and
:class:`SunFollower` keeps the shadow-casting sun above the robot, so that a
small shadow map (``SHADOW_SIZE`` texels over ``2*SHADOW_CLIP``: 2 mm each)
shadows the robot sharply wherever it walks.

Shadow acne (the speckles a shadow map scatters over surfaces that should be
lit) comes from the depth bias being too small for the map's precision.
MuJoCo draws a directional light's shadow map over the *camera's* depth range
``[znear, zfar]`` and biases it with a fixed ``glPolygonOffset`` in depth
units, so the bias in metres grows with that range: at a 50 m far plane the
carpet speckles in the corner of the shadow box nearest the sun (453 speckled
pixels in an 800x800 top view of the robot on a 512-texel map; 0 from a 2 km
far plane on). :data:`ZFAR` is therefore far beyond the carpet: the camera
loses nothing (its depth precision is set by the near plane), and the bias,
about a millimetre, leaves no visible gap under the paws.

Software rendering (Mesa llvmpipe) pays for a shadow with a depth pass and a
second pass of the whole scene, and for multisampling with every fragment
four times: with 512 texels and no multisampling a 640x480 frame costs about
twice one without shadows, a sixth of MuJoCo's defaults (4096 texels, 4
samples) on this scene.
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

ZNEAR = 0.02
"""Camera near plane [m] (the tracking camera is 0.6 m from the robot)."""
ZFAR = 5000.0
"""Camera far plane [m], also the depth range of the sun's shadow map: far beyond the
40 m carpet, so that MuJoCo's shadow bias clears the carpet of shadow acne (the
module's docstring); the sky box is drawn at 0.7 of it."""
SHADOW_CLIP = 0.5
"""Half-width [m] of the directional light's shadow box, centred on the robot."""
SHADOW_SIZE = 512
"""Shadow map size [texels]."""
SUN_DISTANCE = 0.6
"""Distance [m] of the sun's shadow camera from the robot's centre of mass, against
its direction. Close keeps the shadow depth test precise (no acne); it only has to
clear the robot (its head is below 0.35 m)."""
OFFSAMPLES = 0
"""Multisamples of the offscreen buffer: none (4 would cost ~3x a frame in software)."""
SHADOWS = ("soft", "map")
"""How a video shadows the robot: ``soft`` draws a soft dark ellipse on the carpet
under each of the robot's shapes (:class:`SoftShadows`: no second render pass, a
640x480 frame costs about 10 ms here); ``map`` uses the sun's shadow map (sharp,
about 34 ms)."""
SOFT_SHADE = (0.085, 0.24, 0.105)
"""Colour of the drawn shadows: the carpet's two greens (world.py) at about 57 %."""
SOFT_FADE = 0.25
"""Height [m] of a shape's centre above the carpet at which its drawn shadow is gone."""


def tune(model: mujoco.MjModel, width: int = 0, height: int = 0,
         shadows: str = "map") -> None:
    """Set this module's render settings on ``model``, before its Renderer is made.

    Also widens the offscreen buffer to ``width`` x ``height`` [px] where the
    model's ``<global offwidth offheight>`` are smaller. Only render settings
    change (``model.vis``, the lights' shadow flags): a model
    tuned so steps exactly as before.
    """
    g = model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    extent = float(model.stat.extent) or 1.0
    model.vis.map.znear = ZNEAR / extent
    model.vis.map.zfar = ZFAR / extent
    model.vis.map.shadowclip = SHADOW_CLIP / extent
    model.vis.quality.shadowsize = SHADOW_SIZE
    model.vis.quality.offsamples = OFFSAMPLES
    if shadows == "soft":  # no shadow map: SoftShadows draws them
        model.light_castshadow[:] = 0


class SoftShadows:
    """A shadow under each of the robot's visible shapes, added to a rendered scene.

    Each shape the renders draw (the visual meshes: geom groups 0-2 of the
    bodies under the root free joint) casts a flat dark ellipse straight down
    onto the carpet: the ellipse of the horizontal spread of the corners of the
    shape's bounding box (so an elongated shape casts an elongated shadow along
    its length), shrinking with its height (gone at :data:`SOFT_FADE`). The
    ellipses are opaque, in the carpet's colour darkened to :data:`SOFT_SHADE`,
    each a hair above the last, so that together they draw one shadow outline at
    the cost of a few opaque shapes (translucent ones would cost half a frame
    more in software). Call it after ``Renderer.update_scene`` and before ``render``.
    """

    def __init__(self, model: mujoco.MjModel, joint: str = "root") -> None:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        root = int(model.jnt_bodyid[jid]) if jid >= 0 else min(1, model.nbody - 1)
        body = model.geom_bodyid
        self.geoms = np.flatnonzero((model.body_rootid[body] == root) & (body > 0)
                                    & (model.geom_rgba[:, 3] > 0) & (model.geom_group < 3))
        box = model.geom_aabb[self.geoms]  # centre, half sizes in each geom's frame
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
        self._corners = box[:, None, :3] + signs[None] * box[:, None, 3:]
        self._rgba = np.array([*SOFT_SHADE, 1.0], np.float32)

    def ellipses(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(centres (n, 2), semi-axes (n, 2), axes (n, 2, 2))`` [m] of the shadows:
        centre and principal axes of each shape's box corners seen from above
        (the box's half sizes for a level box), semi-axes scaled by the fade."""
        rot = data.geom_xmat[self.geoms].reshape(-1, 3, 3)
        pts = data.geom_xpos[self.geoms][:, None] + np.einsum("nij,nkj->nki", rot,
                                                              self._corners)
        xy = pts[..., :2]
        centre = xy.mean(axis=1)
        d = xy - centre[:, None]
        var, axes = np.linalg.eigh(np.einsum("nki,nkj->nij", d, d) / len(self._corners[0]))
        axes[:, :, 1] *= np.sign(np.linalg.det(axes))[:, None]  # a rotation, not a mirror
        fade = np.clip(1.0 - data.geom_xpos[self.geoms, 2] / SOFT_FADE, 0.0, 1.0)
        return centre, np.sqrt(np.maximum(var, 0.0)) * fade[:, None], axes

    def __call__(self, data: mujoco.MjData, scene: mujoco.MjvScene) -> None:
        centre, semi, axes = self.ellipses(data)
        for k in range(len(centre)):
            if semi[k].min() < 2e-3 or scene.ngeom >= scene.maxgeom:
                continue
            (ax, bx), (ay, by) = axes[k]  # columns: the principal directions
            mat = np.array([ax, bx, 0.0, ay, by, 0.0, 0.0, 0.0, 1.0])
            mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                                np.array([semi[k, 0], semi[k, 1], 1e-4]),
                                np.array([*centre[k], 5e-4 + 2e-5 * k]), mat, self._rgba)
            scene.ngeom += 1


class SunFollower:
    """Moves the shadow-casting directional lights over the robot, frame by frame.

    A directional light's position only places its shadow box; call the
    follower after ``mj_forward`` and before ``Renderer.update_scene``.
    """

    def __init__(self, model: mujoco.MjModel, joint: str = "root") -> None:
        self.lights = [i for i in range(model.nlight)
                       if model.light_castshadow[i] and
                       model.light_type[i] == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL]
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        self.body = int(model.jnt_bodyid[jid]) if jid >= 0 else min(1, model.nbody - 1)

    def __call__(self, data: mujoco.MjData) -> None:
        com = data.subtree_com[self.body]
        for i in self.lights:
            d = data.light_xdir[i]
            data.light_xpos[i] = com - SUN_DISTANCE * d / max(float(np.linalg.norm(d)), 1e-9)
