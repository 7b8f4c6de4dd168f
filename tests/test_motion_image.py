"""Motion image: Eq. 4 -> Eq. 5 exact in float, within half a quantum through a real 8-bit BMP file."""

import numpy as np
import pytest

from glove_io.errors import BadInput
from realtime.motion_image import (
    Normalization,
    dequantize,
    features_to_image,
    fit_normalization,
    image_to_features,
    quantize,
    read_bmp,
    widen,
    write_bmp,
    zero_on_a_level,
)

GROUPS = np.r_[np.zeros(27, int), np.ones(27, int)]


def hand_like_features(n_gestures=20, k=9, seed=0):
    """(B, k, 3, 54): angles in degrees (tens) and velocities in deg/s (hundreds), as a hand codec makes."""
    rng = np.random.default_rng(seed)
    f = np.empty((n_gestures, k, 3, 54))
    f[..., :27] = rng.uniform(-40, 100, size=(n_gestures, k, 3, 27))
    f[..., 27:] = rng.normal(scale=400.0, size=(n_gestures, k, 3, 27))
    return f


@pytest.mark.parametrize("mode", ["global", "group", "channel"])
def test_float_round_trip_is_exact_to_float32(mode):
    data = hand_like_features()
    norm = fit_normalization(data, mode, GROUPS)
    for f in data[:5]:
        img = features_to_image(f, norm)
        assert img.shape == (3, 9, 54) and img.dtype == np.float32
        assert img.min() >= 0.0 and img.max() <= 1.0
        back = image_to_features(img, norm)
        span = np.broadcast_to(norm.p_max - norm.p_min, back.shape)
        assert np.all(np.abs(back - f) <= span * 2.0**-23 * 2)  # float32 rounding of v in [0, 1]


@pytest.mark.parametrize("mode", ["global", "group", "channel"])
def test_bmp_round_trip_within_half_a_quantum(tmp_path, mode):
    data = hand_like_features(seed=1)
    norm = fit_normalization(data, mode, GROUPS)
    f = data[3]
    path = tmp_path / "gesture.bmp"
    write_bmp(path, features_to_image(f, norm))
    u8 = read_bmp(path)
    assert u8.shape == (3, 9, 54) and u8.dtype == np.uint8
    back = image_to_features(u8, norm)
    half_quantum = np.broadcast_to(norm.quantum / 2, back.shape)
    assert np.all(np.abs(back - f) <= half_quantum * (1 + 1e-6))
    assert np.abs(back - f).max() > 0  # it really went through 8 bits


def test_bmp_matches_an_independent_reader(tmp_path):
    """Pillow (a BMP reader nobody here wrote) sees the same pixels; and we read a BMP Pillow wrote."""
    image_mod = pytest.importorskip("PIL.Image")
    rng = np.random.default_rng(2)
    u8 = rng.integers(0, 256, size=(3, 9, 27), dtype=np.uint8)  # width 27: rows need padding
    ours = tmp_path / "ours.bmp"
    write_bmp(ours, u8)
    seen = np.asarray(image_mod.open(ours).convert("RGB"))
    assert np.array_equal(seen, np.transpose(u8, (1, 2, 0)))
    theirs = tmp_path / "theirs.bmp"
    image_mod.fromarray(np.transpose(u8, (1, 2, 0)), "RGB").save(theirs, format="BMP")
    assert np.array_equal(read_bmp(theirs), u8)


def test_group_mode_keeps_angles_apart_from_velocities():
    data = hand_like_features()
    glob = fit_normalization(data, "global", GROUPS)
    group = fit_normalization(data, "group", GROUPS)
    assert np.unique(glob.p_min).size == 1
    assert group.p_min[0, 0] == pytest.approx(data[..., :27].min())
    assert group.p_max[0, 30] == pytest.approx(data[..., 27:].max())
    # angles get many more grey levels in group mode
    assert group.quantum[0, 0] < glob.quantum[0, 0] / 3


def test_channel_mode_widens_a_column_that_never_moves():
    data = hand_like_features()
    data[..., 1, 6] = 0.0  # a fingertip's fixed angle
    norm = fit_normalization(data, "channel")
    assert norm.p_max[1, 6] > norm.p_min[1, 6]
    img = features_to_image(data[0], norm)
    assert np.isfinite(img).all() and img[1, :, 6] == pytest.approx(0.5)


def test_out_of_range_values_are_clipped_to_the_image_range():
    norm = Normalization(np.zeros((3, 2)), np.ones((3, 2)))
    img = features_to_image(np.array([[[2.0, -1.0]] * 3]), norm)
    assert img.min() == 0.0 and img.max() == 1.0


def test_quantize_and_dequantize():
    v = np.array([0.0, 0.4 / 255, 0.6 / 255, 1.0, 0.2, 1.5, -0.5])
    assert quantize(v).tolist() == [0, 0, 1, 255, 51, 255, 0]
    assert dequantize(np.array([0, 255], dtype=np.uint8)).tolist() == [0.0, 1.0]


def test_normalization_to_dict_round_trip():
    norm = fit_normalization(hand_like_features(), "group", GROUPS)
    again = Normalization.from_dict(norm.to_dict())
    assert again.mode == "group" and np.array_equal(again.p_min, norm.p_min)


def test_bad_bmp_names_the_file(tmp_path):
    path = tmp_path / "broken.bmp"
    write_bmp(path, np.zeros((3, 9, 27), dtype=np.uint8))
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(BadInput, match="broken.bmp.*truncated"):
        read_bmp(path)
    other = tmp_path / "notabmp.bmp"
    other.write_bytes(b"\x89PNG" + bytes(100))
    with pytest.raises(BadInput, match="notabmp.bmp.*not a BMP"):
        read_bmp(other)


def test_wrong_width_is_bad_input():
    norm = Normalization(np.zeros((3, 27)), np.ones((3, 27)))
    with pytest.raises(BadInput, match="54 columns"):
        image_to_features(np.zeros((3, 9, 54), dtype=np.float32), norm)


def test_zero_velocity_lands_exactly_on_a_grey_level():
    data = hand_like_features()
    norm = fit_normalization(data, "group", GROUPS)
    zeroed = zero_on_a_level(norm, np.arange(27, 54))
    assert np.all(zeroed.p_min[:, 27:] <= norm.p_min[:, 27:])
    assert np.all(zeroed.p_max[:, 27:] >= norm.p_max[:, 27:])
    assert np.array_equal(zeroed.p_min[:, :27], norm.p_min[:, :27])  # angle columns untouched
    still = np.zeros((9, 3, 54))
    u8 = quantize(features_to_image(still, zeroed))
    assert np.all(u8[:, :, 27:] == 128)
    assert np.abs(image_to_features(u8, zeroed)[:, :, 27:]).max() < 1e-12 * np.abs(zeroed.p_max).max()


def test_a_widened_range_keeps_values_beyond_the_fitted_extremes():
    """A gesture larger than every training gesture (another action, a wider wrist) survives encode and
    decode once the ranges have a margin; without it, it is clipped to the training extremes."""
    f = hand_like_features()
    norm = fit_normalization(f, "channel")
    beyond = f[:1].copy()
    beyond[..., 0, 3] = norm.p_min[0, 3] - 0.2 * (norm.p_max[0, 3] - norm.p_min[0, 3])
    clipped = image_to_features(features_to_image(beyond[0], norm), norm)
    assert clipped[:, 0, 3] == pytest.approx(norm.p_min[0, 3])
    wide = widen(norm, 0.25)
    np.testing.assert_allclose(wide.p_max - wide.p_min, 1.5 * (norm.p_max - norm.p_min))
    kept = image_to_features(features_to_image(beyond[0], wide), wide)
    np.testing.assert_allclose(kept, beyond[0], atol=1e-3)
    with pytest.raises(ValueError, match="fraction"):
        widen(norm, -0.1)
