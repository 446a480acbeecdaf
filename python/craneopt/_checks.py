"""Argument checks shared by the pure-Python modules (one definition each): a real scalar
and a finite vector of a given length, with errors that name the argument."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .systems import Layout


def real(name: str, value: object) -> float:
    """``value`` as a finite float: ``TypeError`` naming ``name`` unless it is a real number
    (``bool`` is not), ``ValueError`` unless it is finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


def vector(name: str, value: ArrayLike, n: int, lay: Layout | None = None) -> NDArray[np.float64]:
    """``value`` as a finite float64 ``(n,)`` array; ``ValueError`` naming ``name`` (and the
    system of layout ``lay``, when given) otherwise."""
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (n,):
        of = "" if lay is None else f" for {lay.describe()}"
        raise ValueError(f"{name} must have shape ({n},){of}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a
