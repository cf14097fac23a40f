"""The ERS-7's visual meshes, generated from its dimensions with numpy.

Every part is built from smooth closed surfaces: superellipsoids (the trunk,
head, visor, muzzle, ears, leg casings, paw pads) and lofted tubes (the neck
and the tail). The sizes are the robot's published ones where a source gives
them (the trunk spans the Webots body mesh's extent, the head the Webots head
capsule, the leg casings the collision shapes of :mod:`zmpgait.robot.ers7`,
which follow rUNSWift's measurements); the rest (how round a casing is, where
the visor ends) is drawn to look like the robot and moves no physics: the
meshes are visual only (geom group 1, no collisions, no mass).

Each mesh is given in the frame of the body (or head frame) it hangs on, in
metres, its vertices on a grid of 2**-17 m (7.6 µm): such numbers are exact in
float32 and print as short decimals, so a mesh written inline in MJCF
(``<mesh vertex=... face=...>``) and the same mesh read from an OBJ file of
:func:`write_meshes` compile to bit-identical arrays. Leg meshes are symmetric
about their leg plane, so the left and right legs share them. Faces wind
counter-clockwise seen from outside (MuJoCo checks this); every mesh is closed.

The generation is deterministic (no randomness, fixed resolutions) and cached.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import pairwise
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from zmpgait.robot.description import MM, RobotDescription

GRID = 2.0 ** -17
"""[m] vertex grid: exact in float32 and in short decimals."""
RESOLUTION = 0.7
"""Scale of every part's ring counts: the meshes' size (about 3000 vertices in all)
against smoothness; each model build parses and processes them (tens of ms)."""


def _n(count: int) -> int:
    """A ring count scaled by :data:`RESOLUTION`, even, at least 6."""
    return max(6, 2 * round(count * RESOLUTION / 2))

MATERIALS: dict[str, dict[str, str]] = {
    # Pearl-white plastic casing, satin.
    "ers7_white": {"rgba": "0.9 0.9 0.92 1", "specular": "0.35", "shininess": "0.45"},
    # Grey joint covers and ears.
    "ers7_grey": {"rgba": "0.42 0.43 0.46 1", "specular": "0.3", "shininess": "0.4"},
    # The smoked face visor and the rubber paw pads: dark, the visor glossy.
    "ers7_dark": {"rgba": "0.07 0.07 0.09 1", "specular": "0.6", "shininess": "0.8"},
}
"""MuJoCo materials of the visual meshes (``<material>`` attributes)."""


@dataclass(frozen=True)
class TriMesh:
    """A closed triangle mesh [m]: ``vertices (n, 3)``, ``faces (m, 3)`` (0-based)."""

    name: str
    vertices: NDArray[np.float64]
    faces: NDArray[np.int32]

    def volume(self) -> float:
        """Signed enclosed volume [m³]: positive when the faces wind outward."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def is_closed(self) -> bool:
        """Every edge is shared by exactly two faces, walked once each way."""
        f = self.faces
        edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        fwd = {tuple(e) for e in edges.tolist()}
        return len(fwd) == len(edges) and all((b, a) in fwd for a, b in fwd)

    def vertex_text(self) -> str:
        """The vertices as MJCF ``vertex`` text (exact: grid values, shortest repr)."""
        return " ".join(repr(float(v)) for v in self.vertices.ravel())

    def face_text(self) -> str:
        """The faces as MJCF ``face`` text."""
        return " ".join(str(int(i)) for i in self.faces.ravel())

    def obj_text(self) -> str:
        """The mesh as a Wavefront OBJ file (the same numbers as :meth:`vertex_text`)."""
        lines = [f"# {self.name}: zmpgait's generated ERS-7 visual mesh, metres",
                 *(f"v {x!r} {y!r} {z!r}" for x, y, z in self.vertices.tolist()),
                 *(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in self.faces.tolist())]
        return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class VisualPart:
    """One visual geom: a mesh on a body.

    Attributes:
        name: geom name (``{leg}_`` is prefixed on leg parts).
        body: ``trunk``, ``head`` (the head body), ``head_top`` (the head's
            frame at the second tilt axis), or ``rotator``/``thigh``/``shank``
            for each leg.
        mesh: mesh name (:func:`ers7_meshes`).
        material: a key of :data:`MATERIALS`.
        pos: geom position in the body frame [m], left-leg form (y mirrored
            for right legs).
    """

    name: str
    body: str
    mesh: str
    material: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _spow(x: NDArray, p: float | NDArray) -> NDArray:
    return np.sign(x) * np.abs(x) ** p


def _loft(centers: NDArray, u_ref: NDArray, half_u: NDArray, half_v: NDArray,
          exponent: float, n_around: int) -> tuple[NDArray, NDArray]:
    """Rings of superellipse sections along a path; a ring of zero size is one vertex.

    Ring k is ``c + a cos^(2/e) θ u + b sin^(2/e) θ v`` with ``t`` the path's
    tangent, ``u`` the part of ``u_ref`` across it and ``v = t x u``, so that
    (u, v, t) is right-handed and the faces below wind outward.
    """
    centers = np.asarray(centers, float)
    t = np.gradient(centers, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    u = u_ref - np.einsum("ij,j->i", t, u_ref)[:, None] * t
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(t, u)
    theta = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    cu, cv = _spow(np.cos(theta), 2.0 / exponent), _spow(np.sin(theta), 2.0 / exponent)
    verts: list[NDArray] = []
    rings: list[list[int]] = []
    for k in range(len(centers)):
        if half_u[k] <= 0 or half_v[k] <= 0:
            rings.append([sum(len(x) for x in verts)])
            verts.append(centers[k][None])
            continue
        ring = (centers[k] + half_u[k] * cu[:, None] * u[k] + half_v[k] * cv[:, None] * v[k])
        start = sum(len(x) for x in verts)
        rings.append(list(range(start, start + n_around)))
        verts.append(ring)
    faces = []
    for r0, r1 in pairwise(rings):
        for i in range(n_around):
            j = (i + 1) % n_around
            if len(r0) == 1:
                faces.append((r0[0], r1[j], r1[i]))
            elif len(r1) == 1:
                faces.append((r0[i], r0[j], r1[0]))
            else:
                faces += [(r0[i], r0[j], r1[j]), (r0[i], r1[j], r1[i])]
    return np.concatenate(verts), np.asarray(faces, np.int64)


def superellipsoid(semi: tuple[float, float, float], center=(0.0, 0.0, 0.0),
                   ends: float = 2.0, section: float = 2.0, axis=(1.0, 0.0, 0.0),
                   up=(0.0, 0.0, 1.0), n_along: int = 14,
                   n_around: int = 28) -> tuple[NDArray, NDArray]:
    """A superellipsoid [m]: semi-axes ``(along axis, across, along up)``.

    ``ends`` is the profile exponent along ``axis`` (2: round, larger: blunter
    ends), ``section`` the exponent of its cross-sections (2: elliptical,
    larger: a rounded box). ``axis`` and ``up`` need not be unit vectors.
    """
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    up = np.asarray(up, float)
    phi = np.linspace(-np.pi / 2, np.pi / 2, _n(n_along) + 1)
    tau = _spow(np.sin(phi), 2.0 / ends)
    scale = _spow(np.cos(phi), 2.0 / ends)
    scale[[0, -1]] = 0.0
    centers = np.asarray(center, float) + semi[0] * tau[:, None] * axis
    # u = up across the axis carries semi[2]; v = t x u carries semi[1]
    return _loft(centers, up, semi[2] * scale, semi[1] * scale, section, _n(n_around))


def tube(path: NDArray, radius: NDArray, up=(0.0, 1.0, 0.0), n_around: int = 16,
         cap: int = 4) -> tuple[NDArray, NDArray]:
    """A round tube along ``path (n, 3)`` of ``radius (n,)`` [m], its ends domed."""
    path, radius = np.asarray(path, float), np.asarray(radius, float)
    d0 = (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    d1 = (path[-1] - path[-2]) / np.linalg.norm(path[-1] - path[-2])
    ang = np.linspace(np.pi / 2, 0.0, cap + 1)[:-1]  # from the tip to just short of the rim
    head_c = path[0] - (np.sin(ang) * radius[0])[:, None] * d0
    tail_c = path[-1] + (np.sin(ang[::-1]) * radius[-1])[:, None] * d1
    centers = np.concatenate([head_c, path, tail_c])
    radii = np.concatenate([np.cos(ang) * radius[0], radius, np.cos(ang[::-1]) * radius[-1]])
    radii[[0, -1]] = 0.0
    return _loft(centers, np.asarray(up, float), radii, radii, 2.0, _n(n_around))


def _mesh(name: str, *parts: tuple[NDArray, NDArray]) -> TriMesh:
    verts, faces, n = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + n)
        n += len(v)
    v = np.round(np.concatenate(verts) / GRID) * GRID
    return TriMesh(name, v, np.concatenate(faces).astype(np.int32))


def _mirror_pair(v: NDArray, f: NDArray) -> tuple[NDArray, NDArray]:
    """A part and its mirror image in the plane y = 0, the part at +y (ears)."""
    m = v * [1.0, -1.0, 1.0]
    return np.concatenate([v, m]), np.concatenate([f, f[:, ::-1] + len(v)])


def _deg_dir(angle_deg: float) -> tuple[float, float, float]:
    """Unit vector in the x-z plane pitched ``angle_deg`` below +x."""
    a = np.radians(angle_deg)
    return (float(np.cos(a)), 0.0, float(-np.sin(a)))


@lru_cache(maxsize=4)
def ers7_meshes(robot: RobotDescription) -> dict[str, TriMesh]:
    """The visual meshes of ``robot`` (an ERS-7 description), by name."""
    t, fore, hind = robot.trunk, robot.fore, robot.hind
    mm = MM
    out: dict[str, TriMesh] = {}
    # Trunk: the Webots body mesh's extent, x -117..114, y +-50, z -53..60 mm
    # [Wb BODY_MAIN], as a rounded box: blunt ends, squarish sections.
    out["trunk"] = _mesh("trunk", superellipsoid(
        (115.5 * mm, 50 * mm, 56.5 * mm), (-1.5 * mm, 0, 3.5 * mm), ends=3.2, section=3.0,
        n_along=24, n_around=36))
    # Tail: a short stub rising backwards from its pivot [Tk].
    px, _, pz = t.tail_pivot
    s = np.linspace(0, 1, 6)
    tail_path = np.stack([px - 6 * mm - 28 * mm * s ** 1.3, 0 * s, pz + 8 * mm + 40 * mm * s], 1)
    out["tail"] = _mesh("tail", tube(tail_path, (8.5 - 3.5 * s) * mm, n_around=14))
    # Neck: from the tilt pivot to the second tilt axis, radius 11.7 mm [Wb BXNECK].
    neck = np.array([[0, 0, 0], [0, 0, t.neck_length - 12 * mm]])
    neck = np.linspace(neck[0], neck[1], 4)
    out["neck"] = _mesh("neck", tube(neck, np.full(4, 12 * mm), up=(1, 0, 0)))
    # Head, relative to the second tilt axis: the Webots head capsule (radius
    # 34 mm, its axis (5, -10)..(63, -28) mm, pitched 17 deg) [Wb BXHEAD_MIDDLE]
    # as a rounded helmet a little wider than tall; the visor, a smoked dome on
    # its front around the camera (81 mm ahead, 14.6 mm below the axis) [Tk];
    # the muzzle below the visor; the ears, flaps on the sides [Wb BXEAR 6 x 83 x 45 mm].
    head_axis = _deg_dir(17.0)
    head_semi, head_c = np.array([59, 37, 35]) * mm, np.array([30, 0, -16]) * mm
    head_shape = {"ends": 2.2, "section": 2.4, "axis": head_axis, "up": (0.3, 0, 1)}
    out["head"] = _mesh("head", superellipsoid(head_semi, head_c, **head_shape,
                                               n_along=22, n_around=36))
    # The visor: the head's own shape, shrunk (to 92 % along, 90 % across) and
    # moved 8 mm along the face's direction (30 deg below the fore-aft axis), so
    # that it stands 3-4 mm proud of the head over the front of the face.
    out["visor"] = _mesh("visor", superellipsoid(
        head_semi * [0.92, 0.9, 0.9], head_c + 8 * mm * np.asarray(_deg_dir(30.0)),
        **head_shape, n_along=22, n_around=36))
    out["muzzle"] = _mesh("muzzle", superellipsoid(
        (22 * mm, 20 * mm, 10 * mm), (56 * mm, 0, -50 * mm), ends=2.4, section=2.6,
        axis=_deg_dir(14.0), n_along=12, n_around=28))
    ear = superellipsoid((23 * mm, 2.5 * mm, 16 * mm), (-12 * mm, 37.5 * mm, -12 * mm),
                         ends=2.2, section=2.2, axis=_deg_dir(115.0), up=(0.9, -0.15, 0.4),
                         n_along=10, n_around=20)
    out["ears"] = _mesh("ears", _mirror_pair(*ear))
    # Shoulder/hip: the J1 drum, radius 20 mm [Wb BXFORELEG_J1 radius 32 mm,
    # mostly inside the trunk], its axis across the body.
    out["shoulder"] = _mesh("shoulder", superellipsoid(
        (11 * mm, 20 * mm, 20 * mm), (0, 0, 0), ends=4.0, section=2.0, axis=(0, 1, 0),
        up=(0, 0, 1), n_along=10, n_around=28))
    for kind, leg in (("fore", fore), ("hind", hind)):
        knee = np.asarray(leg.knee) * [1, 0, 1]
        # Thigh: a rounded box from hip to knee, 36 x 32 mm at the hip, 30 x 29 at
        # the knee [Wb BXFORELEG_J2 33 x 28 mm; it covers the 14 mm collision capsule].
        length = float(np.linalg.norm(knee))
        out[f"{kind}_thigh"] = _mesh(f"{kind}_thigh", superellipsoid(
            (length / 2 + 14 * mm, 16 * mm, 18 * mm), knee / 2, ends=2.6, section=3.0,
            axis=knee, up=(1, 0, 0), n_along=14, n_around=28))
        paw = np.asarray(leg.paw) - np.asarray(leg.knee)
        pad = superellipsoid((14 * mm, 13.5 * mm, 12.5 * mm), paw - [0, 0, 0.6 * mm],
                             ends=2.2, section=2.4, n_along=10, n_around=24)
        out[f"{kind}_pad"] = _mesh(f"{kind}_pad", pad)
        if kind == "fore":
            # Forearm: the collision ellipsoid (20 x 18.5 x 36 mm at (-5, 0, -40),
            # rUNSWift's cowl) drawn a little fuller; the knee housing above it
            # [Wb BXFOREKNEE 33 x 40 x 26 mm].
            f_ = next(s for s in leg.casing if s.name == "forearm")
            casing = superellipsoid((f_.size[2] + 0.5 * mm, f_.size[1] + 1 * mm,
                                     f_.size[0] + 1 * mm), f_.pos, ends=2.2, section=2.5,
                                    axis=(0, 0, -1), up=(1, 0, 0), n_along=18, n_around=30)
            knee_box = superellipsoid((15 * mm, 17.5 * mm, 14 * mm), (0, 0, -8 * mm),
                                      ends=3.0, section=3.0, n_along=10, n_around=24)
            out["fore_shank"] = _mesh("fore_shank", casing, knee_box)
        else:
            # Hind shin: along the collision capsule (radius 16 mm, 10..52 mm below
            # the knee), a knee housing, and the foot from heel to toes around the
            # toes sphere (rUNSWift's toe point) [Wb BXHINDLEGLOWERLEG 80 x 35 mm].
            shin = next(s for s in leg.casing if s.name == "shin")
            a, b = np.asarray(shin.fromto[:3]), np.asarray(shin.fromto[3:])
            shin_mesh = superellipsoid((float(np.linalg.norm(b - a)) / 2 + 17 * mm, 17.5 * mm,
                                        18 * mm), (a + b) / 2, ends=2.4, section=2.6,
                                       axis=b - a, up=(1, 0, 0), n_along=16, n_around=28)
            toes = next(s for s in leg.casing if s.name == "toes")
            foot_c = (np.asarray(toes.pos) + paw) / 2 + [0, 0, 4 * mm]
            foot = superellipsoid((float(np.linalg.norm(np.asarray(toes.pos) - paw)) / 2
                                   + 10 * mm, 15 * mm, 11 * mm), foot_c, ends=2.4,
                                  section=2.6, axis=np.asarray(toes.pos) - paw,
                                  n_along=12, n_around=24)
            knee_box = superellipsoid((15 * mm, 17.5 * mm, 15 * mm), (0, 0, -6 * mm),
                                      ends=3.0, section=3.0, n_along=10, n_around=24)
            out["hind_shank"] = _mesh("hind_shank", shin_mesh, knee_box, foot)
    return out


@lru_cache(maxsize=4)
def mesh_texts(robot: RobotDescription) -> dict[str, tuple[str, str]]:
    """``{name: (vertex text, face text)}`` of :func:`ers7_meshes`, for inline MJCF."""
    return {name: (m.vertex_text(), m.face_text()) for name, m in ers7_meshes(robot).items()}


def visual_parts(robot: RobotDescription) -> tuple[VisualPart, ...]:
    """Where each mesh of :func:`ers7_meshes` goes: geom, body, material, position."""
    side = robot.fore.knee[1]  # the leg plane, 4.7 mm outward of the hip [Tk]
    parts = [
        VisualPart("trunk_shell", "trunk", "trunk", "ers7_white"),
        VisualPart("tail", "trunk", "tail", "ers7_white"),
        VisualPart("neck", "head", "neck", "ers7_grey"),
        VisualPart("head_shell", "head_top", "head", "ers7_white"),
        VisualPart("visor", "head_top", "visor", "ers7_dark"),
        VisualPart("muzzle", "head_top", "muzzle", "ers7_white"),
        VisualPart("ears", "head_top", "ears", "ers7_grey"),
    ]
    for kind in ("fore", "hind"):
        parts += [
            VisualPart(f"{kind}:shoulder", "rotator", "shoulder", "ers7_grey",
                       (0.0, 12 * MM, 0.0)),
            VisualPart(f"{kind}:thigh_shell", "thigh", f"{kind}_thigh", "ers7_white",
                       (0.0, side, 0.0)),
            VisualPart(f"{kind}:shank_shell", "shank", f"{kind}_shank", "ers7_white"),
            VisualPart(f"{kind}:pad", "shank", f"{kind}_pad", "ers7_dark"),
        ]
    return tuple(parts)


MESH_DIR = "assets"
"""Folder of the mesh files in an exported model folder."""


def mesh_file(name: str) -> str:
    """File name of mesh ``name`` in :data:`MESH_DIR`."""
    return f"{name}.obj"


def write_meshes(folder: str | Path, robot: RobotDescription) -> list[Path]:
    """Write each mesh of ``robot`` as an OBJ file into ``folder``; return the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, mesh in ers7_meshes(robot).items():
        path = folder / mesh_file(name)
        path.write_text(mesh.obj_text(), encoding="utf-8")
        paths.append(path)
    return paths
