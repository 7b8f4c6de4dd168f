"""The ``emoglove`` console script: one subcommand per job, each a thin shell over library calls.

Exit status: 0 success, 2 bad input or usage (one line on stderr naming the file and the fault, no
traceback), 1 a fault of the program itself, 130 interrupted.
Each subcommand lives in ``emoglove.commands.<module>`` with ``add_arguments(parser)`` and
``run(args) -> int``; modules import their heavy dependencies inside ``run`` so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import NoReturn

from emoglove.logs import LONG_RUNNING, setup_logging
from glove_io.errors import BadInput

log = logging.getLogger("emoglove")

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


class UsageError(Exception):
    """A command line argparse refused; the message is the whole line to print."""


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr (``emoglove CMD: error: ... (see --help)``), exit status 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: error: {message} (see {self.prog} --help)")


#: what to install for a missing optional module (the pyproject extras)
EXTRAS = {"torch": "train", "onnx": "train", "onnxscript": "train", "bvhio": "dev"}


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="emoglove",
        description="Read a data glove, record sessions, and re-perform gestures with an emotion.",
    )
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(f"emoglove.commands.{module_name}")
        p = sub.add_parser(name, help=help_text, description=(module.__doc__ or help_text).strip())
        module.add_arguments(p)
        if name in LONG_RUNNING:
            where = "; default: emoglove-gui.log in the user's log folder" if name == "gui" else ""
            p.add_argument("--log-file", metavar="FILE", default=None,
                           help=f"also log to FILE (timestamps, thread names, full tracebacks){where}")
        p.set_defaults(_run=module.run)
    return parser


def _version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version

        return f"emoglove {version('emoglove')}"
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "emoglove (source)"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    try:
        # the GUI adds its own log file (in the user's log folder by default) once its arguments are checked
        log_file = None if args.command == "gui" else getattr(args, "log_file", None)
        setup_logging(log_file, command=args.command)
        return int(args._run(args) or 0)
    except BadInput as exc:
        log.info("%s: bad input: %s", args.command, exc)
        print(f"emoglove {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        extra = EXTRAS.get((exc.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"emoglove {args.command}: error: this command needs {exc.name}, which is not installed: "
              f"pip install 'emoglove[{extra}]'", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"emoglove {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception:  # a fault of the program: its traceback in the log file, and on stderr (exit 1)
        log.exception("%s failed", args.command)
        raise


if __name__ == "__main__":
    sys.exit(main())
