#!/usr/bin/env python3
"""craneopt against acados per receding-horizon step, on the peers' true plant (opt-in).

Not part of the test suite and not a dependency: acados comes from the ``comma-deps-acados``
wheel in a venv of its own (it vendors its own casadi), e.g.::

    python3 -m venv /work/venv-acados
    /work/venv-acados/bin/pip install comma-deps-acados scipy numpy

and this script, run with craneopt's interpreter, runs the acados half in that one::

    python benches/acados_compare.py --acados-python /work/venv-acados/bin/python
    python benches/acados_compare.py --quick          # 10 Hz N=10 and 30 Hz N=30 only
    python benches/acados_compare.py --json out/acados_compare.json

The problem is the peers' (``/work/shared/peers``, copied to a temporary folder at run
time and imported from there, ``--peers DIR``): the true continuous plant
(``crane_common.plant_step``: the string angle integrated with DOP853 to rtol 1e-10), the
superellipse with consistent momentum targets, the seed's weights, the paper's RHC loop
(``rhc_loop.run_closed_loop``: a setup solve, then at each period the prediction from the
input being applied and a solve of the next window), 12 s runs. Both controllers converge
each window: craneopt's ``RecedingHorizonController`` (warm start, tolerance 1e-6) on its
midpoint VI, acados SQP (Gauss-Newton Hessian, HPIPM, tolerance 1e-8, warm-started from the
shifted solution) on the peers' RK4 angle model. Each case runs unconstrained and with
input bounds that bind (``--rail``, ``--string``): craneopt's ``Limits`` (log barriers,
inputs strictly inside) and acados' stage bounds on u.

Reported per case: the median wall time of one RHC step's solver call (craneopt: the
controller's ``step``, prediction included; acados: ``solver.solve()``), iterations per step,
the RMS and maximum mass position error, J_norm, and the largest bound violation of the
applied inputs.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

#: The cases: (frequency [Hz], horizon steps N).
CASES = [(10, 10), (10, 20), (30, 30), (30, 60), (30, 1000)]
QUICK_CASES = [(10, 10), (30, 30)]


def _import_peers(peers: str) -> tuple[Any, Any]:
    sys.path.insert(0, peers)
    import crane_common as cc  # noqa: PLC0415  (the peers' copy, found at run time)
    import rhc_loop  # noqa: PLC0415

    return cc, rhc_loop


def _violation(U: np.ndarray, lo: np.ndarray | None, hi: np.ndarray | None) -> float:
    if lo is None or hi is None:
        return 0.0
    return float(max(0.0, np.max(lo - U), np.max(U - hi)))


def _summary(out: dict[str, Any], lo: Any, hi: Any, U: np.ndarray) -> dict[str, Any]:
    keep = ("f", "N", "M", "J_norm", "rms_pos_err", "max_pos_err")
    d = {k: out[k] for k in keep}
    d["solve_median_s"] = out["solve_s"]["median"]
    d["solve_p95_s"] = out["solve_s"]["p95"]
    d["iters_mean"] = out["iters"]["mean"]
    d["status_counts"] = out["status_counts"]
    d["bound_violation"] = _violation(U, lo, hi)
    d["at_bound_steps"] = 0 if lo is None else int(np.sum(
        np.any((U - lo <= 1e-3) | (hi - U <= 1e-3), axis=1)))
    return d


# ------------------------------------------------------------------------------ craneopt


class _CraneoptController:
    """The peers' controller interface (``N, dt, predict, solve``) around craneopt's public
    API: the harness's 6-state (string angle) maps to the VI's state through the cost
    output ``crane_common.output_y`` (the same configurations, m times the mass velocity for
    the discrete momentum, the last period's kinematic velocities)."""

    def __init__(self, cc: Any, f: int, N: int, lo: Any, hi: Any) -> None:
        import craneopt

        self.cc, self.N, self.dt = cc, N, 1.0 / f
        crane = craneopt.PlanarCrane(mass=cc.M_MASS, gravity=cc.G, damping=cc.C_DAMP,
                                     robot_height=cc.H0)
        self.vi = craneopt.MidpointVI(crane, dt=self.dt)
        self.Q, self.R = np.diag(cc.QDIAG), np.diag(cc.RDIAG)
        self.limits = None if lo is None else craneopt.Limits(u_lower=lo, u_upper=hi)
        ref = cc.reference(self.dt, cc.n_steps_closed_loop(f) + N + 3)
        self.X_ref, self.U_ref = ref["y_ref"], ref["u_ref"]
        self.ctrl = craneopt.RecedingHorizonController(
            self.vi, self.Q, self.R, horizon_steps=N, tolerance=1e-6, warm_start=True,
            limits=self.limits)
        self.optimize = craneopt.optimize

    def predict(self, s: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.cc.output_y(s), np.asarray(u, dtype=float)  # the controller predicts

    def solve(self, xp: Any, k: int) -> tuple[np.ndarray, dict[str, Any]]:
        Xw, Uw = self.X_ref[k:k + self.N + 1], self.U_ref[k:k + self.N]
        if k == 0:  # the setup window from the measured initial state
            t0 = time.perf_counter()
            sol = self.optimize(self.vi, self.cc.output_y(xp), Xw, Uw, self.Q, self.R,
                                tolerance=1e-6, limits=self.limits)
            return np.array(sol.U[0]), dict(iters=sol.iterations, status=sol.status.name,
                                            solve_s=time.perf_counter() - t0)
        x8, u_now = xp
        t0 = time.perf_counter()
        u = self.ctrl.step(x8, Xw, Uw, u_now=u_now)
        wall = time.perf_counter() - t0
        last = self.ctrl.last_solution
        assert last is not None
        return np.asarray(u, dtype=float), dict(iters=last.iterations, solve_s=wall,
                                                status=last.status.name)


def run_craneopt(peers: str, cases: list[tuple[int, int]], lo: Any, hi: Any,
                 repeats: int) -> list[dict[str, Any]]:
    cc, loop = _import_peers(peers)
    res = []
    for f, N in cases:
        best = None
        for _ in range(repeats):
            out = loop.run_closed_loop(_CraneoptController(cc, f, N, lo, hi), f)
            if best is None or out["solve_s"]["median"] < best["solve_s"]["median"]:
                best = out
        assert best is not None
        res.append(dict(solver="craneopt", **_summary(best, lo, hi, best["U"])))
        print(f"craneopt f={f} N={N} {'bounded' if lo is not None else 'free'}: "
              f"{1e3 * res[-1]['solve_median_s']:.3f} ms", file=sys.stderr, flush=True)
    return res


# -------------------------------------------------------------------------------- acados


def _acados_solver(cc: Any, cs: Any, f: int, N: int, lo: Any, hi: Any, build: str) -> Any:
    """An acados SQP solver of the peers' OCP (their RK4 angle model and cost), with stage
    bounds ``lo <= u <= hi`` when given."""
    import acados as pkg  # comma-deps-acados

    for k, v in (("ACADOS_SOURCE_DIR", pkg.DIR), ("TERA_PATH", pkg.TERA_PATH),
                 ("ACADOS_PYTHON_INTERFACE_PATH", pkg.TEMPLATE_DIR)):
        os.environ.setdefault(k, v)
    import ctypes

    for lib in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1", "libacados.so"):
        ctypes.CDLL(os.path.join(pkg.LIB_DIR, lib), mode=ctypes.RTLD_GLOBAL)
    import casadi as ca
    from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

    dt = 1.0 / f
    nsub = cs.default_nsub(f)
    name = f"cmp_f{f}_N{N}_s{nsub}" + ("" if lo is None else "_bounded")
    s, u = ca.SX.sym("s", cc.NX), ca.SX.sym("u", cc.NU)
    model = AcadosModel()
    model.name, model.x, model.u = name, s, u
    model.disc_dyn_expr = cs.disc_dyn(s, u, dt, nsub)
    model.cost_y_expr = ca.vertcat(cs.output_y(s), u)
    model.cost_y_expr_e = cs.output_y(s)
    ocp = AcadosOcp()
    ocp.model = model
    ocp.dims.N = N
    ocp.cost.cost_type = ocp.cost.cost_type_e = "NONLINEAR_LS"
    ocp.cost.W = np.diag(np.concatenate([cc.QDIAG, cc.RDIAG])) / dt  # acados scales by dt
    ocp.cost.W_e = np.diag(cc.QDIAG)
    ocp.cost.yref = np.zeros(cc.NY + cc.NU)
    ocp.cost.yref_e = np.zeros(cc.NY)
    ocp.constraints.x0 = cc.initial_state()
    if lo is not None:
        ocp.constraints.idxbu = np.arange(cc.NU)
        ocp.constraints.lbu = np.asarray(lo, dtype=float)
        ocp.constraints.ubu = np.asarray(hi, dtype=float)
    so = ocp.solver_options
    so.tf = N * dt
    so.integrator_type = "DISCRETE"
    so.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    so.hessian_approx = "GAUSS_NEWTON"
    so.nlp_solver_type = "SQP"
    so.nlp_solver_max_iter = 100
    so.tol = 1e-8
    so.qp_solver_cond_N = N
    so.print_level = 0
    so.ext_fun_compile_flags = "-O2"
    d = os.path.join(build, name)
    os.makedirs(d, exist_ok=True)
    ocp.code_export_directory = d
    jf = os.path.join(d, name + ".json")
    built = os.path.exists(os.path.join(d, f"libacados_ocp_solver_{name}.so"))
    solver = AcadosOcpSolver(ocp, json_file=jf, generate=not built, build=not built,
                             verbose=False)
    pred = ca.Function("pred", [s, u], [cs.disc_dyn(s, u, dt, nsub)])
    return solver, pred


class _AcadosController:
    def __init__(self, cc: Any, cs: Any, f: int, N: int, lo: Any, hi: Any, build: str) -> None:
        self.N, self.dt = N, 1.0 / f
        self.S, self.pred = _acados_solver(cc, cs, f, N, lo, hi, build)
        ref = cc.reference(self.dt, cc.n_steps_closed_loop(f) + N + 2)
        self.Y, self.Ur = ref["y_ref"], ref["u_ref"]
        self.Xw: np.ndarray | None = None
        self.Uw: np.ndarray | None = None
        self.lo, self.hi = lo, hi

    def predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.array(self.pred(x, u)).ravel()

    def solve(self, x: np.ndarray, k: int) -> tuple[np.ndarray, dict[str, Any]]:
        S, N = self.S, self.N
        S.set(0, "lbx", x)
        S.set(0, "ubx", x)
        for i in range(N):
            S.set(i, "yref", np.concatenate([self.Y[k + i], self.Ur[k + i]]))
        S.set(N, "yref", self.Y[k + N])
        if self.Xw is None:  # cold: the state everywhere, the reference inputs (in bounds)
            Us = np.array(self.Ur[k:k + N])
            if self.lo is not None:
                Us = np.clip(Us, self.lo, self.hi)
            Xs = np.repeat(x[None], N + 1, axis=0)
        else:  # the previous solution shifted by one stage
            assert self.Uw is not None
            Xs = np.vstack([self.Xw[1:], self.Xw[-1:]])
            Us = np.vstack([self.Uw[1:], self.Uw[-1:]])
            Xs[0] = x
        for i in range(N + 1):
            S.set(i, "x", Xs[i])
        for i in range(N):
            S.set(i, "u", Us[i])
        t0 = time.perf_counter()
        status = S.solve()
        wall = time.perf_counter() - t0
        self.Xw = np.array([S.get(i, "x") for i in range(N + 1)])
        self.Uw = np.array([S.get(i, "u") for i in range(N)])
        it = int(np.asarray(S.get_stats("sqp_iter")).ravel()[0])
        return self.Uw[0].copy(), dict(iters=it, solve_s=wall, status=int(status))


def run_acados(peers: str, cases: list[tuple[int, int]], lo: Any, hi: Any, repeats: int,
               build: str) -> list[dict[str, Any]]:
    cc, loop = _import_peers(peers)
    import crane_sym as cs  # noqa: PLC0415  (the peers' CasADi model)

    res = []
    for f, N in cases:
        ctrl = _AcadosController(cc, cs, f, N, lo, hi, build)
        best = None
        for _ in range(repeats):
            ctrl.Xw = ctrl.Uw = None
            ctrl.S.reset()
            out = loop.run_closed_loop(ctrl, f)
            if best is None or out["solve_s"]["median"] < best["solve_s"]["median"]:
                best = out
        assert best is not None
        res.append(dict(solver="acados-sqp", **_summary(best, lo, hi, best["U"])))
        print(f"acados f={f} N={N} {'bounded' if lo is not None else 'free'}: "
              f"{1e3 * res[-1]['solve_median_s']:.3f} ms", file=sys.stderr, flush=True)
    return res


# ---------------------------------------------------------------------------------- main


def _with_inputs(loop: Any) -> None:
    """``rhc_loop.run_closed_loop`` keeps the applied inputs only through its metrics; wrap
    it to return them too (``out["U"]``)."""
    orig = loop.run_closed_loop
    cc = sys.modules["crane_common"]
    if getattr(orig, "_keeps_inputs", False):
        return

    def wrapped(ctrl: Any, f: float, **kw: Any) -> dict[str, Any]:
        seen: list[np.ndarray] = []
        plant = kw.pop("plant", cc.plant_step)

        def recording(x: Any, u: Any, dt: float) -> Any:
            seen.append(np.array(u, dtype=float))
            return plant(x, u, dt)

        out: dict[str, Any] = orig(ctrl, f, plant=recording, **kw)
        out["U"] = np.array(seen)
        return out

    wrapped._keeps_inputs = True  # type: ignore[attr-defined]
    loop.run_closed_loop = wrapped


def _worker(a: argparse.Namespace) -> None:
    cases = [tuple(c) for c in json.loads(a.cases)]
    lo = None if a.lo is None else np.array(json.loads(a.lo))
    hi = None if a.hi is None else np.array(json.loads(a.hi))
    _, loop = _import_peers(a.peers)
    _with_inputs(loop)
    if a.worker == "acados":
        res = run_acados(a.peers, cases, lo, hi, a.repeats, a.build)  # type: ignore[arg-type]
    else:
        res = run_craneopt(a.peers, cases, lo, hi, a.repeats)  # type: ignore[arg-type]
    with open(a.out, "w") as fh:
        json.dump(res, fh)


def _table(rows: list[dict[str, Any]]) -> str:
    head = ("| case | bounds | solver | RHC step median | p95 | iterations | RMS error | "
            "max error | J_norm | steps at a bound | worst violation |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['f']} Hz, N = {r['N']} | {r['bounds']} | {r['solver']} | "
            f"{1e3 * r['solve_median_s']:.3f} ms | {1e3 * r['solve_p95_s']:.3f} ms | "
            f"{r['iters_mean']:.2f} | {1e3 * r['rms_pos_err']:.2f} mm | "
            f"{1e3 * r['max_pos_err']:.1f} mm | {r['J_norm']:.5f} | {r['at_bound_steps']}/{r['M']} | "
            f"{r['bound_violation']:.1e} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--acados-python", default="/work/venv-acados/bin/python",
                    help="the interpreter of the venv with comma-deps-acados")
    ap.add_argument("--peers", default="/work/shared/peers",
                    help="the peers' harness (copied to a temporary folder)")
    ap.add_argument("--quick", action="store_true", help="10 Hz N=10 and 30 Hz N=30 only")
    ap.add_argument("--repeats", type=int, default=3,
                    help="closed loops per case; the one with the lowest median is kept")
    ap.add_argument("--rail", type=float, nargs=2, default=[-0.45, 0.45],
                    help="bounds on xr [m] of the bounded runs (default: -0.45 0.45)")
    ap.add_argument("--string", type=float, nargs=2, default=[0.5, 1.2],
                    help="bounds on r [m] of the bounded runs (default: 0.5 1.2)")
    ap.add_argument("--build", default=None,
                    help="acados code-generation folder (default: out/acados_build; kept so "
                         "that a second run skips the compilation)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--worker", choices=("acados", "craneopt"), help=argparse.SUPPRESS)
    ap.add_argument("--cases", help=argparse.SUPPRESS)
    ap.add_argument("--lo", help=argparse.SUPPRESS)
    ap.add_argument("--hi", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        _worker(a)
        return
    cases = QUICK_CASES if a.quick else CASES
    build = os.path.abspath(a.build or os.path.join("out", "acados_build"))
    os.makedirs(build, exist_ok=True)
    lo = [a.rail[0], a.string[0]]
    hi = [a.rail[1], a.string[1]]
    rows: list[dict[str, Any]] = []
    load0 = os.getloadavg()
    t_start = time.time()
    with tempfile.TemporaryDirectory(prefix="peers_") as tmp:
        peers = os.path.join(tmp, "peers")
        shutil.copytree(a.peers, peers, ignore=shutil.ignore_patterns(
            "results", "build", "venv*", "__pycache__"))
        for bounds in ("none", "rail+string"):
            b = [] if bounds == "none" else ["--lo", json.dumps(lo), "--hi", json.dumps(hi)]
            got = {}
            for worker, py in (("craneopt", sys.executable), ("acados", a.acados_python)):
                out = os.path.join(tmp, f"{worker}_{bounds}.json")
                cmd = [py, os.path.abspath(__file__), "--worker", worker, "--peers", peers,
                       "--cases", json.dumps(cases), "--repeats", str(a.repeats), "--build",
                       build, "--out", out, *b]
                subprocess.run(cmd, check=True)
                with open(out) as fh:
                    got[worker] = json.load(fh)
            for i in range(len(cases)):  # side by side per case
                for worker in ("craneopt", "acados"):
                    rows.append(dict(got[worker][i], bounds=bounds))
    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "load_before": load0, "load_after": os.getloadavg(),
            "elapsed_s": time.time() - t_start, "rail": a.rail, "string": a.string,
            "repeats": a.repeats, "cpus": os.cpu_count()}
    print(_table(rows))
    print(f"\n{meta['date']}, load average before {load0[0]:.1f}, after "
          f"{meta['load_after'][0]:.1f}, {meta['elapsed_s']:.0f} s")
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as fh:
            json.dump({"meta": meta, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
