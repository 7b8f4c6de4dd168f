"""The 27-joint hand: names, order, parents, bone lengths, axis convention, rest pose, limits and FK.

This module is the single place where the hand's conventions are defined; FK, BVH, the simulator
and the GUI all use it.

Axis convention (right-handed, millimetres, degrees)
---------------------------------------------------
Global frame at the elbow: +Z runs along the forearm from elbow to fingertips, +Y is the back of the
hand (the palm faces -Y), +X points to the thumb side of a *right* hand. A left hand is the mirror
image (x -> -x); frames carry the hand side, angles are the same numbers for both hands.

Every joint's local frame is parallel to the global frame in the rest pose (no pre-rotations), so the
rest pose is "all 81 angles zero": forearm straight, hand flat, fingers straight and together along
+Z with their natural splay given by the offsets, the thumb lying in the palm plane pointing
forwards-outwards.

Each joint carries three local rotations, in degrees, stored as (x, y, z):
- x = flexion about the local X axis; positive curls the bone towards the palm (+Z turns to -Y),
- y = abduction/splay about the local Y axis; positive turns the bone towards +X (the thumb side),
- z = twist about the local Z axis (along the bone).
They compose as R = Rz(z) @ Rx(x) @ Ry(y) (intrinsic Z, then X, then Y: the BVH channel order
"Zrotation Xrotation Yrotation", the one our BVH files use). A joint's rotation moves its
descendants: child_position = position + global_rotation @ child_offset.
"""

from __future__ import annotations

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "elbow",
    "wrist",
    "palm",
    "thumb_metacarpal",
    "thumb_proximal",
    "thumb_distal",
    "thumb_tip",
    *(
        f"{finger}_{part}"
        for finger in ("index", "middle", "ring", "little")
        for part in ("metacarpal", "proximal", "intermediate", "distal", "tip")
    ),
)
N_JOINTS = len(JOINT_NAMES)  # 27
N_CHANNELS = N_JOINTS * 3  # 81
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}
FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
AXES: tuple[str, ...] = ("x", "y", "z")
#: CSV column names after ``time_s``: ``elbow_x, elbow_y, elbow_z, wrist_x, ...``
CHANNEL_NAMES: tuple[str, ...] = tuple(f"{j}_{a}" for j in JOINT_NAMES for a in AXES)
#: BVH rotation channel order matching :func:`euler_to_matrix`.
BVH_ROTATION_ORDER = "ZXY"


def _parent_of(name: str) -> str | None:
    if name == "elbow":
        return None
    if name in ("wrist",):
        return "elbow"
    if name == "palm" or name.endswith("_metacarpal"):
        return "wrist"
    i = JOINT_NAMES.index(name)
    return JOINT_NAMES[i - 1]


PARENTS: tuple[int, ...] = tuple(
    -1 if _parent_of(n) is None else JOINT_INDEX[_parent_of(n)] for n in JOINT_NAMES  # type: ignore[index]
)
CHILDREN: tuple[tuple[int, ...], ...] = tuple(
    tuple(c for c, p in enumerate(PARENTS) if p == j) for j in range(N_JOINTS)
)

#: Bone lengths in mm (Buryanov & Kotiuk 2010, adult hand): metacarpal, proximal, intermediate, distal.
#: The thumb has no intermediate phalanx.
BONE_LENGTHS_MM: dict[str, tuple[float, ...]] = {
    "thumb": (46.0, 32.0, 22.0),
    "index": (68.0, 40.0, 22.0, 16.0),
    "middle": (65.0, 45.0, 26.0, 17.0),
    "ring": (58.0, 41.0, 26.0, 17.0),
    "little": (54.0, 33.0, 18.0, 16.0),
}
FOREARM_LENGTH_MM = 250.0
PALM_CENTRE_MM = np.array([0.0, 0.0, 45.0])

# Where each metacarpal starts (carpometacarpal joint, relative to the wrist) and the rest direction
# of its ray (unit vector in the palm plane, fanned slightly); right hand.
_RAY_BASE_MM = {
    "thumb": np.array([22.0, -8.0, 12.0]),
    "index": np.array([11.0, 0.0, 14.0]),
    "middle": np.array([1.0, 0.0, 14.0]),
    "ring": np.array([-9.0, 0.0, 13.0]),
    "little": np.array([-18.0, 0.0, 11.0]),
}
_RAY_DIRECTION = {
    "thumb": np.array([0.62, -0.15, 0.77]),
    "index": np.array([0.17, 0.0, 0.985]),
    "middle": np.array([0.04, 0.0, 1.0]),
    "ring": np.array([-0.10, 0.0, 0.995]),
    "little": np.array([-0.22, 0.0, 0.975]),
}


def _rest_offsets() -> np.ndarray:
    off = np.zeros((N_JOINTS, 3))
    off[JOINT_INDEX["wrist"]] = (0.0, 0.0, FOREARM_LENGTH_MM)
    off[JOINT_INDEX["palm"]] = PALM_CENTRE_MM
    for finger in FINGERS:
        direction = _RAY_DIRECTION[finger] / np.linalg.norm(_RAY_DIRECTION[finger])
        parts = ("metacarpal", "proximal", "distal", "tip") if finger == "thumb" else (
            "metacarpal", "proximal", "intermediate", "distal", "tip")
        off[JOINT_INDEX[f"{finger}_metacarpal"]] = _RAY_BASE_MM[finger]
        for part, length in zip(parts[1:], BONE_LENGTHS_MM[finger], strict=True):
            off[JOINT_INDEX[f"{finger}_{part}"]] = direction * length
    return off


#: Offset of each joint from its parent, in the parent's frame, in mm (right hand, rest pose).
REST_OFFSETS_MM: np.ndarray = _rest_offsets()
REST_OFFSETS_MM.flags.writeable = False

#: The rest pose: all local rotations zero, shape (27, 3).
REST_POSE_DEG: np.ndarray = np.zeros((N_JOINTS, 3))
REST_POSE_DEG.flags.writeable = False


def _limits() -> np.ndarray:
    """Anatomical limits (min, max) per joint and axis in degrees, shape (27, 3, 2)."""
    lim = np.zeros((N_JOINTS, 3, 2))
    lim[JOINT_INDEX["elbow"]] = [(-30, 30), (-40, 40), (-90, 90)]  # forearm pose/pronation stand-in
    lim[JOINT_INDEX["wrist"]] = [(-70, 80), (-20, 30), (-10, 10)]  # flexion/extension, radial/ulnar
    lim[JOINT_INDEX["palm"]] = [(0, 0), (0, 0), (0, 0)]  # rigid with the wrist
    lim[JOINT_INDEX["thumb_metacarpal"]] = [(-20, 50), (-30, 40), (-30, 30)]  # CMC, saddle joint
    lim[JOINT_INDEX["thumb_proximal"]] = [(-10, 60), (-10, 10), (-10, 10)]  # MCP
    lim[JOINT_INDEX["thumb_distal"]] = [(-15, 80), (0, 0), (0, 0)]  # IP
    lim[JOINT_INDEX["thumb_tip"]] = 0
    for finger in FINGERS[1:]:
        lim[JOINT_INDEX[f"{finger}_metacarpal"]] = [(0, 15 if finger in ("ring", "little") else 5),
                                                    (-3, 3), (-3, 3)]  # CMC barely moves
        lim[JOINT_INDEX[f"{finger}_proximal"]] = [(-30, 90), (-20, 20), (-5, 5)]  # MCP
        lim[JOINT_INDEX[f"{finger}_intermediate"]] = [(0, 110), (0, 0), (0, 0)]  # PIP: hinge
        lim[JOINT_INDEX[f"{finger}_distal"]] = [(-5, 90), (0, 0), (0, 0)]  # DIP: hinge
        lim[JOINT_INDEX[f"{finger}_tip"]] = 0
    return lim


#: Anatomical range per joint and axis, degrees, shape (27, 3, 2) as (min, max). Tip joints and the
#: palm are fixed at 0; hinge joints (PIP, DIP, thumb IP) only flex.
JOINT_LIMITS_DEG: np.ndarray = _limits()
JOINT_LIMITS_DEG.flags.writeable = False


def euler_to_matrix(angles_deg: np.ndarray) -> np.ndarray:
    """Local rotation matrices from (..., 3) Euler angles (x, y, z) in degrees: Rz(z) @ Rx(x) @ Ry(y)."""
    a = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    cx, cy, cz = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sx, sy, sz = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    m = np.empty(a.shape[:-1] + (3, 3))
    # Product Rz @ Rx @ Ry written out (saves three matmuls per joint per frame).
    m[..., 0, 0] = cz * cy - sz * sx * sy
    m[..., 0, 1] = -sz * cx
    m[..., 0, 2] = cz * sy + sz * sx * cy
    m[..., 1, 0] = sz * cy + cz * sx * sy
    m[..., 1, 1] = cz * cx
    m[..., 1, 2] = sz * sy - cz * sx * cy
    m[..., 2, 0] = -cx * sy
    m[..., 2, 1] = sx
    m[..., 2, 2] = cx * cy
    return m


def matrix_to_euler(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`euler_to_matrix` (x in [-90, 90]); returns (..., 3) degrees (x, y, z)."""
    m = np.asarray(m, dtype=np.float64)
    x = np.arcsin(np.clip(m[..., 2, 1], -1.0, 1.0))
    y = np.arctan2(-m[..., 2, 0], m[..., 2, 2])
    z = np.arctan2(-m[..., 0, 1], m[..., 1, 1])
    return np.rad2deg(np.stack([x, y, z], axis=-1))


def forward_kinematics(
    angles_deg: np.ndarray, left_hand: bool = False, offsets_mm: np.ndarray | None = None
) -> np.ndarray:
    """Joint positions in mm, shape (..., 27, 3), from local angles of shape (..., 27, 3) degrees.

    The elbow sits at the origin. ``left_hand`` mirrors the result in x.
    """
    angles = np.asarray(angles_deg, dtype=np.float64)
    if angles.shape[-2:] != (N_JOINTS, 3):
        raise ValueError(f"expected angles of shape (..., {N_JOINTS}, 3), got {angles.shape}")
    offsets = REST_OFFSETS_MM if offsets_mm is None else offsets_mm
    local = euler_to_matrix(angles)
    batch = angles.shape[:-2]
    glob = np.empty(batch + (N_JOINTS, 3, 3))
    pos = np.empty(batch + (N_JOINTS, 3))
    for j, p in enumerate(PARENTS):  # parents precede children in canonical order
        if p < 0:
            glob[..., j, :, :] = local[..., j, :, :]
            pos[..., j, :] = offsets[j]
        else:
            glob[..., j, :, :] = glob[..., p, :, :] @ local[..., j, :, :]
            pos[..., j, :] = pos[..., p, :] + glob[..., p, :, :] @ offsets[j]
    if left_hand:
        pos[..., 0] *= -1.0
    return pos


def clip_to_limits(angles_deg: np.ndarray) -> np.ndarray:
    """Angles clipped into :data:`JOINT_LIMITS_DEG` (same shape as the input, (..., 27, 3))."""
    return np.clip(angles_deg, JOINT_LIMITS_DEG[..., 0], JOINT_LIMITS_DEG[..., 1])


def within_limits(angles_deg: np.ndarray, tolerance_deg: float = 1e-6) -> np.ndarray:
    """Boolean mask (..., 27, 3): which angles lie inside the anatomical limits."""
    a = np.asarray(angles_deg)
    return (a >= JOINT_LIMITS_DEG[..., 0] - tolerance_deg) & (a <= JOINT_LIMITS_DEG[..., 1] + tolerance_deg)
