"""Program output shared by every command line (the library's and the FMI layer's): the one JSON object
on stdout, with non-finite numbers as null."""
from __future__ import annotations

import json
import math

__all__ = ["json_safe", "emit_json"]


def json_safe(value):
    """JSON-safe: non-finite floats become null (in dicts and lists too)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    return value


def emit_json(obj) -> None:
    """The one JSON object on stdout (non-finite numbers as null)."""
    print(json.dumps(json_safe(obj)))
