"""The gesture codec: HandMotion <-> (3, k, W) image, timing from velocities, metadata round trip."""

import json

import numpy as np
import pytest

from glove_io.errors import BadInput, BadModel
from glove_io.motion import HandMotion
from glove_io.skeleton import JOINT_LIMITS_DEG, within_limits
from realtime.codec import GestureCodec, HandGestureCodec
from realtime.motion_image import read_bmp, write_bmp


def sway(duration=1.5, rate=120.0, speed=1.0, seed=0):
    """A smooth hand gesture inside the joint limits; ``speed`` plays the same path faster."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / speed * rate)) + 1
    t = np.arange(n) / rate
    phase = rng.uniform(0, 2 * np.pi, (27, 3))
    freq = rng.uniform(0.3, 1.2, (27, 3))
    lo, hi = JOINT_LIMITS_DEG[..., 0], JOINT_LIMITS_DEG[..., 1]
    u = 0.5 + 0.45 * np.sin(2 * np.pi * freq * (t * speed)[:, None, None] + phase)
    return HandMotion(t, lo + u * (hi - lo), meta={"action": "test"})


@pytest.fixture(scope="module")
def fitted():
    return HandGestureCodec().fit([sway(seed=s, speed=v) for s in range(4) for v in (0.5, 1.0, 2.0)])


def test_encode_shapes_and_range(fitted):
    img = fitted.encode(sway(seed=1))
    assert img.shape == (3, 9, 54) and img.dtype == np.float32
    assert 0.0 <= img.min() and img.max() <= 1.0
    paper = HandGestureCodec(layout="angles").fit([sway(seed=s) for s in range(3)])
    assert paper.encode(sway(seed=1)).shape == (3, 9, 27)


def test_decode_passes_through_the_keyframes_and_keeps_the_duration(fitted):
    motion = sway(seed=2)
    keys = fitted.keyframes(motion)
    assert keys.indices[0] == 0 and keys.indices[-1] == len(motion) - 1
    out = fitted.decode(fitted.encode_keyframes(keys), rate=120.0)
    assert out.duration == pytest.approx(motion.duration, rel=0.01)  # from the velocity columns alone
    decoded = fitted.decode_keyframes(fitted.encode_keyframes(keys))
    assert np.allclose(decoded.times, keys.times, atol=1e-4)
    assert np.allclose(decoded.values, keys.values, atol=1e-3)  # float32 image precision
    nearest = np.abs(out.times[None, :] - decoded.times[:, None]).argmin(axis=1)
    assert np.allclose(out.times[nearest], decoded.times, atol=1e-6)  # keys land on output frames
    assert np.allclose(out.angles[nearest], decoded.values, atol=1e-6)  # and the output passes through them
    assert within_limits(out.angles).all()
    # and the whole motion is close to the input (k = 9 on a smooth sway)
    wrist = np.interp(motion.times, out.times, out.angles[:, 1, 0])
    rms = np.sqrt(np.mean((wrist - motion.angles[:, 1, 0]) ** 2))
    assert rms < 5.0


def test_speed_transfers_through_the_velocity_columns(fitted):
    slow, fast = sway(seed=3, speed=0.5), sway(seed=3, speed=2.0)
    img_slow, img_fast = fitted.encode(slow), fitted.encode(fast)
    angle_gap = np.abs(img_slow[:, :, :27] - img_fast[:, :, :27]).mean()
    speed_gap = np.abs(img_slow[:, 1:, 27:] - img_fast[:, 1:, 27:]).mean()
    assert speed_gap > 5 * angle_gap  # the same path at other speeds: the velocity columns differ
    d_slow = fitted.decode(img_slow).duration
    d_fast = fitted.decode(img_fast).duration
    assert d_slow == pytest.approx(slow.duration, rel=0.01)
    assert d_fast == pytest.approx(fast.duration, rel=0.01)
    assert d_slow / d_fast == pytest.approx(4.0, rel=0.02)


def test_durations_survive_the_8_bit_bmp(fitted, tmp_path):
    motion = sway(seed=4)
    write_bmp(tmp_path / "g.bmp", fitted.encode(motion))
    out = fitted.decode(read_bmp(tmp_path / "g.bmp"))
    assert out.duration == pytest.approx(motion.duration, rel=0.05)


def test_still_joints_have_exactly_zero_velocity_after_8_bits(fitted):
    from realtime.motion_image import image_to_features, quantize

    feats = image_to_features(quantize(fitted.encode(sway(seed=4))), fitted.normalization)
    fixed = (JOINT_LIMITS_DEG[..., 0] == JOINT_LIMITS_DEG[..., 1]).T  # (3, 27): tips, palm, hinge axes
    assert fixed.sum() > 20 and np.abs(feats[:, :, 27:][:, fixed]).max() < 1e-9


def test_angles_layout_keeps_the_given_timing():
    codec = HandGestureCodec(layout="angles").fit([sway(seed=s) for s in range(3)])
    motion = sway(seed=5, speed=0.8)
    keys = codec.keyframes(motion)
    img = codec.encode_keyframes(keys)
    out = codec.decode(img, key_times=keys.times, start_time=2.0)
    assert out.times[0] == 2.0 and out.duration == pytest.approx(motion.duration)
    assert np.allclose(np.array(out.meta["key_times"]) - 2.0, keys.times)
    assert codec.decode(img, duration=3.0).duration == pytest.approx(3.0)
    assert codec.decode(img).duration == pytest.approx(codec.default_duration_s)


def test_given_duration_rescales_the_velocity_rhythm(fitted):
    img = fitted.encode(sway(seed=6))
    free = np.diff(fitted.decode(img).meta["key_times"])
    forced = np.diff(fitted.decode(img, duration=3.0).meta["key_times"])
    assert forced.sum() == pytest.approx(3.0) and np.allclose(forced / forced.sum(), free / free.sum())


def test_decode_rate(fitted):
    out = fitted.decode(fitted.encode(sway(seed=7)), rate=60.0)
    assert np.allclose(np.diff(out.times)[:-1], 1 / 60)


def test_decoded_keys_are_clipped_to_the_joint_limits(fitted):
    img = np.ones(fitted.image_shape, dtype=np.float32)  # a generator gone to the top of the range
    out = fitted.decode(img)
    assert within_limits(out.angles).all()


def test_to_dict_round_trip_through_json(fitted):
    meta = json.loads(json.dumps(fitted.to_dict()))
    again = GestureCodec.from_dict(meta)
    assert isinstance(again, HandGestureCodec) and again.k == 9 and again.layout == "angles+velocity"
    motion = sway(seed=8)
    assert np.array_equal(again.encode(motion), fitted.encode(motion))
    assert HandGestureCodec.from_dict(meta).fitted


def test_malformed_metadata_is_bad_model(fitted):
    meta = fitted.to_dict()
    with pytest.raises(BadModel, match="format"):
        GestureCodec.from_dict({**meta, "format": "something-else"})
    broken = dict(meta)
    del broken["k"]
    with pytest.raises(BadModel, match="malformed"):
        GestureCodec.from_dict(broken)
    with pytest.raises(BadModel, match="columns"):
        HandGestureCodec.from_dict({**meta, "layout": "angles"})  # 54-column range, 27-column layout


def test_bad_images_and_motions_are_bad_input(fitted):
    with pytest.raises(BadInput, match="shape"):
        fitted.decode(np.zeros((3, 9, 27), dtype=np.float32))
    with pytest.raises(BadInput, match="too short"):
        fitted.encode(sway().slice(0, 5))


def test_unfitted_generic_codec_refuses_to_encode():
    codec = GestureCodec(n_joints=4)
    with pytest.raises(BadModel, match="fit"):
        codec.encode_values(np.arange(20) / 30.0, np.zeros((20, 4, 3)))


def test_fit_on_the_synthetic_corpus():
    synth = pytest.importorskip("glove_io.synth")
    motions = [synth.generate_gesture(a, e, seed=0) for a in ("gripping", "pointing")
               for e in ("angry", "sad")]
    codec = HandGestureCodec().fit(motions)
    for m in motions:
        assert codec.decode(codec.encode(m)).duration == pytest.approx(m.duration, rel=0.01)


def test_a_margin_widens_every_fitted_range_and_keeps_zero_velocity_on_a_level():
    """fit(margin=f): each range reaches f of its span beyond the data (velocities then re-levelled so a
    still joint is grey level 128 exactly); a gesture bigger than the data set survives the round trip."""
    from glove_io.synth import generate_gesture
    from realtime.motion_image import ZERO_LEVEL, features_to_image, quantize

    motions = [generate_gesture(a, "neutral", seed=0) for a in ("gripping", "pointing")]
    tight = HandGestureCodec(layout="angles+velocity", norm_mode="channel").fit(motions)
    wide = HandGestureCodec(layout="angles+velocity", norm_mode="channel").fit(motions, margin=0.5)
    t, w = tight.normalization, wide.normalization
    np.testing.assert_allclose((w.p_max - w.p_min)[:, :27], 2.0 * (t.p_max - t.p_min)[:, :27])
    assert np.all(w.p_max[:, 27:] > t.p_max[:, 27:]) and np.all(w.p_min[:, 27:] < t.p_min[:, 27:])
    assert np.all(quantize(features_to_image(np.zeros((9, 3, 54)), w))[:, :, 27:] == ZERO_LEVEL)
    bigger = motions[0].slice(0, len(motions[0]))
    mean = bigger.angles.mean(axis=0)
    bigger.angles = mean + 1.3 * (bigger.angles - mean)  # 30 % more range than anything the codec saw
    for codec, ok in ((tight, False), (wide, True)):
        keys = codec.keyframes(bigger)
        back = codec.decode_keyframes(codec.encode(bigger), key_times=keys.times)
        assert np.allclose(back.values, np.clip(keys.values, codec.limits[..., 0], codec.limits[..., 1]),
                           atol=1e-3) == ok


def test_keys_past_a_limit_are_clipped_but_keep_their_timing():
    """Eq. 6 runs on the keys as encoded: a gesture 5 degrees past its limits plays at its own speed."""
    lo, hi = JOINT_LIMITS_DEG[..., 0], JOINT_LIMITS_DEG[..., 1]
    codec = HandGestureCodec().fit([sway(seed=s) for s in range(4)], margin=0.5)
    motion = sway(seed=5)
    for j in range(27):  # every moving joint's peak pushed 5 degrees past its upper limit
        for a in range(3):
            if hi[j, a] > lo[j, a]:
                motion.angles[:, j, a] += hi[j, a] + 5.0 - motion.angles[:, j, a].max()
    keys = codec.keyframes(motion)
    assert (keys.values > hi + 1.0).any()
    decoded = codec.decode_keyframes(codec.encode_keyframes(keys))
    assert within_limits(decoded.values).all()
    np.testing.assert_allclose(decoded.times, keys.times, rtol=1e-5, atol=1e-5)


def test_a_gesture_beyond_the_codec_range_keeps_its_timing(fitted):
    """Angles outside the fitted range are clipped in the image; their velocities follow the clipped
    keys, so the channels still inside the range give the gesture's own duration back."""
    motion = sway(seed=6)
    top = fitted.normalization.p_max[:, :2].T  # (2, 3): forearm and wrist rise from inside the range
    ramp = np.linspace(-30.0, 300.0, len(motion))[:, None, None]  # ... to far past it
    motion.angles[:, :2] = top + ramp
    keys = fitted.keyframes(motion)
    decoded = fitted.decode_keyframes(fitted.encode_keyframes(keys))
    np.testing.assert_allclose(decoded.times, keys.times, rtol=1e-4, atol=1e-4)
