"""The model folder's thumbnail: the robot alone on white, rendered offscreen.

As MuJoCo Menagerie shows each model: a square render of the robot in its
``home`` pose, from its left front, on a plain white background, no floor.
:func:`render_thumbnail` renders it in a child process
(``python -m zmpgait.outputs.render.thumbnail SCENE.xml OUT.png SIZE``), trying
each offscreen OpenGL backend in turn as the videos do
(:mod:`zmpgait.outputs.render.video`), and raises
:class:`~zmpgait.outputs.render.video.VideoError` if none works.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

THUMBNAIL_SIZE = 640
"""[px] width and height of the thumbnail."""
AZIMUTH, ELEVATION = 140.0, -18.0
"""[deg] the thumbnail camera: from the robot's left front, a little above."""
FILL = 0.95
"""Fraction of the frame the corners of the boxes around the robot's shapes span (the
robot itself, inside its boxes, a little less)."""
FOVY = 45.0
"""[deg] vertical field of view of MuJoCo's free camera (``<visual><global fovy>``)."""


def thumbnail_scene(robot_doc: ET.Element) -> str:
    """MJCF text of the robot document alone (meshes inline) on a white background,
    with a key light and a fill light and no floor."""
    root = ET.fromstring(ET.tostring(robot_doc))
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "headlight", ambient="0.45 0.45 0.45", diffuse="0.35 0.35 0.35",
                  specular="0.1 0.1 0.1")
    ET.SubElement(visual, "global", offwidth="1024", offheight="1024", fovy=f"{FOVY:g}")
    ET.SubElement(visual, "quality", offsamples="8")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", name="white_sky", type="skybox", builtin="flat",
                  rgb1="1 1 1", rgb2="1 1 1", width="16", height="16")
    world = root.find("worldbody")
    assert world is not None
    ET.SubElement(world, "light", name="key", pos="0.6 1.0 1.5", dir="-0.35 -0.6 -0.75",
                  directional="true", diffuse="0.55 0.55 0.55", specular="0.25 0.25 0.25",
                  castshadow="false")
    ET.SubElement(world, "light", name="fill", pos="0.6 -1.0 0.6", dir="-0.4 0.7 -0.4",
                  directional="true", diffuse="0.2 0.2 0.2", specular="0 0 0",
                  castshadow="false")
    return ET.tostring(root, encoding="unicode")


def camera_distance(corners: np.ndarray, lookat: np.ndarray, azimuth: float,
                    elevation: float, fovy: float = FOVY, fill: float = FILL) -> float:
    """[m] the free camera's distance from ``lookat`` at which every point of
    ``corners (n, 3)`` lies within ``fill`` of a square frame's half-width."""
    fwd, right, up = _basis(azimuth, elevation)
    d = corners - lookat
    depth = d @ fwd
    half = fill * np.tan(np.radians(fovy) / 2)
    need = np.maximum(np.abs(d @ right), np.abs(d @ up)) / half - depth
    return float(need.max())


def _basis(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) of MuJoCo's free camera at ``azimuth``, ``elevation`` [deg]."""
    az, el = np.radians(azimuth), np.radians(elevation)
    fwd = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return fwd, right, np.cross(right, fwd)


def outline_offset(corners: np.ndarray, lookat: np.ndarray, azimuth: float,
                   elevation: float) -> np.ndarray:
    """[m] the shift of ``lookat`` across the view that centres the outline of
    ``corners`` (an orthographic estimate, exact in the limit of a far camera)."""
    _, right, up = _basis(azimuth, elevation)
    d = corners - lookat
    x, y = d @ right, d @ up
    return (x.min() + x.max()) / 2 * right + (y.min() + y.max()) / 2 * up


def render_thumbnail_now(xml: str, size: int = THUMBNAIL_SIZE) -> np.ndarray:
    """The thumbnail image ``(size, size, 3)`` of scene ``xml`` (this process's GL)."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    if m.nkey:
        mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    shown = np.flatnonzero((m.geom_group < 3) & (m.geom_rgba[:, 3] > 0))
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    box = m.geom_aabb[shown]
    local = box[:, None, :3] + signs[None] * box[:, None, 3:]
    rot = d.geom_xmat[shown].reshape(-1, 3, 3)
    corners = (d.geom_xpos[shown][:, None] + np.einsum("nij,nkj->nki", rot, local)).reshape(-1, 3)
    cam = mujoco.MjvCamera()
    cam.azimuth, cam.elevation = AZIMUTH, ELEVATION
    lookat = (corners.min(axis=0) + corners.max(axis=0)) / 2
    for _ in range(3):  # centre the robot's outline in the frame, then fit it
        lookat = lookat + outline_offset(corners, lookat, AZIMUTH, ELEVATION)
    cam.lookat[:] = lookat
    cam.distance = camera_distance(corners, lookat, AZIMUTH, ELEVATION)
    with mujoco.Renderer(m, size, size) as renderer:
        renderer.update_scene(d, camera=cam)
        return renderer.render()


def render_thumbnail(robot_doc: ET.Element, size: int = THUMBNAIL_SIZE) -> bytes:
    """The PNG bytes of the thumbnail of ``robot_doc`` (meshes inline).

    Raises:
        VideoError: no offscreen OpenGL backend rendered it.
    """
    from zmpgait.outputs.render.video import BACKENDS, VideoError

    wanted = os.environ.get("MUJOCO_GL", "").lower()
    errors = []
    with tempfile.TemporaryDirectory(prefix="zmpgait-thumb-") as tmp:
        scene, path = Path(tmp) / "scene.xml", Path(tmp) / "thumbnail.png"
        scene.write_text(thumbnail_scene(robot_doc), encoding="utf-8")
        for backend in [wanted] if wanted in BACKENDS else list(BACKENDS):
            env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
            proc = subprocess.run([sys.executable, "-m", "zmpgait.outputs.render.thumbnail",
                                   str(scene), str(path), str(size)], env=env,
                                  stdin=subprocess.DEVNULL, capture_output=True, text=True)
            if proc.returncode == 0:
                return path.read_bytes()
            lines = [s for s in proc.stderr.splitlines() if s.strip()]
            errors.append(f"{backend}: {lines[-1] if lines else proc.returncode} "
                          f"(needs the {BACKENDS[backend]})")
    raise VideoError("the thumbnail could not be rendered offscreen:\n  " + "\n  ".join(errors))


def main(scene: str, out: str, size: str) -> int:
    import imageio.v2 as imageio

    image = render_thumbnail_now(Path(scene).read_text(encoding="utf-8"), int(size))
    imageio.imwrite(out, image)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
