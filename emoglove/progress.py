"""A progress bar for the commands that stream through a file (on a terminal only)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def file_progress(desc: str) -> Iterator[Callable[[float], None]]:
    """Yields ``update(fraction_read)``; the bar shows on stderr when it is a terminal, and is made on
    the first update so that bad input prints one clean line."""
    from tqdm import tqdm

    bars: list[tqdm] = []

    def update(fraction: float) -> None:
        if not bars:
            bars.append(tqdm(total=100, desc=desc, unit="%", leave=False, disable=None,
                             bar_format="{desc}: {percentage:3.0f}% |{bar}| {elapsed}<{remaining}"))
        bars[0].update(max(0, round(100 * fraction) - bars[0].n))

    try:
        yield update
    finally:
        for bar in bars:
            bar.close()
