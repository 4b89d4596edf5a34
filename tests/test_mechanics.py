"""The quasi-static motion cone against hand-computed cases: a block 10 x 5 cm, its centre
of friction at its origin, c the limit surface's radius."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from stratcli.mechanics import LimitSurface, admits, motion_cone, nearest_admitted

TASKS = Path(__file__).resolve().parent.parent / "tasks"
LS = LimitSurface((0.0, 0.0), 0.03)
A = 0.05  # half length: the -x face is at x = -A
ORIGIN = np.zeros(2)


def cone(offset: float, mu: float) -> np.ndarray:
    """One contact on the -x face at y = offset, pushing +x."""
    return motion_cone(np.array([[-A, offset]]), np.array([[1.0, 0.0]]), mu, LS, ORIGIN, 0.0)


def test_a_centred_face_push_is_admissible_straight_on() -> None:
    assert admits(cone(0.0, 0.5), np.array([1.0, 0.0, 0.0]), LS.radius)


def test_a_centred_frictionless_push_admits_only_straight_on() -> None:
    gens = cone(0.0, 0.0)
    assert admits(gens, np.array([1.0, 0.0, 0.0]), LS.radius)
    assert not admits(gens, np.array([1.0, 0.3, 0.0]), LS.radius)
    assert not admits(gens, np.array([1.0, 0.0, 5.0]), LS.radius)


def test_a_pure_turn_about_the_contact_point_is_not_admissible() -> None:
    """Turning about (-A, 0) leaves the contact point still: v_o = w z x (o - p)."""
    w = 1.0
    v = w * np.array([0.0, A])  # z x (o - p) with o - p = (A, 0)
    for mu in (0.2, 0.5, 1.0):
        assert not admits(cone(0.0, mu), np.array([v[0], v[1], w]), LS.radius)


def test_an_off_centre_push_turns_the_right_way() -> None:
    """Above the centre line (offset > 0) a push along +x turns the block clockwise: with
    no friction the twist is H w for w = (1, 0, -offset), omega = -offset / c^2."""
    e = 0.015
    gens = cone(e, 0.0)
    expected = np.array([1.0, 0.0, -e / LS.radius**2])
    assert admits(gens, expected, LS.radius)
    assert not admits(gens, np.array([1.0, 0.0, +e / LS.radius**2]), LS.radius)
    # with friction too, while mu < e / A = 0.3, every twist of the cone turns clockwise:
    # the edge force (1, -mu) at (-A, e) has moment A mu - e < 0
    assert all(g[2] < 0 for g in cone(e, 0.2))


def test_the_nearest_admitted_twist_of_a_straight_ask_off_centre_turns() -> None:
    e = 0.015
    near = nearest_admitted(cone(e, 0.0), np.array([1.0, 0.0, 0.0]), LS.radius)
    assert near is not None and near[2] < 0 and near[0] > 0


def test_a_pull_has_no_admitted_twist() -> None:
    assert nearest_admitted(cone(0.0, 0.5), np.array([-1.0, 0.0, 0.0]), LS.radius) is None


@pytest.mark.parametrize(("mu", "inside"), [(0.3, True), (0.0, False)])
def test_two_contacts_squeeze_within_or_outside_their_friction_cones(
    mu: float, inside: bool
) -> None:
    """Two contacts on opposite faces (-x and +x, at y = 0): squeezing, their normal forces
    cancel and their friction carries a sideways push, (0, 1, 0); without friction no
    wrench of theirs has a sideways force, so that twist is outside their motion cone."""
    pts = np.array([[-A, 0.0], [A, 0.0]])
    nrm = np.array([[1.0, 0.0], [-1.0, 0.0]])
    gens = motion_cone(pts, nrm, mu, LS, ORIGIN, 0.0)
    assert admits(gens, np.array([0.0, 1.0, 0.0]), LS.radius) is inside
    assert admits(gens, np.array([1.0, 0.0, 0.0]), LS.radius)  # one pushing: always


def test_the_limit_surface_of_a_uniform_grid() -> None:
    us, vs = np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5))
    pts = np.column_stack([0.05 * us.ravel() + 0.01, 0.025 * vs.ravel()])
    ls = LimitSurface.of_support(pts)
    assert ls.centre == pytest.approx((0.01, 0.0))
    assert 0.02 < ls.radius < 0.04
    assert math.isfinite(ls.radius)


def _two_finger_cones(tmp_path: Path, margin: float, pressure: float = 0.2):  # noqa: ANN202 - a test helper
    """The two-finger task's cone test with both fingers on the block's -y face (x = +-30
    mm, 0.5 mm off it), planned at `margin` of its contact friction 1.0 and at
    `pressure` margin on its limit surface's radius."""
    import yaml

    from stratcli.scene import load_scene
    from stratcli.space import StratifiedSpace

    src = TASKS / "ablation"
    task = yaml.safe_load((src / "two_finger_push.yaml").read_text())
    task["planner"]["friction_margin"] = margin
    task["planner"]["pressure_margin"] = pressure
    task["model"]["mjcf"] = str(src / task["model"]["mjcf"])
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(task))
    space = StratifiedSpace(load_scene(tmp_path / "t.yaml"))
    q = space.topo.start_q.copy()
    y = -0.025 - 0.01 - 0.0005
    q[:4] = [0.03, y, -0.03, y]
    space.proj.evaluate(q)
    return space.cones, space.cones.data((0, 1))


@pytest.mark.parametrize(("margin", "admitted"), [(1.0, True), (0.4, False)])
def test_friction_margin_narrows_the_motion_cone(
    tmp_path: Path, margin: float, admitted: bool
) -> None:
    """Two fingers pushing a face: a translation 30 degrees off the normal (its force
    through the centre meets the face between them) needs tan 30 = 0.58 of friction,
    within the task's 1.0 but not within 0.4 of it; straight on is admitted at either."""
    cones, cone = _two_finger_cones(tmp_path, margin)
    slant = np.array([math.sin(math.radians(30)), math.cos(math.radians(30)), 0.0])
    assert bool(cones.mech.admits(cone, slant[None, :])[0]) is admitted
    assert bool(cones.mech.admits(cone, np.array([[0.0, 1.0, 0.0]]))[0])


def test_a_push_steers_inside_the_motion_cone_not_onto_its_edge(tmp_path: Path) -> None:
    """Asked to slide the block sideways along the fingers, the push the cone gives turns
    less from the normal than the cone's edge (atan 0.4 = 21.8 degrees)."""
    cones, cone = _two_finger_cones(tmp_path, 0.4)
    twist = cones.mech.nearest(cone, np.array([1.0, 0.0, 0.0]))
    assert twist is not None
    angle = math.degrees(math.atan2(abs(twist[0]), twist[1]))
    assert 0.0 < angle < math.degrees(math.atan(0.4)) - 1.0
    assert bool(cones.mech.admits(cone, twist[None, :])[0])


@pytest.mark.parametrize(("pressure", "admitted"), [(0.0, True), (0.2, False)])
def test_pressure_margin_refuses_a_turn_only_the_uniform_pressure_allows(
    tmp_path: Path, pressure: float, admitted: bool
) -> None:
    """Two fingers pushing a face straight on while turning the block 20 rad per metre
    pushed: the uniform pressure's limit surface admits it, one of a 25 % larger radius
    (more moment per turn, the pressure spread further out) does not; the push without the
    turn is admitted under either."""
    cones, cone = _two_finger_cones(tmp_path, 0.4, pressure)
    assert bool(cones.mech.admits(cone, np.array([[0.0, 1.0, 20.0]]))[0]) is admitted
    assert bool(cones.mech.admits(cone, np.array([[0.0, 1.0, 0.0]]))[0])
