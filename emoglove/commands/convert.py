"""Convert a hand recording between MCAP, CSV and BVH, by file extension.

A truncated MCAP (a killed recording) is converted up to its last complete chunk, with a warning
saying how much was recovered; --strict refuses damaged input instead (exit 2). A recording of two
hands becomes one file per hand (both.mcap out.csv -> out.left.csv, out.right.csv), or the hand --hand
names.
Examples: emoglove convert take1.mcap take1.csv     emoglove convert take1.csv take1.bvh
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="a .mcap, .csv or .bvh hand recording")
    parser.add_argument("output", metavar="OUT", help="the file to write: .mcap, .csv or .bvh")
    parser.add_argument("--strict", action="store_true",
                        help="refuse a truncated or damaged recording instead of recovering it")
    parser.add_argument("--hand", choices=("left", "right"), default=None,
                        help="from a two-hand recording, convert only this hand (to OUT itself)")


def run(args: argparse.Namespace) -> int:
    from glove_io.recording.io import convert_hands

    written = convert_hands(args.input, args.output, strict=args.strict, hand=args.hand)
    for path, motion in written.items():
        if motion.meta.get("truncated"):
            print(f"emoglove convert: warning: {motion.meta['recovery']}", file=sys.stderr)
        side = f" ({motion.meta['hand']} hand)" if len(written) > 1 and motion.meta.get("hand") else ""
        print(f"wrote {path}{side}: {len(motion)} frames, {motion.duration:.3f} s")
    return 0
