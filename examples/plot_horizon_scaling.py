"""
Compute time against the horizon length
=======================================

Every part of an iteration (linearization, the two Riccati sweeps, the projection's
rollouts) is one pass over the horizon, so the cost of a solve grows linearly with the
number of steps N. This example times :func:`craneopt.optimize` on windows of the
superellipse from N = 5 to N = 200 (10 Hz, from the reference's start state) and the
closed loop's per-period solve time at 30 Hz. The times are those of the machine that
built this page (the best of a few repeats, to cut the noise of a shared machine).
"""

# %%
import craneopt
import matplotlib.pyplot as plt
import numpy as np
from craneopt.simulate import DEFAULT_Q, DEFAULT_R

crane = craneopt.PlanarCrane()
ref = craneopt.Superellipse()
vi = craneopt.MidpointVI(crane, dt=0.1)

Ns = np.array([5, 10, 20, 40, 80, 120, 160, 200])
best_solve, per_iter = [], []
for N in Ns:
    X_ref, U_ref = ref.window(0.1 * np.arange(N + 1))
    times, its = [], 0
    for _ in range(5):
        sol = craneopt.optimize(vi, X_ref[0], X_ref, U_ref, DEFAULT_Q, DEFAULT_R)
        times.append(sol.solve_time_s)
        its = len(sol.history)
    best_solve.append(min(times))
    per_iter.append(min(times) / its)
best_solve_a, per_iter_a = np.array(best_solve), np.array(per_iter)
slope, intercept = np.polyfit(Ns, per_iter_a, 1)
print(f"per direction computation: {1e6 * slope:.2f} us per step + {1e6 * intercept:.1f} us")

fig, ax = plt.subplots(figsize=(7, 4))
ax.plot(Ns, 1e3 * best_solve_a, "o-", label="whole solve (to 1e-6)")
ax.plot(Ns, 1e3 * per_iter_a, "s-", label="per direction computation")
ax.plot(Ns, 1e3 * (slope * Ns + intercept), "k--", lw=0.8, label="linear fit")
ax.set_xlabel("horizon N [steps]")
ax.set_ylabel("wall time [ms]")
ax.set_title("One window, cold start from the reference rollout")
ax.legend()
fig.tight_layout()

# %%
# In closed loop
# --------------
# Warm-started from the previous plan, a converged solve takes two or three iterations,
# so the per-period time stays far below the 33 ms period even for a 3 s horizon.
rows = craneopt.run_sweep(crane, ref, freqs=(30.0,), horizons_s=(0.2, 0.5, 1.0, 2.0, 3.0))
fig, ax = plt.subplots(figsize=(7, 4))
N30 = np.array([r.horizon_steps for r in rows])
mean = np.array([r.time_mean_s for r in rows]) * 1e3
mx = np.array([r.time_max_s for r in rows]) * 1e3
ax.plot(N30, mean, "o-", label="mean per period")
ax.plot(N30, mx, "v:", label="max per period")
ax.axhline(1e3 / 30.0, color="k", ls="--", lw=0.8, label="control period")
ax.set_yscale("log")
ax.set_xlabel("horizon N [steps] at 30 Hz")
ax.set_ylabel("solve time [ms]")
ax.legend()
fig.tight_layout()
for r in rows:
    print(f"N = {r.horizon_steps:3d}: mean {1e3 * r.time_mean_s:.3f} ms, max {1e3 * r.time_max_s:.3f} ms, "
          f"{r.iterations_mean:.2f} iterations")
