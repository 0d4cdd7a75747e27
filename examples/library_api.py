#!/usr/bin/env python3
"""The cranebrake library in a few lines: plan an e-stop, look at it, check it by simulating the plant.

    .venv/bin/python examples/library_api.py
"""
from cranebrake import EStopState, Rig, plan_stop
from cranebrake.verify import simulate

rig = Rig(length=0.5, a_max=0.9)                    # cable length L [m], acceleration limit [m/s²]
plan = plan_stop(rig, EStopState(speed=0.27), "steps", 4, cycle_time=0.01)   # on a 10 ms controller cycle

print(f"{plan.name}: braking {plan.stage.duration_applied:.3f} s, then shaping {plan.shaping_time:.3f} s")
print(f"safety limit X = {plan.safety_limit:.6f} m, payload goes to {plan.payload_max_excursion:.6f} m")
print(f"stops in {plan.duration:.3f} s, residual swing {plan.residual_swing_amplitude:.1e} rad, "
      f"peak |u''| {plan.peak_acceleration:.3f} m/s²")
for seg in plan.segments[:3]:                         # u'' = Σ c_k (t - start)^k on [start, end)
    print(f"  u'' = {seg.coefficients[0]:+.4f} m/s² on [{seg.start:.3f}, {seg.end:.3f}) s")

sample = plan.at_time([0.0, plan.stage.duration, plan.duration])  # exact closed-form state
print("trolley speed at the e-stop, at t_d, at rest:", [f"{v:.4f}" for v in sample.velocity])

# independent check: integrate the plant ODE (scipy) under the plan's segment table, 2 s beyond the stop
trajectory = simulate(plan.segments, rig.length, rig.gravity, speed=0.27, t_end=plan.duration + 2.0)
print(f"ODE: max payload {trajectory.x_payload.max():.6f} m, final speed {trajectory.v[-1]:.1e} m/s, "
      f"swing left {trajectory.swing_amplitude(rig.length, rig.gravity):.1e} rad")
