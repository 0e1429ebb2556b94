"""The workbench's settings: which parameters are in force, the config they make, the file
they are saved to.

The parameters in force are those of :class:`~ocl.config.PlannerConfig`: the planner's own
concerns (:data:`ocl.config.CONCERNS`), the scene's task type's weights and the chosen
optimiser's parameters (:func:`groups`). The workbench's values, by flat name as its controls
give them (text as typed), are read by :func:`build_config` exactly as a config file's
are (:meth:`PlannerConfig.from_sources`: each value by its field's rule), and
:func:`save_config` writes the config so that ``ocl --config FILE`` reads it back to the
same config.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ocl.config import CONCERNS, PlannerConfig, optimizer_params_type, task_weights_type
from ocl.fields import Params
from ocl.workbench.controls import as_text

SOURCE = "workbench"
"""The source named in errors of values set in the workbench."""


@dataclass(frozen=True)
class Group:
    """A group of parameters with one declaring class: ``key`` (a concern's name, ``task``
    or ``optimizer``), the folder's ``label``, the class ``params``."""

    key: str
    label: str
    params: type[Params]


def groups(task_type: str, optimizer: str) -> list[Group]:
    """Every group of parameters in force for task type ``task_type`` and ``optimizer``:
    the planner's concerns, the task's weights, the optimiser's parameters."""
    out = [Group(key, key.replace("_", " "), cls) for key, cls in CONCERNS.items()]
    out.append(Group("task", f"task weights ({task_type})", task_weights_type(task_type)))
    out.append(Group("optimizer", f"optimiser ({optimizer})", optimizer_params_type(optimizer)))
    return out


def build_config(task_type: str, values: Mapping[str, Any]) -> PlannerConfig:
    """The config of ``values`` (every parameter by flat name, with ``preset`` and
    ``seed``), each checked by its rule as a config file's value is; one
    :class:`~ocl.errors.ConfigError` naming the first it refuses."""
    return PlannerConfig.from_sources((SOURCE, values), task=task_type)


def config_text(config: PlannerConfig, comment: str = "") -> str:
    """``config`` as a config file: every parameter by flat name (YAML), after
    ``comment``'s lines as YAML comments."""
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + yaml.safe_dump(config.to_dict(), sort_keys=False, default_flow_style=None)


def save_config(config: PlannerConfig, path: str | Path, comment: str = "") -> Path:
    """Write :func:`config_text` to ``path`` atomically (a temporary name, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(config_text(config, comment))
    tmp.replace(path)
    return path


ABSENT = "–"
"""How :func:`differences` shows a parameter a config does not have (another optimiser's)."""


def differences(a: PlannerConfig, b: PlannerConfig) -> list[tuple[str, str, str]]:
    """``(name, value in a, value in b)`` of every parameter that differs, each value as
    the command line writes it (:data:`ABSENT` where a config does not have it)."""
    da, db = a.to_dict(), b.to_dict()

    def shown(d: dict[str, Any], k: str) -> str:
        return as_text(d[k]) if k in d else ABSENT

    return [(k, shown(da, k), shown(db, k)) for k in dict.fromkeys([*da, *db])
            if (k in da, da.get(k)) != (k in db, db.get(k))]
