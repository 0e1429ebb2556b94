"""The validation kit: every value a user writes (a scene file, a config file, ``--set``)
is read by these functions, so that every error has one shape and names where it is.

Two halves, one set of checks:

- **Parsers** for plain data, as scene sections and plug-ins' own sections use them:
  :class:`Field` (where a value came from: ``file: objects[2].mass``) and
  :func:`mapping`, :func:`number`, :func:`integer`, :func:`vector`, :func:`interval`,
  :func:`string`, :func:`boolean`, ... Each returns the value or raises one error naming
  the file, the field, what was expected and what it got. :func:`read_data_file` reads a
  YAML or JSON file defensively.
- **Declared parameters** for frozen parameter values (the planner's concerns, a task's
  cost weights, an optimiser's parameters): a dataclass field declares its rule with
  :data:`param` (``n_c: int = param.count(4, 1, 256)``) and :class:`Params` checks every
  field by its rule through the same parsers, so a config value and a scene value that
  break the same rule read the same.

This module is a leaf: it imports nothing of OCL but :mod:`ocl.errors`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import yaml

from ocl.errors import ConfigError, OCLError, SceneError

Range = tuple[float, float]
"""A closed interval ``(lo, hi)``."""
FILE_BYTES = 16 * 1024 * 1024
"""The largest scene, config or report file read (16 MiB)."""


def show_range(r: Range, unit: str = "") -> str:
    """``[0.001, 100] kg``."""
    return f"[{r[0]:g}, {r[1]:g}]{' ' + unit if unit else ''}"


def show(v: Any) -> str:
    """A value as an error message quotes it (at most 60 characters)."""
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


class Field:
    """Where a value came from, for error messages: ``file: objects[2].mass``.

    ``error`` is the :class:`~ocl.errors.OCLError` subclass :meth:`fail` builds (scene files:
    :class:`~ocl.errors.SceneError`; planner parameters: :class:`~ocl.errors.ConfigError`)."""

    def __init__(self, source: str, path: str = "", error: type[OCLError] = SceneError) -> None:
        self.source, self.path, self.error = source, path, error

    def __truediv__(self, key: str | int) -> Field:
        if isinstance(key, int):
            return Field(self.source, f"{self.path}[{key}]", self.error)
        return Field(self.source, f"{self.path}.{key}" if self.path else key, self.error)

    def fail(self, expected: str, got: Any = dataclasses.MISSING) -> OCLError:
        """The error for this field: ``source: path: expected X, got Y`` (or ``source:
        path: X`` when nothing was got)."""
        where = f"{self.source}: {self.path or '<top level>'}"
        if got is dataclasses.MISSING:
            return self.error(f"{where}: {expected}")
        return self.error(f"{where}: expected {expected}, got {show(got)}")


# ----------------------------------------------------------------------------- parsers


def mapping(v: Any, f: Field, keys: Sequence[str], required: Sequence[str] = ()) -> dict:
    """A mapping with keys from ``keys`` (and every key of ``required``)."""
    if not isinstance(v, Mapping):
        raise f.fail("a mapping", v)
    unknown = [k for k in v if k not in keys]
    if unknown:
        raise (f / str(unknown[0])).fail(
            f"unknown field; valid fields here: {', '.join(keys)}")
    for k in required:
        if k not in v:
            raise (f / k).fail("missing required field")
    return dict(v)


def number(v: Any, f: Field, *, positive: bool = False, nonneg: bool = False,
           within: Range | None = None, maximum: float | None = None,
           fraction: bool = False, unit: str = "") -> float:
    """A finite number. ``within``: the closed range it must lie in, named with its
    ``unit`` in the error; ``positive`` (``> 0``) or ``nonneg`` (``>= 0``), up to
    ``maximum``; ``fraction``: in ``(0, 1]``."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise f.fail("a finite number", v)
    try:
        x = float(v)
    except OverflowError:  # an integer beyond any float
        x = math.inf
    if not math.isfinite(x):
        raise f.fail("a finite number", v)
    if fraction:
        if not 0 < x <= 1:
            raise f.fail("a number in (0, 1]", v)
        return x
    if maximum is not None:
        low = "(0" if positive else "[0" if nonneg else "(-inf"
        if (positive and x <= 0) or (nonneg and x < 0) or x > maximum:
            raise f.fail(f"a number in {low}, {maximum:g}]", v)
    if positive and x <= 0:
        raise f.fail("a positive number", v)
    if nonneg and x < 0:
        raise f.fail("a non-negative number", v)
    if within is not None and not within[0] <= x <= within[1]:
        raise f.fail(f"a number in {show_range(within, unit)}", v)
    return x


def integer(v: Any, f: Field, *, minimum: int = 0, maximum: int | None = None) -> int:
    """An integer in ``[minimum, maximum]`` (no bool)."""
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum \
            or (maximum is not None and v > maximum):
        raise f.fail(f"an integer >= {minimum}" if maximum is None else
                     f"an integer in [{minimum}, {maximum}]", v)
    return int(v)


def vector(v: Any, f: Field, n: int | None = None, **kw: Any) -> tuple[float, ...]:
    """A list of ``n`` numbers, each checked as :func:`number` (``kw``)."""
    if not isinstance(v, list | tuple) or (n is not None and len(v) != n):
        raise f.fail(f"a list of {n} numbers" if n else "a list of numbers", v)
    return tuple(number(x, f / i, **kw) for i, x in enumerate(v))


def vector3(v: Any, f: Field, **kw: Any) -> tuple[float, float, float]:
    x, y, z = vector(v, f, 3, **kw)
    return (x, y, z)


def vector4(v: Any, f: Field, **kw: Any) -> tuple[float, float, float, float]:
    a, b, c, d = vector(v, f, 4, **kw)
    return (a, b, c, d)


def interval(v: Any, f: Field, *, positive: bool = True, within: Range | None = None,
             unit: str = "") -> tuple[float, float]:
    """Bounds ``[l, u]`` with ``l <= u`` (``positive``: ``l > 0``)."""
    lo, hi = vector(v, f, 2, within=within, unit=unit)
    if positive and lo <= 0:
        raise f.fail("a positive lower bound [l, u]", list(v))
    if lo > hi:
        raise f.fail(f"expected bounds [l, u] with l <= u, got inverted bounds [{lo}, {hi}]")
    return (lo, hi)


def string(v: Any, f: Field) -> str:
    """A non-empty string."""
    if not isinstance(v, str) or not v:
        raise f.fail("a non-empty string", v)
    return v


def boolean(v: Any, f: Field) -> bool:
    if not isinstance(v, bool):
        raise f.fail("true or false", v)
    return v


def one_of(v: Any, f: Field, options: Sequence[str]) -> str:
    """One of ``options``."""
    if not isinstance(v, str) or v not in options:
        raise f.fail(f"one of {', '.join(options)}", v)
    return v


def ranged(within: Range, unit: str = "") -> Callable[[Any, Field], float]:
    """A field parser for :func:`parse_flat`: a number in ``within``."""
    return lambda v, f: number(v, f, within=within, unit=unit)


def positive(v: Any, f: Field) -> float:
    return number(v, f, positive=True)


def nonneg(v: Any, f: Field) -> float:
    return number(v, f, nonneg=True)


def parse_flat(cls: type, v: Any, f: Field, parsers: dict[str, Any]) -> Any:
    """Parse a flat mapping into dataclass ``cls``; absent keys keep their defaults."""
    keys = [fl.name for fl in dataclasses.fields(cls) if fl.name != "kind"]
    d = mapping(v if v is not None else {}, f, keys)
    return cls(**{k: parsers[k](val, f / k) for k, val in d.items()})


def read_data_file(path: Path, what: str, error: type[OCLError] = SceneError) -> Any:
    """Parse a YAML (or, for ``.json``, JSON) file; unreadable or malformed files raise
    ``error`` naming the file, the line and column where known, and what is wrong. At most
    :data:`FILE_BYTES`, UTF-8."""
    kind = "JSON" if path.suffix == ".json" else "YAML"
    try:
        with path.open("rb") as fh:
            raw = fh.read(FILE_BYTES + 1)
    except OSError as e:
        raise error(f"{path}: cannot read {what} ({e.strerror or e})") from None
    if len(raw) > FILE_BYTES:
        raise error(f"{path}: {what} larger than {FILE_BYTES // 2**20} MiB; not read")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{path}: {what} is not UTF-8 text (byte {e.start}: "
                    f"{raw[e.start:e.start + 1]!r})") from None
    try:
        return json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        msg = getattr(e, "problem", None) or (str(e).splitlines() or [type(e).__name__])[0]
        raise error(f"{path}: malformed {kind}{where}: {msg}") from None
    except RecursionError:
        raise error(f"{path}: malformed {kind}: nested too deeply to read") from None
    except (ValueError, TypeError, OverflowError, MemoryError) as e:
        # e.g. an integer of more digits than Python converts, a timestamp out of range
        msg = (str(e).splitlines() or [type(e).__name__])[0][:120]
        raise error(f"{path}: malformed {kind}: {msg}") from None


# ---------------------------------------------------------------------- declared fields


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a declared parameter may be: ``check(value, field)`` returns it (converted
    where a type has one form, e.g. an ``int`` given for a float) or raises through
    ``field``; ``text`` is true when the value is read from text as it stands (a name),
    not as YAML. The rest describes the rule as data, for what builds a control for it (the
    workbench): ``kind`` (``count``, ``number``, ``choice``, ``flag``, ``numbers`` or
    ``custom``), the closed range ``lo``..``hi`` (``None``: unbounded), whether ``lo`` is
    excluded (``open_lo``), ``options`` of a choice, and whether null is allowed."""

    check: Callable[[Any, Field], Any]
    text: bool = False
    kind: str = "custom"
    lo: float | None = None
    hi: float | None = None
    open_lo: bool = False
    options: tuple[str, ...] = ()
    optional: bool = False
    choices: Callable[[], Sequence[str]] | None = None
    """For a ``custom`` rule whose values are names looked up elsewhere (a registry): the
    names it accepts now."""


def _declare(default: Any, rule: Rule, name: str | None = None,
             factory: Callable[[], Any] | None = None) -> Any:
    meta: dict[str, Any] = {"rule": rule}
    if name is not None:
        meta["name"] = name
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _float(v: Any) -> Any:
    return float(v) if isinstance(v, int) and not isinstance(v, bool) and abs(v) < 2**1023 \
        else v


class param:  # noqa: N801 - a namespace of declarations, read as ``param.count(...)``
    """Declarations of parameter fields (each a :func:`dataclasses.field` carrying its
    :class:`Rule`); ``name``: the flat name, when it differs from the field's."""

    @staticmethod
    def count(default: int | None, lo: int, hi: int, *, optional: bool = False,
              name: str | None = None) -> Any:
        """An integer in ``[lo, hi]`` (``optional``: or null)."""
        def check(v: Any, f: Field) -> Any:
            if v is None and optional:
                return None
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise f.fail(f"an integer in [{lo}, {hi}]" + (" or null" if optional else ""),
                             v)
            return v
        return _declare(default, Rule(check, kind="count", lo=lo, hi=hi, optional=optional),
                        name)

    @staticmethod
    def number(default: float | None, *, positive: bool = False, hi: float | None = None,
               fraction: bool = False, optional: bool = False, name: str | None = None) -> Any:
        """A finite number: ``>= 0`` (``positive``: ``> 0``), at most ``hi``; ``fraction``:
        in ``(0, 1]``; ``optional``: a positive finite number or null."""
        def check(v: Any, f: Field) -> Any:
            if optional:
                if v is None:
                    return None
                if isinstance(v, bool) or not isinstance(v, int | float) \
                        or not 0 < v < math.inf:
                    raise f.fail("a positive finite number or null", v)
                return _float(v)
            return number(v, f, positive=positive, nonneg=not positive, maximum=hi,
                          fraction=fraction)
        rule = (Rule(check, kind="number", lo=0.0, hi=1.0, open_lo=True) if fraction else
                Rule(check, kind="number", lo=0.0, hi=hi, open_lo=positive or optional,
                     optional=optional))
        return _declare(default, rule, name)

    @staticmethod
    def choice(default: str, options: tuple[str, ...], *, name: str | None = None) -> Any:
        """One of ``options``."""
        return _declare(default, Rule(lambda v, f: one_of(v, f, options), text=True,
                                      kind="choice", options=options), name)

    @staticmethod
    def flag(default: bool, *, name: str | None = None) -> Any:
        """True or false."""
        return _declare(default, Rule(boolean, kind="flag"), name)

    @staticmethod
    def numbers(default: tuple[float, ...] | None, *, name: str | None = None) -> Any:
        """A list of positive finite numbers (read as a tuple), or null."""
        def check(v: Any, f: Field) -> Any:
            if v is None:
                return None
            v = tuple(v) if isinstance(v, list) else v
            if not isinstance(v, tuple) or not v or any(
                    isinstance(x, bool) or not isinstance(x, int | float)
                    or not 0 < x < math.inf for x in v):
                raise f.fail("a list of positive finite numbers, one per joint, or null",
                             list(v) if isinstance(v, tuple) else v)
            return tuple(float(x) for x in v)
        return _declare(default, Rule(check, kind="numbers", lo=0.0, open_lo=True,
                                      optional=True), name)

    @staticmethod
    def custom(default: Any, check: Callable[[Any, Field], Any], *, text: bool = False,
               name: str | None = None,
               choices: Callable[[], Sequence[str]] | None = None) -> Any:
        """A field checked by ``check(value, field)`` (``text``: read from text as it
        stands, not as YAML; ``choices``: the names it accepts, when it is one of a
        registry's)."""
        return _declare(default, Rule(check, text, choices=choices), name)


_FLAT: dict[type, dict[str, str]] = {}


class Params:
    """Base of frozen parameter values: every field checked by its declared :class:`Rule`
    when the value is made, one flat name per field (the field's own, or its declared
    ``name``).

    ``kind`` names what the value is in messages (``planner parameter``)."""

    kind: ClassVar[str] = "planner parameter"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            rule = f.metadata.get("rule")
            if rule is not None:
                value = rule.check(getattr(self, f.name), self.field(f, "value"))
                object.__setattr__(self, f.name, value)

    @classmethod
    def field(cls, f: dataclasses.Field, source: str) -> Field:
        """Where field ``f`` of a value from ``source`` is, for errors."""
        return Field(source, f"{cls.kind} {f.metadata.get('name', f.name)}", ConfigError)

    @classmethod
    def flat(cls) -> dict[str, str]:
        """``{flat name: field name}`` of this value."""
        if cls not in _FLAT:
            _FLAT[cls] = {f.metadata.get("name", f.name): f.name
                          for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        return _FLAT[cls]

    @classmethod
    def declared(cls) -> dict[str, dataclasses.Field]:
        """``{flat name: field}``: every field with its declared rule, the one source the
        command line, config files, scene sections and the workbench's controls read."""
        by_name = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        return {flat: by_name[attr] for flat, attr in cls.flat().items()}

    def values(self) -> dict[str, Any]:
        """``{flat name: value}``."""
        return {flat: getattr(self, name) for flat, name in self.flat().items()}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Any:
        """Build from a mapping of field names; an unknown key is an error naming the valid
        ones."""
        if not isinstance(values, Mapping):
            raise ConfigError(f"{cls.__name__} needs a mapping, got {type(values).__name__}")
        valid = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(str(k) for k in values if k not in valid)
        if unknown:
            raise ConfigError(f"unknown {cls.__name__} option(s) {', '.join(unknown)}; "
                              f"valid: {', '.join(valid)}")
        return cls(**values)

    @classmethod
    def parse(cls, flat: str, raw: Any, source: str) -> Any:
        """The value of flat-named field ``flat`` from ``raw`` as a source gives it: YAML
        data, or a ``name=value`` string read as YAML (``1e-9``, which YAML 1.1 reads as
        a string, is the number); checked by the field's rule."""
        f = cls.declared()[flat]
        rule: Rule = f.metadata["rule"]
        where = cls.field(f, source)
        if isinstance(raw, str) and not rule.text:
            text, raw = raw, _yaml_value(raw, where)
            if isinstance(raw, str):
                with contextlib.suppress(ValueError):
                    raw = float(text)
        return rule.check(raw, where)


def _yaml_value(raw: str, where: Field) -> Any:
    if not raw.strip():
        raise where.fail("a value after '=' (nothing was given)")
    try:
        return yaml.safe_load(raw)
    except (yaml.YAMLError, RecursionError, ValueError):
        raise where.fail(f"a value that parses (cannot parse {raw[:60]!r})") from None
