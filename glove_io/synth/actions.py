"""The paper's seven hand actions as parametric joint trajectories (deltas from the relaxed pose).

Each action is a function of per-part normalised time: ``u[part]`` (N,) in [0, 1] for every part in
:data:`PARTS`. Neutral performances give every part the same ``u``; emotions (fearful) and
performers give parts their own lags, so the action code never sees the emotion. Every action's
deltas are zero at u = 0 and u = 1 (the gesture starts and ends at the relaxed pose).

Signs (see :mod:`glove_io.skeleton`): x > 0 flexes towards the palm, x < 0 extends; y > 0 splays
towards the thumb; wrist x > 0 is palmar flexion, x < 0 extension (dorsiflexion).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from glove_io.synth.hand import LONG_FINGERS, Deltas, X, Y, Z
from glove_io.synth.shapes import bump, cycles, envelope, hold, taps

PARTS: tuple[str, ...] = ("thumb", *LONG_FINGERS, "wrist", "elbow")
Phases = dict[str, np.ndarray]


def crawling(u: Phases) -> Deltas:
    """Fingers walk the hand forwards: three gait cycles, index/middle and ring/little alternating
    like legs, each finger reaching out (extending) then clawing back (PIP-led flexion)."""
    d = Deltas(len(u["wrist"]))
    for finger, phase in zip(LONG_FINGERS, (0.0, 0.5, 0.25, 0.75), strict=True):
        e, c = envelope(u[finger]), cycles(u[finger], 3, phase)
        d.finger(finger, mcp=e * (-8.0 + 30.0 * c), pip=e * (-12.0 + 55.0 * c), splay=e * 3.0 * (c - 0.5))
    e, c = envelope(u["thumb"]), cycles(u["thumb"], 3, 0.6)
    d.thumb(cmc_flex=e * 10.0 * c, cmc_abd=e * 4.0, mcp=e * 12.0 * c, ip=e * 10.0 * c)
    e = envelope(u["wrist"])
    d.add("wrist", X, e * 7.0 * (cycles(u["wrist"], 3, 0.1) - 0.3))
    d.add("wrist", Y, e * 4.0 * np.sin(2.0 * np.pi * 1.5 * u["wrist"]))
    d.add("elbow", X, -6.0 * hold(u["elbow"], (0.05, 0.9), (0.9, 1.0)))  # the forearm follows forwards
    return d


def gripping(u: Phases) -> Deltas:
    """Close into a power grip, squeeze, release: fingers together, the thumb wrapping last,
    the wrist extending slightly as in any strong grasp."""
    d = Deltas(len(u["wrist"]))
    for i, finger in enumerate(LONG_FINGERS):
        g = hold(u[finger], (0.1, 0.45), (0.7, 0.95)) + 0.12 * bump(u[finger], 0.58, 0.2)
        d.finger(finger, mcp=46.0 * g, pip=58.0 * g, splay=(-3.0 + 2.5 * i) * g)
    g = hold(u["thumb"], (0.2, 0.5), (0.68, 0.92)) + 0.1 * bump(u["thumb"], 0.58, 0.2)
    d.thumb(cmc_flex=18.0 * g, cmc_abd=-6.0 * g, mcp=26.0 * g, ip=30.0 * g, opposition=15.0 * g)
    d.add("wrist", X, -10.0 * hold(u["wrist"], (0.1, 0.45), (0.7, 0.95)))
    d.add("elbow", X, 3.0 * bump(u["elbow"], 0.58, 0.4))
    return d


def patting(u: Phases) -> Deltas:
    """Pat something three times: the wrist lifts and flexes down, fingers nearly straight and
    flicking a little behind the wrist, the forearm helping."""
    d = Deltas(len(u["wrist"]))
    e = envelope(u["wrist"], 0.15)
    d.add("wrist", X, e * (-22.0 + 40.0 * cycles(u["wrist"], 3, 0.0)))
    for finger in LONG_FINGERS:
        e, c = envelope(u[finger], 0.15), cycles(u[finger], 3, 0.08)
        d.finger(finger, mcp=e * (-12.0 + 18.0 * c), pip=e * (-14.0 + 12.0 * c), splay=e * 2.0)
    e = envelope(u["thumb"], 0.15)
    d.thumb(cmc_abd=e * 6.0, mcp=-5.0 * e, ip=-6.0 * e)
    e = envelope(u["elbow"], 0.15)
    d.add("elbow", X, e * (-6.0 + 12.0 * cycles(u["elbow"], 3, -0.05)))
    return d


def impatient(u: Phases) -> Deltas:
    """Drum the fingers: wrist up, fingers lifted, three rounds of taps little -> ring -> middle -> index."""
    d = Deltas(len(u["wrist"]))
    rounds = 0.15 + np.arange(3) * 0.235
    for k, finger in enumerate(reversed(LONG_FINGERS)):  # little first
        e = envelope(u[finger], 0.15)
        tap = taps(u[finger], rounds + 0.05 * k, 0.075)
        d.finger(LONG_FINGERS[3 - k], mcp=-10.0 * e + 32.0 * tap, pip=-4.0 * e + 14.0 * tap)
    e = envelope(u["thumb"], 0.15)
    d.thumb(cmc_abd=-3.0 * e, mcp=5.0 * e, ip=6.0 * e)
    e = envelope(u["wrist"], 0.15)
    d.add("wrist", X, -12.0 * e + 2.5 * taps(u["wrist"], rounds + 0.07, 0.2))
    d.add("wrist", Y, -4.0 * e)
    return d


def hand_on_mouse(u: Phases) -> Deltas:
    """Cover a computer mouse, move it from side to side with the wrist and forearm, click twice
    with the index finger."""
    d = Deltas(len(u["wrist"]))
    for finger in LONG_FINGERS:
        g = hold(u[finger], (0.03, 0.28), (0.78, 0.97))
        click = taps(u[finger], [0.45, 0.6], 0.08) if finger == "index" else 0.0
        d.finger(finger, mcp=20.0 * g + 12.0 * click, pip=20.0 * g + 6.0 * click, splay=-1.5 * g)
    g = hold(u["thumb"], (0.03, 0.28), (0.78, 0.97))
    d.thumb(cmc_flex=8.0 * g, cmc_abd=12.0 * g, mcp=8.0 * g)
    g = hold(u["wrist"], (0.03, 0.28), (0.78, 0.97))
    d.add("wrist", X, -6.0 * g)
    d.add("wrist", Y, g * 12.0 * np.sin(2.0 * np.pi * 2.0 * u["wrist"]))
    d.add("wrist", X, g * 4.0 * np.sin(2.0 * np.pi * 1.5 * u["wrist"] + 1.0))
    g = hold(u["elbow"], (0.03, 0.28), (0.78, 0.97))
    d.add("elbow", Y, g * 9.0 * np.sin(2.0 * np.pi * 1.5 * u["elbow"] + 0.4))
    d.add("elbow", X, g * 5.0 * np.sin(2.0 * np.pi * 1.0 * u["elbow"] + 2.0))
    return d


def pointing(u: Phases) -> Deltas:
    """Point with the index finger: index straightens, the other fingers curl in with the thumb over
    them, a jab of the wrist at the target, then back."""
    d = Deltas(len(u["wrist"]))
    for finger in LONG_FINGERS:
        g = hold(u[finger], (0.08, 0.35), (0.72, 0.95))
        if finger == "index":
            d.finger(finger, mcp=-12.0 * g + 6.0 * taps(u[finger], [0.46, 0.63], 0.17),
                     pip=-18.0 * g, splay=-2.0 * g)
        else:
            d.finger(finger, mcp=52.0 * g, pip=62.0 * g)
    g = hold(u["thumb"], (0.12, 0.38), (0.7, 0.93))
    d.thumb(cmc_flex=18.0 * g, cmc_abd=-8.0 * g, mcp=22.0 * g, ip=20.0 * g, opposition=10.0 * g)
    g = hold(u["wrist"], (0.08, 0.35), (0.72, 0.95))
    jabs = taps(u["wrist"], [0.45, 0.62], 0.17)  # two emphatic jabs at the target
    d.add("wrist", X, -8.0 * g + 12.0 * jabs)
    arm = hold(u["elbow"], (0.05, 0.35), (0.72, 0.97))
    d.add("elbow", X, -6.0 * arm - 5.0 * taps(u["elbow"], [0.44, 0.61], 0.17))
    return d


def pushing(u: Phases) -> Deltas:
    """Push something away with the palm: wrist extends hard, fingers straighten and fan out, the
    forearm moves forwards and pronates, a press, then back."""
    d = Deltas(len(u["wrist"]))
    rise, fall = (0.08, 0.42), (0.6, 0.93)
    for finger, splay in zip(LONG_FINGERS, (8.0, 2.0, -5.0, -10.0), strict=True):
        g = hold(u[finger], rise, fall)
        press = bump(u[finger], 0.51, 0.2)
        d.finger(finger, mcp=-24.0 * g - 8.0 * press, pip=-20.0 * g + 6.0 * press, splay=splay * g)
    g = hold(u["thumb"], rise, fall)
    d.thumb(cmc_flex=-10.0 * g, cmc_abd=15.0 * g, mcp=-5.0 * g, ip=-8.0 * g)
    g = hold(u["wrist"], rise, fall)
    d.add("wrist", X, -40.0 * g - 7.0 * bump(u["wrist"], 0.51, 0.2))
    g = hold(u["elbow"], (0.08, 0.45), fall)
    d.add("elbow", X, -18.0 * g - 5.0 * bump(u["elbow"], 0.52, 0.2))
    d.add("elbow", Z, 12.0 * g)
    return d


@dataclass(frozen=True)
class ActionSpec:
    name: str
    trajectory: Callable[[Phases], Deltas]
    neutral_duration_s: float  # a typical neutral performance, before performer tempo


ACTION_SPECS: dict[str, ActionSpec] = {
    spec.name: spec
    for spec in (
        ActionSpec("crawling", crawling, 3.0),
        ActionSpec("gripping", gripping, 1.8),
        ActionSpec("patting", patting, 2.4),
        ActionSpec("impatient", impatient, 2.8),
        ActionSpec("hand_on_mouse", hand_on_mouse, 2.2),
        ActionSpec("pointing", pointing, 2.0),
        ActionSpec("pushing", pushing, 2.2),
    )
}
