"""Emotion and action classifiers that stand in for the paper's user study (§4.1).

Both are trained on captured (corpus) motions only, never on generated ones, and then judge the
transferred motions. They are small numpy softmax regressions (L2-regularised, fitted by L-BFGS) on
hand-crafted features:

- emotion: Table 1's cues, measured on the motion in real time: duration, mean and peak angular speed,
  range of motion (overall, per finger, wrist), finger asynchrony (how little the five fingers' flexion
  curves move together), and high-frequency jitter;
- action: the time-normalised shape of the gesture (every channel resampled to 12 frames, minus its mean
  pose so a performer's baseline posture matters less), which is what stays when the emotion changes.

Every motion, captured or generated, is first passed through the same keyframe representation (the codec's
encode -> decode), so that the spline smoothing of keyframed output is not itself a cue.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from glove_io.motion import HandMotion
from glove_io.skeleton import FINGERS, JOINT_NAMES

_FINGER_JOINTS = {f: [i for i, n in enumerate(JOINT_NAMES) if n.startswith(f + "_")] for f in FINGERS}
_WRIST = JOINT_NAMES.index("wrist")

EMOTION_FEATURES: tuple[str, ...] = (
    "log_duration", "mean_speed", "peak_speed", "rom_mean", "rom_max", "finger_rom_mean",
    "finger_rom_spread", "wrist_rom", "asynchrony", "peak_lag", "jitter", "flexion_mean",
)


def resample(motion: HandMotion, n: int) -> np.ndarray:
    """Angles (n, 27, 3) at n instants evenly spaced over the motion's duration (time-normalised)."""
    flat = motion.flat
    if len(motion) < 2:
        return np.repeat(motion.angles[:1], n, axis=0)
    u = (motion.times - motion.times[0]) / max(motion.duration, 1e-9)
    grid = np.linspace(0.0, 1.0, n)
    out = np.empty((n, flat.shape[1]))
    for c in range(flat.shape[1]):
        out[:, c] = np.interp(grid, u, flat[:, c])
    return out.reshape(n, 27, 3)


def emotion_features(motion: HandMotion) -> np.ndarray:
    """The Table 1 cues of one motion as a vector (names in :data:`EMOTION_FEATURES`)."""
    a = motion.angles
    dur = max(motion.duration, 1e-3)
    dt = np.diff(motion.times)
    dt = np.where(dt > 0, dt, 1e-3)
    vel = np.diff(a, axis=0) / dt[:, None, None] if len(a) > 1 else np.zeros((1, 27, 3))
    speed = np.linalg.norm(vel.reshape(len(vel), -1), axis=1)
    rom = a.max(axis=0) - a.min(axis=0)  # (27, 3)
    moving = rom.reshape(-1)[rom.reshape(-1) > 1e-6]
    finger_curves = np.stack([a[:, _FINGER_JOINTS[f], 0].sum(axis=1) for f in FINGERS])  # (5, N)
    finger_rom = finger_curves.max(axis=1) - finger_curves.min(axis=1)
    d = np.diff(finger_curves, axis=1)
    if d.shape[1] >= 3 and np.all(d.std(axis=1) > 1e-9):
        corr = np.corrcoef(d)
        asyn = 1.0 - float(corr[np.triu_indices(5, 1)].mean())
    else:
        asyn = 0.0
    peaks = finger_curves.argmax(axis=1) / max(len(a) - 1, 1)
    # jitter: second differences on the time-normalised curve, relative to the range
    r = resample(motion, 48).reshape(48, -1)
    jitter = float(np.abs(np.diff(r, 2, axis=0)).mean() / (np.abs(np.diff(r, axis=0)).mean() + 1e-6))
    return np.array([
        np.log(dur), speed.mean(), np.percentile(speed, 95), moving.mean() if len(moving) else 0.0,
        rom.max(), finger_rom.mean(), finger_rom.std(), rom[_WRIST].sum(), asyn, peaks.std(), jitter,
        a[:, :, 0].mean(),
    ], dtype=np.float64)


def action_features(motion: HandMotion, frames: int = 12) -> np.ndarray:
    """The time-normalised gesture shape (frames x 81, mean pose removed) plus its mean pose, scaled down."""
    r = resample(motion, frames).reshape(frames, -1)
    mean = r.mean(axis=0)
    return np.concatenate([(r - mean).reshape(-1), 0.3 * mean])


class SoftmaxClassifier:
    """Multinomial logistic regression with standardised inputs and an L2 penalty (numpy + L-BFGS)."""

    def __init__(self, classes: Sequence[str], l2: float = 1e-2) -> None:
        self.classes = tuple(classes)
        self.l2 = l2
        self.mean: np.ndarray | None = None
        self.scale: np.ndarray | None = None
        self.weights: np.ndarray | None = None

    def fit(self, x: np.ndarray, y: Sequence[str]) -> SoftmaxClassifier:
        x = np.asarray(x, np.float64)
        yi = np.array([self.classes.index(v) for v in y])
        self.mean = x.mean(axis=0)
        self.scale = x.std(axis=0) + 1e-6
        xs = np.hstack([(x - self.mean) / self.scale, np.ones((len(x), 1))])
        n, d = xs.shape
        k = len(self.classes)
        onehot = np.eye(k)[yi]

        def loss(w_flat: np.ndarray) -> tuple[float, np.ndarray]:
            w = w_flat.reshape(d, k)
            z = xs @ w
            z -= z.max(axis=1, keepdims=True)
            p = np.exp(z)
            p /= p.sum(axis=1, keepdims=True)
            nll = -np.sum(onehot * np.log(p + 1e-12)) / n
            reg = 0.5 * self.l2 * np.sum(w[:-1] ** 2)
            grad = xs.T @ (p - onehot) / n
            grad[:-1] += self.l2 * w[:-1]
            return nll + reg, grad.ravel()

        res = minimize(loss, np.zeros(d * k), jac=True, method="L-BFGS-B", options={"maxiter": 500})
        self.weights = res.x.reshape(d, k)
        return self

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        if self.weights is None:
            raise RuntimeError("classifier is not fitted")
        xs = np.hstack([(np.asarray(x, np.float64) - self.mean) / self.scale, np.ones((len(x), 1))])
        z = xs @ self.weights
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(axis=1, keepdims=True)

    def predict(self, x: np.ndarray) -> list[str]:
        return [self.classes[i] for i in self.predict_proba(x).argmax(axis=1)]


@dataclass
class MotionClassifier:
    """A feature function plus a softmax classifier over it.

    With ``relative=True`` each motion is judged beside a reference performance (its neutral version),
    as the paper's user study showed the neutral animation first: the features are the motion's own and
    their difference from the reference's.
    """

    features: Callable[[HandMotion], np.ndarray]
    model: SoftmaxClassifier
    relative: bool = False

    def _x(self, motions: Sequence[HandMotion], references: Sequence[HandMotion] | None) -> np.ndarray:
        own = np.stack([self.features(m) for m in motions])
        if not self.relative:
            return own
        if references is None or len(references) != len(motions):
            raise ValueError("a relative classifier needs one reference motion per motion")
        ref = np.stack([self.features(m) for m in references])
        return np.hstack([own, own - ref])

    def fit(self, motions: Sequence[HandMotion], labels: Sequence[str],
            references: Sequence[HandMotion] | None = None) -> MotionClassifier:
        self.model.fit(self._x(motions, references), labels)
        return self

    def predict(self, motions: Sequence[HandMotion],
                references: Sequence[HandMotion] | None = None) -> list[str]:
        if not motions:
            return []
        return self.model.predict(self._x(motions, references))


def emotion_classifier(emotions: Sequence[str], relative: bool = True) -> MotionClassifier:
    return MotionClassifier(emotion_features, SoftmaxClassifier(emotions, l2=1e-2), relative)


def action_classifier(actions: Sequence[str]) -> MotionClassifier:
    return MotionClassifier(action_features, SoftmaxClassifier(actions, l2=1e-1))


def confusion_matrix(truth: Sequence[str], predicted: Sequence[str], classes: Sequence[str]) -> np.ndarray:
    """Row-normalised confusion matrix (rows: true class, columns: predicted), as the paper's Tables 3-4."""
    m = np.zeros((len(classes), len(classes)))
    for t, p in zip(truth, predicted, strict=True):
        m[classes.index(t), classes.index(p)] += 1
    rows = m.sum(axis=1, keepdims=True)
    return np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)


def accuracy(truth: Sequence[str], predicted: Sequence[str]) -> float:
    return float(np.mean([t == p for t, p in zip(truth, predicted, strict=True)])) if truth else float("nan")
