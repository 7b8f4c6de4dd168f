"""Running the command line as a user does: ``python -m emoglove ...`` in a child process."""

from __future__ import annotations

import subprocess
import sys


def emoglove(*args, timeout: float = 180, env: dict | None = None,
             cwd=None) -> subprocess.CompletedProcess:
    """``emoglove ARGS`` (each argument turned to text), its output captured as text."""
    return subprocess.run([sys.executable, "-m", "emoglove", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=cwd)
