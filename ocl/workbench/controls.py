"""The workbench's controls, generated from the parameters' declared rules.

Every planner parameter is a field of a :class:`~ocl.fields.Params` carrying its
:class:`~ocl.fields.Rule` (:meth:`Params.declared`), the one source the command line, config
files and scene sections validate with. :func:`controls` turns each declared field into one
:class:`Control` — what widget shows it, its range and its value — by the rule's kind alone,
and :func:`raw_value` turns a widget's value back into what :meth:`Params.parse` reads, so a
value typed in the workbench is checked exactly as ``--set NAME=VALUE`` is:

=====================================  ==================================================
rule                                   control
=====================================  ==================================================
``count`` (an integer in [lo, hi])     a slider of step 1 when the range holds at most
                                       :data:`SLIDER_COUNTS` values, else an integer
                                       number input within [lo, hi]
``number`` in a range at most 1 wide   a slider of :data:`SLIDER_STEPS` steps over it
other ``number``                       a number input within its range
``choice``                             a dropdown of its options
``flag``                               a checkbox
``custom`` with registry ``choices``   a dropdown of the registry's names now (the
                                       optimiser, the risk measure)
``numbers``, optional ones, ``custom``  a text input, read as the command line reads it
=====================================  ==================================================

Nothing here names a parameter: a plug-in's parameters (a task's weights, an optimiser's)
get their controls the same way. This module knows no viewer library.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import yaml

from ocl.fields import Params, Rule

Widget = Literal["slider", "number", "dropdown", "checkbox", "text"]

SLIDER_COUNTS = 257
"""A count whose range holds at most this many integers is a slider (``n_c``'s 1..256)."""
SLIDER_STEPS = 100
"""Steps of a number slider (a number whose range is at most 1 wide: a share, a fraction)."""


@dataclass(frozen=True)
class Control:
    """One parameter's control: flat ``name``, ``widget``, its ``value`` in the widget's
    own form (text for a text input), the range ``lo``..``hi`` (``None``: unbounded) and
    ``step`` of sliders and number inputs, ``options`` of a dropdown, and a ``hint``
    saying what the rule accepts."""

    name: str
    widget: Widget
    value: Any
    lo: float | None = None
    hi: float | None = None
    step: float | None = None
    options: tuple[str, ...] = ()
    hint: str = ""

    @property
    def integer(self) -> bool:
        return self.widget in ("slider", "number") and isinstance(self.value, int)


def as_text(value: Any) -> str:
    """A value as a text input shows it, in the command line's form: YAML, one line
    (``null``, ``[0.1, 0.2]``, ``cvar:0.25``); a string as it is."""
    if isinstance(value, str):
        return value
    if isinstance(value, tuple):
        value = list(value)
    return str(yaml.safe_dump(value, default_flow_style=True, width=10**6)).strip() \
        .removesuffix("...").strip()


def _range(rule: Rule) -> str:
    lo = "(-inf" if rule.lo is None else f"{'(' if rule.open_lo else '['}{rule.lo:g}"
    hi = "inf)" if rule.hi is None else f"{rule.hi:g}]"
    return f"{lo}, {hi}"


def _hint(rule: Rule, where: str) -> str:
    what = {"count": f"an integer in {_range(rule)}", "number": f"a number in {_range(rule)}",
            "choice": f"one of {', '.join(rule.options)}", "flag": "true or false",
            "numbers": "a list of positive numbers, e.g. [0.1, 0.1, 0.5]"}.get(
        rule.kind, "checked as --set NAME=VALUE is")
    if rule.choices is not None:
        what = f"one of the registered {', '.join(rule.choices())}"
    if rule.optional:
        what += ", or null"
    return f"{where}: {what}"


def _finite(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


def control(name: str, field: dataclasses.Field, value: Any, where: str = "") -> Control:
    """The control of declared parameter ``name`` (its ``field``, carrying its rule) showing
    ``value`` (see the module docstring); ``where`` names its group in the hint."""
    rule: Rule = field.metadata["rule"]
    hint = _hint(rule, where or name)
    lo, hi = _finite(rule.lo), _finite(rule.hi)
    optional_value = rule.optional and value is None
    if rule.kind == "flag" and isinstance(value, bool):
        return Control(name, "checkbox", value, hint=hint)
    if rule.kind == "choice":
        return Control(name, "dropdown", value, options=rule.options, hint=hint)
    if rule.choices is not None and isinstance(value, str):
        options = tuple(rule.choices())
        # A value the registry lists under another spelling (cvar:0.25 of cvar) stays shown.
        return Control(name, "dropdown", value,
                       options=options if value in options else (*options, value), hint=hint)
    if rule.kind == "count" and not rule.optional and isinstance(value, int):
        assert lo is not None and hi is not None  # a count's range is closed
        if hi - lo < SLIDER_COUNTS:
            return Control(name, "slider", value, lo, hi, 1, hint=hint)
        return Control(name, "number", value, lo, hi, 1, hint=hint)
    if rule.kind == "number" and not optional_value and not rule.optional \
            and isinstance(value, int | float):
        if lo is not None and hi is not None and hi - lo <= 1:
            return Control(name, "slider", float(value), lo, hi, (hi - lo) / SLIDER_STEPS,
                           hint=hint)
        return Control(name, "number", float(value), lo, hi, hint=hint)
    return Control(name, "text", as_text(value), hint=hint)


def controls(cls: type[Params], values: Mapping[str, Any], where: str = "") -> list[Control]:
    """One control per declared parameter of ``cls``, in declaration order, showing
    ``values`` (by flat name; a missing one: the field's default)."""
    out = []
    for name, f in cls.declared().items():
        if "rule" not in f.metadata:
            continue
        default = f.default if f.default is not dataclasses.MISSING else None
        out.append(control(name, f, values.get(name, default), where))
    return out


def raw_value(c: Control, value: Any) -> Any:
    """What :meth:`Params.parse` reads from control ``c``'s widget ``value``: a text
    input's text as the command line gives it, a slider's or number input's number (an
    integer for a count), a checkbox's bool, a dropdown's name."""
    if c.widget in ("slider", "number") and c.integer and isinstance(value, float) \
            and value.is_integer():
        return int(value)
    return value
