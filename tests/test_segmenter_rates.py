"""GestureSegmenter at any rate (30 Hz .. 2 kHz) and any length: the buffer follows the measured rate,
a whole long stream pushed at once is cut like one pushed block by block, and the same session sampled
at different rates gives the same gestures."""

import numpy as np
import pytest

from glove_io.synth.stream import perform
from realtime.ring_buffer import FrameRing
from realtime.segmenter import GestureSegmenter


def _resampled(times, flat, rate):
    """The same performance sampled at ``rate`` (linear between the original frames)."""
    t = np.arange(0.0, times[-1], 1.0 / rate)
    return t, np.stack([np.interp(t, times, flat[:, c]) for c in range(flat.shape[1])], axis=1)


def _find(times, flat, block=None):
    seg = GestureSegmenter()
    if block is None:
        found = seg.push(times, flat)
    else:
        found = []
        for a in range(0, len(times), block):
            found += seg.push(times[a:a + block], flat[a:a + block])
    return np.array([(s.start_s, s.end_s) for s in found + seg.flush()]), seg


@pytest.fixture(scope="module")
def session_120hz():
    motion, _ = perform(120.0, None, "neutral", performer=1, seed=4, rate=120.0)
    return motion.times, motion.flat


def test_a_long_stream_pushed_at_once_is_cut_like_one_pushed_block_by_block(session_120hz):
    times, flat = session_120hz  # 14,400 frames: more than the initial buffer of 8,192
    whole, _ = _find(times, flat)
    blocks, _ = _find(times, flat, block=37)
    assert len(whole) >= 20
    np.testing.assert_allclose(whole, blocks, atol=1e-9)
    assert whole[-1, 1] > 100.0  # gestures found to the end of the stream


@pytest.mark.parametrize("rate", [30.0, 530.0, 1000.0, 2000.0])
def test_the_same_session_at_another_rate_gives_the_same_gestures(session_120hz, rate):
    times, flat = session_120hz
    reference, _ = _find(times, flat)
    t, a = _resampled(times, flat, rate)
    found, seg = _find(t, a, block=None if rate != 1000.0 else 250)
    assert found.shape == reference.shape
    # within two frames at 120 Hz; at 30 Hz the 25 ms boundary smoothing is below a frame: four frames
    tolerance = (2.0 / 120.0 if rate > 120.0 else 4.0 / rate) + 1e-9
    assert np.abs(found - reference).max() <= tolerance, np.round(np.abs(found - reference).max(axis=0), 4)
    if rate == 2000.0:  # 6 s + pre-roll + hold at 2 kHz is more than the initial 8,192 frames
        assert seg._ring.capacity > 8192


def test_a_long_gesture_at_2khz_is_cut_at_its_true_start_and_at_the_maximum_length():
    rate = 2000.0
    t = np.arange(0.0, 14.0, 1.0 / rate)
    flat = np.zeros((len(t), 81))
    moving = (t >= 2.0) & (t < 10.0)
    flat[moving, 21:60] = 30.0 * np.sin(2 * np.pi * 0.7 * (t[moving, None] - 2.0))
    found, _ = _find(t, flat, block=64)  # as the live pipeline feeds it
    assert len(found) == 2
    assert abs(found[0, 0] - 2.0) <= 0.1  # the segmenter's documented boundary accuracy
    assert abs(found[0, 1] - 8.0) <= 0.1  # cut max_length_s = 6 after it was detected
    assert abs(found[1, 1] - 10.0) <= 0.1


def test_frame_ring_grow_keeps_every_frame_and_its_global_index():
    ring = FrameRing(5)
    times = np.arange(13, dtype=float)
    ring.extend(times, np.arange(13 * 81, dtype=float).reshape(13, 27, 3), np.arange(13))
    ring.grow(9)
    ring.extend(times[:3] + 13, np.zeros((3, 27, 3)), np.arange(13, 16))
    held = ring.since(0)
    assert held.lost == 8 and held.start == 8 and ring.capacity == 9
    np.testing.assert_array_equal(held.times, np.arange(8, 16))
    np.testing.assert_array_equal(held.seq, np.arange(8, 16))
    assert held.angles[0, 0, 0] == 8 * 81
    assert ring.first_at_or_after(10.5) == 11 and ring.first_at_or_after(99.0) == 16
