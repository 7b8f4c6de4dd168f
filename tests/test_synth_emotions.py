"""The synthetic corpus' emotions differ from neutral as the paper's Table 1 says, measured with
effect sizes over many ground-truth pairs (same action, performer and seed; only the emotion
changed), not single samples.

Effect size: Cohen's d_z of the paired log ratio (emotion / neutral), i.e. mean / std of the
per-pair differences; plus a margin that every single pair must clear.
"""

import numpy as np
import pytest
from scipy.signal import welch

from glove_io.labels import ACTIONS, EMOTIONS
from glove_io.skeleton import JOINT_INDEX
from glove_io.synth import generate_gesture, render_clean
from glove_io.synth.metrics import finger_asynchrony, finger_curves, range_of_motion

SEEDS = range(20)  # per action: 20 performances x 7 actions = 140 pairs per emotion
N_PERFORMERS = 8


def d_z(x: np.ndarray) -> float:
    return float(np.mean(x) / np.std(x, ddof=1))


def cohen_d(a: np.ndarray, b: np.ndarray) -> float:
    pooled = np.sqrt((np.var(a, ddof=1) + np.var(b, ddof=1)) / 2.0)
    return float((np.mean(a) - np.mean(b)) / pooled)


@pytest.fixture(scope="module")
def pairs():
    """(action, performer, seed) -> {emotion: HandMotion}."""
    return {(a, s % N_PERFORMERS, s): {e: generate_gesture(a, e, s % N_PERFORMERS, s) for e in EMOTIONS}
            for a in ACTIONS for s in SEEDS}


@pytest.fixture(scope="module")
def log_ratios(pairs):
    """emotion -> {"range": (pairs,), "duration": (pairs,)} log(emotion / neutral)."""
    out = {}
    for e in EMOTIONS:
        rom = [np.log(range_of_motion(p[e]) / range_of_motion(p["neutral"])) for p in pairs.values()]
        dur = [np.log(p[e].duration / p["neutral"].duration) for p in pairs.values()]
        out[e] = {"range": np.array(rom), "duration": np.array(dur)}
    return out


@pytest.mark.parametrize("emotion", ["angry", "happy"])
def test_angry_and_happy_have_a_larger_range_of_motion(log_ratios, emotion):
    r = log_ratios[emotion]["range"]
    assert np.exp(r.mean()) > 1.2  # geometric-mean ratio
    assert np.exp(r.min()) > 1.05  # every single pair
    assert d_z(r) > 2.0


@pytest.mark.parametrize("emotion", ["sad", "fearful"])
def test_sad_and_fearful_have_a_smaller_range_of_motion(log_ratios, emotion):
    r = log_ratios[emotion]["range"]
    assert np.exp(r.mean()) < 0.8
    assert np.exp(r.max()) < 0.97
    assert d_z(r) < -2.0


def test_angry_is_faster_and_sad_slower(log_ratios):
    angry, happy, sad = (log_ratios[e]["duration"] for e in ("angry", "happy", "sad"))
    assert np.exp(angry.max()) < 0.75  # every angry performance at most 3/4 of its neutral time
    assert np.exp(sad.min()) > 1.25
    assert np.exp(happy.max()) < 0.95  # happy: "a bit faster"
    assert (angry < happy).all()  # the paper's order: angry fastest, then happy (§4.2.1, §4.2.3)
    assert d_z(angry) < -3 and d_z(sad) > 3 and d_z(happy) < -3


def test_fearful_fingers_move_out_of_step(pairs):
    asynchrony = {e: np.array([finger_asynchrony(p["neutral"], p[e]) for p in pairs.values()])
                  for e in EMOTIONS if e != "neutral"}
    fearful = asynchrony.pop("fearful")
    for emotion, values in asynchrony.items():
        assert cohen_d(fearful, values) > 1.5, emotion
        assert np.median(fearful) > 4 * np.median(values) + 0.01, emotion
    assert np.percentile(fearful, 25) > 0.02  # fingers lag each other by 2 % of the gesture or more


def _band_power(motion, lo_hz, hi_hz, joints):
    x = motion.angles[:, joints, 0]
    f, p = welch(x - x.mean(axis=0), fs=motion.rate, nperseg=64, axis=0)
    return float(p[(f >= lo_hz) & (f <= hi_hz)].sum())


def test_fearful_hands_tremble_at_8_to_12_hz(pairs):
    fingers = [JOINT_INDEX[f"{f}_{p}"] for f in ("index", "middle", "ring", "little")
               for p in ("proximal", "intermediate")]
    ratio = np.array([np.log(_band_power(p["fearful"], 8, 12, fingers)
                             / _band_power(p["neutral"], 8, 12, fingers)) for p in pairs.values()])
    assert np.exp(np.median(ratio)) > 5.0
    assert d_z(ratio) > 1.5


def test_happy_bounces(pairs):
    wrist = [JOINT_INDEX["wrist"]]
    ratio = np.array([np.log(_band_power(p["happy"], 2.5, 4.0, wrist)
                             / _band_power(p["neutral"], 2.5, 4.0, wrist)) for p in pairs.values()])
    assert np.median(ratio) > 0 and d_z(ratio) > 0.5


def test_sad_droops_and_tires(pairs):
    wrist = JOINT_INDEX["wrist"]
    droop = np.array([p["sad"].angles[:, wrist, 0].mean() - p["neutral"].angles[:, wrist, 0].mean()
                      for p in pairs.values()])
    assert d_z(droop) > 1.5  # the wrist hangs (palmar flexion) more than in the same neutral performance

    def late_over_early(m):  # finger speed late in the gesture over early (same phases of the action)
        v = np.gradient(finger_curves(m)[1:], axis=1)
        n = v.shape[1]
        early, late = v[:, int(0.15 * n):int(0.4 * n)], v[:, int(0.6 * n):int(0.85 * n)]
        return np.sqrt((late ** 2).mean() / (early ** 2).mean())

    sag = np.array([np.log(late_over_early(p["sad"]) / late_over_early(p["neutral"]))
                    for (a, _, _), p in pairs.items() if a in ("crawling", "patting", "impatient")])
    assert d_z(sag) < -1.0  # the movement sags over the gesture


def test_pairs_are_the_same_performance(pairs):
    """An emotional version correlates with its own neutral performance more than with another
    performance of the same action by the same performer."""
    same, other = [], []
    for (action, performer, seed), p in pairs.items():
        if seed >= N_PERFORMERS:  # partner: the same action and performer, a different seed
            continue
        partner = pairs[(action, performer, seed + N_PERFORMERS)]["neutral"]
        ref = finger_curves(p["neutral"]).ravel()
        for e in ("angry", "happy", "sad"):
            cur = finger_curves(p[e]).ravel()
            same.append(np.corrcoef(ref, cur)[0, 1])
            other.append(np.corrcoef(finger_curves(partner).ravel(), cur)[0, 1])
    assert np.mean(same) > np.mean(other)
    assert np.mean(np.array(same) > np.array(other)) > 0.7


def test_generation_is_deterministic_and_seeds_differ():
    a = generate_gesture("patting", "fearful", 3, 11)
    b = generate_gesture("patting", "fearful", 3, 11)
    c = generate_gesture("patting", "fearful", 3, 12)
    assert np.array_equal(a.angles, b.angles)
    assert not np.array_equal(a.angles[: len(c)], c.angles[: len(a)])
    assert a.meta == {**a.meta, "action": "patting", "emotion": "fearful", "performer": 3, "seed": 11}


def test_performers_have_their_own_style():
    durations = np.array([generate_gesture("crawling", "neutral", p, 0).duration for p in range(8)])
    relaxed = np.stack([render_clean("gripping", "neutral", p, 0)[0] for p in range(8)])
    assert np.std(durations) / np.mean(durations) > 0.03  # own tempo
    gaps = [np.abs(relaxed[i] - relaxed[j]).max() for i in range(8) for j in range(i)]
    assert min(gaps) > 1.0  # every pair of performers holds the hand differently at rest
