"""The one exception tree of OCL.

Every error a user can cause is an :class:`OCLError`. The CLI turns one into a single line on
stderr and exit status 2; anything else escaping the CLI is a bug in OCL.
"""

from __future__ import annotations


class OCLError(Exception):
    """Root of every error OCL raises on purpose."""


class SceneError(OCLError, ValueError):
    """A scene file or scene value is malformed, inconsistent or physically impossible."""


class ConfigError(OCLError, ValueError):
    """A planner, executor or experiment parameter is invalid."""


class BackendError(OCLError):
    """A physics backend is unknown, not installed, or failed."""


class MetricsError(OCLError, ValueError):
    """Arrays passed to the divergence metrics or the robustness graph are malformed."""


class PlanningError(OCLError):
    """The planner could not run (not: could not find a feasible plan, which is a result)."""


class ExecutionError(OCLError):
    """An episode could not be executed."""


class PolicyError(ExecutionError):
    """A controller's action cannot be executed (a policy of the user's, or an agent in the
    Gymnasium environment: not the robot's joint velocities), or its policy failed."""
