"""A small Python re-implementation of the projection-based optimizer (MODEL_SPEC §6).

Test double only: it lets the closed-loop bookkeeping of ``simulate_rhc`` be checked against
``rhc_runs.json`` with the core's VI primitives (``step``, ``linearize``, ``second_order``,
``tv_lqr``) before, and independently of, the compiled optimizer. Written from the math in
MODEL_SPEC; not tuned for speed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

BETA = 0.7
ALPHA = 1e-5


@dataclass
class PySolution:
    X: np.ndarray
    U: np.ndarray
    cost: float
    iterations: int
    status: str
    solve_time_s: float = 0.0
    history: list[tuple[float, float, str]] = field(default_factory=list)


def _cost(X: np.ndarray, U: np.ndarray, Xr: np.ndarray, Ur: np.ndarray, Q: np.ndarray, R: np.ndarray) -> float:
    E = X - Xr
    dU = U - Ur
    return float(0.5 * np.einsum("ij,jk,ik->", E, Q, E) + 0.5 * np.einsum("ij,jk,ik->", dU, R, dU))


def optimize(
    vi: Any, tv_lqr: Any, x0: np.ndarray, Xr: np.ndarray, Ur: np.ndarray, Q: np.ndarray, R: np.ndarray,
    tolerance: float = 1e-6, max_steps: int = 100,
) -> PySolution:
    import time

    t_start = time.perf_counter()
    N = Ur.shape[0]
    I8, I2 = np.eye(8), np.eye(2)
    U = np.array(Ur, dtype=float)
    X = np.asarray(vi.rollout(x0, U), dtype=float)
    hist: list[tuple[float, float, str]] = []
    accepted = 0
    for it in range(max_steps):
        cost0 = _cost(X, U, Xr, Ur, Q, R)
        A = np.empty((N, 8, 8))
        B = np.empty((N, 8, 2))
        for k in range(N):
            A[k], B[k] = vi.linearize(X[k], U[k])
        Kp, _ = tv_lqr(A, B, I8, I2, I8)
        q = (X - Xr) @ Q  # Q symmetric
        r = (U - Ur) @ R
        methods = ["steepest"] if it == 0 else ["newton", "quasi", "steepest"]
        for method in methods:
            if method == "steepest":
                Qm = np.broadcast_to(I8, (N + 1, 8, 8))
                Sm = np.zeros((N, 8, 2))
                Rm = np.broadcast_to(I2, (N, 2, 2))
            elif method == "quasi":
                Qm = np.broadcast_to(Q, (N + 1, 8, 8))
                Sm = np.zeros((N, 8, 2))
                Rm = np.broadcast_to(R, (N, 2, 2))
            else:
                Qm = np.empty((N + 1, 8, 8))
                Sm = np.empty((N, 8, 2))
                Rm = np.empty((N, 2, 2))
                Qm[N] = Q
                z = q[N].copy()
                for k in range(N - 1, -1, -1):
                    fxx, fxu, fuu = vi.second_order(X[k], U[k], z)
                    Qm[k] = Q + fxx
                    Sm[k] = fxu
                    Rm[k] = R + fuu
                    z = q[k] - Kp[k].T @ r[k] + (A[k] - B[k] @ Kp[k]).T @ z
            P = np.array(Qm[N])
            b = q[N].copy()
            K = np.empty((N, 2, 8))
            C = np.empty((N, 2))
            for k in range(N - 1, -1, -1):
                BtP = B[k].T @ P
                G = Rm[k] + BtP @ B[k]
                BPA_S = BtP @ A[k] + Sm[k].T
                K[k] = np.linalg.solve(G, BPA_S)
                C[k] = np.linalg.solve(G, B[k].T @ b + r[k])
                b = q[k] - K[k].T @ r[k] + (A[k] - B[k] @ K[k]).T @ b
                P = Qm[k] + A[k].T @ P @ A[k] - BPA_S.T @ K[k]
                P = 0.5 * (P + P.T)
            dX = np.zeros((N + 1, 8))
            dU = np.empty((N, 2))
            for k in range(N):
                dU[k] = -K[k] @ dX[k] - C[k]
                dX[k + 1] = A[k] @ dX[k] + B[k] @ dU[k]
            dcost = float(np.sum(q * dX) + np.sum(r * dU))
            if dcost <= 0.0:
                break
        hist.append((cost0, dcost, method))
        if abs(dcost) < tolerance:
            return PySolution(X, U, cost0, accepted, "CONVERGED", time.perf_counter() - t_start, hist)
        ok = False
        for i in range(30):
            lam = BETA**i
            bX = X + lam * dX
            bU = U + lam * dU
            nX = np.empty_like(X)
            nU = np.empty_like(U)
            nX[0] = bX[0]
            for k in range(N):
                nU[k] = bU[k] - Kp[k] @ (nX[k] - bX[k])
                nX[k + 1] = vi.step(nX[k], nU[k])
            if _cost(nX, nU, Xr, Ur, Q, R) < cost0 + ALPHA * lam * dcost:
                X, U = nX, nU
                ok = True
                accepted += 1
                break
        if not ok:
            return PySolution(X, U, cost0, accepted, "LINE_SEARCH_FAILED", time.perf_counter() - t_start, hist)
    return PySolution(X, U, _cost(X, U, Xr, Ur, Q, R), accepted, "MAX_ITERATIONS", time.perf_counter() - t_start, hist)


class PyController:
    """The RHC per-period logic of API.md (cold start: rollout of the reference inputs)."""

    def __init__(self, vi: Any, tv_lqr: Any, Q: np.ndarray, R: np.ndarray, tolerance: float = 1e-6) -> None:
        self.vi, self.tv_lqr, self.Q, self.R, self.tolerance = vi, tv_lqr, Q, R, tolerance
        self.last_solution: PySolution | None = None

    def step(self, x_est: np.ndarray, Xw: np.ndarray, Uw: np.ndarray, u_now: np.ndarray | None = None) -> np.ndarray:
        assert u_now is not None
        x_start = self.vi.step(x_est, u_now)
        sol = optimize(self.vi, self.tv_lqr, x_start, Xw, Uw, self.Q, self.R, self.tolerance)
        self.last_solution = sol
        return np.array(sol.U[0], dtype=np.float64)
