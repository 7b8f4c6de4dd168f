"""The OpenGloves serial protocol ("alpha" encoding): LucidGloves and other DIY gloves.

Glove -> host: one line per sample, ``\\n``-terminated (``\\r\\n`` accepted), made of keys each followed
by an unsigned decimal value, for example::

    A1200B3000C2900D2800E2700(AB)2048(BB)2048F2048G2048P0HJ

Keys (the OpenGloves driver's input list; analog values run 0..``max_value``, 4095 by default, which
is what LucidGloves firmware on an ESP32 sends; Arduino builds send 0..1023, so use ``?max=1023``):

============================  =========================================================================
``A`` ``B`` ``C`` ``D`` ``E``  whole-finger curl of thumb, index, middle, ring, pinky (0 open .. max fist)
``(AB)`` .. ``(EB)``           splay of each finger (max/2 = straight, 0 and max the two extremes)
``(AAA)`` ``(AAB)`` ``(AAC)``  per-joint curl of the thumb, joints 0..2
``(BAA)`` .. ``(EAD)``         per-joint curl of index..pinky, joints 0..3 (``(XAD)`` exists for the thumb
                               too, unused)
``F`` ``G``                    joystick x, y (max/2 = centre)
``P``                          analog trigger value
``H`` ``I`` ``J`` ``K``        joystick click, trigger button, A button, B button
``L`` ``M`` ``N`` ``O``        grab gesture, pinch gesture, system menu button, calibration button
``(ZV)`` ``(ZG)`` ``(ZH)``     information a glove may send: firmware version, device type, hand
                               (``0`` left, ``1`` right)
============================  =========================================================================

Buttons are booleans: present (with or without a value; a value of ``0`` counts as released) means
pressed. A per-joint curl that is missing takes the value of the joint before it, and joint 0 that of
the whole-finger key, as the driver does; SenseShift firmware with per-joint sensing sends joint 0 under
the whole-finger key. A finger with neither a whole-finger key nor a joint key keeps its last value.

Host -> glove (:func:`encode_force_feedback`, :func:`encode_haptic`): ``A..E`` force feedback per finger,
0 (free) .. 1000 (fully held back), the driver's scale, ``\\n``-terminated; a vibration is
``F<frequency Hz>G<duration ms>H<amplitude 0..1000>`` (SenseShift's haptics keys).

What counts as a bad line (counted, skipped, never raised): bytes other than keys, digits and
whitespace (garbage, a line from a different protocol), an unknown key, a key given twice (two lines
run together after a lost newline), a value beyond ``max_value``, a line with no finger key, a line
longer than ``max_line`` bytes, and a line that lacks analog keys the glove has been sending (bytes
lost in the middle of a line: ``...C29`` + ``00E2700`` reads ``C2900E2700`` without ``D``). The
protocol has no checksum, so a lost stretch that happens to leave a well-formed line is not seen.
The set of analog keys is learnt from the lines: a larger set is adopted at once, a smaller one
after it has come :data:`KEYSET_CHANGE_LINES` times in a row (a glove reflashed without splay).
A line cut at a reconnect starts with digits or half a key and is rejected the same way;
:meth:`OpenGlovesDecoder.reset` forgets the partial line.

Curl -> our 27-joint hand (:func:`pose_from_glove`)
---------------------------------------------------
OpenGloves poses a skeleton by interpolating each bone between an open hand and a fist by its joint's
curl. We do the same on our joints, with a fist inside :data:`glove_io.skeleton.JOINT_LIMITS_DEG`
(:data:`FIST_FLEXION_DEG`): for a finger with curl ``c`` in 0..1 (per joint when the glove sends them),

- joint 0 -> metacarpal flexion ``c x 5`` (index, middle) or ``c x 15`` (ring, pinky) degrees: the
  small cupping of the palm a fist makes;
- joint 1 -> MCP (``*_proximal`` x) ``c x 85``; joint 2 -> PIP (``*_intermediate`` x) ``c x 100``;
  joint 3 -> DIP (``*_distal`` x) ``c x 70``;
- thumb: joint 0 -> CMC (``thumb_metacarpal`` x) ``c x 40``, joint 1 -> MCP (``thumb_proximal`` x)
  ``c x 50``, joint 2 -> IP (``thumb_distal`` x) ``c x 70``.

Splay ``s`` = value / (max/2) - 1 in -1..1 becomes abduction (y, positive towards the thumb side, as
our angles are): ``*_proximal`` y = ``s x 20`` for the fingers, ``thumb_metacarpal`` y = ``s x 30``
for the thumb. Without splay keys abduction is 0. The wrist, elbow, twists and tips are 0: the gloves
measure fingers only. The raw values go into ``Frame.extras["opengloves"]`` (``curl``, ``splay``,
``joints``, ``joystick``, ``trigger``, ``buttons``), so calibration and per-sensor health can use them.

OpenGloves lines carry no sequence number or clock: ``seq`` counts frames per decoder and
``device_time_us`` is the host's monotonic clock at decoding, as for the Senso provider.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from glove_io.frame import Frame
from glove_io.protocols.lines import LineSplitter
from glove_io.skeleton import JOINT_INDEX, N_JOINTS

DEFAULT_MAX_VALUE = 4095
MAX_LINE_BYTES = 512  # a full line with every key is about 200 bytes
KEYSET_CHANGE_LINES = 8
FORCE_FEEDBACK_MAX = 1000
FINGER_LETTERS = "ABCDE"
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
#: our joints for OpenGloves' joints 0..3 per finger (the thumb has three)
JOINTS_OF_FINGER: dict[str, tuple[str, ...]] = {
    "thumb": ("thumb_metacarpal", "thumb_proximal", "thumb_distal"),
    **{og: tuple(f"{ours}_{part}" for part in ("metacarpal", "proximal", "intermediate", "distal"))
       for og, ours in (("index", "index"), ("middle", "middle"), ("ring", "ring"), ("pinky", "little"))},
}
#: flexion (degrees) of each joint at full curl, inside the skeleton's joint limits
FIST_FLEXION_DEG: dict[str, tuple[float, ...]] = {
    "thumb": (40.0, 50.0, 70.0),
    "index": (5.0, 85.0, 100.0, 70.0),
    "middle": (5.0, 85.0, 100.0, 70.0),
    "ring": (15.0, 85.0, 100.0, 70.0),
    "pinky": (15.0, 85.0, 100.0, 70.0),
}
#: abduction (degrees) at full splay, per finger: the joint it turns and the range
SPLAY_JOINT = {"thumb": "thumb_metacarpal", "index": "index_proximal", "middle": "middle_proximal",
               "ring": "ring_proximal", "pinky": "little_proximal"}
SPLAY_RANGE_DEG = {"thumb": 30.0, "index": 20.0, "middle": 20.0, "ring": 20.0, "pinky": 20.0}

BUTTON_KEYS = {"H": "joystick_click", "I": "trigger_button", "J": "a", "K": "b", "L": "grab",
               "M": "pinch", "N": "menu", "O": "calibrate"}
_INFO_KEYS = {"(ZV)": "firmware_version", "(ZG)": "device_type", "(ZH)": "hand"}
_ANALOG_KEYS = {
    *FINGER_LETTERS, "F", "G", "P",
    *(f"({f}B)" for f in FINGER_LETTERS),
    *(f"({f}A{j})" for f in FINGER_LETTERS for j in "ABCD"),
}
_TOKEN = re.compile(rb"(\([A-Z]{1,4}\)|[A-Z])([0-9]*)")
_ALLOWED_SPACE = b" \t\r"


@dataclass
class GloveInput:
    """One decoded input line, values normalised: curls 0..1, splay/joystick -1..1 (None: not sent)."""

    curl: list[float | None] = field(default_factory=lambda: [None] * 5)
    joints: list[list[float | None]] = field(default_factory=lambda: [[None] * 4 for _ in range(5)])
    splay: list[float | None] = field(default_factory=lambda: [None] * 5)
    joystick: tuple[float, float] | None = None
    trigger: float | None = None
    buttons: frozenset[str] = frozenset()

    def joint_curls(self, finger: int, base: float) -> list[float]:
        """Curl of each of the finger's four joints: its own value, else the joint before (driver rule)."""
        out, previous = [], base
        for value in self.joints[finger]:
            previous = previous if value is None else value
            out.append(previous)
        return out


def pose_from_glove(curls: Sequence[Sequence[float]], splay: Sequence[float | None]) -> np.ndarray:
    """(27, 3) degrees from per-joint curls (5 fingers x 3-4 joints, 0..1) and splay (-1..1 or None)."""
    angles = np.zeros((N_JOINTS, 3))
    for f, finger in enumerate(FINGERS):
        for joint, fist, c in zip(JOINTS_OF_FINGER[finger], FIST_FLEXION_DEG[finger], curls[f], strict=False):
            angles[JOINT_INDEX[joint], 0] = min(max(c, 0.0), 1.0) * fist
        if splay[f] is not None:
            s = min(max(float(splay[f]), -1.0), 1.0)
            angles[JOINT_INDEX[SPLAY_JOINT[finger]], 1] = s * SPLAY_RANGE_DEG[finger]
    return angles


def encode_glove_line(frame: Frame, max_value: int = DEFAULT_MAX_VALUE) -> bytes:
    """A LucidGloves-style input line for ``frame`` (for the simulated glove on a pty): each finger's
    curl is its total flexion over the fist's, splay its abduction over the range; lossy (one curl per
    finger, as most gloves send)."""
    a = np.asarray(frame.angles, dtype=np.float64)
    parts, splays = [], []
    for finger, letter in zip(FINGERS, FINGER_LETTERS, strict=True):
        joints = [JOINT_INDEX[j] for j in JOINTS_OF_FINGER[finger]]
        curl = float(a[joints, 0].sum()) / sum(FIST_FLEXION_DEG[finger])
        parts.append(f"{letter}{round(min(max(curl, 0.0), 1.0) * max_value)}")
        s = a[JOINT_INDEX[SPLAY_JOINT[finger]], 1] / SPLAY_RANGE_DEG[finger]
        splays.append(f"({letter}B){round((min(max(float(s), -1.0), 1.0) + 1.0) / 2.0 * max_value)}")
    if not all(math.isfinite(float(v)) for v in a.reshape(-1)):
        raise ValueError("frame angles must be finite")
    return ("".join(parts) + f"F{max_value // 2 + 1}G{max_value // 2 + 1}" + "".join(splays) + "\n").encode()


def encode_force_feedback(values: Sequence[float]) -> bytes:
    """Force feedback for thumb..pinky, each 0 (free) .. 1 (held back): ``A<0..1000>...E<0..1000>\\n``."""
    if len(values) != 5:
        raise ValueError(f"force feedback needs 5 values (thumb..pinky), got {len(values)}")
    parts = []
    for letter, v in zip(FINGER_LETTERS, values, strict=True):
        if not math.isfinite(float(v)) or not 0.0 <= float(v) <= 1.0:
            raise ValueError(f"force feedback {letter}={v!r}: expected 0..1")
        parts.append(f"{letter}{round(float(v) * FORCE_FEEDBACK_MAX)}")
    return ("".join(parts) + "\n").encode()


def encode_haptic(frequency_hz: float, duration_ms: float, amplitude: float) -> bytes:
    """A vibration command: ``F<Hz>G<ms>H<0..1000>\\n`` (amplitude 0..1)."""
    if not (frequency_hz >= 0 and duration_ms >= 0 and 0.0 <= amplitude <= 1.0):
        raise ValueError(f"haptic {frequency_hz} Hz / {duration_ms} ms / amplitude {amplitude}: out of range")
    return f"F{round(frequency_hz)}G{round(duration_ms)}H{round(amplitude * FORCE_FEEDBACK_MAX)}\n".encode()


class _BadLine(Exception):
    def __init__(self, reason: str) -> None:
        self.reason = reason


class OpenGlovesDecoder:
    """Alpha-encoded lines in, frames out; bad lines are counted by reason and skipped, never raised.

    ``hand``: "left", "right" or None (take the glove's own ``(ZH)`` when it sends one, else right).
    """

    def __init__(self, max_value: int = DEFAULT_MAX_VALUE, hand: str | None = None,
                 max_line: int = MAX_LINE_BYTES, clock: Callable[[], float] = time.monotonic) -> None:
        if max_value <= 0:
            raise ValueError(f"max_value must be positive, got {max_value}")
        if hand not in (None, "left", "right"):
            raise ValueError(f"hand {hand!r}: expected 'left', 'right' or None")
        self.max_value = int(max_value)
        self.hand = hand
        self.max_line = max_line
        self._clock = clock
        self._lines = LineSplitter(max_line, lambda head: self._bad("oversize", head))
        self._last_curls: list[list[float]] = [[0.0] * 4 for _ in range(5)]
        self._keyset: frozenset[str] = frozenset()  # analog keys the glove sends
        self._smaller: frozenset[str] | None = None  # a smaller set seen in a row ...
        self._smaller_count = 0  # ... this many times
        self.frames = 0
        self.dropped = 0  # the protocol has no sequence number: gaps cannot be seen
        self.bad_lines: dict[str, int] = {}
        self.info_lines = 0
        self.info: dict[str, int] = {}  # firmware_version, device_type, hand (as the glove said)
        self.last_bad_line = ""

    @property
    def errors(self) -> int:
        return sum(self.bad_lines.values())

    @property
    def glove_hand(self) -> str | None:
        """The hand the glove itself reported, if it did."""
        if "hand" not in self.info:
            return None
        return "left" if self.info["hand"] == 0 else "right"

    @property
    def left_hand(self) -> bool:
        hand = self.hand or self.glove_hand or "right"
        return hand == "left"

    def counters(self) -> dict[str, int]:
        out = {"frames": self.frames, "bad_lines": self.errors, "info_lines": self.info_lines}
        out.update({f"bad_{reason}": n for reason, n in self.bad_lines.items()})
        return out

    @property
    def buffered_bytes(self) -> int:
        """Bytes held waiting for the rest of a line (bounded)."""
        return self._lines.pending

    def reset(self) -> None:
        """Forget a partial line (after a reconnect)."""
        self._lines.reset()  # the keys the glove sends are kept: it is the same glove

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        return self._lines.decode(data, self._line)

    def _bad(self, reason: str, line: bytes) -> None:
        self.bad_lines[reason] = self.bad_lines.get(reason, 0) + 1
        self.last_bad_line = f"{reason}: {bytes(line[:60])!r}"

    def _line(self, line: bytes) -> Frame | None:
        line = line.strip(_ALLOWED_SPACE)
        if not line:
            return None
        if len(line) > self.max_line:
            self._bad("oversize", line)
            return None
        try:
            parsed = self._parse(line)
        except _BadLine as bad:
            self._bad(bad.reason, line)
            return None
        if parsed is None:  # an information line
            self.info_lines += 1
            return None
        return self._frame(parsed)

    def _parse(self, line: bytes) -> GloveInput | None:
        """One line (without its newline) -> :class:`GloveInput`, None for an information-only line;
        raises ``_BadLine`` (internal) with the reason."""
        values: dict[str, int | None] = {}
        pos = 0
        for match in _TOKEN.finditer(line):
            if match.start() != pos and line[pos:match.start()].strip(_ALLOWED_SPACE):
                raise _BadLine("garbage")
            pos = match.end()
            key = match[1].decode()
            if key not in _ANALOG_KEYS and key not in BUTTON_KEYS and key not in _INFO_KEYS:
                raise _BadLine("unknown_key")
            if key in values:
                raise _BadLine("repeated_key")
            digits = match[2]
            if len(digits) > 9:
                raise _BadLine("out_of_range")
            values[key] = int(digits) if digits else None
        if pos != len(line) and line[pos:].strip(_ALLOWED_SPACE):
            raise _BadLine("garbage")
        if not values:
            raise _BadLine("garbage")
        info = {name: values[key] for key, name in _INFO_KEYS.items() if key in values}
        for name, value in info.items():
            if value is not None:
                self.info[name] = value
        if not any(k in values for k in _ANALOG_KEYS if k not in ("F", "G", "P")):
            if info:
                return None
            raise _BadLine("no_fingers")
        self._check_keyset(frozenset(k for k in values if k in _ANALOG_KEYS))
        top = self.max_value

        def analog(key: str) -> float | None:
            if key not in values:
                return None
            value = values[key]
            if value is None:
                raise _BadLine("missing_value")
            if value > top:
                raise _BadLine("out_of_range")
            return value / top

        glove = GloveInput()
        for f, letter in enumerate(FINGER_LETTERS):
            glove.curl[f] = analog(letter)
            splay = analog(f"({letter}B)")
            glove.splay[f] = None if splay is None else splay * 2.0 - 1.0
            glove.joints[f] = [analog(f"({letter}A{j})") for j in "ABCD"]
        x, y = analog("F"), analog("G")
        if x is not None or y is not None:
            glove.joystick = (0.0 if x is None else x * 2.0 - 1.0, 0.0 if y is None else y * 2.0 - 1.0)
        glove.trigger = analog("P")
        glove.buttons = frozenset(name for key, name in BUTTON_KEYS.items()
                                  if key in values and values[key] != 0)
        return glove

    def _check_keyset(self, keys: frozenset[str]) -> None:
        if keys >= self._keyset:
            self._keyset, self._smaller, self._smaller_count = keys, None, 0
            return
        if keys == self._smaller:
            self._smaller_count += 1
        else:
            self._smaller, self._smaller_count = keys, 1
        if self._smaller_count >= KEYSET_CHANGE_LINES:
            self._keyset, self._smaller, self._smaller_count = keys, None, 0
            return
        raise _BadLine("incomplete")

    def _frame(self, glove: GloveInput) -> Frame:
        curls = []
        for f in range(5):
            base = glove.curl[f]
            if base is None:
                base = next((v for v in glove.joints[f] if v is not None), None)
            joints = self._last_curls[f] if base is None else glove.joint_curls(f, base)
            self._last_curls[f] = joints
            curls.append(joints)
        angles = pose_from_glove(curls, glove.splay)
        extras = {"opengloves": {
            "curl": [c[0] if glove.curl[f] is None else glove.curl[f] for f, c in enumerate(curls)],
            "joints": [list(c) for c in curls], "splay": list(glove.splay),
            "joystick": glove.joystick, "trigger": glove.trigger, "buttons": sorted(glove.buttons),
        }}
        now = self._clock()
        frame = Frame(angles, self.frames, int(now * 1e6), now, self.left_hand, extras)
        self.frames += 1
        return frame
