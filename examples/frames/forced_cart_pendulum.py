"""
Frames system: a pendulum on a force-driven cart
================================================

trep's pendulum on a force-driven cart (the system of ``reference/frames``).

A cart (1 kg) on a rail carries a pendulum of length 0.5 m with a 0.25 kg bob; both the
cart position ``xc`` and the angle ``th`` are dynamic, and the input is the horizontal
force ``u_xc`` [N] on the cart (``ConfigForce``). State ``[xc, th, p_xc, p_th]``, input
``[u_xc]``.

The task: move the cart back and forth over 0.3 m (a cosine of 5 s, starting at rest)
with the pendulum hanging still. The reference force is the one a rigid pendulum would
need, (M + m)·ẍ_c; the pendulum cannot hang exactly still while the cart accelerates, so
its angle stays within a few hundredths of a radian of the target. Demo: ``craneopt demo
--system examples/frames/forced_cart_pendulum.py --out DIR`` (the file convention is in
``planar_crane.py``).
"""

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

AMPLITUDE, PERIOD = 0.3, 5.0  # [m], [s]
OMEGA = 2.0 * np.pi / PERIOD


def path(t: np.ndarray) -> np.ndarray:
    """Configurations ``(K, 2)`` = [xc, th] at times ``t (K,)`` [s]."""
    return np.stack([0.5 * AMPLITUDE * (1.0 - np.cos(OMEGA * t)), np.zeros_like(t)], axis=1)


def force(t: np.ndarray) -> np.ndarray:
    """The reference force ``(K, 1)`` [N]: (M + m) times the path's acceleration."""
    return (1.25 * 0.5 * AMPLITUDE * OMEGA**2 * np.cos(OMEGA * t))[:, None]


reference = tf.TrajectoryReference(system, path, forces=force)
freq = 20.0  # [Hz]
horizon_steps = 20  # 1 s
t_final = 10.0  # [s]
#: Weights: positions 20, momenta 0.1; the force 0.01 per N².
Q = np.diag([20.0, 20.0, 0.1, 0.1])
R = np.diag([0.01])
