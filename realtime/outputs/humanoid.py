"""emoglove's hand as Unity humanoid bones: local rotations in Unity's left-handed frame, relative to
the humanoid T-pose (docs/streaming.md has the derivation).

Frames. emoglove's hand (glove_io.skeleton) is right-handed: +Z along the forearm towards the fingers,
+Y the back of the hand, +X the thumb side of a right hand; every joint's frame is parallel to it in the
rest pose (hand flat, fingers straight), and a left hand is the mirror image (x -> -x) with the same
angles. Unity is left-handed: +X right, +Y up, +Z forward (the way a humanoid faces). In the humanoid
T-pose the arms stretch sideways with the palms down, so a right hand's forearm runs along +X, the back
of the hand faces +Y and the thumb points forward (+Z); a left hand's forearm runs along -X. A VMC
receiver (EVMC4U, VSeeFace, VMC4B) applies each bone's local rotation to a normalised rig (every bone's
rest rotation the identity, axes parallel to the world's), which is also how emoglove's joints rest.

So a vector with emoglove coordinates v has Unity coordinates ``A @ v`` with, for a right hand,
``A = [[0,0,1],[0,1,0],[1,0,0]]`` (x->Z, y->Y, z->X; det -1, the change of handedness), and for a left
hand ``A = [[0,0,-1],[0,1,0],[-1,0,0]] @ diag(-1,1,1)`` (the mirror first, then forearm -> -X). A local
rotation R becomes ``A @ R @ A.T`` (a proper rotation again), sent as a unit quaternion (x, y, z, w)
with ``w >= 0``.

Bones. Unity's humanoid has no finger metacarpals: a finger's metacarpal rotation (the carpometacarpal
joint, a few degrees) is folded into its Proximal bone, and the Proximal's local position carries the
metacarpal's rotated length, so a receiver that also applies positions puts the knuckles exactly where
emoglove's FK does. The thumb's three bones are the metacarpal (Unity ThumbProximal, the CMC joint), the
proximal phalanx (ThumbIntermediate) and the distal phalanx (ThumbDistal). The elbow joint's rotation is
the LowerArm bone's, the wrist's the Hand's. Positions are in metres.
"""

from __future__ import annotations

import numpy as np

from glove_io.skeleton import JOINT_INDEX, N_JOINTS, REST_OFFSETS_MM, euler_to_matrix

#: Unity's T-pose frame from emoglove's, per hand side (see the module docstring).
A_RIGHT = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
A_LEFT = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]) @ np.diag([-1.0, 1.0, 1.0])
#: The LowerArm's offset from the UpperArm is not measured by a glove; a typical adult upper arm.
UPPER_ARM_M = 0.28

_FINGERS = ("Index", "Middle", "Ring", "Little")
#: (Unity bone without the side prefix, emoglove joints whose local rotations it composes, in order)
BONES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("LowerArm", ("elbow",)),
    ("Hand", ("wrist",)),
    ("ThumbProximal", ("thumb_metacarpal",)),
    ("ThumbIntermediate", ("thumb_proximal",)),
    ("ThumbDistal", ("thumb_distal",)),
    *((f"{f}{part}", joints) for f in _FINGERS for part, joints in (
        ("Proximal", (f"{f.lower()}_metacarpal", f"{f.lower()}_proximal")),
        ("Intermediate", (f"{f.lower()}_intermediate",)),
        ("Distal", (f"{f.lower()}_distal",)))),
)
N_BONES = len(BONES)  # 17: LowerArm, Hand and the 15 finger bones


def bone_names(left_hand: bool) -> tuple[str, ...]:
    """Unity HumanBodyBones names, e.g. ``RightHand``, ``RightThumbProximal`` ... ``RightLittleDistal``."""
    side = "Left" if left_hand else "Right"
    return tuple(side + name for name, _ in BONES)


_FIRST = np.array([JOINT_INDEX[joints[0]] for _, joints in BONES])
_SECOND = np.array([JOINT_INDEX[joints[1]] if len(joints) > 1 else -1 for _, joints in BONES])
_PROXIMAL = np.flatnonzero(_SECOND >= 0)  # the finger Proximal bones (metacarpal folded in)
_META = _FIRST[_PROXIMAL]


def _rest_positions_mm() -> np.ndarray:
    """Each bone's local position in emoglove coordinates (mm) in the rest pose, shape (17, 3)."""
    pos = np.zeros((N_BONES, 3))
    pos[0] = (0.0, 0.0, UPPER_ARM_M * 1e3)  # elbow: along the (straight) upper arm's line
    for b, (_, joints) in enumerate(BONES[1:], start=1):
        j = JOINT_INDEX[joints[0]]
        pos[b] = REST_OFFSETS_MM[j]
        if len(joints) > 1:  # the Proximal starts where the metacarpal ends
            pos[b] = REST_OFFSETS_MM[j] + REST_OFFSETS_MM[JOINT_INDEX[joints[1]]]
    return pos


_REST_POS_MM = _rest_positions_mm()
_META_BASE_MM = REST_OFFSETS_MM[_META]
_META_LENGTH_MM = REST_OFFSETS_MM[_SECOND[_PROXIMAL]]


def local_rotation_matrices(angles_deg: np.ndarray) -> np.ndarray:
    """The 17 bones' local rotations in emoglove coordinates, shape (..., 17, 3, 3)."""
    return _bone_rotations(_joint_rotations(angles_deg))


def _joint_rotations(angles_deg: np.ndarray) -> np.ndarray:
    angles = np.asarray(angles_deg, dtype=np.float64)
    if angles.shape[-2:] != (N_JOINTS, 3):
        raise ValueError(f"expected angles of shape (..., {N_JOINTS}, 3), got {angles.shape}")
    return euler_to_matrix(angles)


def _bone_rotations(local: np.ndarray) -> np.ndarray:
    bones = local[..., _FIRST, :, :]  # fancy indexing: a copy
    bones[..., _PROXIMAL, :, :] = local[..., _META, :, :] @ local[..., _SECOND[_PROXIMAL], :, :]
    return bones


def unity_bones(angles_deg: np.ndarray, left_hand: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Local positions (..., 17, 3) in metres and rotations (..., 17, 4) as unit quaternions
    (x, y, z, w), w >= 0, in Unity's frame, for the bones of :data:`BONES` (names: :func:`bone_names`)."""
    a = A_LEFT if left_hand else A_RIGHT
    local = _joint_rotations(angles_deg)
    quat = matrix_to_quaternion(a @ _bone_rotations(local) @ a.T)
    pos = np.empty(local.shape[:-3] + (N_BONES, 3))
    pos[...] = _REST_POS_MM
    meta = local[..., _META, :, :]
    pos[..., _PROXIMAL, :] = _META_BASE_MM + (meta @ _META_LENGTH_MM[..., None])[..., 0]
    return (pos @ a.T) * 1e-3, quat


def _quaternion_rows() -> tuple[np.ndarray, np.ndarray]:
    """K = m.reshape(9) @ W + C: each row of K (4x4) is 4 q_i q for one component q_i of q = (x, y, z, w)."""
    rows = [  # (coefficient, matrix element) sums per K entry, the constant 1 as index None
        [[(1, 7), (-1, 5)], [(1, 2), (-1, 6)], [(1, 3), (-1, 1)], [(1, None), (1, 0), (1, 4), (1, 8)]],
        [[(1, None), (1, 0), (-1, 4), (-1, 8)], [(1, 1), (1, 3)], [(1, 2), (1, 6)], [(1, 7), (-1, 5)]],
        [[(1, 1), (1, 3)], [(1, None), (-1, 0), (1, 4), (-1, 8)], [(1, 5), (1, 7)], [(1, 2), (-1, 6)]],
        [[(1, 2), (1, 6)], [(1, 5), (1, 7)], [(1, None), (-1, 0), (-1, 4), (1, 8)], [(1, 3), (-1, 1)]],
    ]
    w, c = np.zeros((9, 16)), np.zeros(16)
    for r, row in enumerate(rows):
        for col, terms in enumerate(row):
            for coef, index in terms:
                if index is None:
                    c[4 * r + col] += coef
                else:
                    w[index, 4 * r + col] += coef
    return w, c


_K_W, _K_C = _quaternion_rows()
_K_DIAGONAL = np.array([3, 4, 9, 14])  # in K's 16 entries: 4w*w, 4x*x, 4y*y, 4z*z


def matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as (x, y, z, w) with w >= 0 from rotation matrices (..., 3, 3).

    Shepperd's method, vectorised: each row of K is 4 q_i q for one component q_i; the row with the
    largest diagonal entry (the largest |q_i|) is the well-conditioned one. (scipy's
    Rotation.from_matrix orthogonalises first, which costs ten times as much per frame.)
    """
    m = np.asarray(m, dtype=np.float64)
    batch = m.shape[:-2]
    k = (m.reshape(-1, 9) @ _K_W + _K_C).reshape(-1, 4, 4)
    best = np.argmax(k.reshape(-1, 16)[:, _K_DIAGONAL], axis=-1)
    q = k[np.arange(len(k)), best]
    q /= np.sqrt((q * q).sum(axis=-1))[:, None]
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)  # of the two equal quaternions, the one with w >= 0
    return q.reshape(batch + (4,))
