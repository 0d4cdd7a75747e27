"""The status-code contract of the cranebrake FMUs, as data (FMI 2.0 names; `status_codes(3)`: FMI 3.0's).

One row per case: (case, what the call returns, what is logged). The FMUs' documentation/index.html
(cranebrake_fmi.fmu_docs) and docs/importing.md are written from these rows, so they cannot disagree.
The FMI 3.0 FMUs keep the same contract (fmu_src/runtime/fmu_instance.c is shared): the rows with FMI
3.0's names, the optional capabilities FMI 3.0 has, and one case FMI 2.0 does not have (nValues).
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

#: FMI 2.0 words -> FMI 3.0 words, applied to the rows and notes in this order
_FMI3_WORDS = (
    ("fmi2SetReal", "fmi3SetFloat64"),
    ("fmi2Instantiate fails", "fmi3InstantiateCoSimulation fails"),
    ("GUID mismatch", "instantiationToken mismatch, eventModeUsed"),
    ("bad resource location", "bad resourcePath"),
    ("(FMU state get/set/serialize, directional derivatives, input derivatives, asynchronous doStep)",
     "(FMU state get/set/serialize, directional and adjoint derivatives, output derivatives, event mode, clocks, "
     "configuration mode, model exchange and scheduled execution functions)"),
    ("FMI 2.0 §2.1.5 allows this: logging of errors is always on is a valid choice; fmi2SetDebugLogging controls "
     "categories", "as in the FMI 2.0 FMUs; fmi3SetDebugLogging controls categories"),
    ("fmi2", "fmi3"),
)
_FMI3_ONLY = (("nValues not equal to nValueReferences (every variable is a scalar)", "fmi3Error",
               "yes: function and both counts"),)


def _fmi3(text: str) -> str:
    for old, new in _FMI3_WORDS:
        text = text.replace(old, new)
    return text


def status_codes(fmi_version: int = 2) -> tuple:
    """The rows with the names of FMI `fmi_version` (2: STATUS_CODES)."""
    if fmi_version == 2:
        return STATUS_CODES
    rows = tuple(tuple(_fmi3(cell) for cell in row) for row in STATUS_CODES)
    return rows[:1] + _FMI3_ONLY + rows[1:]


def status_notes(fmi_version: int = 2) -> tuple:
    return STATUS_NOTES if fmi_version == 2 else tuple(_fmi3(note) for note in STATUS_NOTES)


def markdown_table() -> str:
    """The contract as a Markdown table followed by its notes (for docs/importing.md)."""
    rows = ["| " + " | ".join(HEADER) + " |", "|---|---|---|"]
    rows += ["| " + " | ".join(cells) + " |" for cells in STATUS_CODES]
    return "\n".join(rows) + "\n\n" + "\n".join(STATUS_NOTES) + "\n"
