"""GestureSegmenter on simulated sessions (glove_io.synth): gestures found, boundaries accurate, nothing in
rest or noise, long gestures split at the maximum, a silent glove closes the open gesture."""

import numpy as np
import pytest

from glove_io.labels import ACTIONS, EMOTIONS
from glove_io.motion import HandMotion
from glove_io.synth import generate_session, render_clean
from glove_io.synth.generate import rest_pose
from glove_io.synth.hand import glove_sensor, slow_drift
from realtime.segmenter import GestureSegmenter, SegmenterConfig

RATE = 120.0
TOLERANCE_S = 0.1


def _segment(motion, block=37, **config):
    """Feed in odd-sized blocks, as a device would, and flush at the end."""
    seg = GestureSegmenter(**config)
    found = []
    for a in range(0, len(motion), block):
        found += seg.push(motion.times[a:a + block], motion.angles[a:a + block])
    return found + seg.flush(), seg


def _true_motion_span(truth, index, emotion, performer, seed):
    """Where the clean clip really moves (RMS joint speed >= the boundary threshold): its still
    lead-in and lead-out removed."""
    clean = render_clean(truth.action, emotion, performer, seed * 1000 + index, RATE)
    speed = np.sqrt(np.mean((np.diff(clean.reshape(len(clean), -1), axis=0) * RATE) ** 2, axis=1))
    moving = np.flatnonzero(speed >= SegmenterConfig().boundary_threshold_deg_s)
    return truth.start_s + moving[0] / RATE, truth.start_s + (moving[-1] + 1) / RATE


@pytest.mark.parametrize("emotion", EMOTIONS)
def test_every_gesture_of_a_simulated_session_is_found_once_with_accurate_boundaries(emotion):
    offsets_truth, offsets_motion = [], []
    for performer in (0, 1, 2):
        seed = performer + 1
        motion, truths = generate_session(list(ACTIONS), emotion, performer, seed, RATE)
        found, seg = _segment(motion)
        assert len(found) == len(truths), [s.as_dict() for s in found]
        for i, (s, truth) in enumerate(zip(found, truths, strict=True)):
            assert s.motion.times[0] == s.start_s and len(s.motion) == s.end_frame - s.start_frame + 1
            offsets_truth += [s.start_s - truth.start_s, s.end_s - truth.end_s]
            on, off = _true_motion_span(truth, i, emotion, performer, seed)
            offsets_motion += [s.start_s - on, s.end_s - off]
    # Against the generator's GestureTruth: its clips can begin with up to ~0.2 s of no motion at all
    # (a neutral push starts still), which no motion-based segmenter can see; so >= 70 % within 100 ms,
    # all within 250 ms ...
    offsets_truth = np.abs(offsets_truth)
    assert np.mean(offsets_truth <= TOLERANCE_S) >= 0.7, np.round(offsets_truth, 3)
    assert offsets_truth.max() <= 0.25
    # ... and every boundary within 100 ms (plus one frame: both spans are frame-quantized) of where
    # the motion really starts and stops.
    assert np.abs(offsets_motion).max() <= TOLERANCE_S + 1.0 / RATE + 1e-9, np.round(offsets_motion, 3)


def test_boundaries_are_within_100_ms_of_the_ground_truth_for_most_gestures_over_many_sessions():
    offsets = []
    for emotion in EMOTIONS:
        for performer in (3, 4):
            motion, truths = generate_session(list(ACTIONS), emotion, performer, 10 + performer, RATE)
            found, _ = _segment(motion, block=120)
            assert len(found) == len(truths)
            offsets += [abs(s.start_s - t.start_s) for s, t in zip(found, truths, strict=True)]
            offsets += [abs(s.end_s - t.end_s) for s, t in zip(found, truths, strict=True)]
    assert np.mean(np.array(offsets) <= TOLERANCE_S) >= 0.8  # the rest: the still lead-ins above


def test_no_gesture_in_a_resting_hand_with_glove_noise_and_drift():
    rng = np.random.default_rng(5)
    n = int(120 * RATE)  # two minutes
    drift, _ = slow_drift(n, RATE, rng, sigma_deg=0.3)
    rest = glove_sensor(rest_pose(0, n), rng, drift)
    found, seg = _segment(HandMotion(np.arange(n) / RATE, rest))
    assert found == [] and seg.rejected == 0


def test_no_gesture_in_pure_noise_twice_the_gloves():
    rng = np.random.default_rng(6)
    n = int(60 * RATE)
    seg = GestureSegmenter()
    times = np.arange(n) / RATE
    noise = rng.normal(0.0, 0.1, (n, 27, 3))
    assert seg.push(times, noise) + seg.flush() == []
    assert seg.energy < SegmenterConfig().start_threshold_deg_s


def test_a_single_glitched_sample_is_not_a_gesture():
    n = int(10 * RATE)
    angles = np.zeros((n, 27, 3))
    angles[600, 10, 0] = 40.0  # one corrupt frame
    seg = GestureSegmenter()
    assert seg.push(np.arange(n) / RATE, angles) + seg.flush() == []


def test_a_long_gesture_is_split_at_the_maximum_length():
    n = int(20 * RATE)
    t = np.arange(n) / RATE
    angles = np.zeros((n, 27, 3))
    moving = (t > 2.0) & (t < 17.0)  # fifteen seconds of continuous finger motion
    angles[moving, 10:22, 0] = 30.0 * (1 - np.cos(2 * np.pi * 0.7 * (t[moving] - 2.0)))[:, None]
    found, _ = _segment(HandMotion(t, angles), max_length_s=6.0)
    assert [s.reason for s in found] == ["max_length", "max_length", "rest"]
    assert found[0].duration == pytest.approx(6.0, abs=0.65)  # the start was moved back by the pre-roll
    assert found[1].duration == pytest.approx(6.0, abs=1.5 / RATE)
    assert found[1].start_frame == found[0].end_frame + 1  # contiguous: nothing lost at the cut
    assert abs(found[0].start_s - 2.0) < TOLERANCE_S and abs(found[-1].end_s - 17.0) < TOLERANCE_S


def test_a_glove_that_stops_sending_closes_the_open_gesture_at_the_gap():
    motion, truths = generate_session(["gripping"], "neutral", 0, 3, RATE)
    cut = int((truths[0].start_s + 0.8) * RATE)  # mid-gesture
    seg = GestureSegmenter()
    assert seg.push(motion.times[:cut], motion.angles[:cut]) == []
    assert seg.in_gesture
    later = motion.times[cut:] + 2.0  # the glove comes back two seconds later
    ended = seg.push(later, motion.angles[cut:])
    assert ended and ended[0].reason == "gap"
    assert ended[0].end_frame == cut - 1 and ended[0].end_s == pytest.approx(motion.times[cut - 1])


def test_flush_closes_a_gesture_when_nothing_more_will_come():
    motion, truths = generate_session(["pointing"], "angry", 1, 2, RATE)
    cut = int((truths[0].start_s + 0.6) * RATE)
    seg = GestureSegmenter()
    seg.push(motion.times[:cut], motion.angles[:cut])
    (closed,) = seg.flush()
    assert closed.reason == "flush" and not seg.in_gesture


def test_block_size_does_not_change_the_result():
    motion, _ = generate_session(["patting", "pushing"], "happy", 2, 4, RATE)
    a, _ = _segment(motion, block=1)
    b, _ = _segment(motion, block=500)
    assert len(a) == 2 and [s.as_dict() for s in a] == [s.as_dict() for s in b]


def test_the_segmenter_parameters_matter():
    """A start threshold above the sad gestures' energy misses them: the thresholds are not decoration."""
    motion, truths = generate_session(list(ACTIONS), "sad", 0, 1, RATE)
    found, _ = _segment(motion, start_threshold_deg_s=40.0)
    assert len(found) < len(truths)
