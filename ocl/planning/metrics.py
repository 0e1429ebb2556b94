"""Divergence metrics from sampled rollouts (paper Sec. V).

For one world ``j`` (the nominal model or one of ``N_w`` randomised worlds) the nominal
controls are rolled out from the observed initial state (nominal trajectory ``x̄_t``) and from
``N_c`` perturbed initial states (``x^i_t``), ``t = 0..T``. With ``M_i(t) = ||x^i_t - x̄_t||``
over the ``d`` components of a metric state (:func:`metric_states`) and the distance profile
``D(t) = (1/N_c) sum_i M_i(t)``:

- expected segment metric ``E_e(p, q) = D(q) / D(p)``: the paper's product of one-step
  metrics ``E_e(t, t+1)``, ``t = p..q-1``, which telescopes to this ratio;
- maximal segment metric ``E_m(p, q) = max_i M_i(q) / M_i(p)``;
- real-world metric ``E^r_h(p, q) = max_j E^j_h(p, q)`` over the nominal model and the ``N_w``
  worlds, ``h ∈ {e, m}``; the reduction over worlds is a :mod:`ocl.planning.risk` strategy
  (``combine``, default worst case). "Normal" metrics (the CP baseline) use the nominal
  model alone: pass ``worlds[:1]``.

**Ratio guard.** Every ratio is ``(num + EPS) / (den + EPS)``, ``EPS = 1e-9`` (metres). When
nothing moves ``0/0`` becomes exactly 1, equal numerator and denominator give exactly 1 (also
for ``d = 0``), and telescoping stays exact. Ratios of deviations near ``EPS`` are biased
toward 1 on purpose: deviations that small are round-off, not divergence.

Shapes: ``nominal (T+1, d)``, ``samples (N_c, T+1, d)``; ``worlds`` is a sequence of
``(nominal, samples)`` pairs, the nominal model first, with equal ``T`` and ``d`` (``N_c`` may
differ). Malformed arrays raise :class:`~ocl.errors.MetricsError`, bad options
:class:`~ocl.errors.ConfigError`.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Literal

import numpy as np

from ocl.errors import ConfigError, MetricsError
from ocl.params import MetricStateConfig
from ocl.risk import WorldCombination, get_combination

DEFAULT_STATE = MetricStateConfig()

__all__ = [
    "EPS",
    "MetricStateConfig",
    "distance_profile",
    "expected_metric",
    "maximal_metric",
    "metric_states",
    "real_world_metric",
    "segment_metrics",
]

#: Guard added to numerator and denominator of every ratio (metres for positions).
EPS = 1e-9

Kind = Literal["expected", "maximal"]
Pair = tuple[np.ndarray, np.ndarray]  # (nominal, samples) or (states, selected)
Span = tuple[int, int] | None  # a segment (p, q), or None for all pairs


def _as_float(x: object, name: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype.kind not in "biuf":
        raise MetricsError(f"{name} must be a real numeric array; got dtype {arr.dtype}")
    return arr.astype(float, copy=False)


def _check_finite(arr: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise MetricsError(f"{name} must be finite; got {arr[index]} at index {index}")


def _check_world(nominal: object, samples: object, where: str = "") -> Pair:
    nom = _as_float(nominal, f"{where}nominal")
    if nom.ndim != 2 or nom.shape[0] == 0:
        raise MetricsError(f"{where}nominal must have shape (T+1, d), T+1 >= 1; got {nom.shape}")
    smp = _as_float(samples, f"{where}samples")
    if smp.ndim != 3 or smp.shape[1:] != nom.shape:
        raise MetricsError(
            f"{where}samples must have shape (N_c, T+1, d) = (N_c, {nom.shape[0]}, "
            f"{nom.shape[1]}) to match {where}nominal {nom.shape}; got {smp.shape}"
        )
    if smp.shape[0] == 0:
        raise MetricsError(f"{where}samples must hold N_c >= 1 rollouts; got {smp.shape}")
    _check_finite(nom, f"{where}nominal")
    _check_finite(smp, f"{where}samples")
    return nom, smp


def _check_worlds(worlds: Sequence[tuple[object, object]]) -> list[Pair]:
    if isinstance(worlds, np.ndarray | str) or not isinstance(worlds, Sequence) or not worlds:
        raise MetricsError(
            "worlds must be a non-empty sequence of (nominal, samples) pairs, the nominal "
            f"model first; got {type(worlds).__name__} {worlds!r:.40}"
        )
    checked: list[Pair] = []
    for j, world in enumerate(worlds):
        if not isinstance(world, Sequence) or len(world) != 2:
            raise MetricsError(f"worlds[{j}] must be a (nominal, samples) pair; got {world!r:.60}")
        nom, smp = _check_world(world[0], world[1], where=f"worlds[{j}] ")
        if checked and nom.shape != checked[0][0].shape:
            raise MetricsError(
                f"worlds[{j}] nominal must have shape (T+1, d) = {checked[0][0].shape} to match "
                f"worlds[0]; got {nom.shape}"
            )
        checked.append((nom, smp))
    return checked


def _check_span(start: object, end: object, n_times: int) -> tuple[int, int]:
    last = n_times - 1
    end = last if end is None else end
    for name, value in (("start", start), ("end", end)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise MetricsError(f"{name} must be an integer time index; got {value!r}")
    if not 0 <= start < end <= last:  # type: ignore[operator]
        raise MetricsError(f"need 0 <= start < end <= T = {last}; got start={start}, end={end}")
    return int(start), int(end)  # type: ignore[call-overload]


def _check_kind(kind: str) -> None:
    if kind not in ("expected", "maximal"):
        raise ConfigError(f"kind must be 'expected' or 'maximal'; got {kind!r}")


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    return (num + EPS) / (den + EPS)


def _deviations(nominal: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """``M_i(t) = ||x^i_t - x̄_t||``: ``(..., T+1, d), (..., N_c, T+1, d) -> (..., N_c, T+1)``."""
    diff = samples - nominal[..., None, :, :]
    return np.sqrt(np.einsum("...k,...k->...", diff, diff))


def _world_deviations(worlds: list[Pair]) -> np.ndarray | list[np.ndarray]:
    """Per-world ``M_ij(t)``: ``(W, N_c, T+1)`` if all ``N_c`` agree, else ``(1, N_c_j, T+1)``s."""
    if len({smp.shape for _, smp in worlds}) > 1:
        return [_deviations(nom, smp)[None] for nom, smp in worlds]
    dev = np.empty((len(worlds), *worlds[0][1].shape[:2]))
    for j, (nom, smp) in enumerate(worlds):  # per world: cache-sized, unlike one (W, N_c, T+1, d)
        dev[j] = _deviations(nom, smp)
    return dev


def _per_world(dev: np.ndarray | list[np.ndarray], kind: Kind, span: Span) -> np.ndarray:
    """Per-world ``E^j_h`` of ``span = (p, q)``, ``(W,)``, or of all pairs, ``(W, T+1, T+1)``.

    ``E_e`` is ``E_m`` of the one "sample" ``D_j``: one guarded division serves both, and a
    single segment and the all-pairs matrix agree to the last bit."""
    if isinstance(dev, list):
        return np.concatenate([_per_world(m, kind, span) for m in dev])
    d: np.ndarray = dev.mean(axis=1, keepdims=True) if kind == "expected" else dev  # D_j(t)
    if span is None:  # broadcast views, not fancy indexing: keeps the N_c axis cheap to reduce
        ratio = _ratio(d[:, :, None, :], d[:, :, :, None])
    else:
        ratio = _ratio(d[:, :, span[1]], d[:, :, span[0]])
    return np.max(ratio, axis=1)


def distance_profile(nominal: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Distance profile ``D(t) = (1/N_c) sum_i ||x^i_t - x̄_t||``, shape ``(T+1,)``.

    ``nominal`` is ``x̄_t``, ``(T+1, d)``; ``samples`` are ``x^i_t``, ``(N_c, T+1, d)``.
    """
    nom, smp = _check_world(nominal, samples)
    return _deviations(nom, smp).mean(axis=0)


def expected_metric(
    nominal: np.ndarray, samples: np.ndarray, start: int = 0, end: int | None = None
) -> float:
    """Expected metric ``E_e(start, end) = D(end) / D(start)`` of one world (:data:`EPS`-guarded).

    Equals the product of one-step metrics ``E_e(t, t+1)``, ``t = start..end-1``; ``end=None``
    means ``T``. Shapes as in :func:`distance_profile`.
    """
    nom, smp = _check_world(nominal, samples)
    start, end = _check_span(start, end, nom.shape[0])
    return float(_per_world(_deviations(nom, smp)[None], "expected", (start, end))[0])


def maximal_metric(
    nominal: np.ndarray, samples: np.ndarray, start: int = 0, end: int | None = None
) -> float:
    """Maximal metric ``E_m = max_i ||x^i_end - x̄_end|| / ||x^i_start - x̄_start||`` of one world.

    ``i = 1..N_c``, each ratio :data:`EPS`-guarded; ``end=None`` means ``T``.
    """
    nom, smp = _check_world(nominal, samples)
    start, end = _check_span(start, end, nom.shape[0])
    return float(_per_world(_deviations(nom, smp)[None], "maximal", (start, end))[0])


def real_world_metric(
    worlds: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    kind: Kind = "expected",
    start: int = 0,
    end: int | None = None,
    combine: WorldCombination | str | None = None,
) -> float:
    """Real-world metric ``E^r_h(start, end)``, by default ``max_j E^j_h`` (paper Sec. V-D).

    ``worlds``: ``(nominal (T+1, d), samples (N_c, T+1, d))`` pairs, the nominal model first,
    then the ``N_w`` randomised worlds. ``kind``: ``"expected"`` (``h = e``) or ``"maximal"``
    (``h = m``). Segment ``start -> end`` with ``0 <= start < end <= T`` (``end=None``: ``T``).
    ``combine``: how the ``N_w + 1`` per-world values are reduced
    (:mod:`ocl.planning.risk`); ``None`` is the worst case.
    """
    _check_kind(kind)
    strategy = get_combination(combine)
    checked = _check_worlds(worlds)
    start, end = _check_span(start, end, checked[0][0].shape[0])
    values = _per_world(_world_deviations(checked), kind, (start, end))
    return float(strategy.combine(values, axis=0))


def segment_metrics(
    worlds: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    kind: Kind = "expected",
    combine: WorldCombination | str | None = None,
) -> np.ndarray:
    """Matrix of real-world segment metrics ``E^r_h(p, q)`` for every pair of time points.

    All pairs at once from the per-world deviations ``M_ij(t)``; entry ``[p, q]`` equals
    ``real_world_metric(worlds, kind=kind, start=p, end=q, combine=combine)`` (bit for bit
    under the worst case). The CP baseline's "normal" metrics: ``segment_metrics(worlds[:1])``.

    Returns an ``(T+1, T+1)`` array: ``[p, q]`` for ``p < q`` is the metric of the segment
    ``p -> q``; the diagonal is exactly 1.0 (an empty segment neither contracts nor diverges);
    entries below it are NaN (time runs forward only), so a stray use of them poisons the
    result instead of passing silently. ``worlds``, ``kind``, ``combine``: as in
    :func:`real_world_metric`.
    """
    _check_kind(kind)
    strategy = get_combination(combine)
    checked = _check_worlds(worlds)
    n_times = checked[0][0].shape[0]
    per_world = _per_world(_world_deviations(checked), kind, None)
    out = np.array(strategy.combine(per_world, axis=0), dtype=float)
    if out.shape != (n_times, n_times):  # a third-party strategy reduced the wrong axis
        raise MetricsError(f"combine {strategy!r} returned shape {out.shape}, not {n_times}²")
    out[np.tril_indices(n_times, -1)] = np.nan
    np.fill_diagonal(out, 1.0)
    return out


def _is_number(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)  # np.bool_ is not Real


def _rotvec_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation vectors (angle × axis) of ``conj(a) ⊗ b``, unit wxyz quaternions, ``(..., 3)``."""
    aw, av, bw, bv = a[..., :1], a[..., 1:], b[..., :1], b[..., 1:]
    w = aw * bw + np.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv - bw * av - np.cross(av, bv)
    v = np.where(w < 0, -v, v)  # q and -q are one rotation: w >= 0 puts the angle in [0, π]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    return v * np.divide(2.0 * np.arctan2(s, np.abs(w)), s, out=np.zeros_like(s), where=s > 0)


def _observation(x: object, name: str, shape: tuple[int | None, ...], layout: str) -> np.ndarray:
    """A finite float array of ``shape`` (``None``: any size), else a MetricsError."""
    arr = _as_float(x, name)
    if arr.ndim != len(shape) or any(
        w not in (None, n) for w, n in zip(shape, arr.shape, strict=True)
    ):
        want = ", ".join("n_q" if w is None else str(w) for w in shape)
        raise MetricsError(f"{name} must have shape {layout} = ({want}); got {arr.shape}")
    _check_finite(arr, name)
    return arr


def metric_states(
    object_positions: np.ndarray,
    config: MetricStateConfig = DEFAULT_STATE,
    *,
    object_quats: np.ndarray | None = None,
    joints: np.ndarray | None = None,
    movable_mask: np.ndarray | None = None,
) -> Pair:
    """Turn the engine-independent observations of one world into metric states ``x_t``.

    Default: the x, y, z positions of the *active* movable objects, those whose position
    moves more than ``active_threshold`` (strictly) from its own t = 0 value in any rollout —
    the paper's "important objects"; far bystanders would dilute every ratio toward 1. With
    no active object the state has width ``d = 0`` and every metric is exactly 1. Velocities
    are never included: contraction is judged on where objects end up.

    Parameters
    ----------
    object_positions : ndarray, shape ``(R, T+1, K, 3)``
        ``R`` rollouts of the world: the nominal rollout first, then the ``N_c`` perturbed.
    object_quats : ndarray, shape ``(R, T+1, K, 4)``, optional
        Orientations (wxyz), needed with ``orientation_scale``.
    joints : ndarray, shape ``(R, T+1, n_q)``, optional
        Robot joint values, needed with ``include_joints``.
    movable_mask : ndarray of bool, shape ``(K,)``, optional
        Objects that may be selected (default: all; the task's
        :meth:`~ocl.tasks.base.Task.metric_mask`, the movable ones by default).
    config : MetricStateConfig
        ``mode``, ``active_threshold``, ``include_joints``, ``orientation_scale`` (the
        planner config's own value). ``orientation_scale = L`` adds ``L`` times the rotation
        vector of ``q̄_t^{-1} q_t`` per selected object, i.e. from the *nominal rollout's*
        orientation at the same t (zero for the nominal): the distance is ``L`` times the geodesic
        angle, free of the sign and wrap-around ambiguity of raw quaternions. An object then
        also counts as active when ``L`` times its rotation from t = 0 exceeds the threshold.

    Returns
    -------
    states : ndarray, shape ``(R, T+1, d)``
        Selected positions (object-major, ``3k``), their scaled rotation vectors (``3k``),
        then joints; ``states[0]`` is ``x̄_t`` and ``states[1:]`` the samples ``x^i_t``.
    selected : ndarray of bool, shape ``(K,)``
        The objects in the state (the active mask in ``"active"`` mode).
    """
    if not isinstance(config, MetricStateConfig):
        raise ConfigError(f"metric_states needs a MetricStateConfig, got {config!r}")
    pos = _as_float(object_positions, "object_positions")
    if pos.ndim != 4 or pos.shape[-1] != 3 or 0 in pos.shape[:2]:
        raise MetricsError(
            f"object_positions must have shape (R, T+1, K, 3), R, T+1 >= 1; got {pos.shape}"
        )
    _check_finite(pos, "object_positions")
    n_roll, n_times, n_obj, _ = pos.shape
    movable = np.ones(n_obj, dtype=bool) if movable_mask is None else np.asarray(movable_mask)
    if movable.dtype != bool or movable.shape != (n_obj,):
        raise MetricsError(
            f"movable_mask must be a bool array of shape (K,) = ({n_obj},); "
            f"got dtype {movable.dtype}, shape {movable.shape}"
        )
    parts = [pos]
    turned = np.zeros(n_obj, dtype=bool)
    if (scale := config.orientation_scale) is not None:
        if object_quats is None:
            raise MetricsError("orientation_scale needs object_quats of shape (R, T+1, K, 4)")
        quats = _observation(object_quats, "object_quats", (*pos.shape[:3], 4), "(R, T+1, K, 4)")
        norms = np.linalg.norm(quats, axis=-1, keepdims=True)
        if np.any(norms == 0):
            raise MetricsError("object_quats must be non-zero quaternions (wxyz)")
        quats = quats / norms
        parts.append(scale * _rotvec_between(quats[:1], quats))
        turn = scale * np.linalg.norm(_rotvec_between(quats[:, :1], quats), axis=-1)
        turned = turn.max(axis=(0, 1), initial=0.0) > config.active_threshold
    shift = np.linalg.norm(pos - pos[:, :1], axis=-1).max(axis=(0, 1), initial=0.0)
    active = (shift > config.active_threshold) | turned
    selected = movable & (active | (config.mode == "all"))
    columns = [part[:, :, selected].reshape(n_roll, n_times, -1) for part in parts]
    if config.include_joints:
        if joints is None:
            raise MetricsError("include_joints=True needs joints of shape (R, T+1, n_q)")
        columns.append(_observation(joints, "joints", (n_roll, n_times, None), "(R, T+1, n_q)"))
    return np.concatenate(columns, axis=-1), selected
