"""How per-world divergence metrics are combined into one real-world metric.

The paper (Sec. V-D) takes the worst case over the nominal model and the ``N_w`` randomised
worlds, ``E^r_h = max_j E^j_h``. That choice is a *strategy*, not a flag: a
:class:`WorldCombination` receives the per-world values with the worlds on one axis and
reduces that axis. :class:`WorstCase` is the paper's choice and the default everywhere;
:class:`Mean` and :class:`CVaR` trade the guarantee for less conservatism.

Strings name the strategies in configs and on the command line (see :func:`get_combination`):
``"worst"``, ``"mean"`` and ``"cvar:ALPHA"``, e.g. ``"cvar:0.25"``.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ocl.errors import ConfigError, MetricsError

__all__ = ["CVaR", "Mean", "WorldCombination", "WorstCase", "get_combination"]

#: Names :func:`get_combination` understands (``cvar`` takes ``:ALPHA``).
VALID_NAMES = ("worst", "mean", "cvar:ALPHA")


def _world_values(values: np.ndarray, axis: int) -> tuple[np.ndarray, int]:
    """Check ``values`` and return it as a float array plus the normalised world axis."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 0:
        raise MetricsError("values must have a worlds axis; got a scalar (shape ())")
    if not -values.ndim <= axis < values.ndim:
        raise MetricsError(f"axis {axis} is out of range for values of shape {values.shape}")
    axis %= values.ndim
    if values.shape[axis] == 0:
        raise MetricsError(
            f"values must hold at least one world on axis {axis}; got shape {values.shape}"
        )
    return values, axis


class WorldCombination(ABC):
    """A robustness strategy: reduce per-world metrics ``E^j_h`` to one value ``E^r_h``."""

    @abstractmethod
    def combine(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
        """Reduce the worlds axis of ``values``.

        Parameters
        ----------
        values : ndarray, shape ``(..., W, ...)``
            Per-world metrics, ``W = N_w + 1`` worlds on ``axis``.
        axis : int
            The worlds axis.

        Returns
        -------
        ndarray
            ``values`` with ``axis`` removed (a 0-d array for 1-d input).
        """

    @property
    @abstractmethod
    def spec(self) -> str:
        """The string :func:`get_combination` turns back into this strategy."""

    def lower_bound(self, known: np.ndarray, worlds: int) -> float:
        """The least the combination of ``worlds`` non-negative values can be when only
        ``known`` (m,) of them are: the combination with the others at 0. A lower bound
        for every strategy that is non-decreasing in each world's value, as these are (the
        planner's racing relies on it, :meth:`ocl.planning.planner.Planner.plan`); a
        strategy that is not must override it (0 is always safe)."""
        known = np.asarray(known, dtype=float)
        padded = np.concatenate([known, np.zeros(max(0, worlds - len(known)))])
        return float(self.combine(padded, axis=0))


@dataclass(frozen=True)
class WorstCase(WorldCombination):
    """``E^r = max_j E^j``: the paper's worst case over all worlds (the default)."""

    def combine(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
        values, axis = _world_values(values, axis)
        return np.max(values, axis=axis)

    @property
    def spec(self) -> str:
        return "worst"


@dataclass(frozen=True)
class Mean(WorldCombination):
    """``E^r = (1/W) sum_j E^j``: the average world; no guarantee for any single world."""

    def combine(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
        values, axis = _world_values(values, axis)
        return np.mean(values, axis=axis)

    @property
    def spec(self) -> str:
        return "mean"


@dataclass(frozen=True)
class CVaR(WorldCombination):
    """Conditional value at risk: the mean of the worst ``k`` of the ``W`` worlds.

    ``k = ceil(alpha * W)``, clamped to ``[1, W]``; the product ``alpha * W`` is first reduced
    by ``1e-9`` so that float round-off (``0.28 * 25 = 7.000000000000001``) does not add a
    world. This is the discrete upper-tail CVaR without fractional weights, so it is always
    the mean of actual worlds: ``alpha = 1`` equals :class:`Mean`, and any
    ``alpha <= 1 / W`` equals :class:`WorstCase`. For every ``alpha``,
    ``WorstCase >= CVaR(alpha) >= Mean``.

    Parameters
    ----------
    alpha : float
        Fraction of worlds in the tail, in ``(0, 1]``.
    """

    alpha: float

    def __post_init__(self) -> None:
        alpha = self.alpha
        if isinstance(alpha, bool) or not isinstance(alpha, numbers.Real):
            raise ConfigError(f"CVaR alpha must be a number in (0, 1]; got {alpha!r}")
        if not (math.isfinite(alpha) and 0.0 < alpha <= 1.0):
            raise ConfigError(f"CVaR alpha must be in (0, 1]; got {alpha!r}")

    def tail_size(self, n_worlds: int) -> int:
        """Number ``k`` of worst worlds averaged out of ``n_worlds``."""
        k = math.ceil(self.alpha * n_worlds - 1e-9)
        return min(max(k, 1), n_worlds)

    def combine(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
        values, axis = _world_values(values, axis)
        k = self.tail_size(values.shape[axis])
        # Ascending sort: the worst k worlds are the last k along the axis.
        tail = np.take(np.sort(values, axis=axis), np.arange(-k, 0), axis=axis)
        return np.mean(tail, axis=axis)

    @property
    def spec(self) -> str:
        return f"cvar:{float(self.alpha)!r}"


def get_combination(name_or_obj: str | WorldCombination | None) -> WorldCombination:
    """Resolve a robustness strategy from a name, an instance, or ``None``.

    Parameters
    ----------
    name_or_obj : str, WorldCombination or None
        ``None`` and ``"worst"`` give :class:`WorstCase`; ``"mean"`` gives :class:`Mean`;
        ``"cvar:ALPHA"`` gives ``CVaR(ALPHA)``. Names are case-insensitive. An instance is
        returned unchanged.

    Raises
    ------
    ConfigError
        For an unknown name (the message lists the valid ones) or a bad CVaR alpha.
    """
    if name_or_obj is None:
        return WorstCase()
    if isinstance(name_or_obj, WorldCombination):
        return name_or_obj
    if not isinstance(name_or_obj, str):
        raise ConfigError(
            "world combination must be a name or a WorldCombination; "
            f"got {type(name_or_obj).__name__} {name_or_obj!r}"
        )
    name = name_or_obj.strip().lower()
    if name == "worst":
        return WorstCase()
    if name == "mean":
        return Mean()
    head, sep, tail = name.partition(":")
    if head == "cvar" and sep:
        try:
            alpha = float(tail)
        except ValueError:
            raise ConfigError(
                f"CVaR alpha must be a number in (0, 1]; got {tail!r} in {name_or_obj!r}"
            ) from None
        return CVaR(alpha)
    raise ConfigError(f"unknown world combination {name_or_obj!r}; valid: {', '.join(VALID_NAMES)}")
