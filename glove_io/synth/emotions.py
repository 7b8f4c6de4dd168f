"""Table 1 of the paper as transformations of a performance.

=========  ==========================================  =========================================
emotion    Table 1                                     here (ranges sampled per performance)
=========  ==========================================  =========================================
angry      exaggerated, fast, large range of motion    duration x0.55-0.70, range x1.40-1.60,
                                                       snapped strokes (peaks widened), clenched
happy      energetic, large range of motion            duration x0.80-0.90, range x1.22-1.38,
                                                       a 2.5-3.5 Hz bounce, hand more open
neutral    (the reference)                             unchanged
sad        sign of tiredness, small range of motion    duration x1.30-1.60, range x0.60-0.72
                                                       sagging further over the gesture, less
                                                       finger extension, wrist drooping
fearful    asynchronous finger movements, small range  per-finger lags (10-18 % of the gesture)
                                                       and jitter, range x0.60-0.72, tremor
                                                       8-12 Hz, fingers guarded
=========  ==========================================  =========================================

The paper's §4.2.1 adds that happy is "faster ... although less exaggerated than angry" and sad is
"slower"; the duration factors follow that order (angry < happy < neutral < sad).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from glove_io.labels import EMOTIONS, check_emotion
from glove_io.skeleton import JOINT_INDEX, N_JOINTS
from glove_io.synth.actions import PARTS
from glove_io.synth.hand import ACTIVE_CHANNELS, LONG_FINGERS, X, Y
from glove_io.synth.shapes import envelope, hold

_FLEX_JOINTS = np.array([JOINT_INDEX[f"{f}_{p}"] for f in LONG_FINGERS for p in ("proximal", "intermediate")])


@dataclass(frozen=True)
class EmotionStyle:
    """How one performance expresses its emotion (parameters drawn by :func:`sample_style`)."""

    emotion: str
    duration_scale: float = 1.0
    range_scale: float = 1.0
    range_end: float = 1.0  # range multiplier reached at the end of the gesture (sad: sagging)
    extension_scale: float = 1.0  # multiplier of finger extension (negative flexion deltas)
    sharpen: float = 1.0  # exponent < 1 widens peaks: abrupt, snapped strokes
    smooth_scale: float = 1.0  # x the performer's smoothing
    posture: np.ndarray = field(default_factory=lambda: np.zeros((N_JOINTS, 3)))  # held offsets
    posture_grows: bool = False  # sad: the posture sinks further as the gesture goes on
    part_lag: np.ndarray = field(default_factory=lambda: np.zeros(len(PARTS)))  # fraction of gesture
    part_jitter: np.ndarray = field(default_factory=lambda: np.zeros(len(PARTS)))  # warp amplitude
    bounce_deg: float = 0.0
    bounce_hz: float = 0.0
    tremor_deg: float = 0.0
    tremor_hz: float = 0.0


def _posture(fingers_mcp: float, fingers_pip: float, wrist_x: float = 0.0, thumb_abd: float = 0.0,
             thumb_flex: float = 0.0, elbow_x: float = 0.0) -> np.ndarray:
    p = np.zeros((N_JOINTS, 3))
    for f in LONG_FINGERS:
        p[JOINT_INDEX[f"{f}_proximal"], X] = fingers_mcp
        p[JOINT_INDEX[f"{f}_intermediate"], X] = fingers_pip
    p[JOINT_INDEX["wrist"], X] = wrist_x
    p[JOINT_INDEX["thumb_metacarpal"], Y] = thumb_abd
    p[JOINT_INDEX["thumb_metacarpal"], X] = thumb_flex
    p[JOINT_INDEX["elbow"], X] = elbow_x
    return p


def sample_style(emotion: str, rng: np.random.Generator) -> EmotionStyle:
    """The expressive parameters of one performance of ``emotion`` (ranges in the module table)."""
    check_emotion(emotion)
    u = rng.uniform
    if emotion == "angry":
        return EmotionStyle(emotion, duration_scale=u(0.55, 0.70), range_scale=u(1.40, 1.60),
                            sharpen=u(0.60, 0.75), smooth_scale=0.6,
                            posture=_posture(u(4, 8), u(6, 10), thumb_flex=u(3, 6)))
    if emotion == "happy":
        return EmotionStyle(emotion, duration_scale=u(0.80, 0.90), range_scale=u(1.22, 1.38),
                            smooth_scale=0.8, bounce_deg=u(3.0, 5.0), bounce_hz=u(2.5, 3.5),
                            posture=_posture(-u(3, 5), -u(4, 6), wrist_x=-u(3, 6), thumb_abd=u(2, 4)))
    if emotion == "sad":
        return EmotionStyle(emotion, duration_scale=u(1.30, 1.60), range_scale=u(0.60, 0.72),
                            range_end=u(0.65, 0.80), extension_scale=u(0.4, 0.6), smooth_scale=1.6,
                            posture=_posture(u(4, 7), u(5, 8), wrist_x=u(8, 12), thumb_abd=-u(2, 4),
                                             elbow_x=u(2, 4)),
                            posture_grows=True)
    if emotion == "fearful":
        span = u(0.10, 0.18)
        lag = rng.uniform(0.0, 1.0, len(PARTS))
        lag = (lag - lag.min()) / max(np.ptp(lag), 1e-9) * span  # the full span is always used
        return EmotionStyle(emotion, duration_scale=u(0.95, 1.10), range_scale=u(0.60, 0.72),
                            part_lag=lag, part_jitter=rng.uniform(-0.3, 0.3, len(PARTS)),
                            tremor_deg=u(0.6, 1.0), tremor_hz=u(8.0, 12.0),
                            posture=_posture(u(3, 5), u(5, 8), wrist_x=u(2, 5), thumb_abd=-u(3, 6)))
    return EmotionStyle(emotion)


def shape_deltas(deltas: np.ndarray, u: np.ndarray, style: EmotionStyle) -> np.ndarray:
    """The action's deltas (N, 27, 3) with the emotion's range, sag, extension and snap applied."""
    scale = style.range_scale * (1.0 + (style.range_end - 1.0) * u)  # sag: linear over the gesture
    out = deltas * scale[:, None, None]
    if style.extension_scale != 1.0:
        flex = out[:, _FLEX_JOINTS, X]
        out[:, _FLEX_JOINTS, X] = np.where(flex < 0, flex * style.extension_scale, flex)
    if style.sharpen != 1.0:
        peak = np.abs(out).max(axis=0, keepdims=True)
        safe = np.where(peak > 1e-9, peak, 1.0)
        out = np.sign(out) * safe * (np.abs(out) / safe) ** style.sharpen
    return out


def posture_offsets(u: np.ndarray, style: EmotionStyle) -> np.ndarray:
    """The emotion's held posture (N, 27, 3), faded in and out so the gesture ends where it began."""
    if not style.posture.any():
        return np.zeros((len(u), N_JOINTS, 3))
    weight = hold(u, (0.0, 0.25), (0.85, 1.0))
    if style.posture_grows:
        weight = weight * (0.5 + 0.5 * u)  # tiredness: sinking further as the gesture goes on
    return weight[:, None, None] * style.posture


def expressive_oscillations(t: np.ndarray, u: np.ndarray, style: EmotionStyle,
                            rng: np.random.Generator) -> np.ndarray:
    """Happy bounce and fearful tremor (N, 27, 3) degrees, active only while the hand moves."""
    out = np.zeros((len(t), N_JOINTS, 3))
    env = envelope(u, 0.15)
    if style.bounce_deg:
        wave = style.bounce_deg * env * np.sin(2.0 * np.pi * style.bounce_hz * t + rng.uniform(0, 2 * np.pi))
        out[:, JOINT_INDEX["wrist"], X] += wave
        out[:, JOINT_INDEX["elbow"], X] += 0.5 * wave
        out[:, _FLEX_JOINTS, X] += 0.4 * wave[:, None]
    if style.tremor_deg:
        # Physiological tremor is 8-12 Hz and normally a fraction of a degree at the finger joints;
        # fear raises circulating adrenaline, which enhances it (beta-adrenergic "enhanced
        # physiological tremor", Elble & Koller 1990; Hallett 1998) in amplitude, not frequency.
        # 0.6-1 deg at MCP/PIP (half at the wrist and thumb) is visible on a glove trace while well
        # under the gesture's own excursions. Each channel has its own phase; the amplitude wanders.
        joints, axes = np.array([c[0] for c in ACTIVE_CHANNELS]), np.array([c[1] for c in ACTIVE_CHANNELS])
        gain = np.where(np.isin(joints, _FLEX_JOINTS), 1.0, 0.5)
        phase = rng.uniform(0.0, 2.0 * np.pi, len(joints))
        hz = style.tremor_hz * rng.uniform(0.95, 1.05, len(joints))
        wander = 1.0 + 0.3 * np.sin(2.0 * np.pi * 0.7 * t[:, None] + phase[None, ::-1])
        tremor = np.sin(2.0 * np.pi * hz[None] * t[:, None] + phase[None]) * wander
        out[:, joints, axes] += style.tremor_deg * gain * env[:, None] * tremor
    return out


EMOTION_INDEX: dict[str, int] = {e: i for i, e in enumerate(EMOTIONS)}
