"""
Robustness to model mismatch (Monte Carlo)
==========================================

Closed loops where the plant's mass and damping differ from the controller's model and
the measurements are noisy, each drawn from a distribution with its own seed
(:func:`craneopt.run_monte_carlo`). The table is the same for any number of workers; pass
``executor=`` (a process pool or a dask client) to spread a large study.
"""

# %%
import craneopt
from craneopt.studies import Normal, Uniform, plot_robustness

rows = craneopt.run_monte_carlo(
    craneopt.PlanarCrane(), craneopt.Superellipse(), n_runs=24, seed=1,
    mass_scale=Uniform(0.4, 1.8), damping_scale=Normal(1.0, 0.2, low=0.2, high=2.0),
    noise_std=Uniform(0.0, 0.005), t_final=6.0)
ok = sum(r.success for r in rows)
print(f"{ok} of {len(rows)} runs succeeded")
for r in sorted(rows, key=lambda r: r.mass_scale)[::6]:
    print(f"mass x{r.mass_scale:.2f}: RMS {1e3 * r.rms_error_m:.1f} mm")

# %%
# RMS error against the mass mismatch (it grows on both sides of the model mass), and the
# success rate against the noise level.
fig = plot_robustness(rows)
