"""A small progress bar on stderr for runs longer than a second (no dependency)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Call with a fraction in [0, 1]; prints only once the run has lasted `delay` seconds, and
    redraws at most every `interval` seconds (and at the end), however often it is called."""

    def __init__(self, label: str, delay: float = 1.0, stream: TextIO | None = None, width: int = 30,
                 interval: float = 0.1):
        self.label, self.delay, self.width, self.interval = label, delay, width, interval
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.shown = False
        self.drawn = -float("inf")  # elapsed time of the last redraw

    def __call__(self, fraction: float) -> None:
        elapsed = time.perf_counter() - self.start
        if elapsed < self.delay and fraction < 1.0:
            return
        if elapsed < self.delay and not self.shown:
            return
        if fraction < 1.0 and elapsed - self.drawn < self.interval:
            return
        self.shown, self.drawn = True, elapsed
        filled = int(self.width * min(max(fraction, 0.0), 1.0))
        eta = elapsed / fraction - elapsed if fraction > 0 else float("nan")
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {100 * fraction:5.1f}% "
                          f"{elapsed:5.1f} s, {eta:4.1f} s left ")
        if fraction >= 1.0:
            self.stream.write("\n")
        self.stream.flush()
