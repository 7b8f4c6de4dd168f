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


def load_motion(path: str | os.PathLike, *, strict: bool = False) -> HandMotion:
    """The hand motion in a recording (MCAP: the raw frames; a truncated file is recovered and
    ``meta["truncated"]``/``meta["recovery"]`` say so, unless ``strict``). Raises :class:`BadRecording`."""
    path = Path(path)
    ext = _extension(path)
    if not path.is_file():
        raise BadRecording(f"{path}: no such file")
    if ext == ".mcap":
        from glove_io.recording.mcap_io import read_recording

        motion = read_recording(path, strict=strict).motion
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


def _save_mcap(path: Path, motion: HandMotion) -> None:
    """Times go to ``device_time_us`` (whole microseconds from the first frame, unless the motion
    keeps its device clock) and ``host_time_s``; log times are the motion's own seconds."""
    from glove_io.recording.mcap_io import RecordingWriter

    n = len(motion)
    t0 = float(motion.times[0]) if n else 0.0
    device_us = (motion.device_time_us if motion.device_time_us is not None
                 else np.round((motion.times - t0) * 1e6).astype(np.int64))
    seq = motion.seq if motion.seq is not None else np.arange(n)
    meta = {k: v for k, v in motion.meta.items() if k not in _READ_ONLY_META}
    device_url = str(motion.meta.get("device_url", ""))
    with RecordingWriter(path, device_url, meta, time_origin_s=t0, host_time_base_s=0.0,
                         epoch_ns=0, flush_interval_s=float("inf")) as writer:
        for i in range(n):
            writer.write_frame(Frame(motion.angles[i], int(seq[i]), int(device_us[i]),
                                     float(motion.times[i]), motion.left_hand))


def convert_motion(src: str | os.PathLike, dst: str | os.PathLike, *, strict: bool = False) -> HandMotion:
    """Convert between .mcap, .csv and .bvh by extension; returns the motion that was written.

    Whether ``dst`` may be written (not the input, not an existing file) is the caller's policy
    (the CLI's is ``emoglove.paths``)."""
    src, dst = Path(src), Path(dst)
    _extension(dst)  # fail before reading a large input
    motion = load_motion(src, strict=strict)
    save_motion(dst, motion)
    return motion
