"""What the planner needs of a space: the `Space` protocol (numpy only).

`stratcli.space.StratifiedSpace` is the MuJoCo space; tests/fake_space.py an analytic one
(a disc and a box in the plane). The planner core (`stratcli.planner`, `stratcli.tree`,
`stratcli.touch`, `stratcli.guide`, `stratcli.shortcut`) imports nothing else of the space.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from stratcli.config import PlannerConfig
from stratcli.tree import Anchor, Segment, State, Waypoint

__all__ = ["GoalTest", "Placed", "Space"]


class GoalTest(Protocol):
    """The task's goal, as the search tests it."""

    @property
    def moves_object(self) -> bool:
        """Whether reaching it needs the object to move."""
        ...

    @property
    def active(self) -> tuple[int, ...]:
        """The contacts it holds (the stratum a goal sample is projected onto)."""
        ...

    def apply(self, q: np.ndarray) -> np.ndarray:
        """q with the goal's coordinates set to the goal."""
        ...

    def distance(self, q: np.ndarray, active: tuple[int, ...]) -> float:
        """How far q is from the goal, in units of its tolerances (<= 1: reached)."""
        ...

    def reached(self, q: np.ndarray, active: tuple[int, ...]) -> bool:
        """Whether q (in the stratum of `active`) meets the goal, within `margin`."""
        ...

    @property
    def margin(self) -> float:
        """The distance at or below which the search counts the goal reached (1: on
        the tolerances' edge)."""
        ...


class Placed(Protocol):
    """A configuration put on a stratum (a projection's or a placement's result)."""

    @property
    def q(self) -> np.ndarray: ...

    @property
    def active(self) -> tuple[int, ...]: ...

    @property
    def anchors(self) -> tuple[Anchor, ...]: ...

    @property
    def converged(self) -> bool: ...


class Space(Protocol):
    """The stratified space as the planner sees it.

    Coordinates are qpos vectors (nq,); tangent vectors have nv entries, of which the
    planned ones are `all_cols` (robot and object) and the object's `object_cols`.
    Pairs are indices into the task's pairs; `support` marks those that may push.
    """

    cfg: PlannerConfig
    nq: int
    nv: int
    start_q: np.ndarray
    all_cols: np.ndarray
    object_cols: np.ndarray
    weights: np.ndarray  # (nv,) the metric's weights
    support: np.ndarray  # (npairs,) bool
    support_pairs: np.ndarray
    contact_pairs: np.ndarray
    contact_tol: float
    min_contacts: int

    @property
    def goal(self) -> GoalTest:
        """The task's goal."""
        ...

    @property
    def evaluations(self) -> int:
        """Distance evaluations so far: the search's work."""
        ...

    @property
    def rejected(self) -> int:
        """Projections rejected so far."""
        ...

    @property
    def faults(self) -> dict[str, int]:
        """Rejected projections so far, by reason."""
        ...

    # ------------------------------------------------------------ the stratum
    def supported(self, active: tuple[int, ...]) -> bool:
        """The minimum-contact rule: may the object move with these contacts held?"""
        ...

    def gaps(self, q: np.ndarray) -> np.ndarray:
        """(npairs,) every pair's signed distance at q."""
        ...

    def state_at(self, q: np.ndarray) -> State:
        """q labelled by the contacts active there."""
        ...

    def faces_at(self, q: np.ndarray, active: tuple[int, ...]) -> tuple[tuple[int, int], ...]:
        """The faces the keep_face contacts of `active` lie on at q."""
        ...

    def project(
        self, q: np.ndarray, active: tuple[int, ...], *, object_free: bool, max_iter: int = 40
    ) -> Placed:
        """q projected onto the stratum of `active`."""
        ...

    # ------------------------------------------------------------ the metric
    def difference(self, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
        """(nv,) the tangent vector taking q1 to q2."""
        ...

    def differences(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(N, nv) the tangent vectors taking each row of Q to q."""
        ...

    def norm(self, dq: np.ndarray) -> float:
        """The weighted length of a tangent vector."""
        ...

    def length(self, dq: np.ndarray) -> float:
        """The unweighted length of a tangent vector over the planned coordinates."""
        ...

    def object_distance(self, qa: np.ndarray, qb: np.ndarray) -> float:
        """The distance [m] between two configurations' object poses."""
        ...

    def object_distances(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(N,) the distances [m] from each row's object pose to q's."""
        ...

    def object_key(self, q: np.ndarray) -> bytes:
        """The object's pose at q as bytes: equal keys, the same pose."""
        ...

    def object_step(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """q moved by the object part of dq."""
        ...

    def object_clearance(self, q: np.ndarray) -> float:
        """The gap [m] between the object at q and what never moves."""
        ...

    def with_object_of(self, q: np.ndarray, source: np.ndarray) -> np.ndarray:
        """q with the object's coordinates of source."""
        ...

    def blend(self, q: np.ndarray, source: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """q with the coordinates of the columns `cols` from source."""
        ...

    # ------------------------------------------------------------ sampling
    def random_config(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        """base with every planned coordinate drawn within its limits."""
        ...

    def random_object_pose(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        """base with the object's coordinates drawn within their limits."""
        ...

    def perturb(
        self, rng: np.random.Generator, q: np.ndarray, spread: float, cols: np.ndarray | None = None
    ) -> np.ndarray:
        """q with its robot coordinates (or those of `cols`) moved by Gaussian noise."""
        ...

    # ------------------------------------------------------------ placing contacts
    def free_cols(self, held: tuple[int, ...] | list[int]) -> np.ndarray:
        """The robot's columns that leave the held contacts' robot bodies where they are."""
        ...

    def rigid_partners(self, pair: int, among: tuple[int, ...]) -> tuple[int, ...]:
        """`pair` and the sticking contacts of `among` on the same rigid robot body."""
        ...

    def moved_by(self, pair: int, cols: np.ndarray) -> bool:
        """Whether the columns `cols` move the robot body of `pair`."""
        ...

    def can_pin(self, pair: int, cols: np.ndarray) -> bool:
        """Whether the columns `cols` can pin a point of `pair`'s robot body."""
        ...

    def chain_cols(self, pair: int, cols: np.ndarray) -> np.ndarray:
        """Those of `cols` that move the robot body of `pair`."""
        ...

    def can_place(self, pair: int) -> bool:
        """Whether `place_contact` applies to `pair`."""
        ...

    def place_contact(
        self,
        rng: np.random.Generator,
        q: np.ndarray,
        pair: int,
        desired: np.ndarray,
        cols: np.ndarray | None = None,
    ) -> Placed | None:
        """The robot's point of `pair` put on the object where its cone admits `desired`."""
        ...

    def place_contacts(
        self,
        rng: np.random.Generator,
        q: np.ndarray,
        pairs: tuple[int, ...],
        desired: np.ndarray,
        cols: np.ndarray | None = None,
    ) -> Placed | None:
        """Two contacts of one rigid robot body put on one face whose normal admits
        `desired`."""
        ...

    def push_alignment(self, q: np.ndarray, active: tuple[int, ...], desired: np.ndarray) -> float:
        """How well the contacts at q push the object along `desired` (> 0: admitted)."""
        ...

    def standoff(self, q: np.ndarray, pairs: tuple[int, ...], gap: float) -> np.ndarray:
        """q with the robot backed off so that each of `pairs` has about `gap` [m]."""
        ...

    # ------------------------------------------------------------ the moves
    def make(self, state: State, pair: int | tuple[int, ...]) -> Segment:
        """Close the gap of `pair` (or of each of several at once), the object held still."""
        ...

    def within(
        self,
        state: State,
        target: np.ndarray,
        *,
        max_steps: int,
        object_free: bool | None = None,
        drive_object: bool = False,
        avoid: np.ndarray | None = None,
        glide: np.ndarray | None = None,
    ) -> Segment:
        """Move within the current stratum toward `target`."""
        ...

    def break_contact(self, state: State, pair: int | tuple[int, ...]) -> Segment:
        """Open the gap of `pair` (or of each of several at once), the object held still."""
        ...

    def press(self, path: list[Waypoint]) -> list[Waypoint]:
        """A solved path with its held contacts pressed in (`stratcli.press`), or the
        path as it is."""
        ...

    def step_clear(self, a: Waypoint, b: Waypoint) -> bool:
        """Whether the straight step from a to b passes through no surface and keeps the
        contacts held at both ends in their cones."""
        ...
