"""Every synthetic frame is a hand a glove could report: inside the documented joint limits (all
actions x emotions x performers, gestures and sessions), DIP following PIP, glove-like noise and
quantisation, gestures starting and ending at rest, and sessions with rests a segmenter can find.
"""

import numpy as np
import pytest

from glove_io.labels import ACTIONS, EMOTIONS
from glove_io.skeleton import JOINT_INDEX, JOINT_LIMITS_DEG, within_limits
from glove_io.synth import REST_RANGE_S, generate_gesture, generate_session
from glove_io.synth.generate import rest_pose
from glove_io.synth.hand import QUANTUM_DEG, SENSOR_NOISE_DEG
from glove_io.synth.metrics import finger_curves, motion_energy

PERFORMERS = range(8)
FIXED = JOINT_LIMITS_DEG[..., 0] == JOINT_LIMITS_DEG[..., 1]  # tips, palm, hinge side axes

#: What "rest" means for the segmenter (realtime.segmenter measures the same RMS joint speed):
#: at least REST_QUIET_S of every rest stays under IDLE_DEG_S, and no gesture is that quiet inside.
IDLE_DEG_S = 1.5
REST_QUIET_S = 0.8


def _assert_inside(angles, what):
    inside = within_limits(angles, tolerance_deg=0.0)
    assert inside.all(), f"{what}: {np.count_nonzero(~inside)} values outside the joint limits"
    assert (angles[:, FIXED] == JOINT_LIMITS_DEG[..., 0][FIXED]).all(), f"{what}: a fixed joint moved"


@pytest.mark.parametrize("emotion", EMOTIONS)
def test_every_gesture_frame_is_inside_the_limits(emotion):
    for action in ACTIONS:
        for performer in PERFORMERS:
            for seed in (0, 1):
                m = generate_gesture(action, emotion, performer, seed)
                _assert_inside(m.angles, f"{action}/{emotion}/performer {performer}/seed {seed}")


@pytest.mark.parametrize("emotion", EMOTIONS)
def test_every_session_frame_is_inside_the_limits(emotion):
    for performer in (0, 5):
        m, _ = generate_session(ACTIONS, emotion, performer, seed=2)
        _assert_inside(m.angles, f"session {emotion}/performer {performer}")


def test_angles_are_quantised_like_the_binary_protocol():
    m = generate_gesture("pointing", "happy", 2, 4)
    steps = m.angles / QUANTUM_DEG
    assert np.abs(steps - np.round(steps)).max() < 1e-6


def test_dip_follows_pip_at_about_two_thirds():
    for performer in PERFORMERS:
        m = generate_gesture("gripping", "neutral", performer, 0)
        for finger in ("index", "middle", "ring", "little"):
            pip = m.angles[:, JOINT_INDEX[f"{finger}_intermediate"], 0]
            dip = m.angles[:, JOINT_INDEX[f"{finger}_distal"], 0]
            slope = np.polyfit(pip, dip, 1)[0]
            assert 0.55 < slope < 0.8, (performer, finger, slope)


def test_mcp_and_pip_move_together_in_a_grip():
    m = generate_gesture("gripping", "neutral", 1, 3)
    for finger in ("index", "middle", "ring", "little"):
        mcp = m.angles[:, JOINT_INDEX[f"{finger}_proximal"], 0]
        pip = m.angles[:, JOINT_INDEX[f"{finger}_intermediate"], 0]
        assert np.corrcoef(mcp, pip)[0, 1] > 0.9


@pytest.mark.parametrize("action", ACTIONS)
def test_gestures_start_and_end_at_rest_and_last_1_to_4_s_at_neutral(action):
    for performer in PERFORMERS:
        m = generate_gesture(action, "neutral", performer, 7)
        assert 1.0 <= m.duration <= 4.0
        for emotion in EMOTIONS:
            m = generate_gesture(action, emotion, performer, 7)
            rest = rest_pose(performer, 1, emotion)[0]  # the emotion's posture is held at rest too
            for frame in (m.angles[0], m.angles[-1]):
                assert np.abs(frame - rest).max() < 2.0  # glove noise and drift only


def test_the_seven_actions_are_distinct_patterns():
    """Nearest-template action recognition across performers: a template per action from
    performers 0-3, tested on performers 4-7 (time-normalised finger, thumb and wrist curves)."""

    def signature(m):
        u = np.linspace(0, 1, len(m))
        wrist = np.interp(np.linspace(0, 1, 200), u, m.angles[:, JOINT_INDEX["wrist"], 0])
        return np.concatenate([finger_curves(m).ravel(), wrist])

    templates = {a: np.mean([signature(generate_gesture(a, "neutral", p, s))
                             for p in range(4) for s in range(3)], axis=0) for a in ACTIONS}
    correct = total = 0
    for a in ACTIONS:
        for p in range(4, 8):
            sig = signature(generate_gesture(a, "neutral", p, 100 + p))
            guess = min(templates, key=lambda t: np.linalg.norm(templates[t] - sig))
            correct += guess == a
            total += 1
    assert correct / total >= 0.95


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


@pytest.mark.parametrize("emotion", EMOTIONS)
def test_sessions_have_rests_the_segmenter_can_find(emotion):
    for performer in (0, 3, 6):
        m, truths = generate_session(ACTIONS, emotion, performer, seed=performer + 1)
        assert [g.action for g in truths] == list(ACTIONS) and {g.emotion for g in truths} == {emotion}
        energy, t = motion_energy(m), m.times
        edges = [0.0, *[x for g in truths for x in (g.start_s, g.end_s)], t[-1]]
        for start, end in zip(edges[::2], edges[1::2], strict=True):
            assert REST_RANGE_S[0] - 0.02 <= end - start <= REST_RANGE_S[1] + 0.02
            quiet = _longest_run(energy[(t >= start) & (t <= end)] < IDLE_DEG_S) / m.rate
            assert quiet >= REST_QUIET_S, (performer, start, quiet)
        for g in truths:
            inside = energy[(t >= g.start_s) & (t <= g.end_s)]
            assert inside.max() > 4 * IDLE_DEG_S, g  # a gesture is clearly not idle
            middle = inside[int(0.2 * len(inside)):int(0.8 * len(inside))]
            assert _longest_run(middle < IDLE_DEG_S) / m.rate < REST_QUIET_S, g


def test_rests_carry_glove_noise_and_slight_drift():
    m, truths = generate_session(["gripping"], "neutral", 2, seed=5)
    rest = m.angles[m.times < truths[0].start_s - 0.05]
    j = JOINT_INDEX["index_proximal"]
    wiggle = np.diff(rest[:, j, 0])
    assert 0.5 * SENSOR_NOISE_DEG < np.std(wiggle) / np.sqrt(2) < 2 * SENSOR_NOISE_DEG
    assert np.abs(rest[:, j, 0] - rest_pose(2, 1)[0, j, 0]).max() < 1.5  # drift stays slight
