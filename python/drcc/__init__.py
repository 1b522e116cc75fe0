"""DRCC-MPC from Python: the Rust controller on NumPy arrays.

DRCC-MPC moves a robot through a crowd while keeping each pedestrian's probability of
collision below a level ``epsilon``, for every forecast distribution with the forecast's mean
and covariance (the distributionally robust CVaR constraint). This package is a thin layer
over the Rust core (``drcc-core``) and the host library (``drcc-host``):

- :class:`Controller` -- one control step on forecast samples ``(P, M, T, 2)`` or moments,
  returning a :class:`Plan` (inputs ``(K, 2)``, positions, status, cost, risk). The step runs
  without the GIL.
- :func:`risk` -- the constraint value of one pedestrian at one or many robot positions, for
  every risk model (``"paper"``, ``"tight"``, ``"exact"``, and the baselines).
- :func:`evaluate` and :func:`evaluate_run` -- ``drcc eval`` as a call: the closed loop on the
  ETH/UCY protocol (or a reactive crowd), with a Python forecaster called back for every
  forecast, returning the records ``drcc eval`` writes to ``eval.json``.

Invalid input raises :class:`InputError` (a ``ValueError``) with the core's message, which
names the field (``forecast.cov of pedestrian 3 at step 7: not positive semi-definite``). An
evaluation that cannot start raises :class:`EvalError`.

Units: metres, seconds, m/s. The controller's grid has ``HORIZON`` (40) steps of ``DT``
(0.1 s); entry ``k`` of a forecast on that grid is the pedestrian at ``(k + 1) * DT`` from now.
"""

from __future__ import annotations

import json
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _drcc
from ._drcc import CAPACITY, DT, HORIZON, SAMPLES, EvalError, ForecastRequest, InputError, Plan

__all__ = [
    "CAPACITY",
    "DT",
    "HORIZON",
    "SAMPLES",
    "Controller",
    "EvalError",
    "ForecastRequest",
    "InputError",
    "Plan",
    "evaluate",
    "evaluate_run",
    "risk",
]

__version__ = _drcc.__version__

ArrayLike = Any
Forecaster = Callable[[ForecastRequest], ArrayLike]


def _f64(name: str, a: Optional[ArrayLike]) -> Optional[np.ndarray]:
    if a is None:
        return None
    try:
        return np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name}: not an array of numbers ({e})") from None


class Controller:
    """The DRCC-MPC controller at the host's capacity.

    ``HORIZON`` = 40 steps of 0.1 s, ``SAMPLES`` = 400 candidates per iteration, 40 elites,
    up to ``CAPACITY`` = 32 pedestrians (pass the nearest first).

    Args:
        config: ``"default"`` (the smooth controller: acceleration limit 2 m/s², the CEM mean
            applied, correlated sampling noise) or ``"paper"`` (the paper's controller: no
            acceleration limit, the best sample applied).
        model: the risk model, as ``drcc eval --model`` names it: ``"paper"`` (the paper's
            DR-CVaR bound), ``"tight"`` (Cantelli's), ``"exact"`` (the exact worst case), or
            the baselines ``"gaussian"``, ``"mean-only"``, ``"reference"``.
        epsilon: the risk level, in (0, 1).
        collision_radius: robot radius plus pedestrian radius (m).
        allocation: ``"per-step"`` (epsilon per pedestrian and step) or ``"joint"``.
        seed: seed of the controller's random generator (PCG-64 MCG).

    Raises:
        InputError: a configuration value out of range (the message names it).
    """

    def __init__(
        self,
        config: str = "default",
        *,
        model: str = "paper",
        epsilon: float = 0.05,
        collision_radius: float = 0.4,
        allocation: str = "per-step",
        seed: int = 0,
    ) -> None:
        self._c = _drcc.Controller(
            config,
            model=model,
            epsilon=epsilon,
            collision_radius=collision_radius,
            allocation=allocation,
            seed=seed,
        )

    def step(
        self,
        robot: ArrayLike,
        goal: ArrayLike,
        *,
        samples: Optional[ArrayLike] = None,
        mean: Optional[ArrayLike] = None,
        cov: Optional[ArrayLike] = None,
        ids: Optional[Sequence[int]] = None,
        forecast_dt: Optional[float] = None,
        origins: Optional[ArrayLike] = None,
    ) -> Plan:
        """Plans one control step.

        Pass the pedestrians' forecasts either as ``samples`` of shape ``(P, M, T, 2)``
        (``M >= 2`` samples each; their per-step mean and unbiased covariance are used) or as
        ``mean`` ``(P, T, 2)`` and ``cov`` ``(P, T, 3)`` (``[xx, xy, yy]``) or ``(P, T, 2, 2)``.
        ``P = 0`` plans without pedestrians.

        By default ``T`` must be ``HORIZON`` (the controller's 0.1 s grid). A forecast on its
        own grid (e.g. Trajectron++'s 12 steps of 0.4 s) is interpolated onto the controller's
        when ``forecast_dt`` (its step, s) and ``origins`` ``(P, 2)`` (each pedestrian's
        observed position when the forecast was made) are given; a forecast shorter than the
        horizon is held at its last step.

        Args:
            robot: the robot's position ``(2,)``, or ``(3,)`` with its heading (rad) for the
                differential-drive plant.
            goal: the goal ``(2,)``.
            ids: the pedestrians' ids (default ``0..P``), used in error messages.

        Returns:
            The :class:`Plan`; apply ``plan.control`` for one ``DT``.

        Raises:
            InputError: a non-finite or out-of-range number, a covariance that is not positive
                semi-definite, fewer than two samples, more than ``CAPACITY`` pedestrians, or a
                shape that does not fit; the message names the field, pedestrian and step.
        """
        return self._c.step(
            _f64("robot", robot),
            _f64("goal", goal),
            samples=_f64("samples", samples),
            mean=_f64("mean", mean),
            cov=_f64("cov", cov),
            ids=None if ids is None else [int(i) for i in ids],
            forecast_dt=forecast_dt,
            origins=_f64("origins", origins),
        )

    def seed(self, seed: int) -> None:
        """Reseeds the controller's random generator."""
        self._c.seed(seed)

    def reset(self) -> None:
        """Forgets the previous plan and applied input (the next step starts cold)."""
        self._c.reset()

    @property
    def horizon(self) -> int:
        """The horizon ``K`` (steps)."""
        return self._c.horizon

    @property
    def dt(self) -> float:
        """The control step (s)."""
        return self._c.dt

    @property
    def previous_input(self) -> np.ndarray:
        """The input applied last, ``(2,)`` (the acceleration limit counts from it)."""
        return self._c.previous_input


def risk(
    positions: ArrayLike,
    mean: ArrayLike,
    cov: ArrayLike,
    *,
    model: str = "paper",
    epsilon: float = 0.05,
    collision_radius: float = 0.4,
) -> Union[float, np.ndarray]:
    """The DR-CVaR constraint value of one pedestrian at robot positions.

    The value is ``<= 0`` where the robot may be: for ``"paper"`` it is
    ``-1 + tr(Sigma E) / epsilon`` (DESIGN §1.3), for ``"tight"`` Cantelli's
    ``-1 + (1 - epsilon) n'Sigma n / (epsilon d^2)``, for ``"exact"`` the exact worst case
    ``-1 + (1 - epsilon) / (epsilon delta^2)`` (DESIGN §1.4b).

    Args:
        positions: one position ``(2,)`` or many ``(N, 2)``.
        mean: the pedestrian's mean ``(2,)``.
        cov: its covariance, ``[xx, xy, yy]`` or ``(2, 2)``.

    Returns:
        A float for one position, else an array ``(N,)``.

    Raises:
        InputError: a non-finite number, a covariance that is not positive semi-definite,
            epsilon outside (0, 1), an unknown model.
    """
    p = _f64("positions", positions)
    out = _drcc.risk(
        p,
        _f64("mean", mean),
        _f64("cov", cov),
        model=model,
        epsilon=epsilon,
        collision_radius=collision_radius,
    )
    return float(out[0]) if p.ndim == 1 else out


def _flag_list(flags: Dict[str, Any]) -> List[str]:
    out: List[str] = []
    for key, value in flags.items():
        name = "--" + key.replace("_", "-")
        if value is True:
            out.append(name)
        elif value is False or value is None:
            continue
        elif isinstance(value, (list, tuple, range)):
            out += [name, ",".join(str(v) for v in value)]
        else:
            out += [name, str(value)]
    return out


def _wrap(forecaster: Forecaster) -> Callable[[ForecastRequest], np.ndarray]:
    def call(request: ForecastRequest) -> np.ndarray:
        return np.ascontiguousarray(forecaster(request), dtype=np.float64)

    return call


def evaluate(
    forecaster: Union[None, str, Forecaster] = None,
    /,
    **flags: Any,
) -> List[Dict[str, Any]]:
    """``drcc eval`` as a call: the closed-loop runs, returned as records.

    Every keyword is a flag of ``drcc eval`` (underscores for dashes; ``True`` for a switch; a
    list for a comma list), with the same defaults and the same checks, e.g.
    ``evaluate(scenes="eth", runs="1..10", eps=0.05, method="drcc", model="tight")``. No
    files are written. The progress bar is off unless ``quiet=False``.

    Args:
        forecaster: ``None`` for ``--forecaster cv``, a string for any ``--forecaster`` value
            (``"learned"``, ``"file:PATH"``), or a callable. A callable is called with a
            :class:`ForecastRequest` for every forecast of every run and returns the samples,
            an array ``(M, H, 2)`` of positions (m, in the scene's centred frame) at
            ``(h + 1) * request.dt`` after ``request.time``; ``M >= 2``. It is called from
            worker threads (one at a time, under the GIL); it should be deterministic given
            ``request.seed`` for runs to be reproducible. An exception it raises stops the
            evaluation and is re-raised here.

    Returns:
        One dict per run, as in ``eval.json``'s ``runs``: ``scene``, ``run``, ``epsilon``,
        ``method``, ``metrics`` (``success``, ``collisions``, ``min_distance``,
        ``positional_cost``, ...), ``motion``, ``comp`` (timings), ``error`` (``None`` if the
        run completed), and more.

    Raises:
        EvalError: bad flags, missing data, an unreadable forecast or model file.
    """
    flags.setdefault("quiet", True)
    if "forecaster" in flags:
        if forecaster is not None:
            raise EvalError("pass the forecaster once: as the first argument or as forecaster=")
        forecaster = flags.pop("forecaster")
    if isinstance(forecaster, str):
        flags["forecaster"] = forecaster
        forecaster = None
    argv = _flag_list(flags)
    if forecaster is None:
        text = _drcc.evaluate(argv)
    else:
        if not callable(forecaster):
            raise EvalError(f"forecaster: {forecaster!r} is neither a string nor callable")
        name = getattr(forecaster, "__name__", type(forecaster).__name__)
        text = _drcc.evaluate(argv, _wrap(forecaster), name)
    return json.loads(text)


def evaluate_run(
    scene: str,
    run: int,
    forecaster: Union[None, str, Forecaster] = None,
    *,
    epsilon: float = 0.05,
    **flags: Any,
) -> Dict[str, Any]:
    """One closed-loop run: :func:`evaluate` with ``scenes=scene``, ``runs=run``,
    ``eps=epsilon``; returns its record.

    ``scene`` is ``eth``, ``hotel``, ``univ``, ``zara1``, ``zara2`` or a CrowdNav scenario
    (``circle-crossing`` with ``crowd="orca"``); ``run`` a row of the protocol's
    ``start_positions.csv`` counted from 1. The other keywords are ``drcc eval``'s flags.
    """
    records = evaluate(forecaster, scenes=scene, runs=f"{run}..{run}", eps=epsilon, **flags)
    if len(records) != 1:
        raise EvalError(f"expected one run, got {len(records)} (pass one scene and one run)")
    return records[0]
