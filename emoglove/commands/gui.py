"""The desktop app: live and transferred hand side by side, emotion control, recording, live plots.

With no --device it opens the simulated glove (sim://) with the shipped model. --screenshot saves a
PNG of the whole window after --after seconds and quits (for docs and tests).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from glove_io.errors import BadInput


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", metavar="URL", default=None,
                        help="device URL (default: the last one used, else sim://)")
    parser.add_argument("--model", metavar="M.onnx", default=None, help="transfer model (default: shipped)")
    parser.add_argument("--screenshot", metavar="PNG", default=None,
                        help="save a screenshot of the window after --after seconds, then quit")
    parser.add_argument("--after", metavar="S", type=float, default=6.0,
                        help="seconds before the screenshot (default 6)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing screenshot file")


def check_arguments(args: argparse.Namespace) -> None:
    """Raise BadInput for what can be checked before a window opens."""
    from glove_io.device import parse_device_url

    if args.device is not None:
        parse_device_url(args.device)
    if args.model is not None and not Path(args.model).is_file():
        raise BadInput(f"{args.model}: model file not found")
    if args.screenshot is not None:
        from emoglove.paths import output_file

        args.screenshot = str(output_file(args.screenshot, overwrite=args.overwrite, suffixes=(".png",)))
        if args.after <= 0:
            raise BadInput(f"--after {args.after}: must be a positive number of seconds")
    on_x_or_wayland = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if not on_x_or_wayland and not os.environ.get("QT_QPA_PLATFORM"):
        raise BadInput("no display (DISPLAY is not set): run on a desktop or under `xvfb-run -a emoglove gui`"
                       )


def run(args: argparse.Namespace) -> int:
    check_arguments(args)
    from emoglove.logs import default_log_dir, setup_logging
    from gui.app import run_gui

    setup_logging(getattr(args, "log_file", None) or default_log_dir() / "emoglove-gui.log")

    return run_gui(args.device, screenshot=args.screenshot, after_s=args.after, model_path=args.model)
