"""Recordings: MCAP sessions (crash-safe), CSV and hand BVH, and loading/saving by file extension."""

from glove_io.recording.csv_io import read_csv, write_csv
from glove_io.recording.io import MOTION_EXTENSIONS, convert_motion, load_motion, save_motion
from glove_io.recording.mcap_io import Recording, RecordingWriter, Recovery, read_recording

__all__ = [
    "MOTION_EXTENSIONS",
    "Recording",
    "RecordingWriter",
    "Recovery",
    "convert_motion",
    "load_motion",
    "read_csv",
    "read_recording",
    "save_motion",
    "write_csv",
]
