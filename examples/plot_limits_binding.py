"""
Limits that bind
================

The paper's superellipse asks the robot to travel about ±0.5 m. Here its rail is shorter
(``xr`` in ±0.42 m) and the winch keeps the string length ``r`` in [0.9, 1.1] m, so the
limits bind on every lap. :class:`craneopt.Limits` goes to the optimizer: every iterate
is a trajectory of the crane *inside* the limits (log barriers, a strictly feasible start,
a line search that rejects trials outside), so each input the controller sends respects
them, whatever the solve's status. The true plant is the continuous crane.
"""

# %%
import craneopt
import numpy as np

crane = craneopt.PlanarCrane()
ref = craneopt.Superellipse()
limits = craneopt.Limits(u_lower=[-0.42, 0.9], u_upper=[0.42, 1.1])
free = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=10, plant="continuous",
                             t_final=12.0)
bound = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=10, plant="continuous",
                              t_final=12.0, limits=limits)
print("without limits:", free.summary())
print("with limits:   ", bound.summary())

# %%
# Every applied input is inside the box (to round-off), and the rail limit is active in
# a good share of the periods: the controller trades tracking error for staying on the rail.
U = np.asarray(bound.U)
lo, hi = np.asarray(limits.u_lower), np.asarray(limits.u_upper)
print("worst excursion beyond a limit [m]:", float(max(np.max(lo - U), np.max(U - hi), 0.0)))
at_rail = np.mean(np.isclose(np.abs(U[:, 0]), 0.42, atol=1e-3))
print(f"periods with the robot at the rail's end: {100 * at_rail:.0f} %")
print(f"max robot travel without limits: {np.max(np.abs(np.asarray(free.U)[:, 0])):.3f} m")

# %%
# The tracking figure draws the rail limits and shades where they bind.
fig = craneopt.plot_tracking([free, bound], title="10 Hz, N = 10: without and with limits")

# %%
# The path of the mass and of the robot, with the rail's ends.
fig = craneopt.plot_path([free, bound], title="the mass path with a short rail")
