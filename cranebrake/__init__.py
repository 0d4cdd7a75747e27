"""cranebrake: shaped-input emergency braking for overhead cranes (Al-Fadhli, Alghanim, Khorshid 2025)."""
from .plan import BrakingPlan, plan_stop
from .rig import EStopState, Rig

__all__ = ["BrakingPlan", "EStopState", "Rig", "plan_stop"]
