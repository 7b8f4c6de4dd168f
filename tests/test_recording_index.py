"""Random access into finished MCAP recordings through their index (what a take's preview shows)."""

from __future__ import annotations

import numpy as np
import pytest

from glove_io.recording import load_motion, save_motion
from glove_io.recording.io import save_hands
from glove_io.recording.mcap_index import RecordingIndex
from glove_io.synth.stream import perform
from realtime.take import TakePlayer


@pytest.fixture(scope="module")
def long_take(tmp_path_factory):
    motion, _ = perform(240.0, performer=2, seed=5, rate=200.0)  # 4 min at 200 Hz
    path = tmp_path_factory.mktemp("index") / "long.mcap"
    save_motion(path, motion)
    return path, load_motion(path)


def test_the_frames_at_any_time_are_the_full_reads(long_take):
    path, full = long_take
    t = full.times - full.times[0]
    with RecordingIndex.open(path) as index:
        assert index.duration_s == pytest.approx(t[-1])
        assert index.frames == len(full)
        for seek in (0.0, 0.001, 59.999, 123.4, 239.0, t[-1]):
            part = index.frames_at(seek)
            times = part.times - index.first_time_s
            assert times[0] <= seek + 1e-9 <= times[-1] + 0.3  # the frame at or before is there
            where = np.searchsorted(t, times)
            np.testing.assert_allclose(t[where], times, atol=1e-9)
            np.testing.assert_allclose(full.angles[where], part.angles, atol=1e-9)


def test_a_preview_seeks_to_the_recorded_frame(long_take):
    path, full = long_take
    t = full.times - full.times[0]
    preview = TakePlayer.preview(path, 200.0)
    try:
        assert not preview.complete and preview.gestures == []
        i = int(np.searchsorted(t, 200.0 + 1e-9, side="right")) - 1
        assert preview.has_frame_at(200.0)
        np.testing.assert_allclose(preview.pose(), full.angles[i])
        assert not preview.has_frame_at(100.0)  # not read yet
        preview.add_frames(preview.frames_for(100.0))
        preview.seek(100.0)
        i = int(np.searchsorted(t, 100.0 + 1e-9, side="right")) - 1
        assert preview.has_frame_at(100.0)
        np.testing.assert_allclose(preview.pose(), full.angles[i])
        preview.end()
        np.testing.assert_allclose(preview.pose(), full.angles[-1])
    finally:
        preview.close()


def test_no_index_no_preview(tmp_path, long_take):
    path, full = long_take
    cut = tmp_path / "cut.mcap"  # a crash: no summary, no footer
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert RecordingIndex.open(cut) is None
    assert TakePlayer.preview(cut) is None
    csv = tmp_path / "take.csv"
    save_motion(csv, full.slice(0, 500))
    assert TakePlayer.preview(csv) is None


def test_a_two_hand_file_previews_the_hand_the_full_read_gives(tmp_path):
    left, _ = perform(20.0, performer=1, seed=1, rate=120.0)
    right, _ = perform(20.0, performer=2, seed=2, rate=120.0)
    left.left_hand = True
    path = tmp_path / "both.mcap"
    save_hands(path, {"left": left, "right": right})
    for hand in ("left", "right"):
        full = load_motion(path, hand=hand)
        with RecordingIndex.open(path, hand=hand) as index:
            assert index.hands == ["left", "right"] and index.left_hand == (hand == "left")
            part = index.frames_at(10.0)
            where = np.searchsorted(full.times - full.times[0], part.times - index.first_time_s)
            np.testing.assert_allclose(full.angles[where], part.angles, atol=1e-9)
    assert TakePlayer.preview(path) is None  # opening it asks which hand first
