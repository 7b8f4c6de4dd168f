"""Cut a stream of hand frames into gestures, emitting each one as soon as it ends.

Motion energy
-------------
The energy of a frame is the hand's *joint angular speed*: the root mean square, over the 81 angle
channels, of each channel's speed in degrees per second. Speeds come from angles low-passed with a
one-pole filter (``smoothing_s``) and the energy is low-passed again (``energy_smoothing_s``), so a
glove's white sensor noise (up to 0.1 degree per sample at 120 Hz) stays under the start threshold and a
single glitched sample cannot start a gesture (and if it did, the minimum length would drop it).

Thresholds (hysteresis, all in deg/s of that RMS speed)
------------------------------------------------------
- ``idle_threshold_deg_s`` (default 1.0 deg/s): the documented idle threshold. Below it the hand is
  at rest. A resting hand with the simulated glove's noise (0.05 degrees white, slow drift) measures
  0.5-0.8 deg/s here, white noise of 0.1 degrees about 2; the slowest gestures of the synthetic corpus
  (sad) peak at 6-10 deg/s and a neutral one at 20-100.
- a gesture *starts* when the energy rises over ``start_threshold_deg_s`` (default 3.0) and *ends* once
  it has stayed under ``stop_threshold_deg_s`` (default 1.5) for ``hold_s`` (default 0.8 s), so that
  the still holds inside a gesture (pointing, a sad push) do not split it. Rests between gestures must
  be longer than ``hold_s``.

Boundaries (pre-roll and post-roll)
-----------------------------------
Detection is causal and therefore late. When a gesture closes, its frames, ``pre_roll_s`` before the
trigger and the ``hold_s`` after it, are looked at again with zero-phase smoothing
(``boundary_smoothing_s``) and the glove's noise floor (measured in that window, subtracted in
quadrature): from the first and last frames that clearly move (over the idle threshold) the boundaries
are moved out to where the motion fades under ``boundary_threshold_deg_s`` (0.4), plus
``boundary_pad_s``. On the synthetic sessions this puts boundaries within 100 ms (and a frame) of where
the motion really starts and stops; the generator's clips can begin with up to 0.2 s of no motion at
all, which no motion-based cut can see. Gestures shorter than ``min_length_s`` are dropped (counted in
``rejected``); one longer than ``max_length_s`` is cut there and the rest continues as a new gesture
(reason ``"max_length"``). A hole in the frame times longer than ``gap_s`` (a glove that stopped
sending) closes the open gesture at the last frame before the hole (reason ``"gap"``);
:meth:`GestureSegmenter.flush` closes it when no frame will come at all.

Memory and rate
---------------
The segmenter keeps the frames it may still cut a gesture from: the open gesture (at most
``max_length_s``) with its pre-roll, or the last ``pre_roll_s`` at rest. Its buffer starts at
``capacity`` frames and grows to whatever that span needs at the measured rate (6 s at 2 kHz is
about 15,000 frames, 10 MB), so any rate and any length of stream work; batches of any size are taken
``BLOCK`` frames at a time. Besides ``max_length_s``, a gesture is cut at ``MAX_GESTURE_FRAMES``
frames (65,536 by default: 6 s at 10 kHz), which bounds the buffer even for timestamps that barely
advance; that cut is logged. :meth:`GestureSegmenter.settled_before` tells a streaming consumer which
frames no gesture still to come can include.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import fftconvolve, lfilter

from glove_io.frame import Frame
from glove_io.motion import HandMotion
from glove_io.skeleton import N_CHANNELS
from realtime.ring_buffer import FrameRing

log = logging.getLogger(__name__)

#: frames taken at a time from a batch (the buffer holds the open gesture plus one block)
BLOCK = 1024
#: a gesture is also cut at this many frames (6 s at 10 kHz), which bounds the buffer
MAX_GESTURE_FRAMES = 1 << 16


@dataclass(frozen=True)
class SegmenterConfig:
    """Every knob of the segmenter (seconds and deg/s; see the module docstring)."""

    idle_threshold_deg_s: float = 1.0
    start_threshold_deg_s: float = 3.0
    stop_threshold_deg_s: float = 1.5
    smoothing_s: float = 0.04
    energy_smoothing_s: float = 0.03
    hold_s: float = 0.8
    min_length_s: float = 0.3
    max_length_s: float = 6.0
    pre_roll_s: float = 0.6
    boundary_smoothing_s: float = 0.025
    boundary_threshold_deg_s: float = 0.4
    boundary_pad_s: float = 0.0
    gap_s: float = 0.25
    capacity: int = 8192  # initial frames held for cutting gestures out; grows with the measured rate

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class Segment:
    """One ended gesture: global frame indices ``start_frame .. end_frame`` (inclusive) and its frames."""

    index: int
    start_s: float
    end_s: float
    start_frame: int
    end_frame: int
    close_frame: int  # the frame whose arrival ended the gesture (detection time)
    reason: str  # "rest", "max_length", "gap" or "flush"
    peak_energy: float
    motion: HandMotion = field(repr=False)

    @property
    def duration(self) -> float:
        return self.end_s - self.start_s

    def as_dict(self) -> dict:
        return {"index": self.index, "start_s": self.start_s, "end_s": self.end_s,
                "start_frame": int(self.start_frame), "end_frame": int(self.end_frame), "reason": self.reason,
                "peak_energy": float(self.peak_energy)}


class GestureSegmenter:
    """Streaming gesture segmentation; :meth:`push` returns the gestures that ended in the new frames."""

    def __init__(self, config: SegmenterConfig | None = None, **overrides: float) -> None:
        base = config or SegmenterConfig()
        self.config = SegmenterConfig(**{**base.as_dict(), **overrides})
        self._ring = FrameRing(self.config.capacity)
        self._angle_state: np.ndarray | None = None  # one-pole filter state per channel
        self._energy_state: np.ndarray | None = None
        self._last_smooth: np.ndarray | None = None
        self._last_time: float | None = None
        self._last_seen_t: float | None = None  # the newest frame's time (kept across gaps)
        self._active = False
        self._start = 0  # global index of the open gesture's provisional start
        self._start_t = 0.0
        self._trigger = 0
        self._last_active = 0
        self._last_active_t = 0.0
        self._split_start = False  # the open gesture began at a max-length cut (no pre-roll refinement)
        self._prev_end = -1
        self._dt_nominal = 1.0 / 120.0
        self.energy = 0.0  # the latest frame's causal energy, deg/s
        self.segments_emitted = 0
        self.rejected = 0  # gestures shorter than min_length_s

    @property
    def in_gesture(self) -> bool:
        return self._active

    @property
    def frames_seen(self) -> int:
        return self._ring.written

    def push_frames(self, frames: list[Frame]) -> list[Segment]:
        """Convenience for device frames (times from the device clock)."""
        if not frames:
            return []
        times = np.array([f.device_time_us * 1e-6 for f in frames])
        return self.push(times, np.stack([f.angles for f in frames]))

    def push(self, times: np.ndarray, angles: np.ndarray) -> list[Segment]:
        """Feed frames (times (n,) seconds, angles (n,27,3) or (n,81) degrees); returns ended gestures."""
        times = np.asarray(times, dtype=np.float64)
        n = len(times)
        if n == 0:
            return []
        flat = np.asarray(angles, dtype=np.float64).reshape(n, N_CHANNELS)
        ended: list[Segment] = []
        # A hole in time splits the batch: the filters restart after it.
        prev = self._last_time if self._last_time is not None else times[0]
        dts = np.diff(np.concatenate([[prev], times]))
        cuts = [0, *np.flatnonzero(dts > self.config.gap_s).tolist(), n]
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            if a == b:
                continue
            if a > 0 or (self._last_time is not None and dts[0] > self.config.gap_s):
                ended += self._close(self._ring.written - 1, "gap")
                self._reset_filters()
            for c in range(a, b, BLOCK):
                ended += self._push_run(times[c:min(c + BLOCK, b)], flat[c:min(c + BLOCK, b)])
        return ended

    def settled_before(self) -> int:
        """Global index of the oldest frame a gesture still to come may include: every frame before it
        is final (at rest, or in a gesture already returned)."""
        cfg = self.config
        if self._active and self._split_start:
            first = self._start
        elif self._active:  # the open gesture's pre-roll reaches pre_roll_s before its trigger
            first = self._ring.first_at_or_after(self._start_t - cfg.pre_roll_s)
        elif self._last_seen_t is not None:  # a trigger still to come comes after the newest frame
            first = self._ring.first_at_or_after(self._last_seen_t - cfg.pre_roll_s)
        else:
            first = self._ring.written
        return max(first, self._prev_end + 1)

    def flush(self) -> list[Segment]:
        """Close the open gesture now (the stream ended or the glove went silent)."""
        ended = self._close(self._ring.written - 1, "flush")
        self._reset_filters()
        return ended

    # -- internals ------------------------------------------------------------------------------

    def _reset_filters(self) -> None:
        self._angle_state = self._energy_state = self._last_smooth = None
        self._last_time = None

    def _push_run(self, times: np.ndarray, flat: np.ndarray) -> list[Segment]:
        """Frames with no hole between them: causal energy, then the hysteresis state machine."""
        cfg = self.config
        self._reserve(len(times))
        first_index = self._ring.extend(times, flat)
        self._last_seen_t = float(times[-1])
        dt_nominal = float(np.median(np.diff(times))) if len(times) > 2 else 1.0 / 120.0
        if self._last_time is not None and len(times) <= 2:
            dt_nominal = max(times[0] - self._last_time, 1e-4)
        dt_nominal = self._dt_nominal = max(dt_nominal, 1e-4)
        a_ang = dt_nominal / (cfg.smoothing_s + dt_nominal)
        a_en = dt_nominal / (cfg.energy_smoothing_s + dt_nominal)
        if self._angle_state is None:
            self._angle_state = flat[0] * (1.0 - a_ang)
        smooth, self._angle_state = lfilter([a_ang], [1.0, a_ang - 1.0], flat, axis=0,
                                            zi=self._angle_state[None, :])
        self._angle_state = self._angle_state[0]
        prev_smooth = smooth[0] if self._last_smooth is None else self._last_smooth
        prev_time = times[0] - dt_nominal if self._last_time is None else self._last_time
        dt = np.maximum(np.diff(np.concatenate([[prev_time], times])), 1e-4)
        vel = np.diff(np.concatenate([prev_smooth[None], smooth]), axis=0) / dt[:, None]
        raw = np.sqrt(np.mean(vel * vel, axis=1))
        if self._energy_state is None:
            self._energy_state = np.array([raw[0] * (1.0 - a_en)])
        energy, self._energy_state = lfilter([a_en], [1.0, a_en - 1.0], raw, zi=self._energy_state)
        self._last_smooth, self._last_time = smooth[-1], float(times[-1])
        self.energy = float(energy[-1])

        return self._run_state_machine(first_index, times, energy)

    def _run_state_machine(self, first_index: int, times: np.ndarray, energy: np.ndarray) -> list[Segment]:
        """The hysteresis, frame by frame in effect, but vectorised between events (a gesture opening,
        closing or cut), so its cost follows the gestures, not the rate."""
        cfg = self.config
        ended: list[Segment] = []
        n, k = len(times), 0
        while k < n:
            if not self._active:
                starts = np.flatnonzero(energy[k:] > cfg.start_threshold_deg_s)
                if starts.size == 0:
                    break
                j = k + int(starts[0])
                self._open(first_index + j, float(times[j]), split=False)
                k = j + 1
                continue
            t, e = times[k:], energy[k:]
            above = e >= cfg.stop_threshold_deg_s
            last_t = np.maximum(self._last_active_t, np.maximum.accumulate(np.where(above, t, -np.inf)))
            rest = ~above & (t - last_t >= cfg.hold_s)
            index = first_index + k + np.arange(len(t))
            cut = (t - self._start_t >= cfg.max_length_s) | (index - self._start >= MAX_GESTURE_FRAMES)
            events = np.flatnonzero(rest | cut)
            stop = int(events[0]) if events.size else len(t) - 1
            moving = np.flatnonzero(above[:stop + 1])
            if moving.size:
                self._last_active, self._last_active_t = int(index[moving[-1]]), float(t[moving[-1]])
            if not events.size:
                break
            i, t_event = int(index[stop]), float(t[stop])
            if rest[stop]:
                ended += self._close(i, "rest")
            else:
                if t_event - self._start_t < cfg.max_length_s:
                    log.warning("gesture cut at %d frames (%.3f s): MAX_GESTURE_FRAMES reached; the frame "
                                "times advance %.1f us per frame", i - self._start, t_event - self._start_t,
                                1e6 * (t_event - self._start_t) / max(i - self._start, 1))
                ended += self._close(i, "max_length")
                self._open(i, t_event, split=True)
            k += stop + 1
        return ended

    def _reserve(self, n: int) -> None:
        """Grow the buffer so that ``n`` new frames overwrite nothing a gesture may still need."""
        ring = self._ring
        limit = MAX_GESTURE_FRAMES + 2 * BLOCK
        keep_from = max(self.settled_before(), ring.written + n - limit)
        need = ring.written + n - keep_from
        if need > ring.capacity:
            ring.grow(min(max(need, 2 * ring.capacity), limit + BLOCK))

    def _open(self, i: int, t: float, split: bool) -> None:
        self._active = True
        self._start = self._trigger = self._last_active = i
        self._start_t = self._last_active_t = t
        self._split_start = split

    def _close(self, close_frame: int, reason: str) -> list[Segment]:
        if not self._active:
            return []
        self._active = False
        cfg = self.config
        lo = max(self._ring.oldest, self._prev_end + 1, self._start if self._split_start else 0,
                 self._trigger - int(2 * cfg.pre_roll_s / self._dt_nominal) - 2)  # bound the copy
        frames = self._ring.since(lo)
        times, flat = frames.times[: close_frame - lo + 1], frames.angles[: close_frame - lo + 1]
        if not self._split_start and self._trigger >= lo:  # pre-roll: at most pre_roll_s before the trigger
            t_trig = times[self._trigger - lo]
            keep = np.flatnonzero(times >= t_trig - cfg.pre_roll_s)[0]
            lo, times, flat = lo + keep, times[keep:], flat[keep:]
        start, end, peak = self._refine(times, flat.reshape(len(times), N_CHANNELS), reason)
        s, e = lo + start, lo + end
        self._prev_end = e
        if times[end] - times[start] < cfg.min_length_s:
            self.rejected += 1
            return []
        motion = HandMotion(times[start:end + 1].copy(), flat[start:end + 1].copy(),
                            meta={"segment": self.segments_emitted, "reason": reason})
        seg = Segment(self.segments_emitted, float(times[start]), float(times[end]), int(s), int(e),
                      close_frame, reason, peak, motion)
        self.segments_emitted += 1
        return [seg]

    def _refine(self, times: np.ndarray, flat: np.ndarray, reason: str) -> tuple[int, int, float]:
        """Zero-phase energy over the gesture's frames, less the glove's noise floor; boundaries where it
        crosses ``boundary_threshold_deg_s``, widened by ``boundary_pad_s``; and the peak energy."""
        cfg = self.config
        n = len(times)
        if n < 3:
            return 0, n - 1, 0.0
        dt = max(float(np.median(np.diff(times))), 1e-4)
        smooth = _gaussian_smooth(flat, cfg.boundary_smoothing_s / dt)
        vel = np.gradient(smooth, times, axis=0)
        energy = np.sqrt(np.mean(vel * vel, axis=1))
        # noise adds in quadrature; the floor is what the quiet part of the window measures
        floor = min(float(np.percentile(energy, 10)), cfg.idle_threshold_deg_s)
        motion = np.sqrt(np.maximum(energy * energy - floor * floor, 0.0))
        # two levels: clearly moving (idle threshold), then out to where motion fades (boundary threshold)
        clear = np.flatnonzero(motion >= cfg.idle_threshold_deg_s)
        start, end = 0, n - 1
        if clear.size == 0:
            return start, end, float(motion.max())
        quiet = motion < cfg.boundary_threshold_deg_s
        pad = int(round(cfg.boundary_pad_s / dt))
        if not self._split_start:
            quiet_before = np.flatnonzero(quiet[: int(clear[0])])
            start = max(0, int(quiet_before[-1]) - pad) if quiet_before.size else 0
        if reason != "max_length":
            last = int(clear[-1])
            quiet_after = np.flatnonzero(quiet[last:])
            end = min(last + int(quiet_after[0]) + pad, n - 1) if quiet_after.size else n - 1
        end = max(end, start)
        return start, end, float(motion[start:end + 1].max())


def _gaussian_smooth(flat: np.ndarray, sigma: float) -> np.ndarray:
    """``gaussian_filter1d(flat, sigma, axis=0, mode="nearest")``; by FFT for wide kernels (fast rates),
    whose direct convolution costs the square of the rate (the same result to rounding)."""
    radius = int(4.0 * sigma + 0.5)  # scipy's default truncate = 4
    if radius <= 16 or len(flat) <= 2 * radius:
        return gaussian_filter1d(flat, sigma, axis=0, mode="nearest")
    x = np.arange(-radius, radius + 1)
    kernel = np.exp(-0.5 * (x / sigma) ** 2)
    kernel /= kernel.sum()
    padded = np.concatenate([np.repeat(flat[:1], radius, axis=0), flat, np.repeat(flat[-1:], radius, axis=0)])
    return fftconvolve(padded, kernel[:, None], mode="valid", axes=0)
