"""Convert a hand recording between MCAP, CSV and BVH, by file extension.

A truncated MCAP (a killed recording) is converted up to its last complete chunk, with a warning
saying how much was recovered; --strict refuses damaged input instead (exit 2).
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


def run(args: argparse.Namespace) -> int:
    from emoglove.progress import file_progress
    from glove_io.recording.io import convert_motion

    with file_progress("convert") as progress:
        motion = convert_motion(args.input, args.output, strict=args.strict, progress=progress)
    if motion.meta.get("truncated"):
        print(f"emoglove convert: warning: {motion.meta['recovery']}", file=sys.stderr)
    print(f"wrote {args.output}: {len(motion)} frames, {motion.duration:.3f} s")
    return 0
