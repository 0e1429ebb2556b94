"""Risk measures: how per-world divergence metrics are combined into one real-world metric.

The paper (Sec. V-D) takes the worst case over the nominal model and the ``N_w`` randomised
worlds, ``E^r_h = max_j E^j_h``. That choice is a *strategy*, not a flag: a
:class:`WorldCombination` receives the per-world values with the worlds on one axis and
reduces that axis. :class:`WorstCase` is the paper's choice and the default everywhere;
:class:`Mean` and :class:`CVaR` trade the guarantee for less conservatism.

Risk measures are plug-ins, found by name like tasks and engines: OCL's own
(:data:`BUILTIN`: ``worst``, ``mean``, ``cvar``), then the entry-point group
``ocl.risk_measures`` (``name = "package.module:Class"``), then :func:`register_risk_measure`
at run time. A config names one as ``NAME`` or ``NAME:ARGUMENT`` (``cvar:0.25``;
:func:`get_combination`), or holds an instance of the user's own class
(``PlannerConfig(combine=MyMeasure())``), which reaches the planner as it is. The lookup is
:class:`ocl.registry.Registry`'s, shared with the other seams. This module works on arrays
alone and imports nothing of OCL but its errors and that registry.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ocl.errors import ConfigError, MetricsError
from ocl.registry import Registry

__all__ = ["BUILTIN", "CVaR", "ENTRY_POINT_GROUP", "Mean", "WorldCombination", "WorstCase",
           "get_combination", "register_risk_measure", "registrations", "risk_measures"]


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
    """A robustness strategy: reduce per-world metrics ``E^j_h`` to one value ``E^r_h``.

    A subclass registered by name gives its ``name`` and builds itself from the text after
    the name's colon (:meth:`from_argument`; none by default)."""

    name: ClassVar[str] = ""
    argument: ClassVar[str] = ""
    """What the text after ``NAME:`` is, for messages (empty: the measure takes none)."""

    @classmethod
    def from_argument(cls, argument: str | None) -> WorldCombination:
        """The measure named ``NAME`` (``argument`` None) or ``NAME:ARGUMENT``."""
        if argument is not None:
            raise ConfigError(f"risk measure {cls.name or cls.__name__!r} takes no argument, "
                              f"got {argument!r}")
        return cls()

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

    name = "worst"

    def combine(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
        values, axis = _world_values(values, axis)
        return np.max(values, axis=axis)

    @property
    def spec(self) -> str:
        return "worst"


@dataclass(frozen=True)
class Mean(WorldCombination):
    """``E^r = (1/W) sum_j E^j``: the average world; no guarantee for any single world."""

    name = "mean"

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
    name = "cvar"
    argument = "ALPHA, the tail's share of the worlds in (0, 1]"

    @classmethod
    def from_argument(cls, argument: str | None) -> WorldCombination:
        if argument is None:
            raise ConfigError("risk measure 'cvar' needs its tail share: cvar:ALPHA with "
                              "ALPHA in (0, 1], e.g. cvar:0.25")
        try:
            alpha = float(argument)
        except ValueError:
            raise ConfigError(f"CVaR alpha must be a number in (0, 1]; got {argument!r} in "
                              f"'cvar:{argument}'") from None
        return cls(alpha)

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


ENTRY_POINT_GROUP = "ocl.risk_measures"
BUILTIN: dict[str, type[WorldCombination]] = {"worst": WorstCase, "mean": Mean, "cvar": CVaR}
"""OCL's own risk measures by name."""


def _shape(name: str, value: Any) -> str | None:
    """What is wrong with ``value`` as a risk measure (None: nothing)."""
    if isinstance(value, type) and issubclass(value, WorldCombination):
        return None
    return "is not a WorldCombination subclass"


_MEASURES: Registry[type[WorldCombination]] = Registry(
    kind="risk measure", group=ENTRY_POINT_GROUP, builtin=BUILTIN, error=ConfigError,
    unknown="unknown risk measure {name!r}; registered: {names} (cvar takes :ALPHA; a "
            "measure registers under the entry-point group {group!r} or with "
            "ocl.risk.register_risk_measure)",
    check=_shape, fold=str.lower, cache=False)
_registered = _MEASURES.registered


def register_risk_measure(name: str, source: type[WorldCombination] | str) -> None:
    """Make risk measure ``name`` known at run time: ``source`` is a
    :class:`WorldCombination` subclass or ``"module:Class"``."""
    _MEASURES.register(name, source)


def registrations() -> dict[str, str]:
    """The run-time registrations made by import path (what worker processes replay)."""
    return _MEASURES.registrations()


def risk_measures() -> list[str]:
    """Names of every known risk measure, OCL's own first."""
    return _MEASURES.names()


def get_combination(name_or_obj: str | WorldCombination | None) -> WorldCombination:
    """Resolve a risk measure from a name, an instance, or ``None``.

    ``None`` gives :class:`WorstCase`; a string is ``NAME`` or ``NAME:ARGUMENT`` of a
    registered measure (case-insensitive: ``"worst"``, ``"mean"``, ``"cvar:0.25"``); an
    instance is returned unchanged.

    Raises
    ------
    ConfigError
        For an unknown name (the message lists the registered ones) or a bad argument.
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
    head, sep, tail = name_or_obj.strip().partition(":")
    return _MEASURES.load(head.strip().lower()).from_argument(tail.strip() if sep else None)
