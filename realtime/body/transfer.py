"""A whole BVH clip re-performed with an emotion: windows -> images -> generator -> keys -> BVH.

Steps (:meth:`BodyTransfer.transfer`):

1. FK positions of the input; the model's joints (its codec's ``joint_names``) must all be in the file.
2. The clip is cut into consecutive windows of about ``window_frames`` frames (1 s at 30 fps; adjacent
   windows share their boundary frame; a clip up to 1.5 windows long is one window), each keyframed
   (``k`` from the model) and encoded as an image in its own window frame (:mod:`representation`).
3. All windows go through the generator in one batch with the target condition (strength mixes the
   neutral and the target label, as the hand runtime does). In ``"delta"`` mode (the default) they also
   go through with the source (neutral) condition and the output is ``x + G(x, target) - G(x, source)``:
   what the label changes, without the generator's label-independent reconstruction error (a small CPU
   model leaves several cm of it, which would otherwise show as jitter and extra speed). ``"raw"`` is
   the paper's ``G(x, target)``. Strength 0 is then exactly the input. ``"posture"`` is ``"delta"`` with
   the position part of the change averaged over each window's keys (a posture shift per joint and
   window; the velocities, and with them the timing, change key by key).
4. Each output image gives key positions and, from its velocities, key durations (Eq. 6). Windows are
   chained: window n+1 starts where window n's output hips ended (so a faster gait travels further),
   and the pose jump at the boundary is faded out over the next window's keys. One spline
   (``realtime.reconstruct``) through all keys gives positions at the input's frame rate.
5. Output frame -> input frame by the key correspondence (key i of output window n is key i of input
   window n), which lets :func:`realtime.body.ik.fit_skeleton` take twist and placement nodes from the
   matching input frame and write the output BVH on the input's skeleton.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glove_io.bvh import BvhMotion, forward_kinematics
from glove_io.errors import BadInput, BadModel
from glove_io.labels import check_emotion
from realtime.body.clips import BODY_EMOTIONS
from realtime.body.ik import fit_skeleton
from realtime.body.representation import (
    GROUND_AXES,
    BodyCodec,
    KeyedWindow,
    keyframe_window,
    spline_positions,
)

DEFAULT_BODY_MODEL = Path(__file__).resolve().parent.parent / "models" / "body_stargan.onnx"
WINDOW_FRAMES = 30
OUTPUT_MODES = ("delta", "posture", "raw")

#: images (B, 3, k, W), conditions (B, E) -> images (B, 3, k, W)
Generator = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class BodyTransferResult:
    """The transferred clip: BVH on the input skeleton, its FK positions, and the network's positions."""

    motion: BvhMotion
    positions: np.ndarray  # (F, J, 3) FK of ``motion``: what the BVH shows
    raw_positions: np.ndarray  # (F, J, 3) spline through the generated keys (before the skeleton fit)
    source_frames: np.ndarray  # (F,) input frame (float) each output frame corresponds to
    emotion: str
    body_joints: list[int]  # indices of the joints the model moves

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self.positions)) * self.motion.frame_time

    @property
    def skeleton_fit_error(self) -> float:
        """Mean distance (file units) between the network's positions and the skeleton-fit ones."""
        j = self.body_joints
        return float(np.linalg.norm(self.positions[:, j] - self.raw_positions[:, j], axis=-1).mean())


def split_windows(n_frames: int, window_frames: int = WINDOW_FRAMES) -> list[tuple[int, int]]:
    """Consecutive (start, stop) windows sharing boundary frames; the last absorbs a short remainder."""
    if n_frames <= int(1.5 * window_frames):
        return [(0, n_frames)]
    bounds = list(range(0, n_frames - 1, window_frames - 1))
    if (n_frames - 1) - bounds[-1] < window_frames // 2:
        bounds.pop()
    bounds.append(n_frames - 1)
    return [(a, b + 1) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


class BodyTransfer:
    """The body model: a generator (ONNX by default) and its :class:`BodyCodec`."""

    def __init__(self, codec: BodyCodec, generator: Generator, emotions: tuple[str, ...] = BODY_EMOTIONS,
                 source: str = "neutral", mode: str = "delta") -> None:
        if mode not in OUTPUT_MODES:
            raise ValueError(f"mode must be one of {OUTPUT_MODES}, got {mode!r}")
        self.codec = codec
        self.generator = generator
        self.emotions = tuple(emotions)
        self.source = source
        self.mode = mode

    @classmethod
    def from_onnx(cls, model_path: str | Path | None = None, threads: int = 2,
                  mode: str = "delta") -> BodyTransfer:
        """Load a body model (default: the shipped ``realtime/models/body_stargan.onnx``)."""
        from realtime.transfer import EmotionTransfer

        path = Path(model_path) if model_path is not None else DEFAULT_BODY_MODEL
        runtime = EmotionTransfer(path, threads=threads)
        spec = runtime.metadata.get("codec")
        if not isinstance(spec, dict):
            raise BadModel(f"{path}: no body codec in the metadata (emoglove.codec)")
        try:
            codec = BodyCodec.from_dict(spec)
        except BadModel as exc:
            raise BadModel(f"{path}: {exc}") from None
        if codec.image_shape != runtime.image_shape:
            raise BadModel(f"{path}: codec image {codec.image_shape} is not the model's "
                           f"{runtime.image_shape}")
        return cls(codec, runtime.transfer_images, runtime.emotions, mode=mode)

    def condition(self, emotion: str, strength: float = 1.0) -> np.ndarray:
        """(E,) float32: ``(1 - strength) * source + strength * emotion``."""
        check_emotion(emotion, self.emotions)
        if not 0.0 <= strength <= 1.0:
            raise BadInput(f"strength must be in [0, 1], got {strength}")
        c = np.zeros(len(self.emotions), np.float32)
        c[self.emotions.index(self.source)] += 1.0 - strength
        c[self.emotions.index(emotion)] += strength
        return c

    def generate(self, images: np.ndarray, condition: np.ndarray) -> np.ndarray:
        """Generated images for (n, 3, k, 2J) ``images`` under one condition (E,), per :attr:`mode`."""
        n = len(images)
        if self.mode == "raw":
            return np.asarray(self.generator(images, np.repeat(condition[None], n, axis=0)))
        src = self.condition(self.source, 1.0)
        both = np.asarray(self.generator(np.concatenate([images, images]),
                                         np.concatenate([np.repeat(condition[None], n, 0),
                                                         np.repeat(src[None], n, 0)])))
        delta = both[:n] - both[n:]
        if self.mode == "posture":  # one pose shift per window and joint: no key-to-key jitter
            j = self.codec.n_joints
            delta[:, :, :, :j] = delta[:, :, :, :j].mean(axis=2, keepdims=True)
        return images + delta

    def joint_indices(self, motion: BvhMotion, where: str = "input") -> list[int]:
        names = motion.names
        missing = [n for n in self.codec.joint_names if n not in names]
        if missing:
            raise BadInput(f"{where}: skeleton lacks joint(s) {', '.join(missing[:5])} that the body model "
                           f"was trained on ({len(self.codec.joint_names)} joints)")
        return [names.index(n) for n in self.codec.joint_names]

    def encode_clip(self, motion: BvhMotion, positions: np.ndarray | None = None,
                    window_frames: int = WINDOW_FRAMES) -> tuple[np.ndarray, list[KeyedWindow], list]:
        """(images (n, 3, k, 2J), keyed windows, key frame indices per window) for the clip's windows."""
        if positions is None:
            positions = forward_kinematics(motion)[0]
        idx = self.joint_indices(motion)
        images, keyed, key_frames = [], [], []
        for a, b in split_windows(motion.n_frames, window_frames):
            w = keyframe_window(positions[a:b, idx], motion.frame_time, self.codec.k)
            keyed.append(w)
            key_frames.append(a + w.times / motion.frame_time)
            images.append(self.codec.encode(w))
        return np.stack(images), keyed, key_frames

    def transfer(self, motion: BvhMotion, emotion: str, strength: float = 1.0,
                 window_frames: int = WINDOW_FRAMES, where: str = "input") -> BodyTransferResult:
        """``motion`` re-performed with ``emotion`` on its own skeleton (module docstring)."""
        if motion.n_frames < 2:
            raise BadInput(f"{where}: a body clip needs at least 2 frames, got {motion.n_frames}")
        self.joint_indices(motion, where)
        positions = forward_kinematics(motion)[0]
        images, inputs, key_frames = self.encode_clip(motion, positions, window_frames)
        outputs = self.generate(images, self.condition(emotion, strength))
        windows = [self.codec.decode(img, w.origin, w.duration / (self.codec.k - 1))
                   for img, w in zip(outputs, inputs, strict=True)]
        key_pos, key_t, key_src = _chain(windows, key_frames)
        t_out = np.arange(int(np.floor(key_t[-1] / motion.frame_time + 1e-6)) + 1) * motion.frame_time
        raw = spline_positions(key_pos, key_t, t_out)
        src = np.interp(t_out, key_t, key_src)
        idx = self.joint_indices(motion)
        targets = positions[np.clip(np.round(src).astype(int), 0, motion.n_frames - 1)].copy()
        targets[:, idx] = raw
        out = fit_skeleton(motion, targets, src, motion.frame_time)
        fitted = forward_kinematics(out)[0]
        return BodyTransferResult(out, fitted, targets, src, emotion, idx)


def _chain(windows: list[KeyedWindow], key_frames: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    """All windows' keys in one world-space sequence: (positions (K, J, 3), times (K,), source frames)."""
    g = list(GROUND_AXES)
    pos_all, t_all, src_all = [], [], []
    origin = windows[0].origin.copy()
    t0 = 0.0
    prev_end = None
    for n, (w, frames) in enumerate(zip(windows, key_frames, strict=True)):
        keys = w.positions.copy()
        if n > 0:
            origin = origin.copy()
            origin[g] = prev_end[0, g] - keys[0, 0, g]  # start where the previous output hips ended
        world = keys + origin
        if prev_end is not None:  # fade the remaining pose jump out over this window
            fade = 1.0 - (w.times - w.times[0]) / max(w.duration, 1e-9)
            world += (prev_end - world[0])[None] * fade[:, None, None]
            world, times, frames = world[1:], w.times[1:], frames[1:]
        else:
            times = w.times
        pos_all.append(world)
        t_all.append(t0 + times - w.times[0])
        src_all.append(frames)
        t0 = t_all[-1][-1]
        prev_end = pos_all[-1][-1]
    return np.concatenate(pos_all), np.concatenate(t_all), np.concatenate(src_all)
