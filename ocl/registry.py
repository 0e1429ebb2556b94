"""One plug-in registry: plug-ins found by name, the logic the seams share.

A seam (tasks, robots, optimisers, risk measures) holds one :class:`Registry`, whose
plug-ins are found, in this order (a later source wins over an earlier one for the same
name):

1. OCL's own, the seam's table of ``"module:attribute"`` strings (or the values themselves);
2. the seam's entry-point group of installed packages (``name = "package.module:attr"``);
3. run-time registrations (:meth:`Registry.register`), by import path or the value itself.

A plug-in's module is imported the first time the plug-in is asked for
(:meth:`Registry.load`), and what it exposes is checked by the seam's own rule, by shape
rather than by class, so that a registry needs to import none of its plug-ins. This module
imports nothing of OCL but its errors.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable, Mapping
from typing import Any, Generic, TypeVar

from ocl.errors import OCLError

T = TypeVar("T")

Check = Callable[[str, Any], str | None]
"""A seam's rule for a loaded value: ``(name, value)`` -> None when the value will do, else
what is wrong with it, as the end of a sentence (``"is not an ocl.tasks.base.TaskType"``)."""


def _a(noun: str) -> str:
    """``noun`` with its indefinite article (``"a task type"``, ``"an optimiser"``)."""
    return f"{'an' if noun[:1] in 'aeiou' else 'a'} {noun}"


class Registry(Generic[T]):
    """The plug-ins of one seam, by name.

    Parameters
    ----------
    kind : str
        What one plug-in is called in messages (``"task type"``, ``"optimiser"``).
    group : str
        The entry-point group installed packages register under.
    builtin : Mapping[str, Any]
        OCL's own plug-ins: name -> ``"module:attribute"`` or the value itself; they come
        first in :meth:`names`, in this order.
    error : type[OCLError]
        The error every refusal raises.
    unknown : str
        The message for a name no source knows, a :meth:`str.format` template of ``name``,
        ``names`` (the known ones, comma-separated) and ``group``.
    check : Check
        The seam's rule for a loaded value (its shape).
    attribute : str
        The attribute a ``"module"`` registration without ``:attribute`` names.
    fold : Callable[[str], str]
        How names are spelt as keys (default: as given; ``str.lower`` for case-insensitive
        names): registered and entry-point names are folded, :meth:`load` expects a folded
        name.
    cache : bool
        Whether a loaded value is kept for the next :meth:`load` of its name.
    forget : Callable[[], None] or None
        What else to forget when a registration changes (a seam's own caches).
    """

    def __init__(self, *, kind: str, group: str, builtin: Mapping[str, Any],
                 error: type[OCLError], unknown: str, check: Check, attribute: str = "",
                 fold: Callable[[str], str] = str, cache: bool = True,
                 forget: Callable[[], None] | None = None) -> None:
        self.kind, self.group, self.builtin, self.error = kind, group, builtin, error
        self.unknown, self.check, self.attribute, self.fold = unknown, check, attribute, fold
        self.cache, self.forget = cache, forget
        self.registered: dict[str, Any] = {}
        """The run-time registrations: name -> ``"module:attribute"`` or the value."""
        self.loaded: dict[str, T] = {}
        """The values loaded so far, by name (empty without ``cache``)."""

    def entry_points(self) -> dict[str, str]:
        """The plug-ins installed packages declare: name -> ``"module:attribute"``."""
        return {self.fold(ep.name): ep.value
                for ep in importlib.metadata.entry_points(group=self.group)}

    def sources(self) -> dict[str, Any]:
        """Every known plug-in: name -> ``"module:attribute"`` or the value (later sources
        win)."""
        return {**self.builtin, **self.entry_points(), **self.registered}

    def names(self) -> list[str]:
        """Names of every known plug-in, OCL's own first, then the rest sorted."""
        names = list(self.sources())
        return ([n for n in self.builtin if n in names]
                + sorted(n for n in names if n not in self.builtin))

    def register(self, name: str, source: Any) -> None:
        """Make plug-in ``name`` known at run time: ``source`` is ``"module:attribute"`` or
        the value itself."""
        if not isinstance(name, str) or not name.isidentifier():
            raise self.error(f"{_a(self.kind)}'s name must be an identifier, got {name!r}")
        key = self.fold(name)
        self.registered[key] = source
        self.loaded.pop(key, None)
        if self.forget is not None:
            self.forget()

    def registrations(self) -> dict[str, str]:
        """The run-time registrations made by import path (what worker processes replay)."""
        return {n: s for n, s in self.registered.items() if isinstance(s, str)}

    def load(self, name: str) -> T:
        """The plug-in called ``name``, checked (imports its module on first use)."""
        if self.cache and name in self.loaded:
            return self.loaded[name]
        sources = self.sources()
        if name not in sources:
            raise self.error(self.unknown.format(name=name, names=", ".join(self.names()),
                                                 group=self.group))
        source = sources[name]
        value = self._imported(name, source) if isinstance(source, str) else source
        wrong = self.check(name, value)
        if wrong is not None:
            raise self.error(f"{self.kind} {name!r} ({source}) {wrong}")
        loaded: T = value
        if self.cache:
            self.loaded[name] = loaded
        return loaded

    def _imported(self, name: str, source: str) -> Any:
        """What ``source`` (``"module:attribute"``) names, imported; a one-line error if it
        cannot be."""
        module, _, attr = source.partition(":")
        try:
            return getattr(importlib.import_module(module), attr or self.attribute)
        except (ImportError, AttributeError) as e:
            raise self.error(f"{self.kind} {name!r} is registered ({source}) but cannot be "
                             f"loaded: {e}") from None

    def module_of(self, name: str, defined_by: Callable[[T], Any] = lambda value: value) -> str:
        """Where plug-in ``name`` is defined: its registration's module, or for a value
        registered as itself the module of ``defined_by(value)`` (a class)."""
        source = self.sources().get(name)
        if isinstance(source, str):
            return source.partition(":")[0]
        return str(defined_by(self.load(name)).__module__)
