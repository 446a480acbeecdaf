"""craneopt works with numpy alone: scipy, matplotlib and tqdm load only when first used.

Each check runs in a fresh interpreter whose import system refuses the optional packages, as
on a machine where they are not installed.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from conftest import load

DATA = Path(__file__).parent / "data"

BLOCK = """
import sys

class _NotInstalled:
    '''A meta-path finder that makes the optional packages look missing.'''
    names = ("scipy", "matplotlib", "tqdm")

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.names:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
        return None

sys.meta_path.insert(0, _NotInstalled())
"""


def run_blocked(body: str) -> dict:  # type: ignore[type-arg]
    """Runs ``body`` with the optional packages blocked; it prints one JSON object."""
    code = BLOCK + textwrap.dedent(body)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       cwd=Path(__file__).parent)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_core_and_vi_closed_loop_need_only_numpy() -> None:
    out = run_blocked("""
        import json
        import numpy as np
        import craneopt
        from craneopt import _core

        # the paper's protocol, so that the run can be checked against the reference runs
        res = craneopt.simulate_rhc(_core.PlanarCrane(), craneopt.Superellipse(targets="paper"),
                                    freq=10.0, horizon_steps=4, tolerance=1e-6, plant="vi",
                                    t_final=1.0, warm_start=False, first_input="reference")
        loaded = sorted(m for m in ("scipy", "matplotlib", "tqdm") if m in sys.modules)
        print(json.dumps({"X": res.X.tolist(), "statuses": list(res.statuses), "loaded": loaded}))
    """)
    assert out["loaded"] == []
    # the same closed loop as the reference run (10 Hz, N = 4, descent tolerance 1e-6)
    run = next(r for r in load("rhc_runs.json")["runs"] if r["freq"] == 10.0 and r["nsteps"] == 4
               and r["descent_tolerance"] == 1e-6 and not r["realtime_cutoff"])
    X = np.asarray(out["X"])
    assert X.shape == (12, 8)
    np.testing.assert_allclose(X, np.asarray(run["X"])[: len(X)], rtol=0, atol=1e-7)
    assert out["statuses"] == ["CONVERGED"] * 11


def test_optimize_needs_only_numpy() -> None:
    case = load("window_opt.json")["cases"][0]
    out = run_blocked(f"""
        import json
        import numpy as np
        import craneopt

        case = json.load(open({str(DATA / "window_opt.json")!r}))["cases"][0]
        vi = craneopt.MidpointVI(craneopt.PlanarCrane(), dt=case["dt"])
        sol = craneopt.optimize(
            vi, np.array(case["X0"]), np.array(case["Xref"]), np.array(case["Uref"]),
            np.diag([20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0]), np.diag([0.1, 0.1]),
            U_init=np.array(case["U_init"]), tolerance=case["descent_tolerance"],
            armijo_alpha=case["armijo_alpha"], armijo_beta=case["armijo_beta"],
            armijo_max_steps=case["armijo_max_iterations"])
        print(json.dumps({{"cost": sol.cost, "status": sol.status.name}}))
    """)
    assert out["status"] == "CONVERGED"
    assert abs(out["cost"] - case["final_cost"]) <= 1e-9 * abs(case["final_cost"])


def test_missing_optional_packages_name_the_extra() -> None:
    out = run_blocked("""
        import json
        import numpy as np
        import craneopt
        from craneopt import sweep

        errors = {}
        def error_of(name, call):
            try:
                call()
            except ImportError as exc:
                errors[name] = str(exc)

        crane = craneopt.PlanarCrane()
        error_of("continuous", lambda: craneopt.simulate_rhc(
            crane, craneopt.Superellipse(), plant="continuous", t_final=0.5))
        error_of("ContinuousCrane", lambda: craneopt.ContinuousCrane(crane, dt=0.1))
        run = craneopt.simulate_rhc(crane, craneopt.Superellipse(), horizon_steps=2, t_final=0.3)
        error_of("plot_tracking", lambda: craneopt.plot_tracking(run))
        error_of("plot_convergence", lambda: craneopt.plot_convergence([(1.0, -0.1, "newton", 0)]))
        error_of("animate_crane", lambda: craneopt.animate_crane(run))
        from craneopt.interactive import display_available
        error_of("display_available", display_available)
        from craneopt import cli
        for cmd in ("demo", "sweep", "interactive"):
            error_of("cli " + cmd, lambda: cli.main([cmd, "--out", "/nonexistent/never-written"]))
        # without tqdm, progress falls back to plain lines
        items = list(sweep.progress_iter([1, 2], desc="runs"))
        print(json.dumps({"errors": errors, "items": items}))
    """)
    errors = out["errors"]
    assert set(errors) == {"continuous", "ContinuousCrane", "plot_tracking", "plot_convergence",
                           "animate_crane", "display_available", "cli demo", "cli sweep",
                           "cli interactive"}
    for name in ("continuous", "ContinuousCrane"):
        assert "scipy" in errors[name] and "craneopt[sim]" in errors[name], errors[name]
    for name in ("plot_tracking", "plot_convergence", "animate_crane", "display_available",
                 "cli demo", "cli sweep", "cli interactive"):
        assert "matplotlib" in errors[name] and "craneopt[plot]" in errors[name], errors[name]
    assert out["items"] == [1, 2]


def test_wheel_requires_numpy_only() -> None:
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    meta = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
    assert [d.split(">")[0] for d in meta["dependencies"]] == ["numpy"]
    extras = meta["optional-dependencies"]
    assert [d.split(">")[0] for d in extras["plot"]] == ["matplotlib"]
    assert [d.split(">")[0] for d in extras["sim"]] == ["scipy"]
    assert set(extras["plot"] + extras["sim"]) <= set(extras["all"])
