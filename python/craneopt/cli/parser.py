"""The argument parser of the ``craneopt`` command."""

from __future__ import annotations

import argparse

from ._common import _budget_arg, _nonneg_float, _positive_float, _positive_int, add_limit_options
from .demo import _cmd_demo, _system_arg
from .integrators import _cmd_study_integrators
from .interactive import _cmd_interactive
from .montecarlo import _cmd_montecarlo, add_executor_args
from .sweep import _cmd_sweep

# -------------------------------------------------------------------------------------------
# parser


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``craneopt`` command."""
    p = argparse.ArgumentParser(
        prog="craneopt",
        description="Real-time trajectory optimization and receding-horizon control of a "
                    "crane (planar or 3-D) with discrete mechanics.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def common(sp: argparse.ArgumentParser, out_default: str) -> None:
        sp.add_argument("--out", default=out_default, metavar="DIR",
                        help=f"output folder (default: {out_default})")
        sp.add_argument("--format", default="png", choices=("png", "pdf", "svg"),
                        help="figure file format (default: png)")
        sp.add_argument("--dpi", type=_positive_int, default=120,
                        help="resolution of PNG figures (default: 120; the GIF uses 72)")
        sp.add_argument("--tolerance", type=_positive_float, default=1e-6,
                        help="descent tolerance of each window solve (default: 1e-6)")
        sp.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
        sp.add_argument("--no-progress", action="store_true", help="no progress bars")

    d = sub.add_parser("demo", help="the paper's experiment in simulation: figures, animation",
                       description="Simulate the paper's superellipse experiment at 10 Hz and "
                       "30 Hz, print a results table and write the tracking figures, a small "
                       "Fig. 2 sweep, the convergence of one window and an animation.")
    common(d, "out")
    d.add_argument("--quick", action="store_true",
                   help="short runs and a tiny sweep (a few seconds)")
    d.add_argument("--plant", default="vi", choices=("vi", "continuous"),
                   help="simulated plant: the VI itself or the continuous system (the crane's, or a "
                        "--system file's equations of motion; default: vi)")
    d.add_argument("--freqs", type=_positive_float, nargs="+", default=[10.0, 30.0],
                   metavar="HZ", help="control frequencies (default: 10 30)")
    d.add_argument("--horizon", type=_positive_float, default=None, metavar="S",
                   help="horizon length in seconds of the tracking runs (default: 1.0; "
                        "quick: 0.5)")
    d.add_argument("--t-final", type=_positive_float, default=None, metavar="S",
                   help="simulated time of the tracking runs (default: 10; quick: 3)")
    d.add_argument("--sweep-horizons", type=_positive_float, nargs="+", default=None,
                   metavar="S", help="horizons of the sweep (default: 0.2 0.4 0.6 0.8 1.0 1.5 2.0;"
                                     " quick: 0.2 0.6)")
    d.add_argument("--sweep-t-final", type=_positive_float, default=None, metavar="S",
                   help="simulated time of each sweep run (default: 10; quick: 2)")
    d.add_argument("--compare-reference", default=None, metavar="RHC_RUNS_JSON",
                   help="overlay the trep reference runs (rhc_runs.json) on the sweep figure "
                        "of the paper's protocol (the protocol they were made with)")
    d.add_argument("--budget", type=_budget_arg, default="none",
                   help="time budget per solve: realtime (1/f), none, or seconds (default: "
                        "none, so the results do not depend on machine load; the table "
                        "still compares each solve time with the period)")
    d.add_argument("--noise", type=_nonneg_float, default=0.0, metavar="STD",
                   help="measurement noise standard deviation (default: 0)")
    d.add_argument("--estimator", default="none", choices=("none", "ekf"),
                   help="state estimate from noisy measurements: none (use them as they are) "
                        "or the EKF (default: none)")
    d.add_argument("--no-animation", action="store_true", help="skip the GIF")
    d.add_argument("--protocol", default="both", choices=("both", "default", "paper"),
                   help="the library's defaults, the paper's protocol (which reproduces the "
                        "reference runs; its figures are tagged _paper), or both (default)")
    d.add_argument("--system", default="planar", type=_system_arg, metavar="SYSTEM",
                   help="planar: the paper's superellipse experiment (both protocols, the "
                        "sweep); spatial: the 3-D crane tracking a closed 3-D curve "
                        "(Lissajous3D), its figures and animation; FILE.py: a system file "
                        "(a craneopt.frames system and its reference, e.g. "
                        "examples/frames/*.py): its closed loop on its own VI, the tracking "
                        "figure, the frame tree and its animation (default: planar)")
    add_limit_options(d, spatial=True)
    d.set_defaults(func=_cmd_demo)

    s = sub.add_parser("sweep", help="the Fig. 2 sweep: cost and compute time vs horizon",
                       description="Closed-loop runs over horizons and frequencies; writes "
                       "sweep.csv, sweep.json and the Fig. 2 figure.")
    common(s, "out/sweep")
    s.add_argument("--freqs", type=_positive_float, nargs="+", default=[10.0, 30.0],
                   metavar="HZ", help="control frequencies (default: 10 30)")
    s.add_argument("--horizons", type=_positive_float, nargs="+",
                   default=[0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0], metavar="S",
                   help="horizon lengths in seconds (default: 0.2 0.4 0.6 0.8 1.0 1.5 2.0)")
    s.add_argument("--plant", default="vi", choices=("vi", "continuous"),
                   help="simulated plant (default: vi)")
    s.add_argument("--noise", type=_nonneg_float, default=0.0, metavar="STD",
                   help="measurement noise standard deviation (default: 0)")
    s.add_argument("--budget", type=_budget_arg, default="none",
                   help="time budget per solve: realtime (1/f), none, or seconds "
                        "(default: none)")
    s.add_argument("--t-final", type=_positive_float, default=10.0, metavar="S",
                   help="simulated time of each run (default: 10)")
    s.add_argument("--estimator", default="none", choices=("none", "ekf"),
                   help="state estimator with --noise (default: none)")
    s.add_argument("--compare-reference", default=None, metavar="RHC_RUNS_JSON",
                   help="overlay the trep reference runs (rhc_runs.json) on the figure")
    s.add_argument("--protocol", default="default", choices=("default", "paper"),
                   help="the library's defaults, or the paper's protocol (p = v = 0 targets, "
                        "reference first inputs, cold starts), which reproduces the reference "
                        "runs (default: default)")
    s.add_argument("--system", default="planar", type=_system_arg, metavar="SYSTEM",
                   help="planar: the paper's superellipse (both protocols); spatial: the 3-D "
                        "crane on its Lissajous curve; FILE.py: a system file's system, "
                        "reference, Q, R and limits (default: planar)")
    add_executor_args(s)
    add_limit_options(s, spatial=True)
    s.set_defaults(func=_cmd_sweep)

    m = sub.add_parser("montecarlo", help="robustness: closed loops with model mismatch, noise "
                       "and dropouts", description="Closed loops whose plant's mass, damping, "
                       "robot height and string length differ from the controller's model, with measurement noise and dropouts "
                       "drawn per run from a study seed; writes montecarlo.csv, "
                       "montecarlo.parquet, montecarlo_summary.json and robustness.png.")
    common(m, "out/montecarlo")
    m.add_argument("--runs", type=_positive_int, default=None, metavar="N",
                   help="number of closed loops (default: 200; quick: 8)")
    m.add_argument("--quick", action="store_true", help="8 runs of 2 s (unless given)")
    m.add_argument("--seed", type=int, default=0, help="study seed (default: 0)")
    m.add_argument("--mass-mismatch", type=_nonneg_float, default=0.5, metavar="FRAC",
                   help="plant mass uniform in model·[1-FRAC, 1+FRAC] (default: 0.5)")
    m.add_argument("--damping-mismatch", type=_nonneg_float, default=0.3, metavar="FRAC",
                   help="plant damping uniform in model·[1-FRAC, 1+FRAC] (default: 0.3)")
    m.add_argument("--height-offset", type=_nonneg_float, default=0.0, metavar="M",
                   help="plant robot height uniform in model + [-M, M] m (default: 0)")
    m.add_argument("--string-offset", type=_nonneg_float, default=0.0, metavar="M",
                   help="plant string length uniform in commanded + [-M, M] m: the winch's "
                        "calibration error (default: 0)")
    m.add_argument("--max-noise", type=_nonneg_float, default=0.02, metavar="STD",
                   help="noise std uniform in [0, STD] m (default: 0.02)")
    m.add_argument("--max-dropout", type=_nonneg_float, default=0.2, metavar="P",
                   help="dropout rate uniform in [0, P] (default: 0.2)")
    m.add_argument("--success-tol", type=_positive_float, default=0.08, metavar="M",
                   help="a run succeeds when its mass error over the second half of the run "
                        "stays at most M m (default: 0.08)")
    m.add_argument("--freq", type=_positive_float, default=10.0, metavar="HZ",
                   help="control frequency (default: 10)")
    m.add_argument("--horizon-steps", type=_positive_int, default=10, metavar="N",
                   help="horizon in steps (default: 10)")
    m.add_argument("--plant", default="vi", choices=("vi", "continuous"),
                   help="simulated plant (default: vi)")
    m.add_argument("--t-final", type=_positive_float, default=None, metavar="S",
                   help="simulated time of each run (default: 10; quick: 2)")
    m.add_argument("--estimator", default="none", choices=("none", "ekf"),
                   help="state estimator (default: none)")
    m.add_argument("--protocol", default="default", choices=("default", "paper"),
                   help="the library's defaults or the paper's protocol (default: default)")
    add_executor_args(m)
    add_limit_options(m)
    m.set_defaults(func=_cmd_montecarlo)

    st = sub.add_parser("study", help="comparison studies (integrators)",
                        description="Comparison studies; `craneopt study integrators` runs the "
                        "VI, RK4 and Euler as the controller's model on the continuous plant.")
    stsub = st.add_subparsers(dest="study", metavar="STUDY", required=True)
    si = stsub.add_parser("integrators", help="the VI vs RK4 vs Euler inside the optimizer",
                          description="Closed loops on the continuous plant (superellipse, the "
                          "same horizon in seconds, converged solves) at control rates from 2 "
                          "to 30 Hz with the VI, RK4 (1 and 4 substeps) and Euler (1 and 4 "
                          "substeps) as the controller's model, ideal and with noise + EKF; "
                          "open-loop energy drift and phase error; compute time per step. "
                          "Writes integrators.csv, integrators_open_loop.csv, "
                          "integrators_meta.json and two figures.")
    common(si, "out/integrators")
    si.add_argument("--quick", action="store_true",
                    help="2 rates, 2 s closed loops, the ideal condition only (CI)")
    si.add_argument("--rates", type=_positive_float, nargs="+", default=None, metavar="HZ",
                    help="control rates (default: 2 3 5 7.5 10 15 20 30; quick: 5 15)")
    si.add_argument("--horizon-s", type=_positive_float, default=2.0, metavar="S",
                    help="horizon in seconds, N = round(S * rate) (default: 2)")
    add_executor_args(si)
    si.set_defaults(func=_cmd_study_integrators)

    i = sub.add_parser("interactive", help="draw the mass path with the mouse; the crane follows",
                       description="Open a window in which the mouse draws the mass's path; the "
                       "simulated crane follows in real time through the receding-horizon "
                       "controller, with the reference delayed by w = N*dt. Without a display, "
                       "--replay FILE runs recorded points headless.")
    common(i, "out/interactive")
    i.add_argument("--freq", type=_positive_float, default=None, metavar="HZ",
                   help="control frequency (default: 10, or the record's)")
    i.add_argument("--horizon-steps", type=_positive_int, default=None, metavar="N",
                   help="horizon steps N (default: 10, or the record's)")
    i.add_argument("--record", default=None, metavar="FILE",
                   help="save the mouse points (JSON) to FILE")
    i.add_argument("--replay", default=None, metavar="FILE",
                   help="run recorded points headless and write the figures, the animation "
                        "and a JSON of the run")
    i.add_argument("--budget", type=_budget_arg, default=None,
                   help="time budget per solve (default: realtime live, none on replay, "
                        "which makes a replay deterministic)")
    i.add_argument("--duration", type=_positive_float, default=None, metavar="S",
                   help="stop after S seconds (default: until the window is closed; on "
                        "replay: the record's duration, else last point + delay + 1 s)")
    i.add_argument("--no-animation", action="store_true", help="skip the GIF")
    i.set_defaults(func=_cmd_interactive)
    return p
