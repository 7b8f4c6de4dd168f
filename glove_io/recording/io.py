"""Load and save a hand motion by file extension: ``.mcap``, ``.csv``, ``.bvh``."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from glove_io.errors import BadRecording
from glove_io.frame import Frame
from glove_io.motion import HandMotion

MOTION_EXTENSIONS: tuple[str, ...] = (".mcap", ".csv", ".bvh")
# meta keys that describe where a motion was read from, not the motion itself
_READ_ONLY_META = ("source", "truncated", "recovery", "device_url")


def _extension(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in MOTION_EXTENSIONS:
        raise BadRecording(f"{path}: unknown file type {ext or '(no extension)'!r}; expected one of: "
                           + ", ".join(MOTION_EXTENSIONS))
    return ext


def load_motion(path: str | os.PathLike, *, strict: bool = False, hand: str | None = None) -> HandMotion:
    """The hand motion in a recording (MCAP: the raw frames; a truncated file is recovered and
    ``meta["truncated"]``/``meta["recovery"]`` say so, unless ``strict``). Raises :class:`BadRecording`.
    A two-hand MCAP needs ``hand`` ("left"/"right"; :func:`load_hands` reads both)."""
    path = Path(path)
    ext = _extension(path)
    if not path.is_file():
        raise BadRecording(f"{path}: no such file")
    if ext == ".mcap":
        from glove_io.recording.mcap_io import read_recording

        recording = read_recording(path, strict=strict)
        if recording.hands:
            if hand is None:
                raise BadRecording(f"{path}: holds two hands ({', '.join(recording.hands)}); "
                                   "choose one (--hand left|right, or ?hand= on a replay:// URL)")
            if hand not in recording.hands:
                raise BadRecording(f"{path}: holds no {hand} hand (it holds {', '.join(recording.hands)})")
            recording = recording.hands[hand]
        elif hand is not None and len(recording.motion) and hand != (
                "left" if recording.motion.left_hand else "right"):
            side = "left" if recording.motion.left_hand else "right"
            raise BadRecording(f"{path}: holds only the {side} hand, not the {hand}")
        motion = recording.motion
    elif ext == ".csv":
        from glove_io.recording.csv_io import read_csv

        motion = read_csv(path)
    else:
        from glove_io.recording.hand_bvh import read_hand_bvh

        motion = read_hand_bvh(path)
    if len(motion) == 0:
        raise BadRecording(f"{path}: the recording holds no frames")
    return motion


def save_motion(path: str | os.PathLike, motion: HandMotion) -> None:
    """Write a motion as ``.mcap`` (raw frames channel), ``.csv`` or ``.bvh`` by extension."""
    path = Path(path)
    ext = _extension(path)
    if ext == ".mcap":
        _save_mcap(path, motion)
    elif ext == ".csv":
        from glove_io.recording.csv_io import write_csv

        write_csv(path, motion)
    else:
        from glove_io.recording.hand_bvh import write_hand_bvh

        write_hand_bvh(path, motion)


def _save_mcap(path: Path, motion: HandMotion, hands: dict[str, HandMotion] | None = None) -> None:
    """Times go to ``device_time_us`` (whole microseconds from the first frame, unless the motion
    keeps its device clock) and ``host_time_s``; log times are the motion's own seconds. With
    ``hands``, a two-hand recording ("left"/"right" -> motion; ``motion`` gives the metadata)."""
    from glove_io.recording.mcap_io import RecordingWriter

    motions = list(hands.values()) if hands else [motion]
    starts = [float(m.times[0]) for m in motions if len(m)]
    t0 = min(starts) if starts else 0.0
    meta = {k: v for k, v in motion.meta.items() if k not in _READ_ONLY_META and k != "hand"}
    device_url = str(motion.meta.get("device_url", ""))
    urls = {h: str(m.meta.get("device_url", "")) for h, m in hands.items()} if hands else None
    with RecordingWriter(path, device_url, meta, time_origin_s=t0, host_time_base_s=0.0,
                         epoch_ns=0, flush_interval_s=float("inf"), hands=urls) as writer:
        for hand, m in (hands or {"": motion}).items():
            n = len(m)
            first = float(m.times[0]) if n else 0.0
            device_us = (m.device_time_us if m.device_time_us is not None
                         else np.round((m.times - first) * 1e6).astype(np.int64))
            seq = m.seq if m.seq is not None else np.arange(n)
            left = m.left_hand if not hand else hand == "left"
            for i in range(n):
                writer.write_frame(Frame(m.angles[i], int(seq[i]), int(device_us[i]), float(m.times[i]),
                                         left))


def save_hands(path: str | os.PathLike, hands: dict[str, HandMotion]) -> list[Path]:
    """Write motions of two hands: one two-hand ``.mcap``, or ``out.left.csv``/``out.right.csv`` (and
    ``.bvh``). One hand is written as :func:`save_motion` does. Returns the files written."""
    path = Path(path)
    ext = _extension(path)
    if len(hands) == 1:
        save_motion(path, next(iter(hands.values())))
        return [path]
    if ext == ".mcap":
        _save_mcap(path, next(iter(hands.values())), hands)
        return [path]
    written = []
    for hand, motion in hands.items():
        written.append(hand_output_path(path, hand))
        save_motion(written[-1], motion)
    return written


def load_hands(path: str | os.PathLike, *, strict: bool = False) -> dict[str, HandMotion]:
    """Every hand in a recording: {"left": ..., "right": ...} for a two-hand MCAP, else the one hand
    under its side."""
    path = Path(path)
    if _extension(path) == ".mcap" and path.is_file():
        from glove_io.recording.mcap_io import read_recording

        recording = read_recording(path, strict=strict)  # read once, however many hands it holds
        if recording.hands:
            empty = [h for h, r in recording.hands.items() if len(r.motion) == 0]
            if empty:
                raise BadRecording(f"{path}: the {empty[0]} hand holds no frames")
            return {hand: r.motion for hand, r in recording.hands.items()}
        if len(recording.motion) == 0:
            raise BadRecording(f"{path}: the recording holds no frames")
        motion = recording.motion
        return {"left" if motion.left_hand else "right": motion}
    motion = load_motion(path, strict=strict)
    return {"left" if motion.left_hand else "right": motion}


def hand_output_path(dst: str | os.PathLike, hand: str) -> Path:
    """``out.csv`` -> ``out.left.csv``: where one hand of a two-hand conversion goes."""
    dst = Path(dst)
    return dst.with_name(f"{dst.stem}.{hand}{dst.suffix}")


def convert_motion(src: str | os.PathLike, dst: str | os.PathLike, *, strict: bool = False,
                   hand: str | None = None) -> HandMotion:
    """Convert between .mcap, .csv and .bvh by extension; returns the motion that was written.
    For a two-hand MCAP give ``hand``, or use :func:`convert_hands`."""
    src, dst = Path(src), Path(dst)
    _extension(dst)  # fail before reading a large input
    if src.resolve() == dst.resolve():
        raise BadRecording(f"{dst}: the output would overwrite the input")
    motion = load_motion(src, strict=strict, hand=hand)
    save_motion(dst, motion)
    return motion


def convert_hands(src: str | os.PathLike, dst: str | os.PathLike, *, strict: bool = False,
                  hand: str | None = None) -> dict[Path, HandMotion]:
    """Like :func:`convert_motion`, and a two-hand MCAP without ``hand`` becomes one file per hand
    (``out.left.csv``, ``out.right.csv``). Returns {path written: motion}."""
    src, dst = Path(src), Path(dst)
    _extension(dst)
    if hand is not None or src.suffix.lower() != ".mcap":
        return {dst: convert_motion(src, dst, strict=strict, hand=hand)}
    hands = load_hands(src, strict=strict)
    if len(hands) == 1:
        return {dst: convert_motion(src, dst, strict=strict)}
    out = {}
    for side, motion in hands.items():
        target = hand_output_path(dst, side)
        if target.resolve() == src.resolve():
            raise BadRecording(f"{target}: the output would overwrite the input")
        save_motion(target, motion)
        out[target] = motion
    return out
