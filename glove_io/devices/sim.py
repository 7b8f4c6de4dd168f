"""``sim://``: the built-in simulated glove, performing the synthetic corpus live.

Options (all optional)::

    sim://?action=crawling&emotion=neutral&rate=120&seed=0&performer=0&hand=right&realtime=1

- ``action``: one of the seven actions, or ``all`` (the default) to cycle through them;
- ``emotion``: how the performer moves (changeable while running with :meth:`SimDevice.set_emotion`);
- ``rate``: frames per second (1-2000); ``seed``, ``performer``: which performances;
- ``hand``: ``right`` or ``left``;
- ``realtime``: 1 (default) paces frames on the wall clock like a real glove; 0 returns the next
  ``batch`` frames (default: ``rate x timeout``, at least 1) on every :meth:`~SimDevice.read`
  without waiting, for tests and benchmarks.

Frames carry ``seq`` (0, 1, 2, ... unbounded; the binary encoder wraps it at 16 bits) and
``device_time_us = seq * 1e6 / rate`` (the simulated glove's own clock), and ``extras["sim"]``
with the truth of the segment the frame belongs to (rest or gesture, action, emotion).
"""

from __future__ import annotations

import math
import time

from glove_io.device import Device, DeviceStats, DeviceURL, RateMeter, parse_hand
from glove_io.errors import BadInput, BadURL
from glove_io.frame import Frame
from glove_io.synth.stream import SimulatedPerformer

OPTIONS = ("action", "emotion", "rate", "seed", "performer", "hand", "realtime", "batch")


class SimDevice(Device):
    """A simulated glove: a :class:`SimulatedPerformer` delivered as frames at ``rate``."""

    def __init__(self, action: str | None = None, emotion: str = "neutral", rate: float = 120.0,
                 seed: int = 0, performer: int = 0, left_hand: bool = False, realtime: bool = True,
                 batch: int | None = None) -> None:
        if not 1.0 <= rate <= 2000.0:
            raise BadInput(f"sim: rate must be between 1 and 2000 Hz, got {rate:g}")
        self.rate = float(rate)
        self.left_hand = left_hand
        self.realtime = realtime
        self.batch = batch
        self.performer = SimulatedPerformer(action, emotion, performer, seed, rate)
        self._open = False
        self._t0 = 0.0
        self._sent = 0
        self._meter = RateMeter()

    # emotion and action while running (any thread); they apply from the next gesture
    def set_emotion(self, name: str) -> None:
        self.performer.set_emotion(name)

    def set_action(self, name: str | None) -> None:
        self.performer.set_action(name)

    def open(self) -> None:
        if not self._open:
            self._open = True
            self._t0 = time.monotonic() - self._sent / self.rate  # resume where we left off

    def close(self) -> None:
        self._open = False

    def read(self, timeout: float = 0.1) -> list[Frame]:
        if not self._open:
            return []
        if self.realtime:
            now = time.monotonic()
            due = int(math.floor((now - self._t0) * self.rate)) + 1 - self._sent
            if due <= 0:
                wait = (self._sent / self.rate) - (now - self._t0)
                if wait > timeout:
                    time.sleep(max(timeout, 0.0))
                    return []
                time.sleep(max(wait, 0.0))
                due = 1
        else:
            due = self.batch or max(1, int(round(self.rate * timeout)))
        angles, labels = self.performer.read(due)
        first = self._sent
        self._sent += due
        host = time.monotonic()
        frames = []
        for k in range(due):
            i = first + k
            frames.append(Frame(
                angles=angles[k], seq=i, device_time_us=int(round(i * 1e6 / self.rate)),
                host_time_s=self._t0 + i / self.rate if self.realtime else host,
                left_hand=self.left_hand, extras={"sim": labels[k]},
            ))
        self._meter.add(due)
        return frames

    @property
    def hand(self) -> str:
        return "left" if self.left_hand else "right"

    @property
    def frames_sent(self) -> int:
        return self._sent

    def stats(self) -> DeviceStats:
        p = self.performer
        return DeviceStats(
            frames=self._sent, frames_per_s=self._meter.rate if self.realtime else 0.0,
            connected=self._open,
            detail={"action": p.action or "all", "emotion": p.emotion, "performer": p.performer,
                    "seed": p.seed, "rate": self.rate, "gestures": p.gestures_started,
                    "realtime": self.realtime},
        )


def _flag(url: DeviceURL, key: str, default: bool) -> bool:
    value = url.get(key)
    if value is None:
        return default
    if value.lower() in ("1", "true", "yes", "on"):
        return True
    if value.lower() in ("0", "false", "no", "off"):
        return False
    raise BadURL(f"{url.text}: option {key}={value!r} is not a boolean (1/0)")


def open_sim_device(url: DeviceURL) -> SimDevice:
    """The factory behind ``sim://`` (registered in :data:`glove_io.device.DEVICE_SCHEMES`)."""
    unknown = sorted(set(url.params) - set(OPTIONS))
    if unknown:
        raise BadURL(f"{url.text}: unknown option {unknown[0]!r}; expected: {', '.join(OPTIONS)}")
    hand = parse_hand(url) or "right"
    batch = url.get_int("batch", 0)
    try:
        return SimDevice(
            action=url.get("action"), emotion=url.get("emotion") or "neutral",
            rate=url.get_float("rate", 120.0), seed=url.get_int("seed", 0),
            performer=url.get_int("performer", 0), left_hand=hand == "left",
            realtime=_flag(url, "realtime", True), batch=batch if batch > 0 else None,
        )
    except BadURL:
        raise
    except BadInput as exc:
        raise BadURL(f"{url.text}: {exc}") from None

