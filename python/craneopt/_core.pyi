"""Type stubs of the compiled core ``craneopt._core`` (Rust, via pyo3).

Conventions: float64 arrays, C order; states ``x = [xm, ym, xr, r, pxm, pym, vxr, vr]``
(nx = 8), inputs ``u = [xr, r]`` at the next step (nu = 2); trajectories are ``(N+1, 8)``
for states and ``(N, 2)`` for inputs. Units are SI.
"""

from typing import ClassVar, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

class CraneoptError(Exception): ...
class ConvergenceError(CraneoptError): ...
class LqrError(CraneoptError): ...

@final
class PlanarCrane:
    """A point mass on a string of length r hung from a robot at (xr, robot_height)."""

    def __new__(
        cls,
        mass: float = 0.1244,
        gravity: float = 9.81,
        damping: float = 0.05,
        robot_height: float = 1.0,
    ) -> PlanarCrane: ...
    @property
    def mass(self) -> float: ...
    @property
    def gravity(self) -> float: ...
    @property
    def damping(self) -> float: ...
    @property
    def robot_height(self) -> float: ...
    nx: ClassVar[int]
    nu: ClassVar[int]

@final
class StepInfo:
    """What one DEL Newton solve found."""

    @property
    def multipliers(self) -> NDArray[np.float64]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def residual(self) -> float: ...

@final
class MidpointVI:
    """The midpoint variational integrator of a crane as a discrete system x' = f(x, u)."""

    def __new__(
        cls,
        system: PlanarCrane,
        dt: float,
        tolerance: float = 1e-10,
        max_iterations: int = 50,
    ) -> MidpointVI: ...
    @property
    def system(self) -> PlanarCrane: ...
    @property
    def dt(self) -> float: ...
    @property
    def tolerance(self) -> float: ...
    @property
    def max_iterations(self) -> int: ...
    def step(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]: ...
    def step_info(self, x: ArrayLike, u: ArrayLike) -> tuple[NDArray[np.float64], StepInfo]: ...
    def linearize(
        self, x: ArrayLike, u: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def second_order(
        self, x: ArrayLike, u: ArrayLike, z: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def rollout(self, x0: ArrayLike, U: ArrayLike) -> NDArray[np.float64]: ...
    def del_residual(
        self, x: ArrayLike, u: ArrayLike, q_next: ArrayLike, multipliers: ArrayLike
    ) -> NDArray[np.float64]: ...

def tv_lqr(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, Qf: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def dare(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    tolerance: float = 1e-12,
    max_iterations: int = 100000,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
