"""Body motion measures: mean joint speed (the paper's §4.2.3 cue).

Speeds are in file units per second (cm/s for the Bandai data) on world positions, so the root's travel
counts: a brisk walk is faster than a slow one even where the limbs swing alike.
"""

from __future__ import annotations

import numpy as np


def mean_joint_speed(positions: np.ndarray, frame_time: float) -> float:
    """Mean over frames and joints of |dp/dt| for positions (F, J, 3)."""
    if len(positions) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).mean() / frame_time)
