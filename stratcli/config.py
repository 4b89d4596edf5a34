"""Planner settings: the `planner:` section of a task file."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["PlannerConfig"]


class PlannerConfig(BaseModel):
    """Tuning of the stratified RRT. Every field has a default; units in brackets."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    step: float = Field(
        0.02,
        gt=0,
        description="length of one geodesic step, weighted metric [m or rad]; unset: 0.4 of"
        " the object's radius (0.02 with no object)",
    )
    contact_tol: float = Field(
        1e-3, gt=0, description="a pair with gap below this is active (in contact) [m]"
    )
    time_limit: float = Field(10.0, gt=0, description="planning wall-time limit [s]")
    max_nodes: int = Field(20000, gt=0, description="node limit of the tree")
    restart_nodes: int = Field(
        0,
        ge=0,
        description="a tree that has grown this many nodes without reaching the goal is"
        " discarded and the search starts again from the start, its random stream going on"
        " (a seed caught in a region it cannot leave gets a fresh chance, where the time to"
        " solve has a long tail); 0: never",
    )
    restart_stall: float = Field(
        2.0,
        ge=0,
        description="a tree that has grown to this many times its size when it last came"
        " closer to the goal by 1 % of the start's goal distance is discarded and the search"
        " starts again from the start, once it holds `restart_floor` nodes (doubled at each"
        " restart, so that a task that needs large trees still gets them); 0: never",
    )
    restart_floor: int = Field(
        200,
        gt=0,
        description="the nodes a tree holds at least before `restart_stall` may discard it"
        " (doubled at each restart)",
    )
    goal_bias: float = Field(0.3, ge=0, le=1, description="probability that a target is the goal")
    goal_margin: float = Field(
        0.5,
        gt=0,
        le=1,
        description="the plan ends within this fraction of the goal's tolerances (1: on their"
        " edge; below 1 leaves the rest of the tolerance to execution)",
    )
    reach: float = Field(
        0.05,
        gt=0,
        description="a contact whose gap is below this may be made directly [m]; unset: 0.05,"
        " or 5 robot clearances where that is less",
    )
    standoff: float = Field(
        0.02,
        gt=0,
        description="gap of the pre-contact pose an approach aims at [m]; unset: 0.02, or 2"
        " robot clearances where that is less",
    )
    slide_gap: float = Field(
        0.005,
        gt=0,
        description="a surface that must stay apart, within 5 contact tolerances, is slid"
        " along (its gap held to first order) once a step would bring it nearer than this;"
        " above it the gap may close freely [m]; unset: 0.005, or half the robot clearance"
        " where that is less",
    )
    hold_apart: bool = Field(
        True,
        description="a step whose correction back onto the stratum closes a pair that must"
        " stay apart holds that pair at a small gap and corrects again (the arm slides"
        " along an obstacle while its contact follows the object) instead of ending there",
    )
    free_stride: float = Field(
        1.0,
        ge=1,
        description="a step of the robot alone may be up to this many steps long where no"
        " gap it can change could come within 5 contact tolerances on the way (lever bound)",
    )
    extend_steps: int = Field(30, gt=0, description="geodesic steps per extension at most")
    object_weight: float = Field(
        1.0,
        gt=0,
        description="weight of passive coordinates in the metric (nodes, steps, projections);"
        " a rotation is also scaled by the object's radius",
    )
    cutoff: float = Field(
        0.05,
        gt=0,
        description="distance queries beyond this gap are skipped [m]; unset: the `reach`",
    )
    candidate_spread: float = Field(
        0.3, gt=0, description="spread of contact candidates around a node's robot pose [m or rad]"
    )
    contact_candidates: int = Field(
        6, gt=0, description="contact placements tried when touching the object anew"
    )
    probe_push: bool = Field(
        False,
        description="a contact placement is kept only where one push step from it moves"
        " the object, tried before the approach to it (which costs far more): pays where"
        " approaches are long and pushes often cannot start (a hand's fingertips); where"
        " approaches are cheap, those that end in no push still leave nodes near the object",
    )
    press: float = Field(
        0.8,
        ge=0,
        le=0.8,
        description="once solved, every held robot-object contact of the path is pressed in"
        " to a gap of minus this many contact tolerances (a sticking one's anchor moved as"
        " far into the object), so that a position-controlled robot following it pushes on"
        " what it holds; 0: the gaps the search held [contact tolerances]",
    )
    sunk_gap: float = Field(
        -0.4,
        le=0,
        description="a touch starts no approach from a node holding a sticking contact whose"
        " gap is below this many contact tolerances (a held contact may sink to -0.5): its"
        " push would stop at its first step [contact tolerances]",
    )
    push_keeps_contacts: bool = Field(
        True,
        description="a push holds the contacts it has and makes no other: the robot slides"
        " along the object where another of its bodies comes near it and stops short of"
        " touching it; a push that cannot take one step so lets the other contact close",
    )
    push_follows: bool = Field(
        True,
        description="a push moves the robot so that each held contact's robot point follows"
        " its object point (no slip): the contact stays where it was made on the object;"
        " false: the least robot motion that keeps the contacts closed, the contact sliding"
        " (so always under `mechanics: simulated`, where physics decides the sliding)",
    )
    object_focus: float = Field(
        1.0,
        ge=0,
        le=1,
        description="probability that an extension grows the object's poses: it starts at the"
        " node whose object pose is nearest the target's and pushes toward it",
    )
    stalled_extends: bool = Field(
        True,
        description="an object growth that has no pose to start from (every one passed over"
        " after growths that moved nothing) extends the tree toward its target as a uniform"
        " extension does; false: the growth is skipped, and only the uniform extensions"
        " (1 - object_focus) end such a stall",
    )
    pose_fail_limit: int = Field(
        4,
        gt=0,
        description="object growths from one pose that moved nothing before the pose is"
        " passed over (no object growth starts from it again)",
    )
    push_fail_limit: int = Field(
        2, gt=0, description="pushes from one node that moved nothing before it pushes no more"
    )
    push_nodes: int = Field(
        8,
        gt=0,
        description="how many of a pose's latest nodes an object growth considers for its"
        " push (the one whose held cones best admit the motion pushes)",
    )
    mechanics: Literal["kinematic", "quasistatic", "simulated"] = Field(
        "kinematic",
        description="what lets the object move: kinematic, the paper's contact cone alone;"
        " quasistatic, also the quasi-static pushing condition, the object's twist in the"
        " motion cone of its held contacts (friction `physics.contact_friction`, an"
        " ellipsoidal limit surface of its underside; planar objects only); simulated, each"
        " push step's object motion is the one `strat simulate`'s physics gives it",
    )
    friction_margin: float = Field(
        0.4,
        gt=0,
        le=1,
        description="under `mechanics: quasistatic`, the fraction of"
        " `physics.contact_friction` the motion cone is taken at: a push the planner admits"
        " still sticks where the contacts' friction is lower than the task says",
    )
    pressure_margin: float = Field(
        0.2,
        ge=0,
        lt=1,
        description="under `mechanics: quasistatic`, a push must also be in the motion cone"
        " of limit surfaces whose radius is this fraction smaller and as much larger"
        " (1 / (1 - k)): the support's pressure is not known exactly; 0: the uniform"
        " pressure's alone",
    )
    breaks: bool = Field(
        True,
        description="whether the planner may break a contact; false is an ablation: a task"
        " that needs a regrasp cannot be solved without",
    )
    drop_detours: bool = Field(
        True,
        description="once solved, a detour of the path through other strata that leaves the"
        " object where it was (a contact made and broken again, let go and made once more)"
        " is replaced by a move within one stratum where such a move arrives"
        " (`stratcli.shortcut`); its time counts as planning time",
    )
    guide: bool = Field(
        True,
        description="before the search, plan the object's path alone (its poses apart from"
        " the obstacles, no robot) and aim object growths along it",
    )
    guide_bias: float = Field(
        0.8,
        ge=0,
        le=1,
        description="probability that an object growth aims at the guide's next pose past"
        " the furthest one the tree has reached",
    )
    guide_clearance: float = Field(
        0.005, gt=0, description="gap the guide keeps between the object and the obstacles [m]"
    )
    guide_spacing: float = Field(
        0.05,
        gt=0,
        description="distance between the guide's poses; a node within half of it has"
        " reached one [m, rotations scaled by the object's radius]; unset: a tenth of the"
        " object's distance from start to goal, at most 0.05",
    )
    guide_stall_limit: int = Field(
        30,
        gt=0,
        description="growths aimed at the guide without it advancing before it is planned"
        " anew from the furthest pose reached",
    )
