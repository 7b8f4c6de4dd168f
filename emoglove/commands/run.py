"""The live pipeline, headless: read a device, re-perform each gesture with an emotion as it ends.

Prints a stats line every second (frames/s, frames, dropped, gestures, gesture-end-to-output latency)
and a summary at the end. With --out, the session is recorded to MCAP: raw frames, gesture segments
and the transferred output. Runs until Ctrl-C, --duration seconds, or the end of a replay:// device.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", required=True, metavar="URL", action="append",
                        help="device URL, e.g. sim://, serial:///dev/ttyUSB0, replay://take.mcap?speed=1; "
                             "twice for two hands (each hand segmented and transferred on its own)")
    parser.add_argument("--to", required=True, metavar="EMOTION", dest="emotion",
                        help="angry, happy, neutral, sad or fearful")
    parser.add_argument("--strength", type=float, default=1.0, metavar="F", help="emotion strength 0..1")
    parser.add_argument("--out", metavar="FILE.mcap", default=None, help="record the session to MCAP")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    parser.add_argument("--model", metavar="M.onnx", default=None,
                        help="model file (default: the shipped one)")


def run(args: argparse.Namespace) -> int:
    from glove_io.errors import BadInput
    from glove_io.labels import check_emotion, check_strength
    from realtime.headless import run_live

    check_emotion(args.emotion)
    check_strength(args.strength)
    if args.duration is not None and args.duration <= 0:
        raise BadInput(f"--duration must be positive, got {args.duration}")
    if args.out is not None and not str(args.out).lower().endswith(".mcap"):
        raise BadInput(f"{args.out}: --out must be an .mcap file")
    if len(args.device) > 1:
        from realtime.headless import run_live_hands

        run_live_hands(args.device, args.emotion, args.strength, args.out, args.duration, args.model,
                       report=lambda line: print(line, flush=True))
        return 0
    run_live(args.device[0], args.emotion, args.strength, args.out, args.duration, args.model,
             report=lambda line: print(line, flush=True))
    return 0
