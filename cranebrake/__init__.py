"""cranebrake: shaped-input emergency braking for overhead cranes (Al-Fadhli, Alghanim, Khorshid 2025)."""
__version__ = "0.2.0"  # the package version (pyproject reads it; the FMUs carry it)

__all__ = ["__version__", "BrakingPlan", "EStopState", "Planner", "Rig", "StopRequest", "plan_stop"]
_LAZY = {"BrakingPlan": "plan", "Planner": "plan", "plan_stop": "plan", "StopRequest": "request", "EStopState": "rig",
         "Rig": "rig"}


def __getattr__(name: str):
    """The public names, imported on first use: `cranebrake --version` and `--help` load no solver
    (scipy, numpy)."""
    if name not in _LAZY:
        raise AttributeError(f"module 'cranebrake' has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
    globals()[name] = value
    return value
