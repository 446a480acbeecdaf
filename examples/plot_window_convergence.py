"""
One window's optimization and its convergence
=============================================

A single call of :func:`craneopt.optimize`: a 2 s window of the superellipse (20 steps at
10 Hz) from a state of a closed-loop run, 3 s into it. Every iterate is a trajectory of the
integrator (the projection rolls the candidate out under LQR feedback), so the cost can be
read at every iteration; ``dcost`` is the directional derivative of the cost along the
descent direction, which the optimizer drives below its tolerance.
"""

# %%
import craneopt
import matplotlib.pyplot as plt
import numpy as np
from craneopt.simulate import DEFAULT_Q, DEFAULT_R

crane = craneopt.PlanarCrane()
ref = craneopt.Superellipse()
run = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=10, t_final=4.0)
vi = craneopt.MidpointVI(crane, dt=0.1)

k0 = 30  # t = 3 s
times = run.t[k0] + 0.1 * np.arange(21)
X_ref, U_ref = ref.window(times)
sol = craneopt.optimize(vi, run.X[k0], X_ref, U_ref, DEFAULT_Q, DEFAULT_R, tolerance=1e-6)
print(sol.status.name, f"{sol.iterations} iterations, cost {sol.initial_cost:.5g} -> {sol.cost:.5g}")
for i, rec in enumerate(sol.history):
    print(f"{i}: {rec.method:8s} cost {rec.cost:.6g}  dcost {rec.dcost:+.3e}  "
          f"armijo exponent {rec.armijo_exponent}")

fig = craneopt.plot_convergence(sol, tolerance=1e-6, title="Steepest first, then Newton (the default)")

# %%
# The three descent models
# ------------------------
# The quadratic model of the LQ subproblem decides the rate. ``steepest`` (identity
# weights) converges linearly. ``quasi`` (the cost's own Hessian, a Gauss-Newton model)
# and ``newton`` (plus the second derivatives of the dynamics contracted with the costate)
# converge in a few iterations: over a 2 s window the crane is mildly nonlinear, so the
# curvature of the dynamics adds little here. The default takes one steepest step first
# because far from the optimum the Newton model need not be positive definite (the
# optimizer then falls back newton → quasi → steepest).
fig, ax = plt.subplots(figsize=(7, 3.6))
for methods in [("steepest", "steepest"), ("quasi", "quasi"), ("steepest", "newton")]:
    s = craneopt.optimize(vi, run.X[k0], X_ref, U_ref, DEFAULT_Q, DEFAULT_R, tolerance=1e-10,
                          max_iterations=40, methods=methods)
    ax.semilogy([abs(r.dcost) for r in s.history], marker="o", ms=3,
                label=f"{methods[0]} then {methods[1]} ({s.status.name})")
ax.axhline(1e-10, color="k", ls="--", lw=0.8)
ax.set_xlabel("iteration")
ax.set_ylabel("|dcost|")
ax.legend()
fig.tight_layout()
