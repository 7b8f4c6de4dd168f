"""Whole-file emotion transfer: every gesture re-performed, the rests passed through, boundaries blended.

The file is cut into gestures by the same :class:`~realtime.segmenter.GestureSegmenter` the live path
uses. The output is the input's rests, unchanged, with each gesture replaced by its transferred version;
since a transferred gesture has its own duration (sad slower, angry faster), everything after it moves
in time by the difference, so the output's time axis follows the new durations. Each transferred
gesture is resampled at the input's frame rate and cross-faded (``blend_s``, smoothstep) from the pose
where the input's gesture began and back to the pose where it ended, so the hand never jumps. Nothing
here depends on the wall clock or on thread timing: the same input and model give the same output.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from glove_io.errors import BadInput
from glove_io.labels import check_emotion
from glove_io.motion import HandMotion
from glove_io.skeleton import N_CHANNELS, N_JOINTS
from realtime.playback import sample_motion, smoothstep
from realtime.segmenter import GestureSegmenter, Segment, SegmenterConfig


def find_gestures(motion: HandMotion, config: SegmenterConfig | None = None) -> list[Segment]:
    """Every gesture in a whole motion (the live segmenter run over it, then flushed)."""
    segmenter = GestureSegmenter(config)
    return segmenter.push(motion.times, motion.angles) + segmenter.flush()


def transfer_motion(motion: HandMotion, emotion: str, strength: float = 1.0, transfer=None,
                    segmenter: SegmenterConfig | None = None, blend_s: float = 0.15,
                    source: str = "neutral") -> HandMotion:
    """``motion`` with every gesture re-performed in ``emotion`` (see the module docstring).

    ``transfer`` is an object with ``transfer_gesture(motion, emotion, strength)`` (default: the shipped
    :class:`realtime.transfer.EmotionTransfer`). ``meta["segments"]`` of the result lists, per gesture,
    its span in the input and in the output.
    """
    if transfer is None:
        from realtime.transfer import EmotionTransfer

        transfer = EmotionTransfer()
    check_emotion(emotion, tuple(transfer.emotions))
    _check_strength(strength)
    if len(motion) < 2:
        return HandMotion(motion.times.copy(), motion.angles.copy(), motion.left_hand, meta=dict(motion.meta))
    if float(strength) == 0.0 or emotion == source:  # the source emotion itself: the take, unchanged
        spans = [{"index": seg.index, "input_start_s": float(motion.times[seg.start_frame]),
                  "input_end_s": float(motion.times[seg.end_frame]),
                  "output_start_s": float(motion.times[seg.start_frame]),
                  "output_end_s": float(motion.times[seg.end_frame])}
                 for seg in find_gestures(motion, segmenter)]
        meta = {**motion.meta, "emotion": emotion, "strength": float(strength), "transferred_from": source,
                "segments": spans}
        return HandMotion(motion.times.copy(), motion.angles.copy(), motion.left_hand, meta=meta)
    rate = motion.rate
    flat = motion.flat
    pieces_t: list[np.ndarray] = []
    pieces_a: list[np.ndarray] = []
    spans: list[dict] = []
    shift = 0.0  # output time minus input time for the part after the last gesture
    cursor = 0  # next input frame not yet copied
    for seg in find_gestures(motion, segmenter):
        s, e = seg.start_frame, seg.end_frame
        pieces_t.append(motion.times[cursor:s] + shift)  # rest before the gesture, as it was
        pieces_a.append(flat[cursor:s])
        out = transfer.transfer_gesture(seg.motion, emotion, strength)
        t_out, a_out = _resampled(out, rate)
        a_out = _blend_ends(t_out, a_out, flat[s], flat[e], blend_s)
        t0 = motion.times[s] + shift
        pieces_t.append(t0 + t_out)
        pieces_a.append(a_out)
        spans.append({"index": seg.index, "input_start_s": float(motion.times[s]),
                      "input_end_s": float(motion.times[e]), "output_start_s": float(t0),
                      "output_end_s": float(t0 + t_out[-1])})
        # the next input frame follows the transferred end as it followed the input's end
        shift = float(t0 + t_out[-1] - motion.times[e])
        cursor = e + 1
    pieces_t.append(motion.times[cursor:] + shift)
    pieces_a.append(flat[cursor:])
    times = np.concatenate(pieces_t)
    angles = np.concatenate(pieces_a).reshape(-1, N_JOINTS, 3)
    meta = {**motion.meta, "emotion": emotion, "strength": float(strength), "transferred_from": source,
            "segments": spans}
    return HandMotion(times, angles, motion.left_hand, meta=meta)


def _resampled(motion: HandMotion, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The transferred gesture on a uniform grid at ``rate`` from 0 to its duration (both ends kept)."""
    duration = motion.duration
    n = max(2, int(round(duration * rate)) + 1)
    t = np.linspace(0.0, duration, n)
    shifted = HandMotion(motion.times - motion.times[0], motion.angles, motion.left_hand)
    return t, sample_motion(shifted, t).reshape(n, N_CHANNELS)


def _blend_ends(t: np.ndarray, a: np.ndarray, start_pose: np.ndarray, end_pose: np.ndarray,
                blend_s: float) -> np.ndarray:
    """Cross-fade from ``start_pose`` into the clip and from the clip into ``end_pose``."""
    if blend_s <= 0 or len(t) < 2:
        return a
    b = min(blend_s, t[-1] / 2.0) or blend_s
    w_in = smoothstep(t / b)[:, None]
    w_out = smoothstep((t[-1] - t) / b)[:, None]
    a = w_in * a + (1.0 - w_in) * start_pose
    return w_out * a + (1.0 - w_out) * end_pose


def transfer_file(in_path: str | Path, out_path: str | Path, emotion: str, strength: float = 1.0,
                  transfer=None) -> HandMotion:
    """Load a recording (.mcap/.csv/.bvh), transfer it, save it by ``out_path``'s extension."""
    from glove_io.recording import load_motion, save_motion

    _check_strength(strength)
    motion = load_motion(in_path)
    out = transfer_motion(motion, emotion, strength, transfer)
    out.meta = {k: v for k, v in out.meta.items() if k not in ("path",)}
    save_motion(out_path, out)
    return out


def motion_files(folder: str | Path) -> list[Path]:
    """The recordings directly inside ``folder`` (by extension, sorted by name)."""
    from glove_io.recording import MOTION_EXTENSIONS

    return sorted(p for p in Path(folder).iterdir() if p.is_file() and p.suffix.lower() in MOTION_EXTENSIONS)


def transfer_folder(in_dir: str | Path, out_dir: str | Path, emotion: str, strength: float = 1.0,
                    transfer=None, progress: bool = True) -> tuple[list[Path], list[str]]:
    """Transfer every recording in ``in_dir`` to ``out_dir`` (same names); returns (written, failures).

    A bad file does not stop the others: its one-line error is collected in ``failures``.
    """
    from tqdm import tqdm

    _check_strength(strength)
    files = motion_files(in_dir)
    if not files:
        raise BadInput(f"{in_dir}: no .mcap, .csv or .bvh files to transfer")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if transfer is None:
        from realtime.transfer import EmotionTransfer

        transfer = EmotionTransfer()
    written, failures = [], []
    for path in tqdm(files, desc=f"transfer to {emotion}", unit="file", disable=not progress):
        target = out_dir / path.name
        try:
            transfer_file(path, target, emotion, strength, transfer)
            written.append(target)
        except BadInput as exc:
            failures.append(str(exc))
    return written, failures


def _check_strength(strength: float) -> None:
    if not 0.0 <= float(strength) <= 1.0:
        raise BadInput(f"emotion strength must be between 0 and 1, got {strength}")
