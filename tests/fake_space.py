"""An analytic `Space` for the planner core's tests: a disc pushing a square in the plane.

q = (x, y, bx, by): the disc's centre (the robot) and the square's centre (the object,
which never turns). One pair, 0, the disc against the square; it may push (a support) and
the object moves only while it is held (min_contacts 1). Signed distances, the cone and
the moves are closed-form; nothing here imports MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stratcli.config import PlannerConfig
from stratcli.tree import Anchor, Segment, State, Waypoint

RADIUS = 0.05  # the disc's [m]
HALF = 0.1  # the square's half side [m]
LIMIT = 1.0  # every coordinate lies in [-LIMIT, LIMIT]


@dataclass(frozen=True)
class Placed:
    q: np.ndarray
    active: tuple[int, ...]
    anchors: tuple[Anchor, ...] = ()
    converged: bool = True


class FakeGoal:
    """The square's centre within `tol` of `at`."""

    def __init__(self, at: tuple[float, float], tol: float):
        self.at = np.array(at, dtype=float)
        self.tol = tol
        self.margin = 1.0

    @property
    def moves_object(self) -> bool:
        return True

    @property
    def active(self) -> tuple[int, ...]:
        return ()

    def apply(self, q: np.ndarray) -> np.ndarray:
        out = q.copy()
        out[2:4] = self.at
        return out

    def distance(self, q: np.ndarray, active: tuple[int, ...] = ()) -> float:
        return float(np.linalg.norm(q[2:4] - self.at)) / self.tol

    def reached(self, q: np.ndarray, active: tuple[int, ...] = ()) -> bool:
        return self.distance(q, active) <= self.margin


def nearest_on_square(p: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The square's surface point nearest p (p outside the square)."""
    return centre + np.clip(p - centre, -HALF, HALF)


class FakeSpace:
    """The disc-and-square space; `calls` logs every move asked of it, in order.

    Args:
        start: the start configuration (x, y, bx, by).
        goal: where the square's centre must end, and within what [m].
        cfg: planner settings (small steps suit the scene's decimetres).
        pushable: whether a push may move the square at all (False: every push is refused
            by the cone, so nothing can reach a goal that moves the square).
    """

    def __init__(
        self,
        start: tuple[float, float, float, float] = (-0.4, 0.0, 0.0, 0.0),
        goal: tuple[float, float] = (0.3, 0.0),
        tol: float = 0.03,
        cfg: PlannerConfig | None = None,
        *,
        pushable: bool = True,
    ):
        self.cfg = cfg or PlannerConfig(
            step=0.02, reach=0.05, standoff=0.02, guide=False, drop_detours=False, time_limit=20.0
        )
        self.nq = self.nv = 4
        self.start_q = np.array(start, dtype=float)
        self.all_cols = np.arange(4)
        self.robot_cols = np.array([0, 1])
        self.object_cols = np.array([2, 3])
        self.weights = np.ones(4)
        self.support = np.array([True])
        self.support_pairs = np.array([0])
        self.contact_pairs = np.array([0])
        self.contact_tol = 1e-3
        self.min_contacts = 1
        self._goal = FakeGoal(goal, tol)
        self.cone_cos = math.cos(math.radians(45.0))
        self.pushable = pushable
        self.calls: list[str] = []
        self._evaluations = 0

    @property
    def goal(self) -> FakeGoal:
        return self._goal

    @property
    def evaluations(self) -> int:
        return self._evaluations

    @property
    def rejected(self) -> int:
        return 0

    @property
    def faults(self) -> dict[str, int]:
        return {}

    # ------------------------------------------------------------ geometry
    def phi(self, q: np.ndarray) -> float:
        """The disc's gap to the square [m] (negative inside)."""
        self._evaluations += 1
        d = np.abs(q[0:2] - q[2:4]) - HALF
        outside = float(np.linalg.norm(np.maximum(d, 0.0)))
        return (outside if outside > 0.0 else float(np.max(d))) - RADIUS

    def inward(self, q: np.ndarray) -> np.ndarray:
        """The unit normal from the disc into the square at the nearest point."""
        v = nearest_on_square(q[0:2], q[2:4]) - q[0:2]
        n = float(np.linalg.norm(v))
        return v / n if n > 1e-12 else np.array([1.0, 0.0])

    def supported(self, active: tuple[int, ...]) -> bool:
        return 0 in active

    def gaps(self, q: np.ndarray) -> np.ndarray:
        return np.array([self.phi(q)])

    def state_at(self, q: np.ndarray) -> State:
        active = (0,) if self.phi(q) <= self.contact_tol else ()
        return State(q.copy(), active)

    def faces_at(self, q: np.ndarray, active: tuple[int, ...]) -> tuple[tuple[int, int], ...]:
        return ()

    def _touching(self, q: np.ndarray) -> np.ndarray:
        """q with the disc moved along its normal to rest on the square."""
        out = q.copy()
        out[0:2] = nearest_on_square(q[0:2], q[2:4]) - (RADIUS + 0.5 * self.contact_tol) * (
            self.inward(q)
        )
        return out

    def project(
        self, q: np.ndarray, active: tuple[int, ...], *, object_free: bool, max_iter: int = 40
    ) -> Placed:
        if 0 not in active:
            return Placed(q.copy(), self.state_at(q).active)
        if self.phi(q) < -RADIUS:
            return Placed(q.copy(), (), converged=False)  # the centre is inside the square
        return Placed(self._touching(q), (0,))

    # ------------------------------------------------------------ metric
    def difference(self, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
        return q2 - q1

    def differences(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        return q[None, :] - Q

    def norm(self, dq: np.ndarray) -> float:
        return float(np.linalg.norm(dq))

    def length(self, dq: np.ndarray) -> float:
        return float(np.linalg.norm(dq))

    def object_distance(self, qa: np.ndarray, qb: np.ndarray) -> float:
        return float(np.linalg.norm(qb[2:4] - qa[2:4]))

    def object_distances(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.asarray(np.linalg.norm(Q[:, 2:4] - q[2:4], axis=1))

    def object_key(self, q: np.ndarray) -> bytes:
        return np.round(q[2:4], 9).tobytes()

    def object_step(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        out = q.copy()
        out[2:4] += dq[2:4]
        return out

    def object_clearance(self, q: np.ndarray) -> float:
        return math.inf

    def with_object_of(self, q: np.ndarray, source: np.ndarray) -> np.ndarray:
        out = q.copy()
        out[2:4] = source[2:4]
        return out

    def blend(self, q: np.ndarray, source: np.ndarray, cols: np.ndarray) -> np.ndarray:
        out = q.copy()
        out[cols] = source[cols]
        return out

    # ------------------------------------------------------------ sampling
    def random_config(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        return -LIMIT + 2.0 * LIMIT * rng.random(4)

    def random_object_pose(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        return self.with_object_of(base, self.random_config(rng, base))

    def perturb(
        self, rng: np.random.Generator, q: np.ndarray, spread: float, cols: np.ndarray | None = None
    ) -> np.ndarray:
        out = q.copy()
        for c in (self.robot_cols if cols is None else cols).tolist():
            out[c] = np.clip(out[c] + rng.normal(0.0, spread), -LIMIT, LIMIT)
        return out

    # ------------------------------------------------------------ placing contacts
    def free_cols(self, held: tuple[int, ...] | list[int]) -> np.ndarray:
        return self.robot_cols[:0] if 0 in held else self.robot_cols

    def rigid_partners(self, pair: int, among: tuple[int, ...]) -> tuple[int, ...]:
        return (pair,)

    def place_contacts(
        self,
        rng: np.random.Generator,
        q: np.ndarray,
        pairs: tuple[int, ...],
        desired: np.ndarray,
        cols: np.ndarray | None = None,
    ) -> None:
        return None

    def moved_by(self, pair: int, cols: np.ndarray) -> bool:
        return bool(np.isin(cols, self.robot_cols).any())

    def can_pin(self, pair: int, cols: np.ndarray) -> bool:
        return False

    def chain_cols(self, pair: int, cols: np.ndarray) -> np.ndarray:
        return cols[np.isin(cols, self.robot_cols)]

    def can_place(self, pair: int) -> bool:
        return False

    def place_contact(
        self,
        rng: np.random.Generator,
        q: np.ndarray,
        pair: int,
        desired: np.ndarray,
        cols: np.ndarray | None = None,
    ) -> Placed | None:
        return None

    def push_alignment(self, q: np.ndarray, active: tuple[int, ...], desired: np.ndarray) -> float:
        if 0 not in active:
            return -1.0
        v = desired[2:4]
        vn = float(np.linalg.norm(v))
        if vn < 1e-12:
            return -1.0
        return float(v @ self.inward(q)) / vn - self.cone_cos

    def standoff(self, q: np.ndarray, pairs: tuple[int, ...], gap: float) -> np.ndarray:
        out = q.copy()
        out[0:2] -= (gap - self.phi(q)) * self.inward(q)
        return out

    # ------------------------------------------------------------ the moves
    def make(self, state: State, pair: int | tuple[int, ...]) -> Segment:
        self.calls.append("make")
        end = self._touching(state.q)
        return Segment(self._line(state.q, end, "make", last=(0,)), "contact")

    def break_contact(self, state: State, pair: int | tuple[int, ...]) -> Segment:
        self.calls.append("break")
        q = state.q.copy()
        q[0:2] -= (self.cfg.standoff - self.phi(q)) * self.inward(q)
        return Segment(self._line(state.q, q, "break", last=()), "broken")

    def press(self, path: list[Waypoint]) -> list[Waypoint]:
        return path

    def step_clear(self, a: Waypoint, b: Waypoint) -> bool:
        return True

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
        self.calls.append("push" if drive_object else "within")
        step = self.cfg.step
        q = state.q.copy()
        free = self.supported(state.active) and object_free is not False
        wps: list[Waypoint] = []
        for _ in range(max_steps):
            if self.goal.reached(q) and wps:
                return Segment(tuple(wps), "goal")
            if free:
                d = target[2:4] - q[2:4]  # a push steers by the object alone
                dn = float(np.linalg.norm(d))
                if dn < 1e-9:
                    return Segment(tuple(wps), "reached")
                if not self.pushable or float(d @ self.inward(q)) < self.cone_cos * dn:
                    return Segment(tuple(wps), "cone")
                move = d * min(1.0, step / dn)
                q = q.copy()
                q[0:4] += np.concatenate([move, move])  # the disc carries the square
                wps.append(Waypoint(State(q.copy(), (0,)), "within"))
                continue
            if state.active:
                return Segment(tuple(wps), "stuck")  # no sliding along the square here
            d = target[0:2] - q[0:2]
            dn = float(np.linalg.norm(d))
            if dn < 1e-9:
                return Segment(tuple(wps), "reached")
            nxt = q.copy()
            nxt[0:2] += d * min(1.0, step / dn)
            if self.phi(nxt) <= self.contact_tol:
                if avoid is not None and avoid[0]:
                    return Segment(tuple(wps), "apart")
                wps.append(Waypoint(State(self._touching(nxt), (0,)), "make"))
                return Segment(tuple(wps), "contact")  # relabelled by the set it reached
            q = nxt
            wps.append(Waypoint(State(q.copy(), ()), "free"))
        return Segment(tuple(wps), "steps")

    def _line(
        self, a: np.ndarray, b: np.ndarray, move: str, *, last: tuple[int, ...]
    ) -> tuple[Waypoint, ...]:
        """Waypoints from a to b in steps, each labelled by its own gap, the last `last`."""
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / self.cfg.step))
        out = [Waypoint(self.state_at(a + (b - a) * (k / n)), move) for k in range(1, n)]
        return (*out, Waypoint(State(b.copy(), last), move))
