"""The glove CSV layout (BRIEF §5): ``time_s`` then the 81 ``{joint}_{x|y|z}`` angles in degrees.

Import takes any file with those columns (in any order, extra columns ignored, ``#`` comment lines
and blank lines skipped) and names the row and column of the first fault. Times are written with
six decimals (1 us), angles with four (1e-4 degree).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from glove_io.errors import BadRecording
from glove_io.motion import HandMotion
from glove_io.skeleton import CHANNEL_NAMES, N_JOINTS

TIME_COLUMN = "time_s"
HEADER: tuple[str, ...] = (TIME_COLUMN, *CHANNEL_NAMES)


def write_csv(path: str | os.PathLike, motion: HandMotion) -> None:
    table = np.column_stack([motion.times, motion.flat])
    fmt = ["%.6f"] + ["%.4f"] * len(CHANNEL_NAMES)
    with open(path, "w", newline="") as f:
        f.write(",".join(HEADER) + "\n")
        np.savetxt(f, table, fmt=fmt, delimiter=",")


def read_csv(path: str | os.PathLike) -> HandMotion:
    """A glove CSV as a motion; :class:`BadRecording` names the file, row and column of a fault."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise BadRecording(f"{path}: cannot open: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise BadRecording(f"{path}: not a text CSV file (byte {exc.start} is not UTF-8)") from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise BadRecording(f"{path}: empty file; expected a header row {TIME_COLUMN},{CHANNEL_NAMES[0]},...")
    header_line, header_text = lines[0]
    columns = _column_map(path, header_line, [c.strip() for c in header_text.split(",")])
    rows = lines[1:]
    if not rows:
        raise BadRecording(f"{path}: header but no data rows")
    names = [c.strip() for c in header_text.split(",")]
    table = _parse_rows(path, rows, names, [columns[name] for name in HEADER])
    bad = ~np.isfinite(table)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise BadRecording(f"{path}: row {r + 1} (line {rows[r][0]}), column {HEADER[c]}: "
                           f"{table[r, c]} is not a finite number")
    times = table[:, 0]
    steps = np.diff(times)
    if (steps <= 0).any():
        r = int(np.argmax(steps <= 0)) + 1
        raise BadRecording(f"{path}: row {r + 1} (line {rows[r][0]}): {TIME_COLUMN} {times[r]:.6f} is not "
                           f"after the previous row's {times[r - 1]:.6f} (time must increase)")
    return HandMotion(times, table[:, 1:].reshape(-1, N_JOINTS, 3), meta={"source": str(path)})


def _column_map(path: Path, line: int, names: list[str]) -> dict[str, int]:
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in index and name in HEADER:
            raise BadRecording(f"{path}: line {line}: column {name} appears twice in the header")
        index.setdefault(name, i)
    missing = [name for name in HEADER if name not in index]
    if missing:
        shown = ", ".join(missing[:12]) + (f" and {len(missing) - 12} more" if len(missing) > 12 else "")
        raise BadRecording(f"{path}: line {line}: header lacks {len(missing)} column(s): {shown}; "
                           f"expected {TIME_COLUMN} and the 81 {{joint}}_{{x|y|z}} columns")
    return index


def _parse_rows(path: Path, rows: list[tuple[int, str]], names: list[str], wanted: list[int]) -> np.ndarray:
    """The wanted columns as floats. Fast path: numpy parses the lot; on failure the first bad row
    is found for the message."""
    try:
        return np.loadtxt([line for _, line in rows], delimiter=",", ndmin=2, dtype=np.float64,
                          usecols=wanted)
    except (ValueError, IndexError):
        pass
    for r, (line_no, line) in enumerate(rows, start=1):
        fields = line.split(",")
        if len(fields) != len(names):
            raise BadRecording(f"{path}: row {r} (line {line_no}) has {len(fields)} fields; "
                               f"the header has {len(names)}")
        for column in wanted:
            try:
                float(fields[column])
            except ValueError:
                raise BadRecording(f"{path}: row {r} (line {line_no}), column {names[column]}: "
                                   f"{fields[column].strip()!r} is not a number") from None
    raise BadRecording(f"{path}: cannot parse the rows as numbers")
