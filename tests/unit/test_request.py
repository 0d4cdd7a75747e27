"""The one-request API: StopRequest (the schema's names, checked by the schema) → Planner.calculate →
BrakingPlan; the CLI's request from its flags; the controller's fallback chain as request variants."""
from __future__ import annotations

import dataclasses
import json

import pytest

from cranebrake import EStopState, Planner, Rig, StopRequest
from cranebrake.cli import build_parser, main, stop_request
from cranebrake.fallback import FALLBACK, variants
from cranebrake.request import FIELDS
from cranebrake.schema import QUANTITIES

from helpers import check_plan_by_ode

BASE = dict(length=0.5, speed=0.27, a_max=0.9)


def test_planner_gives_the_plan_the_cli_prints(capsys):
    plan = Planner().calculate(StopRequest(length=0.5, speed=0.27, a_max=0.9, family="steps", inputs=4))
    assert main(["plan", "--length", "0.5", "--speed", "0.27", "--a-max", "0.9", "--family", "steps",
                 "--inputs", "4", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert plan.feasible and abs(printed["stop_time"] - plan.stop_time) <= 1e-12
    assert printed.pop("warnings") == [] and printed == json.loads(json.dumps(plan.summary()))
    check_plan_by_ode(plan)


def test_every_field_is_a_schema_quantity_and_the_views_are_the_physics_objects():
    assert set(FIELDS) <= set(QUANTITIES)
    request = StopRequest(length=2.0, a_max=0.5, gravity=9.8, v_max=0.7, rear_limit=0.3, speed=-0.6, angle=0.01,
                          rate=-0.02)
    assert request.rig == Rig(2.0, 0.5, 9.8, 0.7, 0.3)
    assert request.state == EStopState(-0.6, 0.01, -0.02)
    assert StopRequest.of(request.rig, request.state) == request
    with pytest.raises(dataclasses.FrozenInstanceError):
        request.speed = 0.1


@pytest.mark.parametrize("field,value,word", [
    ("length", 0.0, "length"), ("a_max", float("nan"), "a_max"), ("gravity", -9.81, "gravity"),
    ("v_max", 0.0, "v_max"), ("rear_limit", -0.1, "rear_limit"), ("speed", float("inf"), "speed"),
    ("angle", 2.0, "angle"), ("rate", 1e4, "rate"), ("family", "spline", "spline"), ("inputs", 2, "inputs"),
    ("inputs", 4.5, "inputs"), ("shaping_time", 0.0, "shaping time"), ("max_shaping_time", 1e3, "max shaping time"),
    ("cycle_time", 2.0, "cycle time"), ("robust", 0.5, "robust")])
def test_a_bad_field_raises_value_error_naming_it_and_the_value(field, value, word):
    with pytest.raises(ValueError, match=word) as raised:
        StopRequest(**dict(BASE, **{field: value}))
    assert repr(value) in str(raised.value) or str(value) in str(raised.value)


def test_values_are_converted_and_time_optimal_takes_no_n():
    request = StopRequest(length=1, speed=1, a_max=1, inputs=5.0, cycle_time=0.01, robust=0)
    assert (type(request.length), type(request.inputs), type(request.robust)) == (float, int, float)
    assert StopRequest(**BASE, family="time-optimal", inputs=0).inputs == 0   # N is ignored


def test_the_cli_fills_every_field_from_its_flag():
    values = dict(length=0.7, a_max=0.8, gravity=9.7, v_max=0.6, rear_limit=0.2, speed=-0.3, angle=0.01,
                  rate=0.02, family="poly", inputs=5, shaping_time=2.5, max_shaping_time=9.0, cycle_time=0.005,
                  robust=0.05)
    assert set(values) == set(FIELDS)
    argv = ["plan"] + [x for name, v in values.items() for x in (QUANTITIES[name].flag, str(v))]
    assert stop_request(build_parser().parse_args(argv)) == StopRequest(**values)
    args = build_parser().parse_args(["plan", "--length", "0.5", "--speed", "0.27", "--a-max", "0.9", "--v-max", "0"])
    assert stop_request(args).v_max is None                                  # 0 = no limit
    compare = build_parser().parse_args(["compare", "--length", "0.5", "--speed", "0.27", "--a-max", "0.9"])
    assert stop_request(compare) == StopRequest(**BASE)                      # the defaults where no flag


def _chain(request):
    return [(r.family, r.inputs, r.robust) for r in variants(request)]


def test_the_fallback_chain_is_the_request_then_its_variants_each_once():
    assert len(FALLBACK) == 5
    robust = StopRequest(**BASE, family="steps", inputs=4, robust=0.1, cycle_time=0.01)
    assert _chain(robust) == [("steps", 4, 0.1), ("steps", 4, 0.0), ("steps", 5, 0.0), ("steps", 8, 0.0),
                              ("poly", 5, 0.0), ("time-optimal", 3, 0.0)]
    assert _chain(StopRequest(**BASE, family="poly", inputs=6)) == [("poly", 6, 0.0), ("steps", 6, 0.0),
                                                                    ("steps", 8, 0.0), ("time-optimal", 3, 0.0)]
    assert all(r.cycle_time == 0.01 and r.rig == robust.rig for r in variants(robust))
    fixed = StopRequest(**BASE, shaping_time=2.0)
    assert [r.shaping_time for r in variants(fixed)][-1] is None   # time-optimal chooses its own
