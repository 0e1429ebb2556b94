"""The workbench's parameter folders: each group's :class:`~ocl.workbench.controls.Control`
specs as viser widgets.

:func:`add_control` makes the widget a control names (slider, number input, dropdown,
checkbox, text input) with its range and value; :class:`ParameterFolder` holds one group's
folder (the graph, the metrics, ..., the task's weights, the optimiser's parameters) and
reads its widgets back as :meth:`~ocl.fields.Params.parse` reads values
(:func:`~ocl.workbench.controls.raw_value`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ocl.workbench.controls import Control, controls, raw_value
from ocl.workbench.settings import Group


def add_control(gui: Any, c: Control, on_change: Callable[[str], None]) -> Any:
    """The viser widget of ``c`` in ``gui``'s current container; ``on_change(name)`` runs
    when its value changes."""
    if c.widget == "checkbox":
        h = gui.add_checkbox(c.name, c.value, hint=c.hint)
    elif c.widget == "dropdown":
        h = gui.add_dropdown(c.name, c.options, initial_value=c.value, hint=c.hint)
    elif c.widget == "slider":
        assert c.lo is not None and c.hi is not None and c.step is not None
        kind = int if c.integer else float
        h = gui.add_slider(c.name, min=kind(c.lo), max=kind(c.hi), step=kind(c.step),
                           initial_value=c.value, hint=c.hint)
    elif c.widget == "number":
        h = gui.add_number(c.name, c.value, min=c.lo, max=c.hi, step=c.step, hint=c.hint)
    else:
        h = gui.add_text(c.name, c.value, hint=c.hint)
    h.on_update(lambda _: on_change(c.name))
    return h


class ParameterFolder:
    """One :class:`~ocl.workbench.settings.Group`'s folder: a control per declared
    parameter, showing ``values`` (by flat name)."""

    def __init__(self, gui: Any, group: Group, values: Mapping[str, Any], *, order: float,
                 on_change: Callable[[str], None], expand: bool = False) -> None:
        self.group = group
        self.controls = controls(group.params, values, group.label)
        self.folder = gui.add_folder(group.label, order=order, expand_by_default=expand)
        with self.folder:
            self.handles = {c.name: add_control(gui, c, on_change) for c in self.controls}

    def raw(self) -> dict[str, Any]:
        """Every parameter's value as the widgets hold it, for :meth:`Params.parse`."""
        return {c.name: raw_value(c, self.handles[c.name].value) for c in self.controls}

    def remove(self) -> None:
        self.folder.remove()
