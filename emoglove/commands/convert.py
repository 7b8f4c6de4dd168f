"""Convert a hand recording between MCAP, CSV and BVH, by file extension.

OUT is never IN, an existing OUT is replaced only with --overwrite, and missing folders are made.
A truncated MCAP (a killed recording) is converted up to its last complete chunk, with a warning
saying how much was recovered; --strict refuses damaged input instead (exit 2). --topic transferred
writes a recorded session's output hand instead of the glove's frames: each transferred gesture played
over the live hand where it played, as the GUI showed it.
Examples: emoglove convert take1.mcap take1.csv     emoglove convert take1.csv take1.bvh
          emoglove convert session.mcap angry.bvh --topic transferred
"""

from __future__ import annotations

import argparse
import sys

from emoglove.paths import add_overwrite_argument, output_file
from glove_io.argtypes import float_range


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="a .mcap, .csv or .bvh hand recording")
    parser.add_argument("output", metavar="OUT", help="the file to write: .mcap, .csv or .bvh")
    parser.add_argument("--strict", action="store_true",
                        help="refuse a truncated or damaged recording instead of recovering it")
    parser.add_argument("--topic", choices=("frames", "transferred"), default="frames",
                        help="frames: the glove's input (default); transferred: a session's output hand")
    parser.add_argument("--start", type=float_range(0.0), default=None, metavar="S",
                        help="keep from S seconds after the first frame (the output's times start at 0)")
    parser.add_argument("--end", type=float_range(0.0), default=None, metavar="S",
                        help="keep up to S seconds after the first frame")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    from glove_io.errors import BadInput
    from glove_io.recording.io import MOTION_EXTENSIONS, convert_motion

    if args.start is not None and args.end is not None and args.end <= args.start:
        raise BadInput(f"--end {args.end:g} must be after --start {args.start:g}")
    if args.topic == "transferred" and (args.start is not None or args.end is not None):
        raise BadInput("--start/--end take a range of the frames; not with --topic transferred")

    out = output_file(args.output, inputs=[args.input], overwrite=args.overwrite, suffixes=MOTION_EXTENSIONS)
    if args.topic == "transferred":
        from realtime.playback import convert_transferred

        motion = convert_transferred(args.input, out, strict=args.strict)
    else:
        motion = convert_motion(args.input, out, strict=args.strict, start_s=args.start, end_s=args.end)
    if motion.meta.get("truncated"):
        print(f"emoglove convert: warning: {motion.meta['recovery']}", file=sys.stderr)
    print(f"wrote {out}: {len(motion)} frames, {motion.duration:.3f} s")
    return 0
