"""Reconstruction: the spline passes through every keyframe; a motion inside the joint limits stays inside."""

import numpy as np
import pytest

from glove_io.skeleton import JOINT_LIMITS_DEG, within_limits
from realtime.reconstruct import output_times, reconstruct, spline_through


@pytest.mark.parametrize("kind", ["pchip", "akima", "makima", "cubic", "linear"])
def test_spline_passes_through_every_keyframe(kind):
    rng = np.random.default_rng(0)
    key_times = np.cumsum(rng.uniform(0.05, 0.4, size=9))
    keys = rng.uniform(-60, 90, size=(9, 27, 3))
    f = spline_through(key_times, keys, kind)
    assert np.allclose(f(key_times), keys, atol=1e-9)


def test_sampled_output_hits_keys_on_the_output_grid():
    """Keys taken from a 120 Hz motion and rebuilt at 120 Hz: those output frames are the keys."""
    rng = np.random.default_rng(1)
    key_frames = np.array([0, 17, 40, 41, 90, 133, 200, 260, 300])
    keys = rng.uniform(-30, 80, size=(9, 81))
    times, out = reconstruct(key_frames / 120.0, keys, rate=120.0)
    assert len(times) == 301 and times[-1] == pytest.approx(2.5, abs=1e-12)
    assert np.allclose(out[key_frames], keys, atol=1e-9)


def keys_at_the_limits(seed=2):
    """9 keyframes inside the hand's joint limits, alternating between the two bounds (the hard case)."""
    rng = np.random.default_rng(seed)
    lo, hi = JOINT_LIMITS_DEG[..., 0], JOINT_LIMITS_DEG[..., 1]
    u = np.where(np.arange(9)[:, None, None] % 2 == 0, rng.uniform(0.9, 1.0, (9, 27, 3)),
                 rng.uniform(0.0, 0.1, (9, 27, 3)))
    u[3] = rng.uniform(0.4, 0.6, (27, 3))  # a key in the middle, so slopes do not vanish everywhere
    return np.cumsum(rng.uniform(0.05, 0.5, size=9)), lo + u * (hi - lo)


def test_pchip_stays_inside_the_joint_limits():
    key_times, keys = keys_at_the_limits()
    assert within_limits(keys).all()
    _, out = reconstruct(key_times, keys.reshape(9, 81), rate=500.0)
    assert within_limits(out.reshape(-1, 27, 3)).all()


def test_a_natural_cubic_would_overshoot_the_limits():
    """The check above can fail: the same keys through a natural cubic leave the joint range."""
    key_times, keys = keys_at_the_limits()
    _, out = reconstruct(key_times, keys.reshape(9, 81), rate=500.0, kind="cubic")
    assert not within_limits(out.reshape(-1, 27, 3), tolerance_deg=0.5).all()


def test_angles_are_unwrapped_before_interpolation():
    """From 170 to -170 degrees is 20 degrees through 180, not 340 through 0."""
    _, out = reconstruct(np.array([0.0, 1.0]), np.array([[170.0], [-170.0]]), rate=10.0, kind="linear")
    assert np.allclose(out[:, 0], np.linspace(170.0, 190.0, 11))
    _, raw = reconstruct(np.array([0.0, 1.0]), np.array([[170.0], [-170.0]]), rate=10.0, kind="linear",
                         angular=False)
    assert raw[5, 0] == pytest.approx(0.0)


def test_output_times_end_exactly_at_the_last_key():
    t = output_times(0.0, 1.0, 30.0)
    assert len(t) == 31 and t[-1] == 1.0 and np.allclose(np.diff(t), 1 / 30)
    t = output_times(2.0, 2.105, 100.0)  # not a whole number of frames: a short last step
    assert t[-1] == 2.105 and t[-2] == pytest.approx(2.1)
    with pytest.raises(ValueError):
        output_times(0.0, 1.0, 0.0)
