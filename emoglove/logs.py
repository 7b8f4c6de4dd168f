"""Logging for the command line and the GUI, set up in one place.

Modules log to their own ``logging.getLogger(__name__)``; this module decides where it goes:

- the console (stderr) gets warnings and errors as one line each, without tracebacks, so a command's
  own output and its one-line errors stay readable;
- a log file (``--log-file`` on the long-running commands; the GUI always writes one in the user's log
  folder, :func:`default_log_dir`) gets everything from INFO up with timestamps, thread names and full
  tracebacks. It rotates at 5 MB, keeping three old files.
"""

from __future__ import annotations

import logging
import logging.handlers
import os
import sys
from pathlib import Path

from glove_io.errors import BadInput

#: the subcommands that take --log-file (they run for a long time or unattended)
LONG_RUNNING = ("run", "record", "serve", "gui", "replay")

_FILE_FORMAT = "%(asctime)s %(levelname)-7s %(threadName)s %(name)s: %(message)s"
_OURS = "_emoglove_handler"  # marks the handlers this module installed (replaced on the next call)


class _OneLine(logging.Formatter):
    """``emoglove CMD: warning: message``, as the command's own lines; a traceback is left to the log file."""

    def __init__(self, command: str = "") -> None:
        super().__init__()
        self._prefix = f"emoglove {command}".strip()

    def format(self, record: logging.LogRecord) -> str:
        return f"{self._prefix}: {record.levelname.lower()}: {record.getMessage()}".splitlines()[0]


def default_log_dir() -> Path:
    """The user's log folder for emoglove: ``$XDG_STATE_HOME/emoglove`` (default ``~/.local/state``) on
    Linux, ``~/Library/Logs/emoglove`` on macOS, ``%LOCALAPPDATA%\\emoglove\\Logs`` on Windows."""
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local")) / "emoglove" / "Logs"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Logs" / "emoglove"
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "emoglove"


def setup_logging(log_file: str | os.PathLike | None = None, *, console_level: int = logging.WARNING,
                  file_level: int = logging.INFO, command: str = "") -> Path | None:
    """Route the ``logging`` records (see the module docstring); returns the log file's path, if any.
    BadInput naming the file when it cannot be written. Calling it again replaces what it set up."""
    root = logging.getLogger()
    for handler in [h for h in root.handlers if getattr(h, _OURS, False)]:
        root.removeHandler(handler)
        handler.close()
    console = logging.StreamHandler(sys.stderr)
    console.setLevel(console_level)
    console.setFormatter(_OneLine(command))
    setattr(console, _OURS, True)
    root.addHandler(console)
    path = None
    level = console_level
    if log_file is not None:
        path = Path(log_file).expanduser()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            handler = logging.handlers.RotatingFileHandler(path, maxBytes=5 << 20, backupCount=3,
                                                           encoding="utf-8")
        except OSError as exc:
            raise BadInput(f"{path}: cannot write the log file: {exc.strerror or exc}") from None
        handler.setLevel(file_level)
        handler.setFormatter(logging.Formatter(_FILE_FORMAT))
        setattr(handler, _OURS, True)
        root.addHandler(handler)
        level = min(level, file_level)
    root.setLevel(level)
    return path
