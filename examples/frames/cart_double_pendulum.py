"""
Frames system: a double pendulum on a kinematic cart
====================================================

A double pendulum hanging from a cart whose position is kinematic (the input sets it).

Two point masses (0.2 kg each) on massless links of 0.5 m, joint angles ``th1`` (from the
downward vertical) and ``th2`` (relative to the first link), light joint damping; the cart
position ``xc`` is the input. State ``[th1, th2, xc, p_th1, p_th2, v_xc]``, input ``[xc]``.

The task: carry the pendulum back and forth over 0.4 m (the cart follows a cosine of 6 s,
starting at rest) while keeping both links hanging still. The angles' targets are 0 and their momenta the
path's (``TrajectoryReference``); the weight on the cart position is raised so the cart
follows its path. Demo: ``craneopt demo --system examples/frames/cart_double_pendulum.py
--out DIR`` (the file convention is in ``planar_crane.py``).
"""

import numpy as np
from craneopt import frames as tf

system = tf.System()
system.import_frames([
    tf.tx("xc", name="cart", kinematic=True), [
        tf.rz("th1", name="joint1"), [
            tf.ty(-0.5, name="m1", mass=0.2), [
                tf.rz("th2", name="joint2"), [
                    tf.ty(-0.5, name="m2", mass=0.2)]]]]])
tf.Gravity(system, (0, -9.81, 0))
tf.Damping(system, 0.01)


def path(t: np.ndarray) -> np.ndarray:
    """Configurations ``(K, 3)`` = [th1, th2, xc] at times ``t (K,)`` [s]."""
    q = np.zeros((len(t), 3))
    q[:, 2] = 0.2 * (1.0 - np.cos(2.0 * np.pi * t / 6.0))
    return q


reference = tf.TrajectoryReference(system, path)
freq = 20.0  # [Hz]
horizon_steps = 20  # 1 s
t_final = 12.0  # [s]
#: Weights: the angles 20, the cart 5 (it must follow), momenta 0.1, cart velocity 1.
Q = np.diag([20.0, 20.0, 5.0, 0.1, 0.1, 1.0])
R = np.diag([0.1])
