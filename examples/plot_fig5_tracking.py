"""
Fig. 5: tracking the superellipse
=================================

The paper's Fig. 5: the x and y coordinates of the mass against time, the reference
(dashed) and the closed loop (solid), at 10 Hz and 30 Hz with a 1 s horizon. Here the
plant is the true continuous crane (``plant="continuous"``), not the integrator the
controller plans with.
"""

# %%
import craneopt

crane = craneopt.PlanarCrane()
paper_runs = [
    craneopt.simulate_rhc(crane, craneopt.Superellipse(targets="paper"), freq=f,
                          horizon_steps=int(f), plant="continuous", t_final=12.0,
                          warm_start=False, first_input="reference")
    for f in (10.0, 30.0)
]
fig = craneopt.plot_tracking(paper_runs, title="The paper's protocol, 1 s horizon")
for run in paper_runs:
    print(run.summary())

# %%
# With the defaults the mass follows the path more closely, most visibly in the first
# second, where the paper's protocol starts from reference inputs that ignore the swing.
default_runs = [
    craneopt.simulate_rhc(crane, craneopt.Superellipse(), freq=f, horizon_steps=int(f),
                          plant="continuous", t_final=12.0)
    for f in (10.0, 30.0)
]
fig = craneopt.plot_tracking(default_runs, show_robot=True, title="The defaults, 1 s horizon")
for run in default_runs:
    print(run.summary())

# %%
# The path in the plane, and the robot's track on its rail: the robot leads the mass.
fig = craneopt.plot_path(default_runs[0], title="10 Hz, N = 10, the defaults")
