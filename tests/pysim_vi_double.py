"""A small pure-Python midpoint VI (MODEL_SPEC §2, closed form), a test double for the core.

Only for the tests of the pure-Python layer while ``craneopt._core`` has no MidpointVI, and
as an independent cross-check afterwards. ``linearize`` uses central finite differences.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np


def seed_crane(**kw: float) -> SimpleNamespace:
    p = dict(mass=0.1244, gravity=9.81, damping=0.05, robot_height=1.0)
    p.update(kw)
    return SimpleNamespace(**p)


class PyMidpointVI:
    def __init__(self, crane: Any, dt: float) -> None:
        self.crane = crane
        self.dt = float(dt)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        m, g, c, h0 = self.crane.mass, self.crane.gravity, self.crane.damping, self.crane.robot_height
        dt = self.dt
        x1, y1, a1, _r1, px, py = (float(v) for v in x[:6])
        a2, r2 = float(u[0]), float(u[1])
        den = m + c * dt
        ax = x1 + dt * px / den
        bx = 2.0 * dt * (x1 - a1) / den
        ay = y1 + dt * (py - 0.5 * dt * m * g) / den
        by = 2.0 * dt * (y1 - h0) / den
        dx, dy = ax - a2, ay - h0
        A = bx * bx + by * by
        B = -2.0 * (bx * dx + by * dy)
        C = dx * dx + dy * dy - r2 * r2
        disc = B * B - 4.0 * A * C
        q = -0.5 * (B + math.copysign(math.sqrt(disc), B))
        lam = C / q
        x2 = ax - bx * lam
        y2 = ay - by * lam
        out = np.empty(8)
        out[0], out[1], out[2], out[3] = x2, y2, a2, r2
        out[4] = m * (x2 - x1) / dt
        out[5] = m * (y2 - y1) / dt - 0.5 * dt * m * g
        out[6] = (a2 - float(x[2])) / dt
        out[7] = (r2 - float(x[3])) / dt
        return out

    def linearize(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, float)
        u = np.asarray(u, float)
        h = 1e-6
        A = np.empty((8, 8))
        B = np.empty((8, 2))
        for i in range(8):
            e = np.zeros(8)
            e[i] = h
            A[:, i] = (self.step(x + e, u) - self.step(x - e, u)) / (2 * h)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            B[:, i] = (self.step(x, u + e) - self.step(x, u - e)) / (2 * h)
        return A, B

    def rollout(self, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
        X = np.empty((len(U) + 1, 8))
        X[0] = x0
        for k, u in enumerate(U):
            X[k + 1] = self.step(X[k], u)
        return X
