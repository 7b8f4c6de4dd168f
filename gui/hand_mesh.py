"""A solid hand from the skeleton's own joints: tapered bones, joint knuckles and a palm slab (numpy only).

The topology (faces) is fixed and made once; each pose only rewrites the vertices, in place, so a view
can upload a new pose every frame without allocating. Sizes are an adult hand's: finger bones taper
from about 9 mm radius at the knuckles to 6 mm at the tips, the palm is a 16 mm thick slab spanning the
metacarpal heads, the forearm a 24 -> 19 mm cone. Everything is in the skeleton's millimetres.
"""

from __future__ import annotations

import numpy as np

from glove_io.skeleton import FINGERS, JOINT_INDEX, N_JOINTS, forward_kinematics

SIDES = 10  # facets around a bone: round enough at hand size, cheap on a software renderer
_PALM_HALF_THICKNESS_MM = 8.0


def _bones() -> tuple[np.ndarray, np.ndarray]:
    """(start joint, end joint) pairs and (start radius, end radius) in mm for every drawn bone."""
    pairs, radii = [(JOINT_INDEX["elbow"], JOINT_INDEX["wrist"])], [(24.0, 19.0)]
    for finger in FINGERS:
        parts = (("metacarpal", "proximal", "distal", "tip") if finger == "thumb"
                 else ("proximal", "intermediate", "distal", "tip"))
        base = {"thumb": 10.5, "index": 9.0, "middle": 9.3, "ring": 8.8, "little": 7.8}[finger]
        if finger == "thumb":
            pairs.append((JOINT_INDEX["wrist"], JOINT_INDEX["thumb_metacarpal"]))
            radii.append((base + 2.0, base + 1.0))
        for i, (a, b) in enumerate(zip(parts[:-1], parts[1:], strict=True)):
            pairs.append((JOINT_INDEX[f"{finger}_{a}"], JOINT_INDEX[f"{finger}_{b}"]))
            r0 = base * (1.0 - 0.12 * i)
            radii.append((r0, r0 * 0.88))
    return np.array(pairs, np.intp), np.array(radii, np.float32)


BONE_PAIRS, BONE_RADII = _bones()
# The palm's outline, thumb side to little side along the knuckles, then back along the wrist.
PALM_OUTLINE = np.array([JOINT_INDEX[n] for n in (
    "index_metacarpal", "index_proximal", "middle_proximal", "ring_proximal", "little_proximal",
    "little_metacarpal", "ring_metacarpal", "middle_metacarpal")], np.intp)
KNUCKLES = np.array([j for j in range(N_JOINTS) if j not in (
    JOINT_INDEX["elbow"], JOINT_INDEX["palm"], *[JOINT_INDEX[f"{f}_metacarpal"] for f in FINGERS[1:]])],
    np.intp)


def _unit_sphere() -> tuple[np.ndarray, np.ndarray]:
    """An octahedron subdivided once: 18 vertices, 32 faces (enough for a knuckle)."""
    v = [np.array(p, float) for p in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))]
    faces = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    cache: dict[tuple[int, int], int] = {}

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in cache:
            m = v[a] + v[b]
            v.append(m / np.linalg.norm(m))
            cache[key] = len(v) - 1
        return cache[key]

    out = []
    for a, b, c in faces:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
    return np.array(v, np.float32), np.array(out, np.int32)


_SPHERE_V, _SPHERE_F = _unit_sphere()


def _faces() -> np.ndarray:
    faces = []
    # bones: two rings of SIDES vertices each -> 2 * SIDES triangles per bone, plus end caps
    for b in range(len(BONE_PAIRS)):
        o = b * 2 * SIDES
        for i in range(SIDES):
            j = (i + 1) % SIDES
            faces += [(o + i, o + j, o + SIDES + i), (o + j, o + SIDES + j, o + SIDES + i)]
    offset = len(BONE_PAIRS) * 2 * SIDES
    for k in range(len(KNUCKLES)):
        faces += (_SPHERE_F + offset + k * len(_SPHERE_V)).tolist()
    offset += len(KNUCKLES) * len(_SPHERE_V)
    # palm: outline on the back (n), on the front (n), and each side a centre vertex for the fans
    n = len(PALM_OUTLINE)
    back, front, centre_back, centre_front = offset, offset + n, offset + 2 * n, offset + 2 * n + 1
    for i in range(n):
        j = (i + 1) % n
        faces += [(centre_back, back + i, back + j), (centre_front, front + j, front + i),
                  (back + i, front + i, back + j), (back + j, front + i, front + j)]
    return np.array(faces, np.int32)


def _knuckle_radii() -> np.ndarray:
    """Each knuckle as wide as the widest bone end that meets it."""
    radii = np.zeros(N_JOINTS, np.float32)
    for (a, b), (ra, rb) in zip(BONE_PAIRS, BONE_RADII, strict=True):
        radii[a], radii[b] = max(radii[a], ra), max(radii[b], rb)
    return radii[KNUCKLES]


FACES = _faces()
KNUCKLE_RADII = _knuckle_radii()
N_VERTICES = len(BONE_PAIRS) * 2 * SIDES + len(KNUCKLES) * len(_SPHERE_V) + 2 * len(PALM_OUTLINE) + 2
_ANGLES = np.linspace(0.0, 2.0 * np.pi, SIDES, endpoint=False)
_COS, _SIN = np.cos(_ANGLES).astype(np.float32), np.sin(_ANGLES).astype(np.float32)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross's axis handling costs more than the products here)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.sqrt((v * v).sum(axis=-1, keepdims=True)), 1e-6)


_X_AXIS, _Y_AXIS = np.array([1.0, 0.0, 0.0], np.float32), np.array([0.0, 1.0, 0.0], np.float32)
_N_BONE_VERTICES = len(BONE_PAIRS) * 2 * SIDES
_N_SPHERE_VERTICES = len(KNUCKLES) * len(_SPHERE_V)


def mesh_vertices(joints: np.ndarray, vertices: np.ndarray, normals: np.ndarray) -> None:
    """Write the meshes of hands with joint positions ``joints`` (H, 27, 3) mm into ``vertices`` and
    ``normals`` (H, N_VERTICES, 3), all hands in one pass. Normals are exact (radial on bones and
    knuckles, the slab's own on the palm)."""
    joints = np.asarray(joints, np.float32)
    hands = len(joints)
    a, b = joints[:, BONE_PAIRS[:, 0]], joints[:, BONE_PAIRS[:, 1]]  # (H, bones, 3)
    d = _unit(b - a)
    # any vector not along the bone makes its cross-section frame
    ref = np.where(np.abs(d[..., :1]) < 0.9, _X_AXIS, _Y_AXIS)
    u = _unit(_cross(d, ref))
    v = _cross(d, u)
    ring = _COS[:, None] * u[:, :, None, :] + _SIN[:, None] * v[:, :, None, :]  # (H, bones, sides, 3)
    bones = vertices[:, :_N_BONE_VERTICES].reshape(hands, len(BONE_PAIRS), 2, SIDES, 3)
    bones[:, :, 0] = a[:, :, None, :] + BONE_RADII[:, 0, None, None] * ring
    bones[:, :, 1] = b[:, :, None, :] + BONE_RADII[:, 1, None, None] * ring
    normals[:, :_N_BONE_VERTICES].reshape(hands, len(BONE_PAIRS), 2, SIDES, 3)[:] = ring[:, :, None]
    o = _N_BONE_VERTICES
    spheres = vertices[:, o: o + _N_SPHERE_VERTICES].reshape(hands, len(KNUCKLES), -1, 3)
    spheres[:] = joints[:, KNUCKLES, None, :] + _SPHERE_OFFSETS
    normals[:, o: o + _N_SPHERE_VERTICES] = _SPHERE_NORMALS
    o += _N_SPHERE_VERTICES
    outline = joints[:, PALM_OUTLINE]  # (H, n, 3)
    across = outline[:, 1] - outline[:, 4]  # index knuckle to little knuckle
    along = outline[:, 2] - joints[:, JOINT_INDEX["wrist"]]
    normal = _unit(_cross(along, across))[:, None, :]  # (H, 1, 3)
    n = len(PALM_OUTLINE)
    half = _PALM_HALF_THICKNESS_MM * normal
    vertices[:, o: o + n] = outline + half
    vertices[:, o + n: o + 2 * n] = outline - half
    centre = outline.mean(axis=1, keepdims=True)
    vertices[:, o + 2 * n: o + 2 * n + 1] = centre + half
    vertices[:, o + 2 * n + 1: o + 2 * n + 2] = centre - half
    normals[:, o: o + n] = normal
    normals[:, o + n: o + 2 * n] = -normal
    normals[:, o + 2 * n: o + 2 * n + 1] = normal
    normals[:, o + 2 * n + 1: o + 2 * n + 2] = -normal


_SPHERE_OFFSETS = (KNUCKLE_RADII[:, None, None] * _SPHERE_V[None]).astype(np.float32)  # (knuckles, v, 3)
_SPHERE_NORMALS = np.broadcast_to(_SPHERE_V[None], (len(KNUCKLES), len(_SPHERE_V), 3)).reshape(-1, 3)


class HandMesh:
    """Vertices and unit normals (N_VERTICES, 3) float32 of one pose, rewritten in place by
    :meth:`update`; faces fixed. ``vertices``/``normals`` may be given: rows of a larger array that
    holds several hands (a view drawing many hands uploads them at once)."""

    faces = FACES

    def __init__(self, vertices: np.ndarray | None = None, normals: np.ndarray | None = None) -> None:
        self.vertices = np.zeros((N_VERTICES, 3), np.float32) if vertices is None else vertices
        self.normals = np.zeros((N_VERTICES, 3), np.float32) if normals is None else normals
        self.joints = np.zeros((N_JOINTS, 3), np.float32)
        self.update(np.zeros((N_JOINTS, 3)))

    def update(self, angles_deg: np.ndarray, left_hand: bool = False) -> None:
        self.update_from_joints(forward_kinematics(angles_deg, left_hand))

    def update_from_joints(self, joints: np.ndarray) -> None:
        self.joints[:] = joints
        mesh_vertices(self.joints[None], self.vertices[None], self.normals[None])
