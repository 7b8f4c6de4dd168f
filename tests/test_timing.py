"""Timing: Eq. 3 velocities between keyframes and Eq. 6 durations back from them (least squares)."""

import numpy as np
import pytest

from glove_io.errors import BadInput
from realtime.timing import durations_from_velocities, keyframe_velocities, times_from_durations


def keys_with_durations(durations, channels=81, seed=0):
    rng = np.random.default_rng(seed)
    times = times_from_durations(np.asarray(durations))
    values = np.cumsum(rng.normal(scale=20.0, size=(len(times), channels)), axis=0)
    return times, values


def test_velocities_are_eq3_with_a_zero_first_row():
    times = np.array([0.0, 0.5, 0.75])
    values = np.array([[0.0, 10.0], [5.0, 10.0], [5.0, 0.0]])
    v = keyframe_velocities(values, times)
    assert v.tolist() == [[0.0, 0.0], [10.0, 0.0], [0.0, -40.0]]


def test_velocities_keep_the_joint_shape():
    times, values = keys_with_durations([0.2, 0.3], channels=81)
    v = keyframe_velocities(values.reshape(3, 27, 3), times)
    assert v.shape == (3, 27, 3)
    assert np.allclose(v[2], (values[2] - values[1]).reshape(27, 3) / 0.3)


def test_known_durations_come_back_exactly():
    durations = [0.05, 0.4, 0.12, 0.9, 0.3, 0.2, 0.07, 0.6]
    times, values = keys_with_durations(durations)
    est = durations_from_velocities(values, keyframe_velocities(values, times))
    assert np.allclose(est, durations, rtol=1e-12)


def test_durations_within_one_percent_from_noisy_velocities():
    """Velocities perturbed by 3 % per channel (as a generator's output might be): durations within 1.5 %."""
    durations = np.array([0.08, 0.25, 0.15, 0.5, 0.33, 0.2, 0.11, 0.4])
    times, values = keys_with_durations(durations, seed=1)
    v = keyframe_velocities(values, times)
    rng = np.random.default_rng(2)
    noisy = v * (1 + rng.normal(scale=0.03, size=v.shape))
    est = durations_from_velocities(values, noisy)
    assert np.all(np.abs(est / durations - 1) < 0.015)
    # a single channel's Eq. 6 would be far off on the same data: the least squares is doing the work
    single = (values[1:, 0] - values[:-1, 0]) / noisy[1:, 0]
    assert np.max(np.abs(single / durations - 1)) > 0.01


def test_near_zero_velocity_channels_do_not_blow_up():
    durations = np.array([0.2, 0.3, 0.4])
    times, values = keys_with_durations(durations, channels=10, seed=3)
    values[:, 3] = 5.0  # a channel that never moves
    v = keyframe_velocities(values, times)
    v[:, 3] = 1e-12  # ... whose velocity came back as round-off noise
    values[2, 3] = 5.5  # with a displacement that is pure noise too
    est = durations_from_velocities(values, v)
    assert np.allclose(est, durations, rtol=1e-3)


def test_a_still_interval_takes_the_fallback():
    durations = np.array([0.2, 0.3, 0.4, 0.5])
    times, values = keys_with_durations(durations, channels=6, seed=4)
    values[3] = values[2]  # no motion between keys 2 and 3
    v = keyframe_velocities(values, times)
    est = durations_from_velocities(values, v)
    assert est[2] == pytest.approx(np.median([0.2, 0.3, 0.5]))
    assert durations_from_velocities(values, v, fallback_s=0.25)[2] == 0.25
    v[:] = 0.0  # nothing known at all
    assert np.allclose(durations_from_velocities(values, v, default_s=0.1), 0.1)


def test_velocity_against_the_displacement_is_not_a_negative_duration():
    times, values = keys_with_durations([0.2, 0.3], channels=4, seed=5)
    v = keyframe_velocities(values, times)
    v[2] *= -1.0
    est = durations_from_velocities(values, v)
    assert est[1] == pytest.approx(0.2) and np.all(est > 0)


def test_times_from_durations():
    assert times_from_durations(np.array([0.5, 0.25]), 1.0).tolist() == [1.0, 1.5, 1.75]


def test_non_increasing_times_are_bad_input():
    with pytest.raises(BadInput, match="increasing"):
        keyframe_velocities(np.zeros((3, 2)), np.array([0.0, 0.0, 1.0]))


def test_max_duration_caps_an_interval_with_vanishing_velocities():
    times, values = keys_with_durations([0.2, 0.3, 0.4], channels=5, seed=6)
    v = keyframe_velocities(values, times)
    v[2] *= 1e-4  # the pose moves but the velocities say almost nothing does
    assert durations_from_velocities(values, v, clamp=None)[1] == pytest.approx(3000.0)
    # its velocities point along its displacement (a slow interval, not noise): believed up to 100 medians
    assert durations_from_velocities(values, v)[1] == pytest.approx(100 * np.median([0.2, 3000.0, 0.4]))
    noisy = v.copy()
    noisy[2] = np.random.default_rng(3).normal(size=noisy.shape[1]) * 1e-3  # velocities that point anywhere
    noisy[2] *= np.sign(np.dot(noisy[2], values[2] - values[1])) or 1.0  # ... but still forwards
    assert durations_from_velocities(values, noisy)[1] <= 10 * np.median([0.2, 0.4, 3000.0]) + 1e-9
    assert durations_from_velocities(values, v, max_duration_s=1.5)[1] == 1.5


def _synthetic_keys(n=24, k=9):
    """Keyframes of synthetic glove gestures (not of a formula): (values (k, 81), times (k,)) each."""
    from glove_io.labels import ACTIONS
    from glove_io.synth import generate_gesture
    from realtime.codec import HandGestureCodec

    codec = HandGestureCodec(k=k)
    out = []
    for i in range(n):
        gesture = generate_gesture(ACTIONS[i % len(ACTIONS)], "neutral", performer=i % 8, seed=i)
        keys = codec.keyframes(gesture)
        out.append((keys.values.reshape(k, -1), keys.times))
    return out


@pytest.mark.parametrize("level", [0.0, 0.05])
def test_duration_is_unbiased_under_additive_velocity_noise(level):
    """Noise of 5 % of each gesture's peak speed on every channel (a generator's error): the total
    duration comes back within 5 %; without noise exactly. The displacement-residual form is far off."""
    rng = np.random.default_rng(7)
    ratios = {"velocity": [], "displacement": []}
    for values, times in _synthetic_keys():
        v = keyframe_velocities(values, times)
        for _ in range(5):
            noisy = v + rng.normal(size=v.shape) * level * np.abs(v).max()
            for residual in ratios:
                est = durations_from_velocities(values, noisy, residual=residual)
                ratios[residual].append(est.sum() / (times[-1] - times[0]))
    ratio = np.mean(ratios["velocity"])
    if level == 0.0:
        np.testing.assert_allclose(ratios["velocity"], 1.0, rtol=1e-12)
    else:
        assert abs(ratio - 1.0) < 0.05, (ratio, np.mean(ratios["displacement"]))
        assert np.mean(ratios["displacement"]) < 0.75  # what the hand used before: far too short


def test_hand_and_body_use_the_same_estimator():
    from realtime.body.representation import durations_eq6

    (values, times), = _synthetic_keys(1)
    rng = np.random.default_rng(8)
    v = keyframe_velocities(values, times) + rng.normal(scale=20.0, size=values.shape)
    nominal = float(np.diff(times).mean())
    body = durations_eq6(values.reshape(9, 27, 3), v.reshape(9, 27, 3), nominal)
    hand = durations_from_velocities(values, v, fallback_s=nominal)
    same = durations_from_velocities(values, v, fallback_s=nominal, nominal_s=nominal, clamp=(0.2, 5.0),
                                     min_duration_s=0.0)
    np.testing.assert_array_equal(body, same)
    np.testing.assert_allclose(body, np.clip(hand, 0.2 * nominal, 5 * nominal), rtol=1e-12)
