"""cranebrake: shaped-input emergency braking for overhead cranes (Al-Fadhli, Alghanim, Khorshid 2025)."""
__version__ = "0.1.0"  # the package version (pyproject reads it; the FMUs carry it)

from .plan import BrakingPlan, Planner, plan_stop
from .request import StopRequest
from .rig import EStopState, Rig

__all__ = ["__version__", "BrakingPlan", "EStopState", "Planner", "Rig", "StopRequest", "plan_stop"]
