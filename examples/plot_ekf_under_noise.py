"""
The extended Kalman filter under measurement noise
==================================================

The controller needs the full state (positions, momenta, kinematic velocities), but a
real crane measures only the four configurations ``[xm, ym, xr, r]``, with noise. Here
the plant is the true continuous crane and each measurement carries Gaussian noise of
standard deviation ``noise_std``. With ``estimator="ekf"`` the controller sees the
estimate of an :class:`craneopt.ExtendedKalmanFilter` whose prediction is the integrator's
step and whose Jacobian is its exact linearization.

For comparison, ``estimator=None`` hands the controller the noisy configurations together
with the plant's *exact* momenta and velocities, an oracle no real system has. The EKF
tracks as well as the oracle: its estimate of the positions is several times more accurate
than the measurement, and the tracking error barely moves with the noise level.
"""

# %%
import craneopt
import matplotlib.pyplot as plt
import numpy as np

crane = craneopt.PlanarCrane()
ref = craneopt.Superellipse()
run = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=10, plant="continuous",
                            t_final=12.0, noise_std=0.005, estimator="ekf", seed=1)
print(run.summary())

fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
for ax, i, name in zip(axes, (0, 1), ("x", "y")):
    ax.plot(run.t, run.Z[:, i], ".", ms=3, color="0.6", label="measured")
    ax.plot(run.t, run.X_est[:, i], lw=1.2, label="EKF estimate")
    ax.plot(run.t, run.X[:, i], "k", lw=0.8, label="true")
    ax.set_ylabel(f"{name} of the mass [m]")
axes[0].legend(ncol=3, fontsize=8)
axes[1].set_xlabel("t [s]")
axes[0].set_title("5 mm measurement noise, 10 Hz, N = 10, continuous plant")
fig.tight_layout()

# %%
# Estimation error and tracking against the noise level
# -----------------------------------------------------
# The RMS of the estimate's position error against the measurement's, and the true
# tracking error of the closed loop (each averaged over three noise seeds).
levels = [0.001, 0.002, 0.005, 0.01]
rows = []
for s in levels:
    est, meas, rms_ekf, rms_oracle = [], [], [], []
    for seed in range(3):
        r = craneopt.simulate_rhc(crane, ref, plant="continuous", t_final=12.0, noise_std=s,
                                  estimator="ekf", seed=seed)
        o = craneopt.simulate_rhc(crane, ref, plant="continuous", t_final=12.0, noise_std=s,
                                  estimator=None, seed=seed)
        est.append(np.sqrt(np.mean(np.sum((r.X_est[1:, :2] - r.X[1:, :2]) ** 2, axis=1))))
        meas.append(np.sqrt(np.mean(np.sum((r.Z[1:, :2] - r.X[1:, :2]) ** 2, axis=1))))
        rms_ekf.append(r.rms_error_m)
        rms_oracle.append(o.rms_error_m)
    rows.append([np.mean(v) * 1e3 for v in (meas, est, rms_ekf, rms_oracle)])
rows_a = np.array(rows)
print("noise [mm]  measurement err  EKF err  tracking (EKF)  tracking (oracle)   [mm]")
for s, row in zip(levels, rows_a):
    print(f"{1e3 * s:9.0f} {row[0]:15.2f} {row[1]:9.2f} {row[2]:14.2f} {row[3]:17.2f}")

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
mm = 1e3 * np.array(levels)
a1.plot(mm, rows_a[:, 0], "o-", label="measurement")
a1.plot(mm, rows_a[:, 1], "s-", label="EKF estimate")
a1.set_xlabel("noise std [mm]")
a1.set_ylabel("RMS position error of the mass [mm]")
a1.legend()
a2.plot(mm, rows_a[:, 2], "s-", label="controller on the EKF")
a2.plot(mm, rows_a[:, 3], "o--", label="oracle momenta")
a2.set_xlabel("noise std [mm]")
a2.set_ylabel("RMS tracking error [mm]")
a2.legend()
fig.tight_layout()
