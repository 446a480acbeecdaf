"""
Fig. 2: cost and compute time against the horizon length
=========================================================

The paper's Fig. 2: closed-loop receding-horizon control of the crane along the
superellipse (10 s, ideal VI plant) at 10 Hz and 30 Hz for horizons from 0.2 s to 2 s.
Left, the normalized closed-loop cost ``J_norm`` (MODEL_SPEC §7); right, the optimizer's
wall time per control period (mean ± std) against the control period (dashed): below it the
controller is real-time feasible.

The paper's protocol (``targets="paper"``, cold starts, reference inputs in the first two
periods) reproduces the reference runs of the original library, drawn as crosses; its
times are those of the original Python code, 2–3 orders of magnitude above these.
"""

# %%
# The sweep with the paper's protocol
# -----------------------------------
from pathlib import Path

import craneopt
import numpy as np
from craneopt.sweep import rows_from_reference_runs

crane = craneopt.PlanarCrane()
paper = craneopt.run_sweep(
    crane,
    craneopt.Superellipse(targets="paper"),
    freqs=(10.0, 30.0),
    horizons_s=(0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0),
    warm_start=False,
    first_input="reference",
)

# The reference runs ship with the source tree (tests/data); skip the overlay elsewhere.
here = Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()
runs_json = here.parent / "tests" / "data" / "rhc_runs.json"
reference = rows_from_reference_runs(runs_json) if runs_json.exists() else None

fig = craneopt.plot_cost_and_time_vs_horizon(
    paper, reference_rows=reference, title="The paper's protocol (crosses: the reference runs)"
)

# %%
# The same numbers as a table; where a reference run exists the two ``J_norm`` agree.
ref_j = {(r.freq, r.horizon_steps): r.J_norm for r in (reference or [])}
print(" f [Hz]   N  horizon [s]   J_norm     reference   RMS [mm]  solve [ms]")
for r in paper:
    rj = ref_j.get((r.freq, r.horizon_steps), np.nan)
    print(f"{r.freq:6.0f} {r.horizon_steps:4d} {r.horizon_s:8.2f} {r.J_norm:12.5g} {rj:12.5g}"
          f" {1e3 * r.rms_error_m:9.1f} {1e3 * r.time_mean_s:10.3f}")

# %%
# The defaults
# ------------
# The defaults (consistent reference rows, a solved first period, warm starts) track the
# path more closely from 0.6 s on. Their ``J_norm`` also counts the momentum and velocity
# errors against the path's own nonzero targets, so compare the RMS mass error, not the
# cost, across protocols.
defaults = craneopt.run_sweep(crane, craneopt.Superellipse(), freqs=(10.0, 30.0),
                              horizons_s=(0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0))
fig = craneopt.plot_cost_and_time_vs_horizon(defaults, title="The defaults")

print(" f [Hz]   N   RMS paper [mm]  RMS defaults [mm]")
for p, d in zip(paper, defaults):
    print(f"{p.freq:6.0f} {p.horizon_steps:4d} {1e3 * p.rms_error_m:12.1f} {1e3 * d.rms_error_m:16.1f}")
