"""
Frames system: the planar crane
===============================

The planar crane of the paper, written as a frames system (issue 12's example).

A mass (0.1244 kg) hangs on a string of length ``r`` from a robot that moves along a rail
at height 1 m; the robot position ``xr`` and the string length ``r`` are kinematic
(the inputs set them), the mass position ``(xm, ym)`` is dynamic. This is the same system
as ``craneopt.PlanarCrane()``: the same state ``[xm, ym, xr, r, p_xm, p_ym, v_xr, v_r]``
and the same discrete equations (``tests/test_frames_reference.py`` checks it to round-off).

Run the closed loop with ``craneopt demo --system examples/frames/planar_crane.py --out DIR``.
The demo file convention (``craneopt demo --system``; the tutorial "Define your own system"): ``system`` (a
:class:`craneopt.frames.System`) and ``reference`` (an object with ``window(times)``) are
required; ``freq`` [Hz], ``horizon_steps``, ``t_final`` [s], ``Q``, ``R`` and ``view`` are
optional.
"""

from craneopt import Superellipse
from craneopt import frames as tf

system = tf.System()
system.import_frames([
    tf.tx("xm", name="x-mass"), [
        tf.ty("ym", name="y-mass", mass=0.1244)],
    tf.ty(1.0, name="robot_plane"), [
        tf.tx("xr", name="x-robot", kinematic=True)]])
tf.Gravity(system, (0, -9.81, 0))
tf.Damping(system, 0.05)
tf.Distance(system, "y-mass", "x-robot", "r")

#: The paper's superellipse; its configurations [xm, ym, xr, r] are the system's.
reference = tf.TrajectoryReference(system, Superellipse().configuration)
freq = 10.0  # control rate [Hz]
horizon_steps = 10  # 1 s
t_final = 10.0  # [s]
# Q, R: the default rule (craneopt.systems.default_weights), the paper's weights here.
