"""Progress on stderr for work that may take seconds (a plan's shortest-shaping-time search).

`Progress` is the `progress` callback of `plan_stop` (called with each shaping time T tried). Nothing is
shown for work that ends within `after` seconds; after that a ticker thread writes the elapsed time and
the last T tried every `every` seconds (one updated line on a terminal, one line per tick otherwise),
so even a long single trial shows that the program is alive.

The environment variable ``CRANEBRAKE_PROGRESS_AFTER`` (seconds, default 1) overrides `after` for the
command line: 0 shows progress for every plan, a large value silences it.
"""
from __future__ import annotations

import os
import sys
import threading
import time


class Progress:
    """Context manager and callback: ``with Progress("planning") as p: plan_stop(..., progress=p)``."""

    def __init__(self, what: str, stream=None, after: float | None = None, every: float = 0.5):
        if after is None:
            after = _after_from_environment()
        self.what, self.stream, self.after, self.every = what, stream or sys.stderr, after, every
        self.tried, self.last = 0, None
        self.shown = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._tick, daemon=True)
        self._t0 = time.perf_counter()

    def __call__(self, shaping_time: float) -> None:
        self.tried += 1
        self.last = shaping_time

    def _line(self) -> str:
        elapsed = time.perf_counter() - self._t0
        last = "" if self.last is None else f", last shaping time tried T = {self.last:.4g} s"
        return f"{self.what}: {elapsed:.1f} s, {self.tried} shaping times tried{last}"

    def _tick(self) -> None:
        if self._stop.wait(self.after):
            return
        tty = getattr(self.stream, "isatty", lambda: False)()
        while True:
            self.shown = True
            self.stream.write(("\r" + self._line() + "\033[K") if tty else self._line() + "\n")
            self.stream.flush()
            if self._stop.wait(self.every if tty else max(self.every, 1.0)):
                break
        if tty:
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> "Progress":
        self._t0 = time.perf_counter()
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        if self.shown:
            self.stream.write(f"{self.what}: done in {time.perf_counter() - self._t0:.1f} s\n")
            self.stream.flush()


def _after_from_environment(default: float = 1.0) -> float:
    """Seconds of silence before progress shows: ``CRANEBRAKE_PROGRESS_AFTER`` if it is a number ≥ 0."""
    text = os.environ.get("CRANEBRAKE_PROGRESS_AFTER")
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"CRANEBRAKE_PROGRESS_AFTER = {text!r} is not a number of seconds") from None
    if not value >= 0:
        raise ValueError(f"CRANEBRAKE_PROGRESS_AFTER = {text!r} must be ≥ 0 seconds")
    return value
