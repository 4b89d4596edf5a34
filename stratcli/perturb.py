"""The perturbed physics `strat bench --perturb` replays each solved plan under.

Standard library only, so that the command line's help can state them without importing
the bench.
"""

from __future__ import annotations

__all__ = ["PERTURBED", "perturbed_label"]

# what a plan is replayed under with `perturb`, by name: friction scales (support,
# contact) and physics keys set; the last is MuJoCo's own contact model (its default time
# constant, no no-slip pass), as a replay written apart from this one may well use
PERTURBED: dict[str, tuple[float, float, dict[str, float | bool]]] = {
    "support_0.5x": (0.5, 1.0, {}),
    "support_2x": (2.0, 1.0, {}),
    "contact_0.5x": (1.0, 0.5, {}),
    "mujoco_contacts": (1.0, 1.0, {"contact_time_constant": 0.02, "noslip": False}),
}


def perturbed_label(name: str) -> str:
    """A perturbation's name as a reader says it: "support_0.5x" -> "support 0.5x",
    "mujoco_contacts" -> "MuJoCo contacts"."""
    return name.replace("_", " ").replace("mujoco", "MuJoCo")
