"""Type hints of the extension module drcc._drcc (python/src/lib.rs). Use the package ``drcc``,
which wraps it (converting array-likes to float64 arrays) and documents every argument."""

from typing import Callable, Optional, Sequence

import numpy as np
import numpy.typing as npt

HORIZON: int
SAMPLES: int
CAPACITY: int
DT: float
__version__: str

class InputError(ValueError):
    """An invalid input; the message is the core's and names the field."""

class EvalError(RuntimeError):
    """An evaluation could not run (bad flags, missing data, an unreadable file)."""

class Plan:
    """The plan of one control step."""

    @property
    def control(self) -> npt.NDArray[np.float64]:
        """The control to apply now, u[0] (m/s), shape (2,)."""
    @property
    def inputs(self) -> npt.NDArray[np.float64]:
        """The planned inputs u[0..K], shape (K, 2)."""
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """The planned positions p[1..=K], shape (K, 2)."""
    @property
    def status(self) -> str:
        """"feasible" or "no-feasible-sample"."""
    @property
    def feasible(self) -> bool:
        """Whether the plan satisfies the constraint at every step for every pedestrian."""
    @property
    def cost(self) -> float:
        """The plan's cost J."""
    @property
    def max_risk(self) -> float:
        """The largest constraint value over steps and pedestrians (<= 0 iff feasible)."""
    @property
    def risk_score(self) -> float:
        """The discounted risk score (paper eq. 11)."""
    @property
    def feasible_candidates(self) -> int:
        """Candidates found feasible over all iterations."""
    @property
    def pedestrians(self) -> int:
        """Pedestrians the step planned against."""

class ForecastRequest:
    """One forecast request of the closed loop, handed to a Python forecaster."""

    id: int
    time: float
    grid: float
    samples: int
    steps: int
    dt: float
    seed: int
    @property
    def history(self) -> npt.NDArray[np.float64]:
        """Observed positions, newest first, every dt (up to 8), shape (n, 2)."""
    @property
    def neighbours(self) -> npt.NDArray[np.float64]:
        """The other pedestrians present, [x, y, vx, vy], shape (n, 4)."""

class Controller:
    def __init__(
        self,
        config: str = "default",
        *,
        model: str = "paper",
        epsilon: float = 0.05,
        collision_radius: float = 0.4,
        allocation: str = "per-step",
        seed: int = 0,
    ) -> None: ...
    def step(
        self,
        robot: npt.NDArray[np.float64],
        goal: npt.NDArray[np.float64],
        *,
        samples: Optional[npt.NDArray[np.float64]] = None,
        mean: Optional[npt.NDArray[np.float64]] = None,
        cov: Optional[npt.NDArray[np.float64]] = None,
        ids: Optional[Sequence[int]] = None,
        forecast_dt: Optional[float] = None,
        origins: Optional[npt.NDArray[np.float64]] = None,
    ) -> Plan: ...
    def seed(self, seed: int) -> None: ...
    def reset(self) -> None: ...
    @property
    def horizon(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def previous_input(self) -> npt.NDArray[np.float64]: ...

def risk(
    positions: npt.NDArray[np.float64],
    mean: npt.NDArray[np.float64],
    cov: npt.NDArray[np.float64],
    *,
    model: str = "paper",
    epsilon: float = 0.05,
    collision_radius: float = 0.4,
) -> npt.NDArray[np.float64]: ...
def evaluate(
    flags: Sequence[str],
    forecaster: Optional[Callable[[ForecastRequest], npt.NDArray[np.float64]]] = None,
    name: Optional[str] = None,
) -> str: ...
