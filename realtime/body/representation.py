"""The full-body representation: keyframed joint positions and velocities (paper Eq. 3), as an image.

Skeleton
    The joint set comes from the file. The *hips* is the first joint, walking down from the root, with more
    than one child (Bandai: ``joint_Root`` -> ``Hips``; a CMU-style file: the root itself). The image holds
    the hips and its descendants (J joints, file order); joints above it are placement nodes whose channels
    are carried over from the input (:mod:`realtime.body.ik`).

Root travel (modelled, in a per-window frame)
    Each window is moved so the hips' ground position (x, z; y is up, as BVH has it) at its first frame is
    the origin; the heading is not changed (the data set's takes face one way). The hips' trajectory
    inside the window, travel included, is one image column, the other joints are relative to the hips, so
    the network sees and changes how far and how fast the body travels (speed is the strongest emotion cue
    in this data). On output the window is put back at the input's start point and the travel the network
    produced is kept; consecutive windows are chained (:mod:`realtime.body.transfer`).

Image (3, k, 2J), channels x, y, z (Eq. 4 in float, ``realtime.motion_image``)
    column 0: the hips' position in the window frame; columns 1..J-1: the other joints minus the hips;
    columns J..2J-1: every joint's velocity between adjacent keyframes (Eq. 3, ``realtime.timing``, on the
    window-frame positions; row 0 is zero). Normalisation (``realtime.motion_image``) by default per plane
    and column ("channel"): the paper's single range would give travel (metres), posture (centimetres)
    and velocity (cm/s) one scale and leave the pose a few grey levels, and a generator's error of a
    fraction of a grey level then costs each joint in proportion to its own range only. "group" (one
    range for the hips, the pose and the velocities) is the alternative.

Durations (Eq. 6)
    Least squares over all joints' channels (:func:`durations_eq6`; by default with the residual on the
    generated velocities, ``realtime.timing``'s displacement form as the option), clamped to [0.2, 5]
    times the window's nominal key spacing so a generated near-zero velocity row cannot stop or explode
    time. Between keys: ``realtime.reconstruct`` (PCHIP, positions not unwrapped).

Keyframe count
    ``k`` per content is chosen by spline reconstruction error (:func:`choose_k`); the model's image
    height is the largest chosen k over the training contents, so one network serves every content.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glove_io.bvh import BvhMotion
from glove_io.errors import BadInput, BadModel
from realtime import kselect
from realtime.keyframes import select_keyframes
from realtime.motion_image import Normalization, features_to_image, fit_normalization, image_to_features
from realtime.reconstruct import spline_through
from realtime.timing import durations_from_velocities, keyframe_velocities, times_from_durations

UP_AXIS = 1  # BVH: y is up
GROUND_AXES = (0, 2)
DT_CLAMP = (0.2, 5.0)
RELATIVE_GAIN = (0.5, 2.0)  # how far the "relative" output may shrink or widen a joint's own motion
CODEC_KIND = "body-positions-velocities-v1"


def hips_index(parents: list[int]) -> int:
    """The first joint from the root with more than one child (the root if it branches or is alone)."""
    children: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    j = parents.index(-1)
    while len(children[j]) == 1:
        j = children[j][0]
    return j


def subtree(parents: list[int], top: int) -> list[int]:
    """``top`` and its descendants, in file order."""
    inside = {top}
    for j, p in enumerate(parents):
        if p in inside:
            inside.add(j)
    return sorted(inside)


def body_joints(motion: BvhMotion) -> list[int]:
    """Indices of the joints in the image: the hips and its descendants (see the module docstring)."""
    return subtree(motion.parents, hips_index(motion.parents))


@dataclass
class KeyedWindow:
    """A window as keyframes: window-frame positions (k, J, 3), velocities (k, J, 3), key times (k,) s.

    ``origin`` (3,) is the world point the window frame's origin sits at (the hips' ground position at
    the window's first frame, height 0).
    """

    positions: np.ndarray
    velocities: np.ndarray
    times: np.ndarray
    origin: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])


def window_origin(positions: np.ndarray) -> np.ndarray:
    """World origin of a window's frame: the hips' (column 0) ground position at its first frame."""
    o = np.zeros(3)
    o[list(GROUND_AXES)] = positions[0, 0, list(GROUND_AXES)]
    return o


def velocities_eq3(key_positions: np.ndarray, key_times: np.ndarray) -> np.ndarray:
    """Eq. 3 on (k, J, 3) key positions: (k, J, 3) velocities, row 0 zero (``realtime.timing``)."""
    k = len(key_positions)
    return keyframe_velocities(key_positions.reshape(k, -1), key_times).reshape(key_positions.shape)


def durations_eq6(key_positions: np.ndarray, velocities: np.ndarray, nominal_dt: float,
                  residual: str = "velocity") -> np.ndarray:
    """Eq. 6 as least squares over joints: the k-1 durations between keys (seconds).

    The hand's estimator, :func:`realtime.timing.durations_from_velocities`: ``residual="velocity"``
    (default) fits ``v = d / dt`` with the error on the velocities, the generated and so noisy quantity:
    ``dt = (d . d) / (d . v)``; noise in v then averages out, where ``residual="displacement"`` (``dt =
    (d . v) / (v . v)``, for comparison) is pulled towards short durations by any noise in v (it adds to
    ``v . v``). Both are exact on consistent data. Clamped to [0.2, 5] x ``nominal_dt``; an interval
    without displacement or with velocities against it takes ``nominal_dt``.
    """
    k = len(key_positions)
    return durations_from_velocities(key_positions.reshape(k, -1), velocities.reshape(k, -1),
                                     fallback_s=nominal_dt, min_duration_s=0.0, residual=residual,
                                     nominal_s=nominal_dt, clamp=DT_CLAMP)


def keyframe_window(positions: np.ndarray, frame_time: float, k: int) -> KeyedWindow:
    """Keyframes (optimal selection, realtime.keyframes) of one window of image-joint positions (L, J, 3)."""
    n = len(positions)
    if n < 2:
        raise BadInput(f"a window needs at least 2 frames, got {n}")
    origin = window_origin(positions)
    local = positions - origin
    if n >= k:
        keys = select_keyframes(local.reshape(n, -1), k)
        times = keys * frame_time
        key_pos = local[keys]
    else:  # fewer frames than keys: k evenly spaced samples of the linear interpolant
        times = np.linspace(0.0, (n - 1) * frame_time, k)
        key_pos = _at_times(local, np.arange(n) * frame_time, times)
    return KeyedWindow(key_pos, velocities_eq3(key_pos, times), times, origin)


def _window_time_scale(steps: np.ndarray, velocities: np.ndarray) -> float:
    """Eq. 6 over a whole window: one key duration fitting all steps (k-1, J, 3) to their velocities."""
    dv = float(np.einsum("kjc,kjc->", steps, velocities))
    return float(np.einsum("kjc,kjc->", steps, steps)) / dv if dv > 1e-12 else float("nan")


def _at_times(values: np.ndarray, t: np.ndarray, at: np.ndarray) -> np.ndarray:
    flat = values.reshape(len(values), -1)
    out = np.stack([np.interp(at, t, flat[:, c]) for c in range(flat.shape[1])], axis=1)
    return out.reshape((len(at),) + values.shape[1:])


def spline_positions(key_positions: np.ndarray, key_times: np.ndarray, out_times: np.ndarray) -> np.ndarray:
    """The spline through the keyframes (``realtime.reconstruct``, PCHIP) at ``out_times`` (s)."""
    k = len(key_times)
    f = spline_through(key_times, key_positions.reshape(k, -1), angular=False)
    out = f(np.clip(out_times, key_times[0], key_times[-1]))
    return out.reshape((len(out_times),) + key_positions.shape[1:])


def reconstruction_error(positions: np.ndarray, frame_time: float, k: int) -> float:
    """Mean joint distance (file units) between a window and its spline through ``k`` keyframes."""
    w = keyframe_window(positions, frame_time, k)
    t = np.arange(len(positions)) * frame_time
    rebuilt = spline_positions(w.positions, w.times, t) + w.origin
    return float(np.linalg.norm(rebuilt - positions, axis=-1).mean())


def choose_k(windows: list[np.ndarray], frame_time: float, ks: range, tolerance: float) -> tuple[int, dict]:
    """The hand's rule (:func:`realtime.kselect.choose_k`: the smallest k within ``tolerance``, else the
    lowest error) on the mean :func:`reconstruction_error` over ``windows``, measured k by k until one
    is within tolerance. Returns (k, {k: mean error})."""
    curve = {}
    for k in ks:
        curve[k] = float(np.mean([reconstruction_error(w, frame_time, k) for w in windows]))
        if curve[k] <= tolerance:
            break
    return kselect.choose_k(curve, curve.values(), tolerance), curve


# --- the image codec (Eq. 4 / Eq. 5) -------------------------------------------------------------
def window_features(window: KeyedWindow) -> np.ndarray:
    """(k, 3, 2J) features: hips, pose relative to the hips, velocities (module docstring)."""
    hips = window.positions[:, :1]
    cols = np.concatenate([hips, window.positions[:, 1:] - hips, window.velocities], axis=1)  # (k, 2J, 3)
    return cols.transpose(0, 2, 1)


def column_groups(n_joints: int) -> np.ndarray:
    """Normalisation group of each image column: 0 hips, 1 pose, 2 velocity."""
    return np.array([0] + [1] * (n_joints - 1) + [2] * n_joints)


@dataclass
class BodyCodec:
    """Keyframed window <-> image (3, k, 2J) in [0, 1] (module docstring)."""

    joint_names: tuple[str, ...]
    k: int
    norm: Normalization
    frame_time: float = 1.0 / 30.0

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def image_shape(self) -> tuple[int, int, int]:
        return (3, self.k, 2 * self.n_joints)

    @classmethod
    def fit(cls, joint_names: list[str], windows: list[KeyedWindow], frame_time: float,
            mode: str = "channel") -> BodyCodec:
        """p_min/p_max over the training windows, per plane and column ("channel") or per group."""
        feats = np.stack([window_features(w) for w in windows])
        norm = fit_normalization(feats, mode, column_groups(len(joint_names)))
        return cls(tuple(joint_names), len(windows[0].times), norm, frame_time)

    def encode(self, window: KeyedWindow) -> np.ndarray:
        """float32 image (3, k, 2J), in [0, 1] inside the training range.

        Not clipped: an unseen content (walking backwards when training only walked forwards) may leave
        the range, and clipping would bend its motion before the generator sees it.
        """
        if window.positions.shape != (self.k, self.n_joints, 3):
            raise ValueError(f"window must be ({self.k}, {self.n_joints}, 3), got {window.positions.shape}")
        return features_to_image(window_features(window), self.norm, clip=False)

    def decode_keys(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 5: image (3, k, 2J) -> window-frame key positions (k, J, 3) and velocities (k, J, 3)."""
        if tuple(np.shape(image)) != self.image_shape:
            raise BadModel(f"model image {np.shape(image)} does not match the codec {self.image_shape}")
        cols = image_to_features(image, self.norm).transpose(0, 2, 1)  # (k, 2J, 3)
        j = self.n_joints
        hips = cols[:, :1]
        return np.concatenate([hips, cols[:, 1:j] + hips], axis=1), cols[:, j:]

    def decode(self, image: np.ndarray, origin: np.ndarray, nominal_dt: float) -> KeyedWindow:
        """A keyed window from an image; key times from the velocities (Eq. 6), starting at 0."""
        pos, vel = self.decode_keys(image)
        dt = durations_eq6(pos, vel, nominal_dt)
        return KeyedWindow(pos, vel, times_from_durations(dt), np.asarray(origin, float))

    def decode_relative(self, image: np.ndarray, source: KeyedWindow) -> KeyedWindow:
        """The generated image as a change of its source window, relative to the window's own motion.

        Pose: each column (the hips, the joints relative to the hips) is the source's mean over the keys
        plus the generated mean's shift, plus the source's own deviation from its mean times a gain per
        joint, the least-squares fit of the generated deviation on the source's, within
        :data:`RELATIVE_GAIN`. Timing: the source's key durations times one factor per window, Eq. 6 over
        the whole window (``sum d.d / sum d.v`` over all keys and joints, the new pose's steps against
        the generated velocities) over the same for the source, within :data:`DT_CLAMP`. Both are
        exact at an unchanged image; a nearly still window cannot gain motion it does not have (its
        deviations and speed are only scaled), where :meth:`decode` turns small generated velocity and
        pose errors into short durations and jitter.
        """
        pos_y, vel_y = self.decode_keys(image)
        pos_x, vel_x = source.positions, source.velocities

        def columns(p: np.ndarray) -> np.ndarray:
            c = p.copy()
            c[:, 1:] -= p[:, :1]
            return c

        cx, cy = columns(pos_x), columns(pos_y)
        mx, my = cx.mean(axis=0), cy.mean(axis=0)
        dx, dy = cx - mx, cy - my
        xx = np.einsum("kjc,kjc->j", dx, dx)
        gain = np.where(xx > 1e-12, np.einsum("kjc,kjc->j", dx, dy) / np.maximum(xx, 1e-12), 1.0)
        out = my + np.clip(gain, *RELATIVE_GAIN)[None, :, None] * dx
        out[:, 1:] += out[:, :1]
        scale = _window_time_scale(np.diff(out, axis=0), vel_y[1:]) / _window_time_scale(
            np.diff(pos_x, axis=0), vel_x[1:])
        scale = float(np.clip(scale, *DT_CLAMP)) if np.isfinite(scale) else 1.0
        times = times_from_durations(np.diff(source.times) * scale)
        return KeyedWindow(out, velocities_eq3(out, times), times, source.origin)

    def to_dict(self) -> dict:
        return {"kind": CODEC_KIND, "joint_names": list(self.joint_names), "k": self.k,
                "norm": self.norm.to_dict(), "frame_time": self.frame_time}

    @classmethod
    def from_dict(cls, d: dict) -> BodyCodec:
        try:
            if d.get("kind") != CODEC_KIND:
                raise KeyError("kind")
            return cls(tuple(d["joint_names"]), int(d["k"]), Normalization.from_dict(d["norm"]),
                       float(d.get("frame_time", 1 / 30)))
        except (KeyError, TypeError, IndexError, ValueError) as exc:
            raise BadModel(f"not a body codec (missing or bad {exc})") from None
