"""Table 1 of the paper as transformations of a performance.

=========  ==========================================  =========================================
emotion    Table 1                                     here (ranges sampled per performance)
=========  ==========================================  =========================================
angry      exaggerated, fast, large range of motion    duration x0.55-0.70, range x1.40-1.60,
                                                       snapped strokes (peaks widened), clenched
happy      energetic, large range of motion            duration x0.80-0.90, range x1.22-1.38,
                                                       a 2.5-3.5 Hz bounce, hand more open
neutral    (the reference)                             unchanged
sad        sign of tiredness, small range of motion    duration x1.30-1.60, range x0.65-0.78
                                                       sagging further over the gesture, less
                                                       finger extension, wrist drooping
fearful    asynchronous finger movements, small range  per-finger lags (10-18 % of the gesture)
                                                       and jitter, range x0.60-0.72, tremor
                                                       8-12 Hz, fingers guarded
=========  ==========================================  =========================================

Each emotion also holds its own hand posture (:data:`EMOTION_POSTURE`), at rest as well as while
moving, and each performance has its own degree of it; the range factors act on the movement.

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
from glove_io.synth.shapes import envelope, hold, ramp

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
    fatigue: np.ndarray = field(default_factory=lambda: np.zeros((N_JOINTS, 3)))  # sad: sinking further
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


#: Each emotion's held hand posture (offsets from the relaxed pose), kept at rest too: the clenched
#: angry hand, the open happy hand with the wrist up, the drooping sad wrist and limp fingers, the
#: guarded fearful hand (fingers drawn in, thumb tucked).
EMOTION_POSTURE: dict[str, np.ndarray] = {
    "angry": _posture(9.0, 12.0, thumb_flex=6.0),
    "happy": _posture(-6.5, -8.0, wrist_x=-8.0, thumb_abd=5.5),
    "neutral": _posture(0.0, 0.0),
    "sad": _posture(6.5, 8.0, wrist_x=15.0, thumb_abd=-4.0, elbow_x=4.5),
    "fearful": _posture(6.5, 9.5, wrist_x=4.0, thumb_abd=-6.5),
}
for _p in EMOTION_POSTURE.values():
    _p.flags.writeable = False


def sample_style(emotion: str, rng: np.random.Generator) -> EmotionStyle:
    """The expressive parameters of one performance of ``emotion`` (ranges in the module table)."""
    check_emotion(emotion)
    u = rng.uniform
    posture = EMOTION_POSTURE[emotion] * u(0.75, 1.25)  # this performance's own degree of it
    if emotion == "angry":
        return EmotionStyle(emotion, duration_scale=u(0.55, 0.70), range_scale=u(1.40, 1.60),
                            sharpen=u(0.60, 0.75), smooth_scale=0.6, posture=posture)
    if emotion == "happy":
        return EmotionStyle(emotion, duration_scale=u(0.80, 0.90), range_scale=u(1.22, 1.38),
                            smooth_scale=0.8, bounce_deg=u(3.0, 5.0), bounce_hz=u(2.5, 3.5), posture=posture)
    if emotion == "sad":
        return EmotionStyle(emotion, duration_scale=u(1.30, 1.60), range_scale=u(0.65, 0.78),
                            range_end=u(0.75, 0.88), extension_scale=u(0.5, 0.7), smooth_scale=1.6,
                            posture=posture, fatigue=_posture(u(1, 3), u(2, 4), wrist_x=u(4, 7)))
    if emotion == "fearful":
        span = u(0.10, 0.18)
        lag = rng.uniform(0.0, 1.0, len(PARTS))
        lag = (lag - lag.min()) / max(np.ptp(lag), 1e-9) * span  # the full span is always used
        return EmotionStyle(emotion, duration_scale=u(0.95, 1.10), range_scale=u(0.60, 0.72),
                            part_lag=lag, part_jitter=rng.uniform(-0.3, 0.3, len(PARTS)),
                            tremor_deg=u(0.6, 1.0), tremor_hz=u(8.0, 12.0), posture=posture)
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


def posture_offsets(u: np.ndarray, style: EmotionStyle, start_emotion: str | None = None) -> np.ndarray:
    """The emotion's posture over the gesture (N, 27, 3): its held posture (:data:`EMOTION_POSTURE`,
    also the rest before and after), this performance's own degree of it faded in and out, and for
    sad a fatigue sinking further as the gesture goes on. With ``start_emotion`` the gesture begins
    in that emotion's posture and settles into its own during its first third (a change of mood
    happens while moving, never at rest)."""
    rest = EMOTION_POSTURE[style.emotion]
    weight = hold(u, (0.0, 0.25), (0.85, 1.0))[:, None, None]
    out = rest[None] + weight * (style.posture - rest)[None]
    if style.fatigue.any():
        out += (weight[:, :, :] * u[:, None, None]) * style.fatigue[None]
    if start_emotion is not None and start_emotion != style.emotion:
        before = EMOTION_POSTURE[check_emotion(start_emotion)]
        out += (1.0 - ramp(u, 0.0, 0.35))[:, None, None] * (before - rest)[None]
    return out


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
