"""craneopt: real-time trajectory generation and receding-horizon control with discrete mechanics."""

from ._core import __version__

__all__ = ["__version__"]
