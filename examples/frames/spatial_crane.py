"""
Frames system: the 3-D crane
============================

The 3-D crane as a frames system: the mass hangs from a robot moving in a horizontal
plane at height 1 m (z up), on a string of length ``r``.

Configurations ``[xm, ym, zm, xr, yr, r]`` as ``craneopt.SpatialCrane``: the mass position is
dynamic, the robot position and the string length kinematic. The reference is the library's
3-D Lissajous curve. Demo: ``craneopt demo --system examples/frames/spatial_crane.py --out DIR``
(the file convention is in ``planar_crane.py``).
"""

from craneopt import Lissajous3D
from craneopt import frames as tf

system = tf.System()
system.import_frames([
    tf.tx("xm", name="x-mass"), [
        tf.ty("ym", name="y-mass"), [
            tf.tz("zm", name="mass", mass=0.1244)]],
    tf.tz(1.0, name="robot_plane"), [
        tf.tx("xr", name="x-robot", kinematic=True), [
            tf.ty("yr", name="robot", kinematic=True)]]])
tf.Gravity(system, (0, 0, -9.81))
tf.Damping(system, 0.05)
tf.Distance(system, "mass", "robot", "r")

reference = tf.TrajectoryReference(system, Lissajous3D().configuration)
freq = 10.0  # [Hz]
horizon_steps = 10
t_final = 10.0  # [s]
