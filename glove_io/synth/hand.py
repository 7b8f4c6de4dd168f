"""Hand-level pieces of the generator: the relaxed pose, finger coupling, limits and glove noise.

A gesture is built as (relaxed pose) + (action deltas), where the action writes flexion of the MCP
(``*_proximal``) and PIP (``*_intermediate``) joints and the DIP (``*_distal``) follows the PIP with
a per-performer ratio near 2/3, as the tendons of real fingers couple them (Rijpkema & Girard 1991;
Lin, Wu & Huang 2000 measured DIP ~ 2/3 PIP). Joint limits are those of
:data:`glove_io.skeleton.JOINT_LIMITS_DEG`: a soft saturation keeps large (angry) motions smooth
near the anatomical stops, then a hard clip guarantees every frame, noise included, is inside them.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from glove_io.skeleton import FINGERS, JOINT_INDEX, JOINT_LIMITS_DEG, N_JOINTS

LONG_FINGERS: tuple[str, ...] = FINGERS[1:]
X, Y, Z = 0, 1, 2

#: Channels (joint index, axis) whose motion makes up a gesture's range: finger MCP/PIP flexion and
#: MCP splay, thumb CMC/MCP/IP, wrist flexion and deviation.
ACTIVE_CHANNELS: tuple[tuple[int, int], ...] = (
    *((JOINT_INDEX[f"{f}_proximal"], X) for f in LONG_FINGERS),
    *((JOINT_INDEX[f"{f}_intermediate"], X) for f in LONG_FINGERS),
    *((JOINT_INDEX[f"{f}_proximal"], Y) for f in LONG_FINGERS),
    (JOINT_INDEX["thumb_metacarpal"], X), (JOINT_INDEX["thumb_metacarpal"], Y),
    (JOINT_INDEX["thumb_proximal"], X), (JOINT_INDEX["thumb_distal"], X),
    (JOINT_INDEX["wrist"], X), (JOINT_INDEX["wrist"], Y),
)

#: Glove sensor noise: white Gaussian (degrees, 1 sigma) of an IMU glove's fused joint angles, and
#: the resolution of the binary protocol (int16 centidegrees).
SENSOR_NOISE_DEG = 0.05
QUANTUM_DEG = 0.01


def relaxed_pose() -> np.ndarray:
    """A relaxed hand resting on a table (27, 3) degrees: the cascade of finger flexion towards the
    little finger, slightly extended wrist, thumb resting beside the index finger."""
    pose = np.zeros((N_JOINTS, 3))
    pose[JOINT_INDEX["wrist"]] = (-5.0, 0.0, 0.0)
    for i, f in enumerate(LONG_FINGERS):
        pose[JOINT_INDEX[f"{f}_proximal"]] = (12.0 + 3.0 * i, 3.0 - 3.0 * i, 0.0)
        pose[JOINT_INDEX[f"{f}_intermediate"], X] = 18.0 + 4.0 * i
    pose[JOINT_INDEX["ring_metacarpal"], X] = 3.0
    pose[JOINT_INDEX["little_metacarpal"], X] = 5.0
    pose[JOINT_INDEX["thumb_metacarpal"]] = (10.0, 10.0, 0.0)
    pose[JOINT_INDEX["thumb_proximal"], X] = 10.0
    pose[JOINT_INDEX["thumb_distal"], X] = 10.0
    return pose


class Deltas:
    """Offsets from the relaxed pose over a gesture, (N, 27, 3) degrees, written per joint by name."""

    def __init__(self, n: int) -> None:
        self.array = np.zeros((n, N_JOINTS, 3))

    def add(self, joint: str, axis: int, values: np.ndarray | float) -> None:
        self.array[:, JOINT_INDEX[joint], axis] += values

    def finger(self, finger: str, mcp: np.ndarray | float = 0.0, pip: np.ndarray | float = 0.0,
               splay: np.ndarray | float = 0.0) -> None:
        """MCP and PIP flexion and MCP splay of a long finger (its DIP follows the PIP later)."""
        self.add(f"{finger}_proximal", X, mcp)
        self.add(f"{finger}_intermediate", X, pip)
        self.add(f"{finger}_proximal", Y, splay)

    def thumb(self, cmc_flex: np.ndarray | float = 0.0, cmc_abd: np.ndarray | float = 0.0,
              mcp: np.ndarray | float = 0.0, ip: np.ndarray | float = 0.0,
              opposition: np.ndarray | float = 0.0) -> None:
        self.add("thumb_metacarpal", X, cmc_flex)
        self.add("thumb_metacarpal", Y, cmc_abd)
        self.add("thumb_metacarpal", Z, opposition)
        self.add("thumb_proximal", X, mcp)
        self.add("thumb_distal", X, ip)


_PIP = np.array([JOINT_INDEX[f"{f}_intermediate"] for f in LONG_FINGERS])
_DIP = np.array([JOINT_INDEX[f"{f}_distal"] for f in LONG_FINGERS])


def couple_dip(angles: np.ndarray, ratio: float | np.ndarray) -> np.ndarray:
    """Set each long finger's DIP flexion to ``ratio`` times its PIP flexion, in place; returns it."""
    angles[:, _DIP, X] = angles[:, _PIP, X] * ratio
    return angles


_LO, _HI = JOINT_LIMITS_DEG[..., 0], JOINT_LIMITS_DEG[..., 1]
#: Flat indices (into the 81 channels) of the channels that can move at all (limits not 0..0).
MOVABLE_CHANNELS = np.flatnonzero((_HI > _LO).ravel())


def soft_limit(angles: np.ndarray, margin_deg: float = 8.0) -> np.ndarray:
    """Angles pushed smoothly into the joint limits: identity inside ``[lo + m, hi - m]``, a tanh
    knee into the last ``m`` degrees (``m`` shrinks on narrow joints), fixed joints set to their value.
    Returns a new (..., 27, 3) array."""
    m = np.minimum(margin_deg, (_HI - _LO) / 4.0)
    top, bottom = np.broadcast_to(_HI - m, angles.shape), np.broadcast_to(_LO + m, angles.shape)
    mm = np.broadcast_to(np.where(m > 0, m, 1.0), angles.shape)
    out = np.where(np.broadcast_to(m > 0, angles.shape), angles, np.broadcast_to(_LO, angles.shape))
    over, under = out > top, out < bottom
    if over.any():  # only the few samples near a stop pay for the tanh
        out[over] = top[over] + mm[over] * np.tanh((out[over] - top[over]) / mm[over])
    if under.any():
        out[under] = bottom[under] - mm[under] * np.tanh((bottom[under] - out[under]) / mm[under])
    return out


def glove_sensor(angles: np.ndarray, rng: np.random.Generator, drift: np.ndarray | None = None) -> np.ndarray:
    """What a glove reports for the true ``angles`` (N, 27, 3): plus slow ``drift`` (N, M) on the
    :data:`MOVABLE_CHANNELS` if given, white sensor noise, rounded to centidegrees, never outside
    the joint limits."""
    n = len(angles)
    flat = angles.reshape(n, N_JOINTS * 3).copy()
    noise = rng.normal(0.0, SENSOR_NOISE_DEG, (n, len(MOVABLE_CHANNELS)))
    if drift is not None:
        noise += drift
    flat[:, MOVABLE_CHANNELS] += noise
    out = (np.round(flat / QUANTUM_DEG) * QUANTUM_DEG).reshape(angles.shape)
    return np.clip(out, _LO, _HI, out=out)


def slow_drift(n: int, rate: float, rng: np.random.Generator, sigma_deg: float = 0.3,
               tau_s: float = 4.0, state: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sensor drift (N, M) on the :data:`MOVABLE_CHANNELS`: an Ornstein-Uhlenbeck process per
    channel with stationary sigma ``sigma_deg`` and time constant ``tau_s`` (IMU gloves drift slowly
    between recalibrations). ``state`` (M,) continues a previous block; returns (drift, last state)."""
    m = len(MOVABLE_CHANNELS)
    a = np.exp(-1.0 / (rate * tau_s))
    x0 = rng.normal(0.0, sigma_deg, m) if state is None else state
    if n == 0:
        return np.zeros((0, m)), x0
    e = rng.normal(0.0, sigma_deg * np.sqrt(1.0 - a * a), (n, m))
    drift, _ = lfilter([1.0], [1.0, -a], e, axis=0, zi=(a * x0)[None])  # x_t = a x_{t-1} + e_t
    return drift, drift[-1].copy()
