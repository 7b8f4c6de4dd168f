"""Re-perform every gesture in a recording (or every recording in a folder) with an emotion.

IN is a .mcap, .csv or .bvh file (OUT a file of any of these types, by extension) or a folder (OUT a
folder; every recording in IN is transferred to the same name in OUT, with a progress bar). Gestures are
found by the live segmenter, re-performed by the model with the new timing, the rests passed through and
the boundaries blended; OUT's time axis follows the new durations. The same input and model always give
byte-identical output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="a .mcap/.csv/.bvh recording or a folder of them")
    parser.add_argument("--to", required=True, metavar="EMOTION", dest="emotion",
                        help="angry, happy, neutral, sad or fearful")
    parser.add_argument("--strength", type=float, default=1.0, metavar="F",
                        help="emotion strength 0..1 (default 1)")
    parser.add_argument("--out", required=True, metavar="OUT", help="output file (or folder when IN is one)")
    parser.add_argument("--model", metavar="M.onnx", default=None,
                        help="model file (default: the shipped one)")


def run(args: argparse.Namespace) -> int:
    from glove_io.errors import BadInput
    from glove_io.labels import check_emotion, check_strength
    from realtime.offline import transfer_file, transfer_folder
    from realtime.transfer import EmotionTransfer

    check_emotion(args.emotion)
    check_strength(args.strength)
    source, target = Path(args.input), Path(args.out)
    if not source.exists():
        raise BadInput(f"{source}: no such file or folder")
    model = EmotionTransfer(args.model)
    if source.is_dir():
        if target.exists() and not target.is_dir():
            raise BadInput(f"{target}: IN is a folder, so OUT must be a folder too")
        written, failures = transfer_folder(source, target, args.emotion, args.strength, model)
        for line in failures:
            print(f"emoglove transfer: skipped: {line}", file=sys.stderr)
        print(f"transferred {len(written)} file(s) to {args.emotion} in {target}")
        if failures:
            total = len(written) + len(failures)
            raise BadInput(f"{len(failures)} of {total} files in {source} could not be transferred "
                           f"(first: {failures[0]})")
        return 0
    from emoglove.progress import file_progress

    with file_progress(f"transfer to {args.emotion}") as progress:
        out = transfer_file(source, target, args.emotion, args.strength, model, progress=progress)
    gestures = out.meta.get("segments", [])
    print(f"{target}: {len(gestures)} gesture(s) re-performed as {args.emotion} "
          f"(strength {args.strength:g}), {out.duration:.2f} s")
    return 0
