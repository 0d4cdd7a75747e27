"""The payload's largest excursion in a co-simulation, including between communication points.

A master sees the plant only at communication points t_k, and with a long step the payload's farthest
point falls between them (`cosim --step 1` used to report 0). Over each step the plant holds a_cmd[k]
(zero-order hold), so for the linear plant the motion inside the step follows exactly from the state the
plant reported at t_k (u, u', θ, θ') and that command: the library's closed-form response
(`cranebrake.response.PiecewiseInput`) of the recorded command from the state at the e-stop, and its
exact maximum (`cranebrake.extrema.max_position`). For the nonlinear plant there is no closed form: the
excursion is the sampled one, and it is flagged as unchecked between steps when the step exceeds a tenth
of the swing period (a quarter swing then spans fewer than 2.5 steps).
"""
from __future__ import annotations

import math

import numpy as np

from cranebrake import extrema
from cranebrake.response import PiecewiseInput, PlantState

UNDERSAMPLED_FRACTION = 0.1   # step > this fraction of the swing period: samples may miss the peak
ABOVE_LIMIT_TOL = 1e-9        # m (and relative to X): rounding allowed before an excursion counts as above X


def payload_excursion(result) -> dict:
    """{payload_max_excursion, excursion_within_steps, excursion_between_steps_unchecked} of a CosimResult:
    the farthest payload position after the e-stop minus the trolley's position at the plan start (the
    origin of the planner's X), in the direction of travel; within steps (exact) for the linear plant,
    else at the communication points."""
    s = result.scenario
    k_e, d = result.estop_index, result.direction
    origin = float(result.x_trolley[result.plan_start_index])
    sampled = float(np.max(d * (result.x_payload[k_e:] - origin)))
    period = 2.0 * math.pi / s.omega
    if s.nonlinear or len(result.t) - k_e < 2:
        return {"payload_max_excursion": sampled, "excursion_within_steps": False,
                "excursion_between_steps_unchecked": bool(s.nonlinear and s.step > UNDERSAMPLED_FRACTION * period)}
    start = PlantState(d * float(result.x_trolley[k_e]), d * float(result.v_trolley[k_e]),
                       d * complex(float(result.dtheta[k_e]), s.omega * float(result.theta[k_e])))
    t = np.asarray(result.t[k_e:], float) - float(result.t[k_e])
    commands = d * np.asarray(result.a_cmd[k_e:-1], float)[:, None]
    response = PiecewiseInput(t, commands, s.omega, s.length, start)
    inside, _ = extrema.max_position(response, period, "payload")
    exact = float(max(inside - d * origin, sampled))
    return {"payload_max_excursion": exact, "excursion_within_steps": True,
            "excursion_between_steps_unchecked": False}


def above_limit(excursion: float, limit: float) -> bool:
    """True when the payload went beyond the safety limit X (both in m, direction of travel)."""
    return bool(excursion > limit + ABOVE_LIMIT_TOL * max(1.0, abs(limit)))
