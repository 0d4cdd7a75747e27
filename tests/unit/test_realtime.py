"""The e-stop controller as a real-time controller (library level, closed loop with the exact plant):

- planning in the background (the planner FMU's mode) gives exactly the synchronous controller's
  commands, over rigs, families, the fallback chain, full deceleration (TORB), swinging e-stop states,
  fixed and random steps, both call orders — while the braking stage really is commanded in closed
  form before the plan exists;
- a plan slower than the braking stage: the step that needs it waits, and the commands stay the same;
- t_d = 0 (nothing to brake first): the plan is made synchronously in the latching call;
- the status (feasible = the requested family, fallback, running);
- the worker lowers the GIL switch interval while a plan is in flight and restores it.
"""
import math
import sys
import threading
import time

import numpy as np
import pytest

from cranebrake import background
from cranebrake import optimal
from cranebrake.controller import EStopController, Measurement
from cranebrake.feasibility import ShapingProblem
from cranebrake.plan import Planner, plan_stop
from cranebrake.plant import CranePlantModel
from cranebrake.rig import EStopState, Rig
from helpers import wait_for


def closed_loop(background_plan, rig, family, n, steps, *, speed, theta0=0.0, dtheta0=0.0, estop_at=0.2,
                robust=0.0, read_first=True, probe=None):
    """Controller + exact linear plant; returns (commands, controller, final plant outputs, planning flags).

    `read_first`: the command is read before the step (plant-first); else after it (planner-first)."""
    ctl = EStopController(rig, family, n, log=lambda *_: None, robust=robust, background=background_plan)
    plant = CranePlantModel(L=rig.length, g=rig.gravity, x0=0.0, v0=speed, theta0=theta0, dtheta0=dtheta0,
                            nonlinear=False, damping=0.0)
    commands, planning, t = [], [], 0.0
    for k, h in enumerate(steps):
        o = plant.outputs()
        m = Measurement(t >= estop_at - 1e-12, 0.0, o["v_trolley"], o["theta"], o["dtheta"])
        if read_first:
            a = ctl.command(t, m)
            planning.append(ctl._job is not None or ctl._request is not None)
            ctl.step(t, h, m)
        else:
            ctl.step(t, h, m)
            a = ctl.command(t + h, m)
            planning.append(ctl._job is not None or ctl._request is not None)
        if probe:
            probe(k, ctl)
        plant.step(a, h)
        commands.append(a)
        t += h
    return commands, ctl, plant.outputs(), planning


def fixed(h, t_end):
    return [h] * int(round(t_end / h))


def random_steps(t_end, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    while sum(out) < t_end:
        out.append(float(rng.uniform(5e-4, 5e-3)))
    return out


CASES = [  # id, rig, family, N, robust, speed, theta0, dtheta0, steps, read_first
    ("steps4-1ms", Rig(0.5, 0.9), "steps", 4, 0.0, 0.27, 0.0, 0.0, fixed(1e-3, 2.5), True),
    ("steps3-10ms-long", Rig(2.0, 0.4), "steps", 3, 0.0, 0.6, 0.0, 0.0, fixed(1e-2, 7.0), True),
    ("poly4-4ms-swinging", Rig(1.0, 1.2), "poly", 4, 0.0, 0.5, 0.02, -0.05, fixed(4e-3, 4.0), True),
    ("time-optimal-1ms", Rig(0.8, 0.7), "time-optimal", 3, 0.0, 0.4, 0.0, 0.0, fixed(1e-3, 3.0), True),
    ("steps5-reverse-2ms", Rig(0.3, 1.5), "steps", 5, 0.0, -0.8, 0.0, 0.0, fixed(2e-3, 2.5), True),
    ("steps4-planner-first", Rig(0.5, 0.9), "steps", 4, 0.0, 0.27, 0.0, 0.0, fixed(1e-3, 2.5), False),
    ("steps4-random", Rig(0.5, 0.9), "steps", 4, 0.0, 0.27, 0.0, 0.0, random_steps(2.5), True),
    ("poly3-fallback-to-steps5", Rig(1.2, 0.5), "poly", 3, 0.0, 0.5, 0.0, 0.0, fixed(1e-2, 6.0), True),
    ("torb-vmax", Rig(0.5, 0.9, 9.81, 0.25), "steps", 4, 0.0, 0.27, 0.0, 0.0, fixed(1e-3, 1.5), True),
    ("robust-steps6", Rig(0.5, 0.9), "steps", 6, 0.1, 0.27, 0.0, 0.0, fixed(1e-2, 6.0), True),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_background_plan_equals_the_synchronous_one(case):
    _, rig, family, n, robust, speed, th, dth, steps, read_first = case
    kw = dict(speed=speed, theta0=th, dtheta0=dth, robust=robust, read_first=read_first)
    sync, c_sync, end_sync, _ = closed_loop(False, rig, family, n, steps, **kw)
    bg, c_bg, end_bg, planning = closed_loop(True, rig, family, n, steps, **kw)
    assert bg == sync, "the background controller commanded something else"
    assert end_bg == end_sync
    assert (c_bg.plan.name, c_bg.feasible, c_bg.fallback, c_bg.running, c_bg.stop_time, c_bg.safety_limit,
            c_bg.residual_swing, c_bg.mode) == \
           (c_sync.plan.name, c_sync.feasible, c_sync.fallback, c_sync.running, c_sync.stop_time,
            c_sync.safety_limit, c_sync.residual_swing, c_sync.mode)
    # the closed form really ran: commands were delivered while the plan was in the making, all -a_max
    during = [a for a, p in zip(bg, planning) if p]
    assert during and set(during) == {-c_bg.plan.direction * rig.a_max}


def test_status_of_the_fallback_chain():
    rig = Rig(1.2, 0.5)
    _, ctl, _, _ = closed_loop(True, rig, "poly", 3, fixed(1e-2, 6.0), speed=0.5)
    assert (ctl.plan.name, ctl.feasible, ctl.fallback, ctl.running) == ("proposed-steps-5", False, True, ("steps", 5))
    _, ctl, _, _ = closed_loop(True, Rig(0.5, 0.9, 9.81, 0.25), "steps", 4, fixed(1e-3, 1.5), speed=0.27)
    assert (ctl.plan.name, ctl.feasible, ctl.fallback, ctl.running) == ("torb", False, True, None)
    _, ctl, _, _ = closed_loop(True, Rig(0.5, 0.9), "steps", 4, fixed(1e-3, 2.5), speed=0.27)
    assert (ctl.feasible, ctl.fallback, ctl.running) == (True, False, ("steps", 4))


def test_a_plan_slower_than_the_braking_stage_is_waited_for(monkeypatch):
    """Planning takes 0.6 s of wall time, far longer than the loop needs to reach the end of the braking
    stage: the first step past the closed-form window waits for the plan; the stop is unchanged."""
    rig, steps = Rig(0.5, 0.9), fixed(1e-3, 2.5)
    sync, _, end_sync, _ = closed_loop(False, rig, "steps", 4, steps, speed=0.27)
    real_calculate = Planner.calculate

    def slow_calculate(self, request, progress=None, stage=None):
        if threading.current_thread() is not threading.main_thread():
            time.sleep(0.6)
        return real_calculate(self, request, progress, stage)

    monkeypatch.setattr(Planner, "calculate", slow_calculate)
    walls = []
    last = [time.perf_counter()]

    def probe(k, ctl):
        now = time.perf_counter()
        walls.append(now - last[0])
        last[0] = now

    bg, ctl, end_bg, planning = closed_loop(True, rig, "steps", 4, steps, speed=0.27, probe=probe)
    assert bg == sync and end_bg == end_sync
    # the closed-form window: full deceleration for the shorter of the braking stage on the grid and
    # |v| / a_max (the last resort, full deceleration until the trolley stands, ends there)
    k_estop = 200
    assert ctl._window.length == min(ctl.plan.stage.duration_applied, 0.27 / 0.9)
    window_cycles = sum(1 for k in range(10_000) if k * 1e-3 + ctl._window.eps < ctl._window.length)
    assert all(planning[k_estop:k_estop + window_cycles]) and not any(planning[k_estop + window_cycles:])
    # the wait happens in the step that ends at the window's end (it could be the last step of full
    # deceleration), nowhere else
    assert int(np.argmax(walls)) == k_estop + window_cycles - 1
    assert walls[k_estop + window_cycles - 1] > 0.3


@pytest.mark.parametrize("speed,theta0,dtheta0", [(0.05, -0.1, 0.3), (0.0, 0.03, 0.0)],
                         ids=["payload-far-ahead-swinging-back", "standstill-at-a-swing-extreme"])
def test_nothing_to_brake_first_plans_synchronously(speed, theta0, dtheta0):
    """t_d = 0 (or no speed to take off): no closed-form command is certain, so the latching call
    makes the plan itself (a real-time host sees that one step take the planning time)."""
    rig, steps = Rig(0.5, 0.9), fixed(1e-3, 3.0)
    seen = []
    bg, ctl, end_bg, planning = closed_loop(True, rig, "steps", 4, steps, speed=speed, theta0=theta0,
                                            dtheta0=dtheta0, probe=lambda k, c: seen.append(c.plan))
    sync, _, end_sync, _ = closed_loop(False, rig, "steps", 4, steps, speed=speed, theta0=theta0, dtheta0=dtheta0)
    assert bg == sync and end_bg == end_sync
    assert not any(planning) and seen[200] is not None   # planned in the e-stop step itself


def test_switch_interval_is_lowered_while_planning_and_restored(idle_switch_interval):
    owner = idle_switch_interval    # the process's one owner, shared by every bundled copy
    before = sys.getswitchinterval()
    job = background.submit(lambda job: sys.getswitchinterval())
    inside = job.result()
    # the result is set before the worker lets go of the job; it releases the interval with the discard
    wait_for(lambda: not background.WORKER.busy, "the worker to let go of the job")
    assert inside == pytest.approx(min(owner.fast, before), rel=1e-6) and inside < before
    assert owner.jobs == 0 and sys.getswitchinterval() == before


def test_a_closed_controller_drops_its_plan_and_the_worker_goes_on():
    rig = Rig(0.5, 0.9)
    ctl = EStopController(rig, "steps", 4, log=lambda *_: None, background=True)
    m = Measurement(True, 0.0, 0.27, 0.0, 0.0)
    ctl.step(0.0, 1e-3, m)
    job = ctl._job
    assert job is not None and ctl.command(1e-3, m) == -0.9
    ctl.close()
    assert job.cancelled and ctl._job is None
    with pytest.raises(background.Cancelled):
        job.result()   # it stopped at its next check (or never started)
    assert background.submit(lambda job: 42).result() == 42


def test_exceptions_in_the_background_reach_the_caller():
    job = background.submit(lambda job: math.sqrt(-1))
    with pytest.raises(ValueError):
        job.result()


def _slow_plan(calls: list, rounds: int = 400, pause: float = 0.005):
    """A Planner.calculate stand-in that takes rounds × pause s and calls `progress` each round (a checkpoint)."""
    real_calculate = Planner.calculate

    def plan(self, request, progress=None, stage=None):
        for _ in range(rounds):
            calls.append(1)
            time.sleep(pause)
            if progress:
                progress(0.0)
        return real_calculate(self, request, progress, stage)
    return plan


def test_close_cancels_a_running_plan_and_waits_for_it(monkeypatch):
    """fmi2Terminate/fmi2FreeInstance (close) must not return while the worker still runs the plan (a
    C host exits next: a plan inside BLAS while the libraries' finalizers run crashes it)."""
    calls = []
    monkeypatch.setattr(Planner, "calculate", _slow_plan(calls))
    ctl = EStopController(Rig(0.5, 0.9), "steps", 4, log=lambda *_: None, background=True)
    m = Measurement(True, 0.0, 0.27, 0.0, 0.0)
    ctl.step(0.0, 1e-3, m)
    job = ctl._job
    while not calls:            # the plan has started on the worker
        time.sleep(1e-3)
    ctl.close()
    assert job.wait(0)          # finished when close returned: nothing of it runs any more
    with pytest.raises(background.Cancelled):
        job.result()
    n = len(calls)
    time.sleep(0.05)
    assert len(calls) == n < 400   # stopped at a checkpoint, long before the plan's end
    ctl.close()                    # idempotent


def test_the_last_release_stops_the_thread_and_hold_starts_it_again():
    worker = background._Worker()
    worker.hold()
    worker.hold()
    assert worker.alive
    worker.release()
    assert worker.alive          # one holder left
    worker.release()
    assert not worker.alive      # no idle thread left behind (an FMU's modules may be forgotten next)
    worker.hold()
    assert worker.alive and worker.submit(lambda job: 7).result() == 7
    assert worker.stop() and not worker.alive


def test_stop_cancels_queued_and_running_jobs():
    worker = background._Worker()
    started = threading.Event()

    def long_job(job):
        started.set()
        while True:
            job.check()
            time.sleep(1e-3)

    running = worker.submit(long_job)
    queued = worker.submit(lambda job: 1)
    started.wait(5)
    assert worker.stop(timeout=5) and not worker.alive
    for job in (running, queued):
        assert job.wait(0)
        with pytest.raises(background.Cancelled):
            job.result()


def test_a_closed_controller_reads_zero_for_a_plan_it_dropped(monkeypatch):
    """Outputs may be read after fmi2Terminate: with the plan dropped mid-making, a_cmd past the window is 0."""
    monkeypatch.setattr(Planner, "calculate", _slow_plan([], rounds=100))
    ctl = EStopController(Rig(0.5, 0.9), "steps", 4, log=lambda *_: None, background=True)
    m = Measurement(True, 0.0, 0.27, 0.0, 0.0)
    ctl.step(0.0, 1e-3, m)
    ctl.close()
    assert ctl.command(0.5, m) == 0.0 and ctl.stop_time == 0.0


@pytest.mark.parametrize("value, expected", [(None, True), ("1", True), ("0", False), (" 0 ", False)])
def test_background_planning_can_be_switched_off(monkeypatch, value, expected):
    if value is None:
        monkeypatch.delenv(background.ENVIRONMENT, raising=False)
    else:
        monkeypatch.setenv(background.ENVIRONMENT, value)
    assert background.enabled() is expected



def _cancel_on_entry(job_box, function):
    def wrapped(*args, **kwargs):
        job_box[0].cancel()
        return function(*args, **kwargs)
    return wrapped


def _count_after_cancel(job_box, counted, function):
    def wrapped(*args, **kwargs):
        if job_box[0].cancelled:
            counted.append(1)
        return function(*args, **kwargs)
    return wrapped


@pytest.mark.parametrize("family, n, cycle", [("poly", 5, None), ("steps", 4, 0.01)],
                         ids=["brent", "cycle-bisection"])
def test_a_plan_cancelled_inside_the_cores_search_stops_at_that_checkpoint(family, n, cycle):
    """The core's search (cb_search.c: the scan, then Brent's method or integer bisection on the cycle grid)
    reports every shaping time it tries through progress; a cancel that arrives during the bisection (at the
    last-but-one trial of the whole search) takes effect at that checkpoint: no further trial is reported and
    the plan is cancelled, not made (counted in trials, not wall time)."""
    rig = Rig(1.0, 0.9)
    whole = []
    plan_stop(rig, EStopState(0.27), family, n, cycle_time=cycle, progress=whole.append)
    assert len(whole) >= 4
    cancel_at, seen = len(whole) - 1, []

    def progress(job):
        def check(T):
            seen.append(T)
            if len(seen) == cancel_at:
                job.cancel()
            job.check(T)
        return check

    job = background.PlanJob(lambda job: plan_stop(rig, EStopState(0.27), family, n, cycle_time=cycle,
                                                   progress=progress(job)))
    job._run()
    with pytest.raises(background.Cancelled):
        job.result()
    assert seen == whole[:cancel_at]


@pytest.mark.parametrize("rig, family, n, cycle, robust, entered, trial", [
    (Rig(1.0, 0.9), "time-optimal", 3, 0.01, 0.0, (optimal, "_sampled_near"), (optimal, "_fixed_first")),
    (Rig(1.0, 0.9), "time-optimal", 3, 0.01, 0.1, (optimal, "_sampled"), (ShapingProblem, "solve"))],
    ids=["sampled-optimum", "robust-sampled-optimum"])
def test_a_plan_cancelled_inside_the_search_stops_at_the_next_trial(monkeypatch, rig, family, n, cycle, robust,
                                                                    entered, trial):
    """A cancel that arrives as the time-optimal refinement on a cycle grid starts (optimal.py, in Python) takes
    effect at the next checkpoint: after exactly one more trial, not at the end of the search (counted in
    trials, not wall time; before the checkpoints the search ran on and the plan was made)."""
    job_box, counted = [None], []
    monkeypatch.setattr(*entered, _cancel_on_entry(job_box, getattr(*entered)))
    monkeypatch.setattr(*trial, _count_after_cancel(job_box, counted, getattr(*trial)))
    job_box[0] = background.PlanJob(lambda job: plan_stop(rig, EStopState(0.27), family, n, cycle_time=cycle,
                                                           robust=robust, progress=job.check))
    job_box[0]._run()
    with pytest.raises(background.Cancelled):
        job_box[0].result()
    assert len(counted) == 1
