"""
Your own system: a pendulum on a force-driven cart
==================================================

A system defined in trep's frame syntax (:mod:`craneopt.frames`) runs through the same
controller as the built-in cranes. A cart (1 kg) on a rail carries a pendulum (0.5 m, a
0.25 kg bob); the input is the horizontal force on the cart (a ``ConfigForce``), so both
configurations are dynamic: ``x = [xc, th, p_xc, p_th]``, ``u = [u_xc]``. The controller
moves the cart back and forth while keeping the pendulum hanging, from noisy measurements of
``(xc, th)`` through the EKF.
"""

# %%
import craneopt
import numpy as np
from craneopt import frames as tf

system = tf.System()
system.import_frames([
    tf.tx("xc", name="cart", mass=1.0), [
        tf.rz("th", name="pivot"), [
            tf.ty(-0.5, name="bob", mass=0.25)]]])
tf.Gravity(system, (0, -9.81, 0))
tf.Damping(system, 0.05)
tf.ConfigForce(system, "xc", "u_xc")
print(system.tree_view())
print(system.state_names, system.input_names)

# %%
# The reference: the cart back and forth over 0.3 m in 5 s (starting at rest), the
# pendulum still; the reference force is the one a rigid pendulum would need. The momenta of the reference rows are
# those the midpoint VI has along the path (``targets="consistent"``).
w = 2 * np.pi / 5.0


def path(t):
    return np.stack([0.15 * (1 - np.cos(w * t)), np.zeros_like(t)], axis=1)


ref = tf.TrajectoryReference(system, path,
                             forces=lambda t: (1.25 * 0.15 * w**2 * np.cos(w * t))[:, None])
run = craneopt.simulate_rhc(system, ref, freq=20.0, horizon_steps=20, t_final=8.0,
                            Q=np.diag([20.0, 20.0, 0.1, 0.1]), R=np.diag([0.01]),
                            noise_std=0.003, estimator="ekf")
print(run.summary())

# %%
# The dynamic configurations (the cart position and the pendulum angle) against time,
# reference dashed, the EKF's estimate dotted.
fig = craneopt.plot_tracking(run, title="Forced cart pendulum, 20 Hz, N = 20, EKF")

# %%
# The frame tree at a few instants: the cart's frame on the rail, the pendulum link and
# the bob's path (its reference dashed).
fig = craneopt.plotting.plot_frame_tree(system, run, snapshots=7)
