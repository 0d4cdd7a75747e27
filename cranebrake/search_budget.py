"""The budget of plan_stop's shaping-time searches under a limit, and the proof they call on the way.

Every search (the shortest-T scan, the time-optimal search) calls plan_stop's `progress` with each shaping
time it tries. Under a speed or rear limit a search for a stop that does not exist can go on for minutes.
`SearchBudget` wraps that `progress`: after PROOF_AFTER shaping times without an answer it runs the
impossible-stop proof (impossible_stop.py, with a rear limit) once and ends the search when it proves
that no shaped stop exists; beyond SEARCH_TRIALS shaping times it ends the search, saying that the budget
ran out and that nothing was proven. Counts, not seconds: the answer does not depend on the load. The core's plan assembly (cb_plan.c) counts the
same way, with PROOF_AFTER and SEARCH_TRIALS read from here at every call; `SearchBudget` serves the Python path
(plan._calculate_in_python).
"""
from __future__ import annotations

from .impossible_stop import no_shaped_stop
from .response import PlantState
from .rig import Rig

PROOF_AFTER = 32      # shaping times tried before the proof runs (one swing period of the scan; a feasible
                      # plan usually answers sooner, and then never pays for the proof's LP)
SEARCH_TRIALS = 2048  # shaping times one search may try (one scan of 20 periods tries 640; the time-optimal
                      # search under a limit scans up to three times when it finds nothing)


class SearchEnded(Exception):
    """The search was ended by its budget; `reason` says why (the proof, or the budget spent)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class SearchBudget:
    """plan_stop's `progress` for a search under a limit: calls `progress` (cancellation, a caller's own
    budget) first, then counts; raises SearchEnded when the proof holds or the budget is spent."""

    def __init__(self, rig: Rig, start: PlantState, limit: float, horizon: float, progress=None):
        self.rig, self.start, self.limit, self.horizon, self.progress = rig, start, limit, horizon, progress
        self.tried = 0
        self._proof = None   # the proof's reason ('' when not proven), once run

    def __call__(self, shaping_time: float) -> None:
        if self.progress:
            self.progress(shaping_time)
        self.tried += 1
        if self.tried == PROOF_AFTER and self.impossible():
            raise SearchEnded(self.impossible())
        if self.tried > SEARCH_TRIALS:
            tried = ("; the impossible-stop proof found no certificate either" if self._proof == "" else "")
            raise SearchEnded(f"search budget exhausted: {SEARCH_TRIALS} shaping times tried up to "
                              f"{shaping_time:.4g} s without meeting every limit{tried} (not proven that no "
                              f"stop exists)")

    def impossible(self) -> str:
        """The proof's reason that no shaped stop exists up to the horizon, run once; '' when not proven
        or without a rear limit (where the proof does not apply)."""
        if self._proof is None:
            self._proof = "" if self.rig.rear_limit is None else \
                no_shaped_stop(self.rig, self.start, self.limit, self.horizon)
        return self._proof


def silent_for(progress, reported):
    """`progress`, silent for the shaping times `reported` already (in their order): the Python path that takes
    over a search the core handed back reports only what the caller has not seen."""
    if not progress or not reported:
        return progress
    at = [0]

    def replay(T: float) -> None:
        if at[0] < len(reported) and reported[at[0]] == T:
            at[0] += 1
            return
        at[0] = len(reported)
        progress(T)
    return replay
