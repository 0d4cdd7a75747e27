"""The FMI 2.0 status-code contract of the cranebrake FMUs, as data.

One row per case: (case, what the call returns, what is logged). The FMUs' documentation/index.html
(cranebrake_fmi.fmu_docs) and docs/importing.md are written from these rows, so they cannot disagree.
"""
from __future__ import annotations

STATUS_CODES = (
    ("success", "fmi2OK", "-"),
    ("unknown value reference, or a value reference of another type (e.g. fmi2SetReal on the Boolean "
     "`e_stop`)", "fmi2Error", "yes: function, value reference, why"),
    ("setting a variable that may not be set now (an output; a fixed parameter after initialization)",
     "fmi2Error", "yes"),
    ("a call in the wrong state (fmi2DoStep before fmi2ExitInitializationMode, fmi2EnterInitializationMode "
     "twice, ...)", "fmi2Error", "yes: the call and the state"),
    ("NaN / inf / out-of-[min,max] parameter (checked when set, and at fmi2ExitInitializationMode)",
     "fmi2Error", "yes: variable name and value"),
    ("NaN / inf / out-of-range input value (checked when set)", "fmi2Error, value not taken",
     "yes: variable name and value"),
    ("communication step size not finite or <= 0", "fmi2Error, state unchanged", "yes"),
    ("an optional capability the FMU does not declare (FMU state get/set/serialize, directional derivatives, "
     "input derivatives, asynchronous doStep)", "fmi2Error", "yes"),
    ("the embedded Python runtime itself is broken (an exception the glue did not expect)", "fmi2Fatal", "yes"),
    ("fmi2Instantiate fails (no Python found, wrong Python version, numpy/scipy missing, bad resource "
     "location, GUID mismatch)", "NULL", "always: logger callback AND stderr, whatever loggingOn is"),
    ("fmi2Terminate / fmi2FreeInstance / fmi2Reset", "fmi2OK (Reset returns to the instantiated state with "
     "start values)", "-"),
)

STATUS_NOTES = (
    "Outputs are never NaN: a failed call leaves them at their last valid values.",
    "Error messages (status error/fatal) go to the logger whatever loggingOn is; loggingOn only gates "
    "info/debug messages (FMI 2.0 §2.1.5 allows this: logging of errors is always on is a valid choice; "
    "fmi2SetDebugLogging controls categories).",
)

HEADER = ("case", "returns", "logged")


def markdown_table() -> str:
    """The contract as a Markdown table followed by its notes (for docs/importing.md)."""
    rows = ["| " + " | ".join(HEADER) + " |", "|---|---|---|"]
    rows += ["| " + " | ".join(cells) + " |" for cells in STATUS_CODES]
    return "\n".join(rows) + "\n\n" + "\n".join(STATUS_NOTES) + "\n"
