"""The stratified configuration space of a scene: a facade over its parts.

The planner sees only this interface (`stratcli.interface.Space`): states, targets, a
metric, and three moves that each return a `Segment` (make a contact, move within the
stratum along a discrete geodesic, break a contact). The parts, each a module named for
its concept, are built here once:

- `Topology`: which coordinates are the robot's and the object's, pair sides, bounds;
- `Metric`: differences, norms, object-pose distances, sampling;
- `Projector`: gaps, the projection onto a stratum, swept steps (`stratcli.projection`);
- `KeptFaces`: the faces held contacts keep; `Cones`: the contact cone;
- `Placement`: where and how a contact is placed;
- `Geodesic` (within) and `Moves` (make, break).
"""

from __future__ import annotations

import math

import numpy as np

from stratcli.cone import Cones
from stratcli.config import PlannerConfig
from stratcli.distance import Geometry
from stratcli.errors import PlanningError, StratError
from stratcli.faces import KeptFaces
from stratcli.goal import Goal
from stratcli.metric import Metric
from stratcli.moves import Moves
from stratcli.placement import Placement
from stratcli.press import Press
from stratcli.projection import Projection, Projector
from stratcli.rigid import RigidContacts
from stratcli.rollout import Rollout
from stratcli.scale import SceneScale
from stratcli.scene import Scene
from stratcli.topology import Topology
from stratcli.tree import Segment, State, Waypoint
from stratcli.within import Geodesic

__all__ = ["Segment", "Waypoint", "StratifiedSpace"]

_APART_TOLS = 10.0  # an apart pair is queried within this many contact tolerances
_CLEARANCE_CUTOFF = 0.05  # a clearance over 1 cm leaves every default; measured well past it


class StratifiedSpace:
    """Coordinates, metric, sampling and moves of one scene's stratified space.

    Args:
        scene: the compiled scene.
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        m = scene.model
        self.model = m
        self.pairs = scene.pairs
        self.goal = Goal(scene.goal, scene.planner.goal_margin)
        topo, metric = self._measure(scene)
        cfg = self._cfg = self.scale.resolve(scene.planner)
        if cfg.cutoff != self.geo.cutoff:
            topo, metric = self._measure(scene, cfg.cutoff)
        self.contact_tol = cfg.contact_tol
        self.offset = 0.5 * cfg.contact_tol
        self.min_contacts = scene.min_contacts

        self.nq, self.nv = topo.nq, topo.nv
        self.robot_cols, self.object_cols, self.all_cols = (
            topo.robot_cols,
            topo.object_cols,
            topo.all_cols,
        )
        self.n = topo.n
        self.start_q = topo.start_q
        self.object_scale = topo.object_scale
        self.lower, self.upper = topo.lower, topo.upper
        self.q_of_dof = topo.q_of_dof  # the qpos address of each hinge or slide dof (-1: none)
        self.support, self.contact_pairs, self.support_pairs = (
            topo.support,
            topo.contact_pairs,
            topo.support_pairs,
        )
        self.cone_cos = topo.cone_cos
        self.object_side, self.robot_pair = topo.object_side, topo.robot_pair
        self.supported = topo.supported
        self.cols_for = topo.cols_for

        self.weights = metric.weights
        self.difference = metric.difference
        self.differences = metric.differences
        self.norm = metric.norm
        self.length = metric.length
        self.object_distance = metric.object_distance
        self.object_distances = metric.object_distances
        self.object_step = metric.object_step
        self.with_object_of = metric.with_object_of
        self.object_key = metric.object_key
        self.blend = metric.blend
        self.random_config = metric.random_config
        self.random_object_pose = metric.random_object_pose

        self.proj = Projector(
            self.geo,
            scene.pairs,
            contact_tol=cfg.contact_tol,
            offset=self.offset,
            lower=topo.lower,
            upper=topo.upper,
            winv=1.0 / metric.weights,
        )
        # the object against what neither robot nor object moves (a block and the
        # obstacles): its own small geometry, for the object's path alone (`guide`)
        fixed = [
            p for i, p in enumerate(scene.pairs) if topo.object_side[i] and not topo.robot_pair[i]
        ]
        self._fixed_geo = (
            Geometry(m, fixed, cutoff=2.0 * cfg.guide_clearance + 0.01, jacobians=False)
            if fixed
            else None
        )
        self.faces = KeptFaces(topo, self.proj, cfg.contact_tol)
        self.faces_at = self.faces.at
        self.faces_kept = self.faces.kept
        self.placement = Placement(topo, metric, self.proj, cfg)
        self.standoff = self.placement.standoff
        self.can_place = self.placement.can_place
        self.place_contact = self.placement.place_contact
        self.free_cols = self.placement.free_cols
        self.moved_by = self.placement.moved_by
        self.rigid = RigidContacts(self.placement)
        self.rigid_partners = self.rigid.partners
        self.place_contacts = self.rigid.place
        self.can_pin = self.placement.can_pin
        self.chain_cols = self.placement.chain_cols
        self.perturb = self.placement.perturb
        reach = topo.reach(metric.random_config)
        self.proj.levers = topo.levers(reach)
        self.proj.geom_levers = reach[self.geo.g1] + reach[self.geo.g2]
        self.cones = Cones(topo, metric, self.proj, scene)
        # a simulated push's robot path is the one physics ran: it is not pressed after
        depth = 0.0 if cfg.mechanics == "simulated" else cfg.press * cfg.contact_tol
        self.press = Press(topo, self.proj, self.cones, self.faces, depth, self.rigid.partners)
        self.step_clear = self.press.clear
        self.push_alignment = self.cones.push_alignment
        self.rollout = _rollout(scene) if cfg.mechanics == "simulated" else None
        self.geodesic = Geodesic(
            topo, metric, self.proj, self.cones, self.faces, self.goal, cfg, self.rollout
        )
        self.within = self.geodesic.within
        self.refiner = self.geodesic.refiner
        self.moves = Moves(topo, metric, self.proj, self.faces, self.refiner, self.state_at, cfg)
        self.make = self.moves.make
        self.break_contact = self.moves.break_contact

    def _measure(self, scene: Scene, cutoff: float | None = None) -> tuple[Topology, Metric]:
        """The geometry (queries to `cutoff`, else the task's), topology and metric, and
        the scene's scale (`stratcli.scale`) measured at the start."""
        m, cfg = scene.model, scene.planner
        # a pair that must stay apart matters only within a few tolerances: every check
        # and repair of one looks at gaps under 5 contact_tol
        self.geo = Geometry(
            m,
            scene.pairs,
            cutoff=cfg.cutoff if cutoff is None else cutoff,
            apart_cutoff=_APART_TOLS * cfg.contact_tol,
        )
        topo = self.topo = Topology(scene, self.geo)
        metric = self.metric = Metric(topo, self.geo, cfg.object_weight)
        q0 = topo.start_q
        goal = self.goal.apply(q0) if len(topo.object_cols) and self.goal.moves_object else q0
        own = [scene.pairs[i] for i in topo.robot_self_pairs()]
        clearance = (
            Geometry(m, own, cutoff=_CLEARANCE_CUTOFF, jacobians=False).min_gap(q0)
            if own
            else math.inf
        )
        self.scale = SceneScale(
            object_radius=topo.object_radius(),
            goal_distance=float(metric.object_distances(q0[None], goal)[0]),
            robot_clearance=float(clearance),
        )
        return topo, metric

    @property
    def cfg(self) -> PlannerConfig:
        """The planner's settings, shared by the parts that read them: the task's, with
        the scaled settings it leaves unset derived from the scene (`stratcli.scale`)."""
        return self._cfg

    @cfg.setter
    def cfg(self, cfg: PlannerConfig) -> None:
        cfg = self._cfg = self.scale.resolve(cfg)
        for part in (self.placement, self.geodesic, self.refiner, self.moves):
            part.cfg = cfg

    # ------------------------------------------------------------ the search's work
    @property
    def evaluations(self) -> int:
        """Distance evaluations so far (`Geometry.evaluations`)."""
        return int(self.geo.evaluations)

    @property
    def rejected(self) -> int:
        """Projections rejected so far."""
        return int(self.proj.rejected)

    @property
    def faults(self) -> dict[str, int]:
        """Rejected projections so far, by reason."""
        return self.proj.faults

    # ------------------------------------------------------------ configurations
    def object_clearance(self, q: np.ndarray) -> float:
        """Smallest gap [m] between the object at q's pose and what never moves (the
        obstacles it must stay apart from); inf where there is nothing of the kind. Gaps
        beyond twice `guide_clearance` (and 1 cm) read as that cut-off."""
        if self._fixed_geo is None:
            return math.inf
        return float(self._fixed_geo.min_gap(q))

    def project(
        self,
        q: np.ndarray,
        active: tuple[int, ...],
        *,
        object_free: bool,
        max_iter: int = 40,
    ) -> Projection:
        """Project an ambient configuration onto a sampled stratum (targets, not paths)."""
        cols = self.all_cols if object_free else self.robot_cols
        return self.proj.project(q, active, (), cols, step_cap=0.5, max_iter=max_iter, through=True)

    def state_at(self, q: np.ndarray) -> State:
        """The state of a configuration with its active set evaluated (no anchors)."""
        phi = self.proj.evaluate(q)
        active: set[int] = set()
        self.proj.join(phi, active)
        anchors = self.proj.record_anchors(active, ())
        key = tuple(sorted(active))
        return State(q.copy(), key, anchors, self.faces.kept((), key) or ())

    def gaps(self, q: np.ndarray) -> np.ndarray:
        """Every pair's phi at q, a copy."""
        return self.proj.evaluate(q)

    def in_collision(self, q: np.ndarray) -> list[tuple[int, float]]:
        """Pairs that penetrate (contact pairs) or touch (apart pairs) at q, with their phi."""
        phi = self.proj.evaluate(q)
        bad = []
        for i, p in enumerate(self.pairs):
            if (p.contact and phi[i] < -self.contact_tol) or (not p.contact and phi[i] <= 0):
                bad.append((i, float(phi[i])))
        return bad


def _rollout(scene: Scene) -> Rollout:
    """The push physics of `mechanics: simulated`.

    Raises:
        PlanningError: the task's object is one the replay does not model.
    """
    try:
        return Rollout(scene)
    except StratError as exc:
        raise PlanningError(
            f"{scene.task_path}: planner.mechanics: simulated steps pushes in strat simulate's "
            f"physics, which cannot take this task: {exc}; use mechanics: kinematic"
        ) from None
