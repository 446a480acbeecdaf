"""``craneopt study integrators``: the VI, RK4 and Euler as the controller's model."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from .._optional import require
from ._common import _progress_enabled, _say
from .montecarlo import _executor

#: The rates, closed-loop duration and open-loop duration of ``--quick``.
QUICK: dict[str, Any] = {"rates_hz": (5.0, 15.0), "t_final": 2.0, "open_loop_t_final": 20.0,
         "conditions": ("ideal",)}


def _cmd_study_integrators(args: argparse.Namespace) -> int:
    from ..studies.integrators import (
        STUDY_RATES_HZ,
        plot_integrators,
        study_integrators,
        write_integrator_tables,
    )

    require("matplotlib", "plot", "craneopt study integrators")
    require("scipy", "sim", "craneopt study integrators (the continuous plant)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    kw: dict[str, Any] = dict(QUICK) if args.quick else {"rates_hz": STUDY_RATES_HZ}
    if args.rates:
        kw["rates_hz"] = tuple(args.rates)
    _say(args, f"craneopt study integrators: rates {list(kw['rates_hz'])} Hz, horizon "
               f"{args.horizon_s:g} s, continuous plant, {'quick' if args.quick else 'full'}")
    with _executor(args) as ex:
        study = study_integrators(horizon_s=args.horizon_s, executor=ex,
                                  progress=_progress_enabled(args), **kw)
    files = write_integrator_tables(study, out)
    files += plot_integrators(study, out, args.format)
    p = out / "integrators_meta.json"
    p.write_text(json.dumps(study.meta, indent=1) + "\n")
    files.append(p)
    _say(args, "wrote " + ", ".join(str(f) for f in files))
    _say(args, f"done in {time.perf_counter() - t0:.1f} s")
    return 0
