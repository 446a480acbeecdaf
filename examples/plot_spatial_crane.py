"""
The 3-D crane
=============

The same controller on :class:`craneopt.SpatialCrane`: the robot moves in a horizontal
plane, the string length is the third kinematic input, and the mass follows a
figure-eight (:class:`craneopt.Lissajous3D`) that dips as it crosses. Every size comes from
the system (``nx = 12``, ``nu = 3``); the true plant is the continuous 3-D crane.
"""

# %%
import craneopt

crane = craneopt.SpatialCrane()
print(crane.nx, crane.nu, crane.state_names)
ref = craneopt.Lissajous3D()
run = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=10, plant="continuous",
                            t_final=10.0)
print(run.summary())

# %%
# The mass coordinates against time (x, y and z), reference dashed.
fig = craneopt.plot_tracking(run, title="3-D crane, 10 Hz, N = 10")

# %%
# A top view of the path with the robot's track, and a side view.
fig = craneopt.plot_path(run, title="3-D crane: top and side views")
