"""Hand pose -> drawable geometry (joint points and bone segments), into buffers reused every frame."""

from __future__ import annotations

import numpy as np

from glove_io.skeleton import N_JOINTS, PARENTS, forward_kinematics

#: (child, parent) index pairs, one per bone (26 bones: every joint but the root).
BONES: np.ndarray = np.array([(j, p) for j, p in enumerate(PARENTS) if p >= 0], dtype=np.intp)
#: Where the drawing looks: the palm region, mm (elbow at the origin, +Z along the forearm).
HAND_CENTRE_MM = np.array([0.0, 0.0, 300.0])


class HandGeometry:
    """Joint positions (27, 3) and bone segment endpoints (2 * 26, 3), float32, rewritten in place."""

    def __init__(self) -> None:
        self.joints = np.zeros((N_JOINTS, 3), dtype=np.float32)
        self.segments = np.zeros((2 * len(BONES), 3), dtype=np.float32)
        self.update(np.zeros((N_JOINTS, 3)))

    def update(self, angles_deg: np.ndarray, left_hand: bool = False) -> None:
        """Forward kinematics of one pose (27, 3) degrees into :attr:`joints` and :attr:`segments`."""
        self.set_joints(forward_kinematics(angles_deg, left_hand))

    def set_joints(self, joints: np.ndarray) -> None:
        """Joint positions (27, 3) mm already computed (several hands' forward kinematics at once)."""
        self.joints[:] = joints
        # segments[0::2] = child ends, segments[1::2] = parent ends (GL "lines" mode pairs them).
        np.take(self.joints, BONES[:, 0], axis=0, out=self.segments[0::2])
        np.take(self.joints, BONES[:, 1], axis=0, out=self.segments[1::2])
