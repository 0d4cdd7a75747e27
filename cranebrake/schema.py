"""Every parameter and reported quantity of cranebrake, defined once (issue 14, item 1).

Each `Quantity` says its one name, unit, type, range (open or closed ends), default, meaning, and where it
appears: Python attribute, command-line flag, TOML key, JSON key, CSV column, FMU variable. The quantity's
name is the argparse attribute of its flag, its TOML key, its `StopRequest` / `Scenario` field and its
sweep column. `check(name, value)` is the one validation: it returns the value converted (float, int, str,
bool) or raises ValueError naming the parameter and the value. The command lines build their flags and help
from here (`flag_help`), the FMU variable tables take unit, min, max, start and description from here
(`fmu_fields`), `fmu_variables` parses the `fmu` fields into the map from FMU variable to quantity (the
planner FMU's request, the SSD's parameter bindings), and `docs/reference.md` is generated from `QUANTITIES`.

Where a layer cannot write "no value" (None), `none` says how it is written there (v_max 0, rear_limit < 0
in the FMU). Where the FMU needs another range than the library, `fmu_range` holds it and `fmu_reason`
says why. This module imports nothing from the package: everything else builds on it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

MAX_SEARCH_PERIODS = 100   # longest shaping time accepted: swing periods (a longer one is a mistake, not a plan)
DEFAULT_MAX_PERIODS = 20   # the longest shaping time searched by default: swing periods
STANDARD_GRAVITY = 9.81    # m/s², the paper's value
DISPLAY_UNITS = {"m/s2": "m/s²", "1": "-", "": "-"}
FAMILY_NAMES = ("steps", "poly", "time-optimal")  # families.py's table, in order (it asserts so): the CLI
                                                   # offers them without importing the solvers


def require_finite(name: str, value) -> float:
    """`value` as float, or ValueError naming it when it is not a number, NaN or infinite."""
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number!r}")
    return number


def require_positive(name: str, value, upper: float = math.inf) -> float:
    """`value` as float, or ValueError naming it unless it is finite, > 0 and ≤ upper."""
    number = require_finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {number!r}")
    if number > upper:
        raise ValueError(f"{name} must be at most {upper:g}, got {number!r}")
    return number


@dataclass(frozen=True)
class Range:
    """low .. high, each end open or closed; `label` replaces the numbers in messages (e.g. ±π/2)."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    label: str = ""

    def contains(self, x: float) -> bool:
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def text(self, integer: bool = False) -> str:
        if self.label:
            return self.label
        if integer:
            return f"{self.low:g}..{self.high:g}"
        lo = "-inf" if self.low == -math.inf else f"{self.low:g}"
        hi = "inf" if self.high == math.inf else f"{self.high:g}"
        left = "(" if self.low_open or self.low == -math.inf else "["
        right = ")" if self.high_open or self.high == math.inf else "]"
        return f"{left}{lo}, {hi}{right}"

    @property
    def fmu_bounds(self) -> dict:
        """min/max attributes of an FMU variable (FMI bounds are closed: an open end is checked by the glue)."""
        return {k: v for k, v in (("min", self.low), ("max", self.high)) if math.isfinite(v)}


ANY = Range()


@dataclass(frozen=True)
class Quantity:
    """One quantity: its name, unit (FMI spelling), type, range, default and meaning, and where it appears
    ("" = not there). A String quantity's values are checked by its own table (the family: families.py)."""

    name: str
    unit: str
    meaning: str
    type: str = "Float64"            # Float64, Int32, Boolean, String
    range: Range = ANY
    default: object = None
    none: str = ""                   # how "no value" is written at the CLI / TOML (Python: None)
    fmu_none: str = ""               # ... and in the FMU
    python: str = ""
    flag: str = ""
    toml: str = ""
    json: str = ""
    csv: str = ""
    fmu: str = ""                    # "Planner.NAME, Plant.NAME": the variables of the quantity; an entry
                                     # noted "(measured)" or "(cosim)" is another quantity's variable that
                                     # carries this one's value (fmu_variables)
    fmu_range: Range | None = None
    fmu_reason: str = ""
    note: str = ""                   # why the range is what it is
    plausible: Range | None = None   # what real overhead cranes have: outside it, a warning (not an error)

    @property
    def display_unit(self) -> str:
        return DISPLAY_UNITS.get(self.unit, self.unit)

    def range_text(self, fmu: bool = False, unit: bool = True) -> str:
        r = self.fmu_range if fmu and self.fmu_range is not None else self.range
        if self.type == "Boolean":
            return "true / false"
        if self.type == "String":
            return "a name"
        text = r.text(integer=self.type == "Int32")
        return text + ("" if not unit or self.unit in ("", "1") or r.label else f" {self.display_unit}")


#: Where the `plausible` ranges come from (a value outside one is planned as given, with a warning).
PLAUSIBLE_NOTE = ("orders of magnitude of real overhead cranes, widened so that laboratory rigs pass: trolley "
                  "speeds about 0.1-1 m/s on industrial overhead and gantry cranes and up to about 4 m/s (240 "
                  "m/min) on ship-to-shore container cranes; trolley accelerations about 0.1-1 m/s²; ropes from "
                  "laboratory rigs (0.3-1 m; the paper's 0.5 m) to some 50 m of lift; gravity on Earth's "
                  "surface 9.76-9.83 m/s². They catch a unit slip (cm/s typed as m/s, mm as m), not a limit")

PERIODS = Range(0.0, math.inf, low_open=True, label=f"(0, {MAX_SEARCH_PERIODS} swing periods]")

_Q = [
    # -- the rig ---------------------------------------------------------------------------------------
    Quantity("length", "m", "cable length L, trolley pivot to payload centre of mass", range=Range(1e-3, 1e3),
             default=0.5, python="Rig.length", flag="--length", toml="length", json="", csv="length",
             fmu="Planner.L, Plant.L", plausible=Range(0.1, 100.0),
             note="[1 mm, 1 km]: the FMUs' published range, kept; the library accepted (0, 1e4] before and "
                  "cosim [1e-3, 1e3]; every value valid in both keeps its result"),
    Quantity("gravity", "m/s2", "gravitational acceleration g", range=Range(1e-3, 1e3), default=STANDARD_GRAVITY,
             plausible=Range(9.7, 9.9),
             python="Rig.gravity", flag="--gravity", toml="gravity", csv="gravity", fmu="Planner.g, Plant.g",
             note="the FMUs' published range (the library had (0, 1e3])"),
    Quantity("a_max", "m/s2", "trolley acceleration limit: the command never exceeds it, braking uses all of it",
             range=Range(1e-6, 1e3), default=0.9, plausible=Range(0.01, 5.0), python="Rig.a_max", flag="--a-max",
             toml="a_max", csv="a_max", fmu="Planner.a_max",
             note="the FMUs' published range (the library had (0, 1e3])"),
    Quantity("v_max", "m/s", "trolley speed limit during the stop, in both stages",
             range=Range(0.0, 1e3, low_open=True), plausible=Range(0.0, 6.0, low_open=True),
             default=None, none="0 = no limit", fmu_none="0 = no limit", python="Rig.v_max",
             flag="--v-max", toml="v_max", json="v_max", csv="v_max", fmu="Planner.v_max",
             note="a limit of 0 cannot be met by a moving trolley, so 0 means no limit wherever None "
                  "cannot be written: `plan --v-max 0` plans without a limit, as cosim always did"),
    Quantity("rear_limit", "m", "rear limit R: trolley and payload stay within R behind the trolley's position "
             "at the plan start (the e-stop), in both stages",
             range=Range(0.0, 1e3), default=None, none="absent = no limit", fmu_none="< 0 = no limit",
             python="Rig.rear_limit", flag="--rear-limit", toml="rear_limit", json="rear_limit", csv="rear_limit",
             fmu="Planner.rear_limit", fmu_range=Range(-math.inf, 1e3),
             fmu_reason="an FMU parameter cannot be absent: a negative value means no rear limit",
             note="0 is a real limit (no rear travel); the library accepted up to 1e4 m before"),
    # -- the state at the e-stop -----------------------------------------------------------------------
    Quantity("speed", "m/s", "trolley speed at the e-stop v_c (either sign; x is its direction)",
             range=Range(-1e3, 1e3), default=0.27, plausible=Range(-6.0, 6.0), python="EStopState.speed", flag="--speed", toml="speed",
             csv="speed", fmu="Plant.v0 (cosim), Planner.v_trolley (measured)"),
    Quantity("angle", "rad", "swing angle at the e-stop (positive: payload behind the trolley)",
             range=Range(-math.pi / 2, math.pi / 2, True, True, label="(-π/2, π/2) rad"), default=0.0,
             python="EStopState.angle", flag="--initial-angle", fmu="Plant.theta0 (cosim), Planner.theta (measured)"),
    Quantity("rate", "rad/s", "swing rate at the e-stop", range=Range(-1e3, 1e3), default=0.0,
             python="EStopState.rate", flag="--initial-rate", fmu="Plant.dtheta0 (cosim), Planner.dtheta (measured)"),
    # -- the plan options ------------------------------------------------------------------------------
    Quantity("family", "", "shaping family (cranebrake/families.py; the FMU takes its integer code)",
             type="String", default="steps", python="StopRequest.family", flag="--family",
             toml="family", csv="family",
             fmu="Planner.shaper (code)", json="name (in the plan name)",
             note="the FMU code is the family table's `code`"),
    Quantity("inputs", "1", "number of shaping inputs N (steps, or polynomial coefficients)", type="Int32",
             range=Range(3, 64), default=4, python="StopRequest.inputs", flag="--inputs",
             toml="inputs", csv="inputs", json="inputs (their values)", fmu="Planner.n_inputs",
             fmu_range=Range(3, 12),
             fmu_reason="the FMU plans while the trolley brakes (t_d = 0.49 s at L 0.5 m, v 0.27 m/s, "
                        "a_max 0.9 m/s²): a polynomial plan on a 1 ms cycle took 2.5 s CPU at N = 12, 9.4 s "
                        "at N = 13 and 71 s at N = 64; the published FMU range 3..12 is kept, and cosim, "
                        "which runs the FMU, has it too",
             note="three end conditions need N ≥ 3; 64 is the largest LP the dense simplex solves"),
    Quantity("shaping_time", "s", "fixed shaping duration T instead of the shortest feasible", range=PERIODS,
             python="StopRequest.shaping_time", flag="--shaping-time",
             note="longer than 100 swing periods is a mistake, refused instead of searched"),
    Quantity("max_shaping_time", "s", "longest shaping time searched", range=PERIODS,
             default=f"{DEFAULT_MAX_PERIODS} swing periods", python="StopRequest.max_shaping_time",
             flag="--max-shaping-time"),
    Quantity("cycle_time", "s", "controller cycle h: the plan is made on its grid",
             range=Range(0.0, 1.0, low_open=True),
             default=None, none="absent = continuous", fmu_none="0 = the communication step size seen at the e-stop",
             python="StopRequest.cycle_time, BrakingPlan.cycle_time", flag="--cycle-time", json="cycle_time",
             fmu="Planner.cycle_time", fmu_range=Range(0.0, 1.0),
             fmu_reason="the FMU always plans on a grid: 0 takes the communication step (cosim's --step)",
             note="the library had no upper end before (the CLI and FMU had 1 s)"),
    Quantity("robust", "1", "relative cable-length error E the stop tolerates: residual swing ≤ 5 % of the "
             "swing at t_d for L(1 ± E)", range=Range(0.0, 0.49), default=0.0,
             python="StopRequest.robust, BrakingPlan.robust", flag="--robust", toml="robust", csv="robust",
             json="robust_tolerance", fmu="Planner.robust_tolerance",
             note="the FMU's published [0, 0.49] (the library had [0, 0.5))"),
    # -- the co-simulation ------------------------------------------------------------------------------
    Quantity("estop_time", "s", "time of the e-stop in a co-simulation", range=Range(0.0, 1e6), default=1.0,
             python="Scenario.estop_time", flag="--estop-time", toml="estop_time", csv="estop_time",
             fmu="Planner.e_stop_time (scheduled e-stop), EStopSchedule.e_stop_time", fmu_range=ANY,
             fmu_reason="e_stop_time schedules the e-stop for masters whose inputs cannot change (< 0 = none)"),
    Quantity("step", "s", "communication step of a co-simulation = the planner's cycle", range=Range(1e-6, 1.0),
             default=0.001, python="Scenario.step", flag="--step", toml="step", csv="step",
             note="the planner's cycle range (0, 1], at least 1 µs so a horizon has a bounded number of steps"),
    Quantity("sim_end", "s", "end of the simulation (after estop_time)", range=Range(0.0, math.inf, True),
             default=None, none="absent = e-stop + the planner FMU's stop_time output + 1 s", python="Scenario.sim_end",
             flag="--sim-end", toml="sim_end", csv="sim_end"),
    Quantity("nonlinear", "", "nonlinear pendulum plant (else linearised)", type="Boolean", default=False,
             python="Scenario.nonlinear", flag="--nonlinear", toml="nonlinear", csv="nonlinear",
             fmu="Plant.nonlinear"),
    # -- the plant FMU only ----------------------------------------------------------------------------
    Quantity("x0", "m", "initial trolley position", default=0.0, python="CranePlantModel(x0=)", fmu="Plant.x0"),
    Quantity("v0", "m/s", "initial trolley velocity (positive = direction of travel)", default=0.27,
             python="CranePlantModel(v0=)", fmu="Plant.v0"),
    Quantity("theta0", "rad", "initial rope angle from the vertical (positive = payload behind trolley)",
             range=Range(-math.pi / 2, math.pi / 2), default=0.0, python="CranePlantModel(theta0=)",
             fmu="Plant.theta0"),
    Quantity("dtheta0", "rad/s", "initial rope angular rate", default=0.0, python="CranePlantModel(dtheta0=)",
             fmu="Plant.dtheta0"),
    Quantity("damping", "1/s", "viscous rope damping c in θ'' = ... - c θ'", range=Range(0.0, math.inf), default=0.0,
             python="CranePlantModel(damping=)", fmu="Plant.damping"),
    # -- the signals between planner and plant ------------------------------------------------------------
    Quantity("e_stop", "", "emergency stop request; latches at the first communication point where it is true",
             type="Boolean", default=False, python="Measurement.e_stop", csv="e_stop (cosim)", fmu="Planner.e_stop"),
    Quantity("a_ref", "m/s2", "operator/drive acceleration command, passed through (clipped to a_max) until "
             "the e-stop", default=0.0, python="Measurement.a_ref", fmu="Planner.a_ref"),
    Quantity("a_cmd", "m/s2", "trolley acceleration command u'', held until the next communication point",
             default=0.0, python="EStopController.command(), BrakingPlan.at_time()[0]",
             csv="a_cmd (cosim), acceleration (plan)", fmu="Planner.a_cmd, Plant.a_trolley"),
    Quantity("v_trolley", "m/s", "trolley velocity u'", default=0.0,
             python="Measurement.v_trolley, PlantState.v, BrakingPlan.at_time()[1]",
             csv="v_trolley (cosim), velocity (plan)", fmu="Planner.v_trolley, Plant.v_trolley"),
    Quantity("x_trolley", "m", "trolley position u", python="BrakingPlan.at_time()[2]",
             csv="x_trolley (cosim), position (plan)", fmu="Plant.x_trolley"),
    Quantity("theta", "rad", "swing angle θ (positive: payload behind the trolley, x_p = x - L θ)", default=0.0,
             python="Measurement.theta, BrakingPlan.at_time()[3]", csv="theta (cosim, plan)",
             fmu="Planner.theta, Plant.theta"),
    Quantity("dtheta", "rad/s", "swing rate θ'", default=0.0, python="Measurement.dtheta, BrakingPlan.at_time()[4]",
             csv="dtheta (cosim, plan)", fmu="Planner.dtheta, Plant.dtheta"),
    Quantity("x_payload", "m", "payload horizontal position: x - L θ (linear) or x - L sin θ",
             python="BrakingPlan.at_time()[5]", csv="x_payload (cosim), payload_position (plan)",
             fmu="Plant.x_payload"),
    Quantity("v_payload", "m/s", "payload horizontal velocity: v - L θ' (linear) or v - L θ' cos θ",
             csv="v_payload (cosim)", fmu="Plant.v_payload"),
    Quantity("braking", "", "true from the e-stop until trolley and payload are at rest", type="Boolean",
             default=False, python="EStopController.braking", csv="braking (cosim)", fmu="Planner.braking"),
    # -- the reported quantities -----------------------------------------------------------------------
    Quantity("stop_time", "s", "time from the e-stop to rest (t_d + T)", python="BrakingPlan.stop_time "
             "(alias .duration)", json="stop_time", fmu="Planner.stop_time",
             csv="stop_time (sweep)"),
    Quantity("plan_start_delay", "s", "time from the e-stop's communication point to the plan's first command "
             "(0 when the master applies the plan in the e-stop's own step)", python="CosimResult.plan_start_delay",
             json="plan_start_delay (cosim)", csv="plan_start_delay (sweep)"),
    Quantity("safety_limit", "m", "safety limit X: the payload's farthest point, from the trolley at the plan "
             "start", python="BrakingPlan.safety_limit", json="safety_limit", csv="safety_limit (sweep)",
             fmu="Planner.safety_limit"),
    Quantity("payload_max_excursion", "m", "the payload's farthest point reached, from the trolley at the plan "
             "start (≤ X when feasible)",
             python="BrakingPlan.payload_max_excursion", json="payload_max_excursion",
             csv="payload_max_excursion (sweep)"),
    Quantity("residual_swing_amplitude", "rad", "swing amplitude left at the end of the stop",
             python="BrakingPlan.residual_swing_amplitude", json="residual_swing_amplitude",
             csv="residual_swing_amplitude (sweep)", fmu="Planner.residual_swing"),
    Quantity("peak_acceleration", "m/s2", "largest |u''| of the stop", python="BrakingPlan.peak_acceleration",
             json="peak_acceleration", csv="peak_acceleration (sweep)"),
    Quantity("final_trolley_velocity", "m/s", "trolley velocity at the end of the stop",
             python="BrakingPlan.final_trolley_velocity", json="final_trolley_velocity", csv="final_trolley_velocity (sweep)"),
    Quantity("peak_reverse_speed", "m/s", "largest trolley speed against the direction of travel",
             python="BrakingPlan.peak_reverse_speed", json="peak_reverse_speed", csv="peak_reverse_speed (sweep)"),
    Quantity("reverses_faster_than_travel", "", "whether the trolley reverses faster than its speed at the e-stop "
             "(peak_reverse_speed > |speed|)", type="Boolean", python="BrakingPlan.reverses_faster_than_travel",
             json="reverses_faster_than_travel", csv="reverses_faster_than_travel (sweep)"),
    Quantity("trolley_min_position", "m", "rearmost trolley position, from its e-stop position",
             python="BrakingPlan.trolley_min_position", json="trolley_min_position",
             csv="trolley_min_position (sweep)"),
    Quantity("payload_min_position", "m", "rearmost payload position, from the trolley's e-stop position",
             python="BrakingPlan.payload_min_position", json="payload_min_position",
             csv="payload_min_position (sweep)"),
    Quantity("plan_feasible", "", "whether the requested family met the limits", type="Boolean",
             python="BrakingPlan.feasible, EStopController.feasible", json="feasible (plan), plan_feasible (cosim)",
             csv="plan_feasible (sweep)", fmu="Planner.plan_feasible"),
    Quantity("shaper_active", "", "the plan that runs (FMU: the family's code; 0 = full deceleration)",
             type="Int32", python="EStopController.running", json="shaper_active (its plan name)",
             csv="shaper_active (sweep)",
             fmu="Planner.shaper_active"),
    Quantity("inputs_active", "1", "N of the running shaping family (0 for time-optimal and full "
             "deceleration, which take no N)", type="Int32", python="EStopController.running",
             json="shaper_active (in its plan name)", fmu="Planner.n_inputs_active"),
    Quantity("fallback", "", "whether the plan that runs is not the requested one", type="Boolean",
             python="EStopController.fallback", json="fallback", csv="fallback (sweep)", fmu="Planner.fallback"),
]
QUANTITIES: dict[str, Quantity] = {q.name: q for q in _Q}


def check(name: str, value, label: str | None = None, fmu: bool = False):
    """`value` of the quantity `name` converted (float, int, str, bool), or ValueError naming `label`
    (default: the name) and the value: not a number, not finite, not an integer, outside the range
    (the FMU's range with `fmu=True`), or not a bool / a name."""
    q = QUANTITIES[name]
    label = label or name
    if q.type == "Boolean":
        if not isinstance(value, bool) and type(value).__name__ not in ("bool_", "bool"):
            raise ValueError(f"{label} must be a bool, got {value!r}")
        return bool(value)
    if q.type == "String":
        if not isinstance(value, str):
            raise ValueError(f"{label} must be a name, got {value!r}")
        return value
    r = q.fmu_range if fmu and q.fmu_range is not None else q.range
    if q.type == "Int32":
        try:
            whole = not isinstance(value, bool) and math.isfinite(float(value)) and float(value).is_integer()
        except (TypeError, ValueError, OverflowError):
            whole = False
        if not whole:
            raise ValueError(f"{label} must be an integer within {r.text(True)}, got {value!r}")
        if not r.contains(int(value)):
            why = " (the planner FMU's range)" if fmu and q.fmu_range is not None else f" ({q.note})" if q.note else ""
            raise ValueError(f"{label} must be within {r.text(True)}{why}, got {value!r}")
        return int(value)
    number = require_finite(label, value)
    if not r.contains(number):
        raise ValueError(f"{label} must be within {q.range_text(fmu)}, got {number!r}")
    return number


def check_optional(name: str, value, label: str | None = None):
    """None (no value), or `check(name, value, label)`."""
    return None if value is None else check(name, value, label)


def check_duration(name: str, value, period: float, label: str | None = None) -> float:
    """A shaping time (s): > 0 and at most MAX_SEARCH_PERIODS swing periods of `period` s."""
    number = require_finite(label or name, value)
    longest = MAX_SEARCH_PERIODS * period
    if not 0.0 < number <= longest:
        raise ValueError(f"{label or name} must be within (0, {MAX_SEARCH_PERIODS} swing periods = {longest:.6g} s], "
                         f"got {number!r}")
    return number


def speed_limit_from(value):
    """v_max as the text layers write it (0 = no limit) -> the library's (None = no limit)."""
    return None if value is None or (isinstance(value, (int, float)) and value == 0.0) else value


def flag_help(name: str, extra: str = "", fmu: bool = False) -> str:
    """The --help text of a quantity's flag: meaning [unit], range (`fmu`: the FMU's, with its reason) and
    how "none" is written."""
    q = QUANTITIES[name]
    unit = f" [{q.display_unit}]" if q.display_unit != "-" else ""
    rng = "" if q.type in ("Boolean", "String") else f"; {q.range_text(fmu, unit=False)}"
    if fmu and q.fmu_range is not None and q.fmu_reason and q.type == "Int32":
        rng += " (the planner FMU's range)"
    none = f"; {q.none}" if q.none else ""
    return f"{q.meaning}{unit}{rng}{none}{extra}"


def fmu_fields(name: str, description: str = "", **overrides) -> dict:
    """type, unit, min, max, start and description of an FMU variable of the quantity `name` (its FMU
    range; how the FMU writes "none" appended to the description); `overrides` replace or add keys (e.g.
    start, or start=None for a variable whose start the slave publishes)."""
    q = QUANTITIES[name]
    r = q.fmu_range if q.fmu_range is not None else q.range
    out = {"type": q.type}
    if q.type == "Float64":
        out["unit"] = q.unit
    if q.type in ("Float64", "Int32"):
        out.update(r.fmu_bounds)
    out["start"] = q.default
    text = description or q.meaning[0].upper() + q.meaning[1:]
    out["description"] = text + (f" ({q.fmu_none})" if q.fmu_none else "")
    out.update(overrides)
    return {k: v for k, v in out.items() if v is not None}


FMU_USES = ("measured", "cosim")   # notes of an `fmu` entry that is another quantity's variable


def fmu_entries(q: Quantity) -> list[tuple[str, str, str]]:
    """(component, variable, note) of each entry of the quantity's `fmu` field ("Planner.L, Plant.L",
    "Planner.shaper (code)")."""
    out = []
    for entry in filter(None, (part.strip() for part in q.fmu.split(", "))):
        name, _, note = entry.partition(" (")
        component, _, variable = name.partition(".")
        out.append((component, variable, note.rstrip(")")))
    return out


def fmu_variables(component: str) -> dict[str, str]:
    """{FMU variable: quantity} of the component ("Planner", "Plant"): every variable the schema gives a
    quantity, in schema order (entries noted "(measured)" / "(cosim)" belong to another quantity)."""
    out: dict[str, str] = {}
    for q in QUANTITIES.values():
        for comp, variable, note in fmu_entries(q):
            if comp == component and note not in FMU_USES:
                if variable in out:
                    raise AssertionError(f"{component}.{variable} is both {out[variable]} and {q.name}")
                out[variable] = q.name
    return out


def _none_rule(q: Quantity) -> str:
    """How the FMU writes "no value": "0" (0 = none) or "< 0" (negative = none), "" when it cannot."""
    return q.fmu_none.partition(" = ")[0] if q.fmu_none else ""


def to_fmu(name: str, value):
    """The value of the quantity `name` as the FMU writes it: None becomes its "no value" (0, or -1 where
    a negative value means none)."""
    if value is not None:
        return value
    rule = _none_rule(QUANTITIES[name])
    if not rule:
        raise ValueError(f"{name} has no value, and the FMU has no way to write none")
    return -1.0 if rule == "< 0" else 0.0


def from_fmu(name: str, value):
    """The FMU's value of the quantity `name` as the library takes it (its "no value" becomes None)."""
    rule = _none_rule(QUANTITIES[name])
    if (rule == "0" and value == 0) or (rule == "< 0" and value < 0):
        return None
    return value
