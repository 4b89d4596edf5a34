"""The small exception tree every user-facing failure goes through."""

from __future__ import annotations

__all__ = ["StratError", "TaskError", "ModelError", "PlanningError", "PlanError"]


class StratError(Exception):
    """Root of every error stratcli reports to a user (one paragraph, no traceback)."""


class TaskError(StratError):
    """A task file that does not parse, validate, or match its model."""


class ModelError(StratError):
    """A model that cannot be found, compiled or composed."""


class PlanningError(StratError):
    """A planning problem that is ill-posed (e.g. start in penetration, LICQ fails)."""


class PlanError(StratError):
    """A plan file that cannot be read (truncated, wrong format version, missing model)."""
