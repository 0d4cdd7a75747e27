"""The C core (cranebrake/core/), loaded with ctypes from the shared library the package's build puts next to
this module (cranebrake/_cbcore*.so); its functions' signatures declared once here."""
from __future__ import annotations

import ctypes
import importlib.machinery
import importlib.resources
from pathlib import Path

REASON_SIZE = 160  # cb_status.h: CB_REASON_SIZE
OK, EINVAL, ENOSPACE, EFAIL = 0, 1, 2, 3  # cb_status
RESPONSE_FIELDS = 7  # cb_response.h: CB_RESPONSE_FIELDS
PLANT_OUTPUTS = 6  # cb_plant.h: CB_PLANT_OUTPUTS
PROOF_TEXT_SIZE = 512  # cb_proof.h: CB_PROOF_TEXT_SIZE

_p = ctypes.c_void_p  # (array addresses: numpy's .ctypes.data)


class LpProblem(ctypes.Structure):
    _fields_ = [("m", ctypes.c_int), ("n", ctypes.c_int), ("k", ctypes.c_int), ("c", _p), ("G", _p), ("h", _p),
                ("A", _p), ("b", _p)]


class LpBases(ctypes.Structure):
    _fields_ = [("count", ctypes.c_int), ("start", _p), ("rows", _p)]


class LpResult(ctypes.Structure):
    _fields_ = [("status", ctypes.c_int), ("pivots", ctypes.c_int), ("basis_size", ctypes.c_int), ("x", _p),
                ("basis", _p), ("preconditioned", ctypes.c_int)]


class LpbProblem(ctypes.Structure):  # cb_lp_bounded.h: cb_lpb_problem
    _fields_ = [("m", ctypes.c_int), ("n", ctypes.c_int), ("k", ctypes.c_int)] + \
               [(name, _p) for name in ("c", "G", "h", "A", "b", "lower", "upper")]


class LpbResult(ctypes.Structure):  # cb_lp_bounded.h: cb_lpb_result
    _fields_ = [("status", ctypes.c_int), ("iterations", ctypes.c_int), ("flips", ctypes.c_int),
                ("objective", ctypes.c_double)] + [(name, _p) for name in ("x", "lam", "nu", "reduced")]


class Response(ctypes.Structure):
    _fields_ = [("segments", ctypes.c_int), ("order", ctypes.c_int), ("omega", ctypes.c_double),
                ("length", ctypes.c_double), ("breaks", _p), ("coefficients", _p), ("u", _p), ("v", _p), ("z", _p)]


class Plant(ctypes.Structure):
    """cb_plant.h's cb_plant (its layout: tests/unit/test_core_plant.py checks it against the C compiler's)."""
    _fields_ = [("length", ctypes.c_double), ("gravity", ctypes.c_double), ("damping", ctypes.c_double),
                ("nonlinear", ctypes.c_int), ("x", ctypes.c_double), ("v", ctypes.c_double),
                ("theta", ctypes.c_double), ("dtheta", ctypes.c_double), ("time", ctypes.c_double),
                ("rows_h", ctypes.c_double), ("rows", ctypes.c_double * 20),
                ("outputs", ctypes.c_double * PLANT_OUTPUTS)]


class Basis(ctypes.Structure):  # cb_bases.h: cb_basis
    _fields_ = [("size", ctypes.c_int), ("segments", ctypes.c_int), ("order", ctypes.c_int), ("breaks", _p),
                ("columns", _p)]


class LimitProblem(ctypes.Structure):  # cb_limit_rows.h: cb_limit_problem
    _fields_ = [("omega", ctypes.c_double), ("length", ctypes.c_double), ("u", ctypes.c_double),
                ("v", ctypes.c_double), ("z", ctypes.c_double * 2), ("limit", ctypes.c_double),
                ("a_eff", ctypes.c_double), ("has_v_max", ctypes.c_int), ("has_rear", ctypes.c_int),
                ("v_max", ctypes.c_double), ("rear", ctypes.c_double)]


class Rig(ctypes.Structure):  # cb_braking.h: cb_rig (math.inf: no v_max, no rear limit)
    _fields_ = [("length", ctypes.c_double), ("a_max", ctypes.c_double), ("gravity", ctypes.c_double),
                ("v_max", ctypes.c_double), ("rear_limit", ctypes.c_double)]


class State(ctypes.Structure):  # cb_braking.h: cb_state
    _fields_ = [("u", ctypes.c_double), ("v", ctypes.c_double), ("z", ctypes.c_double * 2)]


class Stage(ctypes.Structure):  # cb_braking.h: cb_stage
    _fields_ = [("alpha", ctypes.c_double), ("duration", ctypes.c_double), ("safety_limit", ctypes.c_double),
                ("start", State), ("end", State), ("duration_applied", ctypes.c_double), ("limited", ctypes.c_int),
                ("segments", ctypes.c_int), ("breaks", _p), ("levels", _p)]


class RobustBand(ctypes.Structure):  # cb_robust.h: cb_robust_band
    _fields_ = [(name, ctypes.c_double) for name in ("length", "gravity", "a_max", "tolerance", "angle", "rate",
                                                      "braking_time", "allowed")] + \
               [("pieces", ctypes.c_int), ("breaks", _p), ("levels", _p)]


class Check(ctypes.Structure):  # cb_shaping.h: cb_check
    _fields_ = [(name, ctypes.c_double) for name in ("peak", "t_peak", "overshoot", "t_overshoot", "speed_over",
                                                      "t_speed", "rear_over", "t_rear")] + \
               [(name, ctypes.c_int) for name in ("extrema", "peaks", "payload_peaks", "beyond")]


class ProblemParams(ctypes.Structure):  # cb_problem.h: cb_problem_params
    _fields_ = [("limits", LimitProblem), ("a_max", ctypes.c_double), ("period", ctypes.c_double),
                ("family", ctypes.c_int), ("n", ctypes.c_int), ("cycle", ctypes.c_double),
                ("time_tol", ctypes.c_double), ("monotone", ctypes.c_int), ("has_band", ctypes.c_int),
                ("band", RobustBand)]


class ProblemCapacity(ctypes.Structure):  # cb_problem.h: cb_problem_capacity_t
    _fields_ = [("t_cap", ctypes.c_double)] + [(name, ctypes.c_int) for name in ("n", "segments", "order")] + \
               [("growth", ctypes.c_double)] + \
               [(name, ctypes.c_int) for name in ("peaks", "extrema", "beyond", "hint_pos", "hint_acc", "pos", "acc",
                                                  "rows")] + [("lp_bytes", ctypes.c_size_t)] + \
               [(name, ctypes.c_int) for name in ("band_rows", "band_pieces")]


SHAPING_REASON_SIZE = 384  # cb_problem.h: CB_SHAPING_REASON_SIZE


class Trial(ctypes.Structure):  # cb_problem.h: cb_trial
    _fields_ = [("T", ctypes.c_double), ("peak", ctypes.c_double), ("margin", ctypes.c_double),
                ("feasible", ctypes.c_int), ("has_p", ctypes.c_int), ("p", ctypes.POINTER(ctypes.c_double)),
                ("reason", ctypes.c_char * SHAPING_REASON_SIZE)]


class ProblemStats(ctypes.Structure):  # cb_problem.h: cb_problem_counters
    _fields_ = [("lp_solves", ctypes.c_long), ("lp_failures", ctypes.c_long), ("lp_warm_failures", ctypes.c_long),
                ("max_pivots", ctypes.c_int),
                ("struct_size", ctypes.c_size_t)]


PROGRESS = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double)  # cb_search.h: cb_progress
PLAN_LOG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p)  # cb_planner.h: cb_plan_log_fn
PLAN_TEXT_SIZE = 512  # cb_plan.h: CB_PLAN_TEXT_SIZE
MAX_INPUTS = 64  # cb_plan.h: CB_MAX_INPUTS


class Request(ctypes.Structure):  # cb_plan.h: cb_request (NaN: no shaping time, the default max shaping time)
    _fields_ = [("rig", Rig), ("speed", ctypes.c_double), ("angle", ctypes.c_double), ("rate", ctypes.c_double),
                ("family", ctypes.c_int), ("inputs", ctypes.c_int)] + \
               [(name, ctypes.c_double) for name in ("shaping_time", "max_shaping_time", "cycle_time", "robust")]


class Plan(ctypes.Structure):  # cb_plan.h: cb_plan
    _fields_ = [(name, ctypes.c_int) for name in ("feasible", "direction", "family", "inputs", "has_stage")] + \
               [(name, ctypes.c_double) for name in ("alpha", "braking_time", "safety_limit", "shaping_time",
                                                      "cycle_time", "robust")] + \
               [("segments", ctypes.c_int), ("order", ctypes.c_int), ("breaks", ctypes.POINTER(ctypes.c_double)),
                ("coefficients", ctypes.POINTER(ctypes.c_double)), ("capacity_segments", ctypes.c_int),
                ("capacity_order", ctypes.c_int), ("n_inputs", ctypes.c_int),
                ("inputs_values", ctypes.c_double * MAX_INPUTS)] + \
               [(name, ctypes.c_char * PLAN_TEXT_SIZE) for name in ("name", "reason", "note")]


class PlannerLimits(ctypes.Structure):  # cb_planner.h: cb_planner_limits
    _fields_ = [("rig", Rig), ("max_inputs", ctypes.c_int)] + \
               [(name, ctypes.c_double) for name in ("max_shaping_time", "max_speed", "min_cycle")] + \
               [(name, ctypes.c_int) for name in ("robust", "budget_set", "proof_after", "search_trials",
                                                  "fallback_trials")]


class FallbackResult(ctypes.Structure):  # cb_planner.h: cb_fallback_result
    _fields_ = [(name, ctypes.c_int) for name in ("requested_feasible", "family", "inputs", "has_limit_plan")] + \
               [("limit_plan", Plan)]


class BangBangProblem(ctypes.Structure):  # cb_bang_bang.h: cb_bang_bang_problem
    _fields_ = [(name, ctypes.c_double) for name in ("omega", "period", "length", "a_max", "v")] + \
               [("z", ctypes.c_double * 2)]


class BangBangResult(ctypes.Structure):  # cb_bang_bang.h: cb_bang_bang_result
    _fields_ = [(name, ctypes.c_int) for name in ("found", "arcs", "sigma", "switches", "iterations")] + \
               [(name, ctypes.c_double) for name in ("T", "residual")] + \
               [("x", ctypes.c_double * 3), ("why", ctypes.c_char * REASON_SIZE)]


FULL_DECELERATION = 0  # cb_plan.h: CB_FULL_DECELERATION
DRIVE, BRAKING, REST = 0, 1, 2  # cb_controller.h: CB_DRIVE, CB_BRAKING, CB_REST


class Measurement(ctypes.Structure):  # cb_controller.h: cb_measurement
    _fields_ = [("e_stop", ctypes.c_int)] + [(name, ctypes.c_double) for name in ("a_ref", "v_trolley", "theta",
                                                                                   "dtheta")]


class PlanJob(ctypes.Structure):  # cb_controller.h: cb_plan_job
    _fields_ = [(name, ctypes.c_double) for name in ("speed", "angle", "rate", "cycle")] + \
               [("direction", ctypes.c_int), ("stage", Stage), ("seen", ctypes.c_double),
                ("origin", ctypes.c_double), ("submitted", ctypes.c_int), ("slot", ctypes.c_int)]


PLAN_PROVIDER = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(PlanJob), ctypes.POINTER(Plan),
                                 ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int),
                                 ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_double), ctypes.c_void_p,
                                 ctypes.c_size_t)  # cb_controller.h: cb_plan_provider
LOG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p)  # cb_controller.h: cb_log_fn


class ControllerConfig(ctypes.Structure):  # cb_controller.h: cb_controller_config
    _fields_ = [("rig", Rig), ("family", ctypes.c_int), ("inputs", ctypes.c_int),
                ("family_name", ctypes.c_char * 32), ("cycle_time", ctypes.c_double), ("lazy", ctypes.c_int),
                ("provider", PLAN_PROVIDER), ("provider_ctx", _p), ("log", LOG), ("log_ctx", _p)]


class ControllerCapacity(ctypes.Structure):  # cb_controller.h: cb_controller_capacity
    _fields_ = [("max_segments", ctypes.c_int), ("max_order", ctypes.c_int), ("max_coefficients", ctypes.c_long),
                ("braking_work", ctypes.c_size_t)]


class Window(ctypes.Structure):  # cb_controller.h: cb_window
    _fields_ = [("valid", ctypes.c_int), ("direction", ctypes.c_int), ("stage", Stage)] + \
               [(name, ctypes.c_double) for name in ("length", "eps", "command", "safety_limit")]


class ControllerOutputs(ctypes.Structure):  # cb_controller.h: cb_controller_outputs
    _fields_ = [("command", ctypes.c_double)] + [(name, ctypes.c_int) for name in ("mode", "braking", "planning")] + \
               [(name, ctypes.c_double) for name in ("stop_time", "safety_limit")] + \
               [(name, ctypes.c_int) for name in ("feasible", "fallback", "running_family", "running_inputs")] + \
               [(name, ctypes.c_double) for name in ("residual_swing", "origin", "seen", "pending")] + \
               [("has_state", ctypes.c_int)] + [(name, ctypes.c_double) for name in ("speed", "angle", "rate")] + \
               [(name, ctypes.c_int) for name in ("plan_slot", "request", "job")] + [("braking_work_needed", ctypes.c_size_t)]


class OptimalResult(ctypes.Structure):  # cb_optimal.h: cb_optimal_result
    _fields_ = [(name, ctypes.c_int) for name in ("feasible", "pending", "exact")] + \
               [(name, ctypes.c_double) for name in ("T", "peak")] + [("pieces", ctypes.c_int)] + \
               [(name, ctypes.POINTER(ctypes.c_double)) for name in ("breaks", "levels")] + \
               [("t_guess", ctypes.c_double)] + [(name, ctypes.c_int) for name in ("first", "last", "solves")] + \
               [(name, ctypes.c_char * PLAN_TEXT_SIZE) for name in ("reason", "note")]


def library_path(here: Path | None = None) -> Path:
    """The built core in `here` (default: this package's folder, as package data); RuntimeError when the
    package was installed without it."""
    here = Path(str(importlib.resources.files(__package__))) if here is None else here
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"_cbcore{suffix}"
        if path.is_file():
            return path
    raise RuntimeError(f"cranebrake's C core (_cbcore*.so) is not built in {here}: reinstall the package with a "
                       "C compiler present (`pip install -e .` or `make .venv/.installed`)")


def _load() -> ctypes.CDLL:
    lib = ctypes.CDLL(str(library_path()))
    lib.cb_lp_workspace_size.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
    lib.cb_lp_workspace_size.restype = ctypes.c_size_t
    lib.cb_lp_solve.argtypes = [ctypes.POINTER(LpProblem), ctypes.POINTER(LpBases), ctypes.c_int, ctypes.c_void_p,
                                ctypes.c_size_t, ctypes.POINTER(LpResult), ctypes.c_char_p, ctypes.c_size_t]
    lib.cb_lp_solve.restype = ctypes.c_int
    i, d, sz, r = ctypes.c_int, ctypes.c_double, ctypes.c_size_t, ctypes.POINTER(Response)
    plant = ctypes.POINTER(Plant)
    bp, lp, band = ctypes.POINTER(Basis), ctypes.POINTER(LimitProblem), ctypes.POINTER(RobustBand)
    rig, state, stage = ctypes.POINTER(Rig), ctypes.POINTER(State), ctypes.POINTER(Stage)
    params, capacity = ctypes.POINTER(ProblemParams), ctypes.POINTER(ProblemCapacity)
    trial = ctypes.POINTER(Trial)
    bb, bbr = ctypes.POINTER(BangBangProblem), ctypes.POINTER(BangBangResult)
    declare = {  # name: argument types (every one returns a cb_status unless listed in `void` or `returns`)
        "cb_response_propagate": [r, _p, sz],
        "cb_response_at_one": [r, d, _p],
        "cb_response_at": [r, i, _p, _p, _p, sz],
        "cb_evolve": [d, d, d, d, _p, _p, i, d, _p],
        "cb_swing_moments": [i, i, _p, _p, _p, _p, sz],
        "cb_unit_responses": [i, i, _p, d, d, i, _p, _p, _p, _p, _p, sz],
        "cb_dense_times": [i, _p, d, i, i, _p, _p, _p, sz],
        "cb_roots_inside": [_p, i, d, _p],
        "cb_position_peaks": [r, d, i, i, _p, _p, _p, _p, sz],
        "cb_acceleration_extrema": [r, _p, _p, _p, _p, sz],
        "cb_velocity_extrema": [r, _p, _p, sz],
        "cb_expm": [_p, i, _p, sz, _p, _p, sz],
        "cb_plant_init": [plant, d, d, d, i, d, d, d, d, _p, sz],
        "cb_plant_advance": [plant, d, d, _p, sz],
        "cb_plant_outputs": [plant, _p],
        "cb_basis_shape": [i, d, i, d, _p, _p, _p, sz],
        "cb_basis_fill": [i, d, i, d, _p, _p, _p, sz],
        "cb_basis_values": [bp, i, _p, _p, _p, sz],
        "cb_basis_command": [bp, _p, _p, _p, sz],
        "cb_snap_to_grid": [d, d],
        "cb_complex_times_real": [i, i, i, _p, _p, _p, _p, sz],
        "cb_swing_moments_of": [bp, i, _p, _p, _p, sz],
        "cb_velocity_moments_of": [bp, _p, _p, sz],
        "cb_condition_matrix": [bp, d, _p, _p, sz],
        "cb_condition_rhs": [d, d, _p, _p],
        "cb_limit_rows_layout": [lp, i, i, i, _p, _p],
        "cb_limit_rows": [lp, bp, i, _p, i, _p, i, _p, _p, d, _p, sz, _p, _p, _p, _p, sz],
        "cb_row_keys": [i, _p, _p, _p, i, _p, _p, _p, _p, _p, sz],
        "cb_match_rows": [i, _p, _p, _p, i, _p, _p, _p, _p, _p, sz],
        "cb_alpha_minus_sin": [d],
        "cb_solve_alpha": [d, _p, _p, sz],
        "cb_decelerated": [rig, state, d, _p],
        "cb_braking_stage": [rig, d, d, d, stage, _p, sz],
        "cb_velocity_profile": [rig, d, d, _p, _p],
        "cb_sampled_profile": [i, _p, _p, d, d, d, i, _p, _p, _p, _p, sz],
        "cb_farthest_time": [r, d, d, _p, _p, sz],
        "cb_braking_work_size": [rig, state, d],
        "cb_limited_braking": [rig, state, d, _p, sz, stage, _p, sz],
        "cb_apply_braking": [rig, d, d, d, d, _p, sz, stage, _p, sz],
        "cb_braking_lowest": [rig, state, i, _p, _p, _p, sz, _p, _p, sz],
        "cb_shortest_time_bound": [d, _p, d, d, _p, _p, sz],
        "cb_rear_overshoot": [r, d, d, _p, sz, _p],
        "cb_shaping_check": [lp, bp, _p, d, d, _p, sz, i, _p, _p, _p, ctypes.POINTER(Check)],
        "cb_robust_work_size": [i, i],
        "cb_proof_cells": [rig, d],
        "cb_proof_rows_count": [rig, i],
        "cb_proof_work_size": [rig, d],
        "cb_proof_rows": [rig, state, d, i, _p, _p, _p, _p, _p, _p, sz],
        "cb_proof_abs_integral_bound": [i, _p, _p, _p, i, _p, _p, d, _p, sz, _p, _p, sz],
        "cb_proof_certificate": [rig, state, d, d, _p, sz, _p, _p, sz],
        "cb_format_g": [d, i, _p, sz],
        "cb_proof_reason": [rig, d, d, d, _p, sz],
        "cb_no_shaped_stop": [rig, state, d, d, _p, sz, _p, sz, _p, sz],
        "cb_robust_terms": [band, bp, i, _p, _p, _p, _p, sz],
        "cb_robust_rows": [band, bp, d, _p, sz, _p, _p, _p, sz],
        "cb_robust_worst_ratio": [band, bp, _p, _p, sz, _p, _p, sz],
        "cb_lpb_workspace_size": [i, i, i],
        "cb_lpb_solve": [ctypes.POINTER(LpbProblem), i, _p, sz, ctypes.POINTER(LpbResult), _p, sz],
        "cb_problem_capacity": [params, d, d, capacity, _p, sz],
        "cb_problem_workspace_size": [capacity],
        "cb_problem_init": [_p, params, capacity, _p, sz, _p, sz],
        "cb_problem_copy_state": [_p, _p, _p, sz],
        "cb_problem_clear_warm": [_p],
        "cb_problem_warm_export": [_p] + [_p] * 11,
        "cb_problem_stats": [_p, ctypes.POINTER(ProblemStats)],
        "cb_problem_solve": [_p, d, i, i, i, trial, _p, sz],
        "cb_search_shortest": [_p, d, PROGRESS, _p, trial, _p, _p, sz],
        "cb_bang_bang_work_size": [i],
        "cb_planner_size": [ctypes.POINTER(PlannerLimits)],
        "cb_planner_init": [ctypes.POINTER(PlannerLimits), _p, sz, ctypes.POINTER(_p), _p, sz],
        "cb_planner_has_time_optimal": [],
        "cb_planner_stage": [_p, stage, _p, sz],
        "cb_plan_calculate": [_p, ctypes.POINTER(Request), PROGRESS, _p, ctypes.POINTER(Plan), _p, _p, sz],
        "cb_plan_with_fallback": [_p, ctypes.POINTER(Request), PROGRESS, _p, PLAN_LOG, _p, ctypes.POINTER(Plan),
                                  ctypes.POINTER(FallbackResult), _p, _p, sz],
        "cb_switch_times": [d, d, i, d, _p],
        "cb_bang_bang_arcs": [i, i, _p, d, d, _p, _p, _p, sz],
        "cb_bang_bang_residual": [bb, i, i, _p, _p, _p, _p, _p, _p, sz],
        "cb_bang_bang_from_guess": [bb, i, _p, d, _p, sz, _p, _p, bbr, _p, sz],
        "cb_hold_arcs_residual": [bb, i, _p, _p, _p, _p, _p, sz, _p, _p, _p, sz],
        "cb_hold_arcs_from_guess": [bb, d, i, _p, d, _p, sz, _p, _p, bbr, _p, sz],
        "cb_controller_size": [ctypes.POINTER(ControllerCapacity)],
        "cb_controller_init": [_p, sz, ctypes.POINTER(ControllerConfig), ctypes.POINTER(ControllerCapacity), _p, _p,
                               sz],
        "cb_controller_command": [_p, d, ctypes.POINTER(Measurement), _p, _p, sz],
        "cb_controller_step": [_p, d, d, ctypes.POINTER(Measurement), _p, sz],
        "cb_controller_take_job": [_p],
        "cb_controller_move": [_p, _p, sz, ctypes.POINTER(ControllerCapacity), _p, _p, sz],
        "cb_controller_close": [_p],
        "cb_controller_outputs_of": [_p, ctypes.POINTER(ControllerOutputs)],
        "cb_controller_window": [_p],
        "cb_controller_outputs_view": [_p],
        "cb_controller_last_job": [_p],
        "cb_format_repr": [d, _p, sz],
        "cb_measurement_bad": [ctypes.POINTER(Measurement), ctypes.POINTER(ctypes.c_char_p), ctypes.POINTER(d),
                               ctypes.POINTER(ctypes.c_char_p)],
        "cb_time_optimal_workspace_size": [params, d, d],
        "cb_time_optimal_stage": [params, d, d, _p, sz, PROGRESS, _p, ctypes.POINTER(OptimalResult), _p, _p, sz],
    }
    void = {"cb_switch_times", "cb_response_at_one", "cb_evolve", "cb_plant_outputs", "cb_condition_rhs", "cb_decelerated",
            "cb_problem_clear_warm", "cb_problem_stats", "cb_problem_warm_export", "cb_controller_close",
            "cb_controller_outputs_of", "cb_format_repr"}
    returns = {"cb_snap_to_grid": d, "cb_limit_rows_layout": i, "cb_alpha_minus_sin": d, "cb_velocity_profile": i,
               "cb_braking_work_size": sz, "cb_robust_work_size": sz,
               "cb_proof_cells": i, "cb_proof_rows_count": i, "cb_proof_work_size": sz,
               "cb_problem_workspace_size": sz, "cb_lpb_workspace_size": sz,
               "cb_bang_bang_work_size": sz, "cb_controller_size": sz,
               "cb_controller_take_job": ctypes.POINTER(PlanJob), "cb_controller_window": ctypes.POINTER(Window),
               "cb_controller_last_job": ctypes.POINTER(PlanJob), "cb_controller_outputs_view": _p,
               "cb_measurement_bad": i, "cb_planner_size": sz, "cb_planner_has_time_optimal": i,
               "cb_time_optimal_workspace_size": sz}
    for name, argtypes in declare.items():
        function = getattr(lib, name)
        function.argtypes = argtypes
        function.restype = None if name in void else returns.get(name, ctypes.c_int)
    return lib


lib = _load()


def _load_holding_gil() -> ctypes.PyDLL:
    """The e-stop controller's per-step calls through a PyDLL handle of the same library: the GIL stays held
    during the call (as it did while the Python controller ran), so a plan on the background worker cannot take
    the GIL at every command and step; the provider's callback waits for the worker's job with the GIL released."""
    held = ctypes.PyDLL(str(library_path()))
    for name in ("cb_controller_command", "cb_controller_step"):
        function = getattr(held, name)
        function.argtypes, function.restype = getattr(lib, name).argtypes, ctypes.c_int
    return held


held = _load_holding_gil()


def check(status: int, name: str, retry) -> None:
    """Raises for a failed core call: ValueError (EINVAL) or RuntimeError, with the core's reason, which
    `retry(reason_buffer, REASON_SIZE)` gets by calling it again with a buffer (the hot path passes none)."""
    if status != OK:
        reason = ctypes.create_string_buffer(REASON_SIZE)
        retry(reason, REASON_SIZE)
        raise (ValueError if status == EINVAL else RuntimeError)(f"{name}: {reason.value.decode()}")
