"""Shared fixtures: the reference data and the seed's crane."""

from __future__ import annotations

import json
import os
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# Hypothesis profiles. Property tests draw the same examples on every run and machine (a
# seed derived from each test), and no failure database changes what the next run draws:
# "ci", the default. The opt-in long fuzz run of tests/test_fuzz_api.py (CRANEOPT_FUZZ=long)
# draws fresh random examples, many more of them. Tests that set max_examples keep theirs.
settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "long", max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("CRANEOPT_FUZZ", "ci"))

DATA = Path(__file__).parent / "data"

#: The seed's tracking weights (MODEL_SPEC §4).
Q_SEED = np.diag([20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0])
R_SEED = np.diag([0.1, 0.1])


@cache
def load(name: str) -> Any:
    """A reference JSON file from tests/data (parsed once per session)."""
    with open(DATA / name) as f:
        return json.load(f)


def frames_planar_crane(mass: float = 0.1244, gravity: float = 9.81, damping: float = 0.05,
                        height: float = 1.0) -> Any:
    """The planar crane of issue 12 in trep's frame syntax (a ``craneopt.frames.System``):
    the same system as ``PlanarCrane(mass, gravity, damping, height)``."""
    from craneopt import frames as tf

    s = tf.System()
    s.import_frames([
        tf.tx("xm", name="x-mass"), [
            tf.ty("ym", name="y-mass", mass=mass)],
        tf.ty(height, name="robot_plane"), [
            tf.tx("xr", name="x-robot", kinematic=True)]])
    tf.Gravity(s, (0, -gravity, 0))
    tf.Damping(s, damping)
    tf.Distance(s, "y-mass", "x-robot", "r")
    return s


@pytest.fixture
def crane():  # type: ignore[no-untyped-def]
    import craneopt

    return craneopt.PlanarCrane(mass=0.1244, gravity=9.81, damping=0.05, robot_height=1.0)
