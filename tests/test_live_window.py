"""Opt-in end-to-end test of the live ``craneopt interactive`` window.

Needs an X server and a way to move the pointer: run with ``CRANEOPT_LIVE_TEST=1`` under
``xvfb-run`` with ``xdotool`` installed (``apt-get install xvfb xdotool``)::

    CRANEOPT_LIVE_TEST=1 xvfb-run -a python -m pytest tests/test_live_window.py

It opens the window (TkAgg), moves the pointer over it for the session's duration, checks
that the run was written, and that ``--replay`` of the recording gives the same states.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(
    os.environ.get("CRANEOPT_LIVE_TEST") != "1" or not os.environ.get("DISPLAY")
    or shutil.which("xdotool") is None,
    reason="opt-in: CRANEOPT_LIVE_TEST=1 with a DISPLAY (xvfb-run) and xdotool",
)


def test_live_window_records_and_replays(tmp_path: Path) -> None:
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    out = tmp_path / "live"
    rec = out / "rec.json"
    p = subprocess.Popen([sys.executable, "-m", "craneopt", "interactive", "--duration", "5",
                          "--record", str(rec), "--out", str(out), "--no-progress"], env=env)
    wid = None
    for _ in range(240):
        r = subprocess.run(["xdotool", "search", "--name", "Figure"], capture_output=True,
                           text=True)
        if r.stdout.strip():
            wid = r.stdout.split()[0]
            break
        time.sleep(0.25)
    assert wid is not None, "the window did not appear"
    geo = dict(line.split("=") for line in subprocess.run(
        ["xdotool", "getwindowgeometry", "--shell", wid], capture_output=True,
        text=True).stdout.split())
    w, h = int(geo["WIDTH"]), int(geo["HEIGHT"])
    k = 0
    while p.poll() is None and k < 2000:
        x = int(w / 2 + 0.25 * w * math.sin(k / 10))
        y = int(h * 0.62 + 0.08 * h * math.cos(k / 10))
        subprocess.run(["xdotool", "mousemove", "--window", wid, str(x), str(y)])
        time.sleep(0.03)
        k += 1
    assert p.wait(timeout=120) == 0
    live = json.loads((out / "interactive_run.json").read_text())
    assert len(json.loads(rec.read_text())["points"]) > 5
    r = subprocess.run([sys.executable, "-m", "craneopt", "interactive", "--replay", str(rec),
                        "--out", str(tmp_path / "replay"), "-q", "--no-animation"], env=env)
    assert r.returncode == 0
    replay = json.loads((tmp_path / "replay" / "replay_run.json").read_text())
    if set(live["statuses"]) == {"CONVERGED"}:  # no real-time budget cut: bit-identical
        assert replay["X"] == live["X"]
