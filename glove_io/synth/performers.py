"""Performers: personal style, so that emotion is not the only source of variation (paper §4.2.3).

A performer is drawn deterministically from its index: its own relaxed pose (finger cascade, wrist,
thumb), range of motion, tempo, smoothness, DIP/PIP coupling ratio and a habitual lag pattern
between its fingers. Any non-negative index is a performer; the corpus uses the first
:data:`DEFAULT_PERFORMERS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from glove_io.errors import BadInput
from glove_io.skeleton import JOINT_INDEX, N_JOINTS
from glove_io.synth.actions import PARTS
from glove_io.synth.hand import LONG_FINGERS, X, Y, relaxed_pose

DEFAULT_PERFORMERS = 8
_PERFORMER_SEED = 0x5EED_4A4D  # fixed: performer k is the same person in every corpus


@dataclass(frozen=True)
class Performer:
    index: int
    relaxed: np.ndarray  # (27, 3) degrees: this person's relaxed hand
    range_scale: float  # how large this person moves (x the action's deltas)
    part_scale: np.ndarray  # (len(PARTS),) per-part habit around range_scale
    tempo: float  # duration multiplier (> 1 slower)
    smoothness_s: float  # Gaussian smoothing sigma of the motion, seconds
    dip_ratio: float  # DIP / PIP flexion
    part_lag: np.ndarray  # (len(PARTS),) habitual lag of each part, fraction of the gesture


@lru_cache(maxsize=256)
def get_performer(index: int) -> Performer:
    """Performer ``index`` (>= 0), the same on every call and machine."""
    if index < 0:
        raise BadInput(f"performer must be a non-negative integer, got {index}")
    rng = np.random.default_rng([_PERFORMER_SEED, index])
    offsets = np.zeros((N_JOINTS, 3))
    curl = rng.normal(0.0, 4.0)  # some hold their fingers more curled than others
    for f in LONG_FINGERS:
        j_mcp, j_pip = JOINT_INDEX[f"{f}_proximal"], JOINT_INDEX[f"{f}_intermediate"]
        offsets[j_mcp, X] = curl + rng.normal(0.0, 2.0)
        offsets[j_pip, X] = 1.2 * curl + rng.normal(0.0, 2.5)
        offsets[j_mcp, Y] = rng.normal(0.0, 1.5)
    offsets[JOINT_INDEX["wrist"], :2] = rng.normal(0.0, (4.0, 3.0))
    offsets[JOINT_INDEX["thumb_metacarpal"], :2] = rng.normal(0.0, (4.0, 4.0))
    offsets[JOINT_INDEX["thumb_proximal"], X] = rng.normal(0.0, 3.0)
    offsets[JOINT_INDEX["thumb_distal"], X] = rng.normal(0.0, 3.0)
    offsets[JOINT_INDEX["elbow"], :2] = rng.normal(0.0, 3.0, 2)
    lag = rng.uniform(0.0, 0.012, len(PARTS))
    return Performer(
        index=index,
        relaxed=relaxed_pose() + offsets,
        range_scale=float(rng.uniform(0.88, 1.12)),
        part_scale=rng.uniform(0.92, 1.08, len(PARTS)),
        tempo=float(rng.uniform(0.9, 1.1)),
        smoothness_s=float(rng.uniform(0.015, 0.035)),
        dip_ratio=float(rng.uniform(0.6, 0.75)),
        part_lag=lag - lag.min(),
    )
