"""The ``emoglove`` console script: one subcommand per job, each a thin shell over library calls.

Exit status: 0 success, 2 bad input or usage (one line on stderr naming the file and the fault, no
traceback), 1 a fault of the program itself, 130 interrupted.
Each subcommand lives in ``emoglove.commands.<module>`` with ``add_arguments(parser)`` and
``run(args) -> int``; modules import their heavy dependencies inside ``run`` so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from glove_io.errors import BadInput

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "devices": ("devices", "list serial ports, HID devices and simulators"),
    "record": ("record", "record a device to MCAP until Ctrl-C or --duration"),
    "replay": ("replay", "play a recording through the pipeline and print stats"),
    "convert": ("convert", "convert between .mcap, .csv and .bvh (by extension)"),
    "simulate": ("simulate", "write a simulated glove performance to .mcap or .csv"),
    "corpus": ("corpus", "build or plot the synthetic emotional hand-motion corpus"),
    "keyframes": ("keyframes", "reconstruction error against keyframe count k, per action"),
    "transfer": ("transfer", "re-perform every gesture in a file (or folder) with an emotion"),
    "run": ("run", "the live pipeline, headless"),
    "gui": ("gui", "the desktop app (default device: the simulated glove)"),
    "train": ("train", "train the hand StarGAN and export it to ONNX"),
    "evaluate": ("evaluate", "evaluate a hand model (leave-one-action-out) against baselines"),
    "body": ("body", "full-body emotion transfer on BVH (transfer, train, evaluate)"),
    "serve": ("serve", "serve the simulated glove's byte stream on a pty or a loopback TCP port"),
    "calibrate": ("calibrate", "calibrate a glove for one user (four held poses) and save a profile"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="emoglove",
        description="Read a data glove, record sessions, and re-perform gestures with an emotion.",
    )
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(f"emoglove.commands.{module_name}")
        p = sub.add_parser(name, help=help_text, description=(module.__doc__ or help_text).strip())
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _version() -> str:
    try:
        from importlib.metadata import version

        return f"emoglove {version('emoglove')}"
    except Exception:  # running from a source tree that is not installed
        return "emoglove (source)"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except BadInput as exc:
        print(f"emoglove {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"emoglove {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
