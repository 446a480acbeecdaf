"""Ctrl-C reaches a long compiled call: it raises KeyboardInterrupt soon after SIGINT.

Each case runs in a subprocess (so a late signal cannot hit pytest itself): a timer thread
sends SIGINT to the process while the main thread is inside a call that would run for
many seconds, and the child prints the delay from the signal to the KeyboardInterrupt.
The bindings poll for signals at most every 20 ms (every integrator call and every 256
stages of a Riccati recursion count towards a poll); the assertion is generous (< 1 s) so
that it holds on a loaded machine (measured on an idle machine: 0.003-0.06 s).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

PRELUDE = textwrap.dedent(
    """
    import json, os, signal, threading, time
    import numpy as np
    import craneopt

    # A shell starts background jobs with SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler; set it as an interactive session has it.
    signal.signal(signal.SIGINT, signal.default_int_handler)

    crane = craneopt.PlanarCrane()
    vi = craneopt.MidpointVI(crane, dt=0.01)
    x0 = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    Q = np.diag([20.0, 20, 0.1, 0.1, 0.1, 0.1, 1, 1])
    R = np.diag([0.1, 0.1])

    def window(n):
        t = 0.01 * np.arange(n + 1)
        X = np.zeros((n + 1, 8))
        X[:, 0] = X[:, 2] = 0.2 * np.sin(t)
        X[:, 3] = 1.0
        return X, X[1:, 2:4].copy()

    sent = []

    def fire():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    def run(call):
        start = time.perf_counter()
        threading.Timer(0.3, fire).start()
        try:
            call()
        except KeyboardInterrupt:
            end = time.perf_counter()
            print(json.dumps({"latency": end - sent[0], "signal_at": sent[0] - start,
                              "ran": end - start}))
        else:
            print(json.dumps({"finished": time.perf_counter() - start}))
    """
)

CASES = {
    "rollout": """
        n = 5_000_000
        U = np.column_stack([0.05 * np.sin(np.arange(n) * 0.01), np.ones(n)])
        run(lambda: vi.rollout(x0, U))
    """,
    "optimize": """
        X, U = window(20_000)
        run(lambda: craneopt.optimize(vi, x0, X, U, Q, R, tolerance=1e-300,
                                      max_iterations=1000))
    """,
    "controller_step": """
        X, U = window(200_000)
        ctrl = craneopt.RecedingHorizonController(vi, Q, R, horizon_steps=200_000,
                                                  budget_s=None, tolerance=1e-300,
                                                  max_iterations=1000)
        run(lambda: ctrl.step(x0, X, U, u_now=U[0]))
        # The interrupted controller was reset: it needs u_now again.
        try:
            ctrl.step(x0, X, U)
        except ValueError as e:
            assert "u_now" in str(e)
    """,
    "dare": """
        # P grows without bound (B = 0), so the iteration runs to its cap each time.
        def many():
            for _ in range(100):
                try:
                    craneopt.dare(np.eye(8), np.zeros((8, 2)), Q, R, tolerance=1e-300,
                                  max_iterations=1_000_000)
                except craneopt.LqrError:
                    pass
        run(many)
    """,
    "tv_lqr": """
        n = 1_000_000
        A = np.broadcast_to(np.eye(8), (n, 8, 8))
        B = np.broadcast_to(np.vstack([np.zeros((6, 2)), np.eye(2)]), (n, 8, 2))
        def many():
            for _ in range(100):
                craneopt.tv_lqr(A, B, Q, R, Q)
        run(many)
    """,
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_sigint_interrupts_a_long_call(case: str) -> None:
    code = PRELUDE + textwrap.dedent(CASES[case])
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert "latency" in result, f"the call finished without noticing SIGINT: {result}"
    # The signal came while the call ran (it was raised inside the call, not after it
    # returned: a finished call prints "finished"), and the call stopped soon after.
    # Orders of events, not the timer's 0.3 s: a timer may fire a hair early on its clock.
    assert 0.0 < result["signal_at"] <= result["ran"], result
    assert result["latency"] < 1.0, result
    print(case, result)
