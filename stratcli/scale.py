"""The scene's scale: the planner settings a task leaves unset, derived from its sizes.

Six settings are lengths that belong to the scene rather than to the search: the
geodesic step, the guide's spacing, and the gaps of contact making and sliding along
surfaces. A task that sets one keeps its value; one it leaves unset is derived here from
three sizes of the scene, measured at the start:

- the object's radius: a step moves it by at most 0.4 of its radius;
- the object's distance from start to goal: the guide has about ten poses;
- the robot's clearance, the least gap between two of its own bodies that must stay
  apart (a hand's links sit millimetres from each other): approach, reach and slide gaps
  shrink below their tabletop defaults to a few of these clearances.

Distance queries reach as far as a contact can be made from (`cutoff` is the `reach`):
a gap beyond it only says that the pair is not about to touch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stratcli.config import PlannerConfig

__all__ = ["SCALED", "SceneScale"]

# the settings derived where a task leaves them unset
SCALED = ("step", "guide_spacing", "reach", "standoff", "slide_gap", "cutoff")

_STEP_PER_RADIUS = 0.4
_GUIDE_POSES = 10
_CLEARANCES = {"reach": 5.0, "standoff": 2.0, "slide_gap": 0.5}


@dataclass(frozen=True)
class SceneScale:
    """The three sizes of a scene the scaled settings follow [m].

    Attributes:
        object_radius: the object's far points from its first joint's axis; 0: no object.
        goal_distance: the object's pose distance from start to goal (rotations scaled by
            its radius); 0: a goal that does not move the object.
        robot_clearance: the least start gap of the robot's own apart pairs; inf: none.
    """

    object_radius: float
    goal_distance: float
    robot_clearance: float

    def derived(self, reach: float | None = None) -> dict[str, float]:
        """Every scaled setting's derived value; `cutoff` is `reach` (the task's where
        given, else the derived one)."""
        d = PlannerConfig.model_fields
        out = {k: float(d[k].default) for k in SCALED if k != "cutoff"}
        if self.object_radius > 0:
            out["step"] = _STEP_PER_RADIUS * self.object_radius
        if self.goal_distance > 0:
            out["guide_spacing"] = min(out["guide_spacing"], self.goal_distance / _GUIDE_POSES)
        if math.isfinite(self.robot_clearance) and self.robot_clearance > 0:
            for k, n in _CLEARANCES.items():
                out[k] = min(out[k], n * self.robot_clearance)
        out["cutoff"] = out["reach"] if reach is None else reach
        return out

    def resolve(self, cfg: PlannerConfig) -> PlannerConfig:
        """`cfg` with each scaled setting it leaves unset derived (those set kept)."""
        given = cfg.reach if "reach" in cfg.model_fields_set else None
        derived = self.derived(given)
        update = {k: v for k, v in derived.items() if k not in cfg.model_fields_set}
        return cfg.model_copy(update=update) if update else cfg
