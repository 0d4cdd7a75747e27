"""The one owner, per process, of the GIL switch interval that planning lowers (background.py).

`sys.setswitchinterval` is process-wide, but every planner FMU folder loads its own copy of this
package (under its own module name), and the installed `cranebrake` is one more. Each copy saving and
restoring the interval itself loses the host's value when jobs of two copies overlap (the second saves
the first one's lowered value and restores it last). So the first copy imported in a process publishes
one `Owner` in `sys.modules[NAME]` (atomically: `dict.setdefault`), and every copy uses that one: the
first job in flight anywhere saves the host's interval and lowers it, the last one to finish anywhere
restores it. The contract between copies is this name and `acquire()` / `release()`; a change to it
takes a new NAME.

A host that changes the interval itself while jobs are in flight keeps its own value: the last release
restores the saved one only if the interval is still the lowered value the owner set.
"""
from __future__ import annotations

import sys
import threading
import types

NAME = "_cranebrake_switch_interval_1"
FAST = 5e-5   # s, while a plan is in flight (CPython's default is 5e-3 s)


class Owner:
    """Counts the jobs in flight in this process (all copies); lowers the interval for the first,
    restores the host's for the last."""

    def __init__(self, fast: float = FAST):
        self.fast = fast
        self._lock = threading.Lock()
        self._jobs = 0
        self._saved: float | None = None    # the host's interval, while jobs are in flight
        self._lowered: float | None = None  # the interval as set (read back: CPython keeps whole µs)

    @property
    def jobs(self) -> int:
        with self._lock:
            return self._jobs

    def acquire(self) -> None:
        """A job is in flight: the first one saves the host's interval and lowers it to `fast`."""
        with self._lock:
            if self._jobs == 0:
                self._saved = sys.getswitchinterval()
                sys.setswitchinterval(min(self.fast, self._saved))
                self._lowered = sys.getswitchinterval()
            self._jobs += 1

    def release(self) -> None:
        """A job has finished: the last one restores the host's interval (unless the host set its own)."""
        with self._lock:
            if self._jobs == 0:
                raise ValueError("switch interval released with jobs = 0 in flight (more releases than acquires)")
            self._jobs -= 1
            if self._jobs == 0:
                if sys.getswitchinterval() == self._lowered:
                    sys.setswitchinterval(self._saved)
                self._saved = self._lowered = None


def _published() -> Owner:
    """The process's owner: the one in sys.modules[NAME], published now if no copy did so before."""
    module = types.ModuleType(NAME, "The process's one owner of the switch interval cranebrake's planning "
                                    "lowers (cranebrake/switch_interval.py); shared by every bundled copy")
    module.owner = Owner()
    return sys.modules.setdefault(NAME, module).owner


OWNER = _published()
