"""Optional dependencies: loaded when first used, with an error that names the extra.

The package needs only numpy. scipy (the continuous plant) is the ``sim`` extra and
matplotlib (figures, animation, the interactive window) the ``plot`` extra.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["require"]


def require(module: str, extra: str, feature: str) -> ModuleType:
    """Import ``module`` (e.g. ``"scipy.integrate"``) for ``feature``.

    Raises ``ImportError`` naming the missing package and the extra that installs it
    (``pip install 'craneopt[extra]'``).
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        package = module.split(".")[0]
        raise ImportError(
            f"{feature} needs {package}, which is not installed ({exc}); "
            f"install it with `pip install 'craneopt[{extra}]'` (or `pip install {package}`)",
            name=package,
        ) from exc
