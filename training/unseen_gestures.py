"""Neutral hand gestures of kinds the synthetic corpus does not have, for the unseen-gesture benchmark.

Written apart from ``glove_io.synth`` (no shared code, shapes or performers), so a model trained on the
corpus meets content it has never seen, the way a user's own gestures reach it. Neutral only, and with no
emotional versions: a user never has them, so the benchmark judges each transfer against its input.

Kinds (:data:`KINDS`):

- ``finger_flutter``: the four fingers flexing and extending together, fast (4-5 Hz, 10-12 cycles);
- ``wrist_circle``: the wrist alone (flexion and deviation in quadrature), fingers still;
- ``open_close``: the whole hand opening wide and closing to a fist, twice, slowly;
- ``finger_cascade``: the fingers flexing one after another, index to little, and back;
- ``fidget``: small, irregular finger and thumb movements (a few degrees);
- ``slow_reach``: the forearm and wrist reach slowly while the fingers open, then close on an object;
- ``thumb_circle``: the thumb circling, the other fingers still;
- ``pinch_repeat``: thumb and index pinching three times;
- ``scratch``: fast, small flexion of the four fingers (5-6 Hz, 10-12 cycles) with a still wrist.

Each kind is performed by :data:`PERFORMERS` (their own relaxed posture, amplitude and tempo) at 120 Hz
with 0.05 deg of sensor noise on every moving channel; still channels are exactly still.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from glove_io.motion import HandMotion
from glove_io.skeleton import JOINT_INDEX, JOINT_LIMITS_DEG, N_JOINTS

RATE_HZ = 120.0
LONG = ("index", "middle", "ring", "little")
X, Y, Z = 0, 1, 2
#: (amplitude scale, tempo scale, relaxed finger flexion deg, wrist posture deg) of each performer.
PERFORMERS: tuple[tuple[float, float, float, float], ...] = (
    (1.00, 1.00, 12.0, 0.0),
    (0.80, 1.15, 20.0, -6.0),
    (1.20, 0.90, 6.0, 5.0),
)


def _finger(motion: np.ndarray, finger: str, flex: np.ndarray, spread: float = 0.0) -> None:
    """Flex one long finger: proximal ``flex``, intermediate 1.1x, distal 0.7x (coupled)."""
    motion[:, JOINT_INDEX[f"{finger}_proximal"], X] += flex
    motion[:, JOINT_INDEX[f"{finger}_intermediate"], X] += 1.1 * flex
    motion[:, JOINT_INDEX[f"{finger}_distal"], X] += 0.7 * flex
    if spread:
        motion[:, JOINT_INDEX[f"{finger}_proximal"], Y] += spread


def _thumb(motion: np.ndarray, flex: np.ndarray, abduction: np.ndarray | float = 0.0) -> None:
    motion[:, JOINT_INDEX["thumb_metacarpal"], X] += 0.5 * flex
    motion[:, JOINT_INDEX["thumb_proximal"], X] += flex
    motion[:, JOINT_INDEX["thumb_distal"], X] += 0.8 * flex
    motion[:, JOINT_INDEX["thumb_metacarpal"], Y] += abduction


def _bump(u: np.ndarray, centre: float, width: float) -> np.ndarray:
    """A smooth 0..1..0 raised-cosine bump on normalised time ``u``."""
    x = np.clip((u - centre) / width, -1.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * x))


def _ease(u: np.ndarray) -> np.ndarray:
    """0 -> 1 smoothly (and back to 0 at the ends: 0 at u=0 and u=1, 1 in the middle)."""
    return np.sin(np.pi * np.clip(u, 0.0, 1.0)) ** 2


def _flutter(t, u, amp, rng, m):
    hz = rng.uniform(4.0, 5.0)
    wave = 0.5 * (1 - np.cos(2 * np.pi * hz * t)) * _ease(u) ** 0.3
    for f in LONG:
        _finger(m, f, 35.0 * amp * wave)


def _wrist_circle(t, u, amp, rng, m):
    hz = rng.uniform(0.8, 1.1)
    env = _ease(u) ** 0.5
    m[:, JOINT_INDEX["wrist"], X] += 30.0 * amp * np.sin(2 * np.pi * hz * t) * env
    m[:, JOINT_INDEX["wrist"], Y] += 12.0 * amp * np.cos(2 * np.pi * hz * t) * env


def _open_close(t, u, amp, rng, m):
    wave = np.sin(2 * np.pi * 2.0 * u)  # open (negative) then close (positive), twice
    for f in LONG:
        _finger(m, f, amp * np.where(wave > 0, 45.0, 15.0) * wave, spread=0.0)
    _thumb(m, 25.0 * amp * wave)


def _cascade(t, u, amp, rng, m):
    for i, f in enumerate(LONG):
        down = _bump(u, 0.25 + 0.07 * i, 0.22)
        up = _bump(u, 0.75 - 0.07 * i, 0.22)
        _finger(m, f, 50.0 * amp * (down + 0.6 * up))


def _fidget(t, u, amp, rng, m):
    # a sum of a few slow random sinusoids per finger, a few degrees
    for f in (*LONG, "thumb"):
        sig = np.zeros_like(t)
        for _ in range(3):
            sig += rng.uniform(1.0, 2.5) * np.sin(2 * np.pi * rng.uniform(0.5, 2.0) * t + rng.uniform(0, 6.3))
        sig *= amp * _ease(u) ** 0.5
        if f == "thumb":
            _thumb(m, sig)
        else:
            _finger(m, f, sig)


def _slow_reach(t, u, amp, rng, m):
    reach = 0.5 * (1 - np.cos(np.pi * np.clip(u / 0.6, 0, 1)))  # 0 -> 1 over the first 60 %
    grasp = np.clip((u - 0.6) / 0.35, 0, 1) ** 2
    m[:, JOINT_INDEX["elbow"], X] += 20.0 * amp * reach
    m[:, JOINT_INDEX["wrist"], X] += -15.0 * amp * reach
    for f in LONG:
        _finger(m, f, amp * (-10.0 * reach + 45.0 * grasp))
    _thumb(m, amp * (-8.0 * reach + 30.0 * grasp), abduction=10.0 * amp * reach)


def _thumb_circle(t, u, amp, rng, m):
    hz = rng.uniform(1.2, 1.6)
    env = _ease(u) ** 0.5
    _thumb(m, 20.0 * amp * (1 + np.sin(2 * np.pi * hz * t)) * env,
           abduction=18.0 * amp * np.cos(2 * np.pi * hz * t) * env)


def _pinch(t, u, amp, rng, m):
    wave = np.sin(np.pi * 3.0 * u) ** 2  # three pinches
    _finger(m, "index", 40.0 * amp * wave)
    _thumb(m, 30.0 * amp * wave, abduction=-10.0 * amp * wave)


def _scratch(t, u, amp, rng, m):
    hz = rng.uniform(5.0, 6.0)
    wave = 0.5 * (1 - np.cos(2 * np.pi * hz * t)) * _ease(u) ** 0.3
    for f in LONG:
        _finger(m, f, 18.0 * amp * wave)


#: kind -> (duration at tempo 1 in seconds, shape function)
KINDS: dict[str, tuple[float, Callable]] = {
    "finger_flutter": (2.5, _flutter),
    "wrist_circle": (2.2, _wrist_circle),
    "open_close": (3.0, _open_close),
    "finger_cascade": (2.4, _cascade),
    "fidget": (2.5, _fidget),
    "slow_reach": (3.5, _slow_reach),
    "thumb_circle": (2.0, _thumb_circle),
    "pinch_repeat": (2.4, _pinch),
    "scratch": (2.0, _scratch),
}


def unseen_gesture(kind: str, performer: int = 0, seed: int = 0, rate: float = RATE_HZ,
                   noise_deg: float = 0.05) -> HandMotion:
    """One neutral gesture of ``kind`` by ``performer`` (index into :data:`PERFORMERS`)."""
    if kind not in KINDS:
        raise ValueError(f"unknown unseen gesture kind {kind!r}; expected one of {', '.join(KINDS)}")
    amp, tempo, relaxed, wrist = PERFORMERS[performer % len(PERFORMERS)]
    rng = np.random.default_rng([performer, seed, list(KINDS).index(kind)])
    base, shape = KINDS[kind]
    duration = base / tempo
    t = np.arange(int(round(duration * rate)) + 1) / rate
    u = t / t[-1]
    rest = np.zeros((N_JOINTS, 3))
    for f in LONG:
        rest[JOINT_INDEX[f"{f}_proximal"], X] = relaxed
        rest[JOINT_INDEX[f"{f}_intermediate"], X] = 1.2 * relaxed
        rest[JOINT_INDEX[f"{f}_distal"], X] = 0.6 * relaxed
    rest[JOINT_INDEX["wrist"], X] = wrist
    rest[JOINT_INDEX["thumb_proximal"], X] = 0.5 * relaxed
    m = np.zeros((len(t), N_JOINTS, 3))
    shape(t * tempo, u, amp, rng, m)
    moving = np.ptp(m, axis=0) > 0
    m += rest
    m += np.where(moving, rng.normal(0.0, noise_deg, m.shape), 0.0)
    limits = np.asarray(JOINT_LIMITS_DEG)
    m = np.clip(m, limits[..., 0], limits[..., 1])
    return HandMotion(t, m, meta={"kind": kind, "performer": performer, "seed": seed, "emotion": "neutral"})


def unseen_benchmark(performers: int = 3, seeds: int = 1) -> list[HandMotion]:
    """Every kind x performer x seed, neutral."""
    return [unseen_gesture(k, p, s) for k in KINDS for p in range(performers) for s in range(seeds)]
