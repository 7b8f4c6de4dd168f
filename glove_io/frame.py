"""The one frame type every device, recording and pipeline stage passes around."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from glove_io.skeleton import N_JOINTS


@dataclass(slots=True)
class Frame:
    """One hand pose.

    ``angles`` is (27, 3) local Euler angles in degrees, canonical joint order, (x, y, z) per joint
    (see :mod:`glove_io.skeleton`). ``seq`` is the device's 16-bit (or wider) sequence number,
    ``device_time_us`` the device clock in microseconds, ``host_time_s`` the host's monotonic clock
    when the frame was decoded (``time.monotonic()``), ``left_hand`` the hand side.
    """

    angles: np.ndarray
    seq: int = 0
    device_time_us: int = 0
    host_time_s: float = 0.0
    left_hand: bool = False
    extras: dict = field(default_factory=dict)  # protocol-specific (e.g. Senso battery, gesture)

    def __post_init__(self) -> None:
        if self.angles.shape != (N_JOINTS, 3):
            raise ValueError(f"Frame.angles must be ({N_JOINTS}, 3), got {self.angles.shape}")
