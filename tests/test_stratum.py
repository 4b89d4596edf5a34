"""Tests of strata: dimensions n - rank J_A, sticking leaves, LICQ and the tangent projector.

The point robot of the paper's Figure 2 (tasks/point2d.yaml) has four strata of
dimensions 2, 1, 1 and 0; a sticking contact lowers the dimension of its leaf by two more
(n - |A| - 2|A_s|); dependent rows are reported, not projected on.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from stratcli.distance import Geometry
from stratcli.projection import Projector
from stratcli.scene import Scene, load_scene
from stratcli.space import StratifiedSpace
from stratcli.stratum import Anchor, State, licq_rank, stack_rows, tangent_projector

TASKS = Path(__file__).resolve().parents[1] / "tasks"

# Two fingers (x, y, z slides and a yaw hinge each, with a sphere tip off the hinge axis)
# and a passive cube on a ball joint. Finger 1 sticks on the cube's top face; finger 2
# slides on its +x face.
FINGERS_XML = """
<mujoco model="fingers">
  <compiler angle="radian"/>
  <worldbody>
    <body name="finger" pos="0 0 0.1">
      <joint name="f1x" type="slide" axis="1 0 0"/>
      <joint name="f1y" type="slide" axis="0 1 0"/>
      <joint name="f1z" type="slide" axis="0 0 1"/>
      <joint name="f1yaw" type="hinge" axis="0 0 1"/>
      <geom name="tip1" type="sphere" size="0.01" pos="0.03 0 0"/>
    </body>
    <body name="finger2" pos="0.1 0 0">
      <joint name="f2x" type="slide" axis="1 0 0"/>
      <joint name="f2y" type="slide" axis="0 1 0"/>
      <joint name="f2z" type="slide" axis="0 0 1"/>
      <joint name="f2yaw" type="hinge" axis="0 0 1"/>
      <geom name="tip2" type="sphere" size="0.01" pos="0 0.03 0"/>
    </body>
    <body name="cube">
      <joint name="cube_ball" type="ball"/>
      <geom name="cube" type="box" size="0.05 0.05 0.05"/>
    </body>
  </worldbody>
</mujoco>
"""

FINGERS_YAML = """
name: fingers
model: {mjcf: fingers.xml}
passive: [cube_ball]
pairs:
  - {name: stick, body1: finger, body2: cube, stick: true, support: true}
  - {name: slide, body1: finger2, body2: cube, support: true}
min_contacts: 1
start: {qpos: {f1z: -0.03, f2x: -0.03}}
goal: {active: [stick, slide]}
"""

# Two floor boxes side by side, their top faces both at y = 0, meeting at x = 0.5.
SEAM_XML = """
<mujoco model="seam">
  <worldbody>
    <body name="floor_a" pos="0.1 -0.1 0"><geom type="box" size="0.4 0.1 0.1"/></body>
    <body name="floor_b" pos="0.9 -0.1 0"><geom type="box" size="0.4 0.1 0.1"/></body>
    <body name="robot">
      <joint name="x" type="slide" axis="1 0 0" range="-0.3 1.2"/>
      <joint name="y" type="slide" axis="0 1 0" range="-0.3 1.2"/>
      <geom type="sphere" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""

SEAM_YAML = """
name: seam
model: {mjcf: seam.xml}
pairs:
  - {name: a, body1: robot, body2: floor_a}
  - {name: b, body1: robot, body2: floor_b}
start: {qpos: {x: 0.5, y: 0.3}}
goal: {active: [a, b]}
"""


def write_task(folder: Path, name: str, xml: str, yaml_text: str) -> Path:
    (folder / f"{name}.xml").write_text(xml)
    path = folder / f"{name}.yaml"
    path.write_text(yaml_text)
    return path


@pytest.fixture(scope="module")
def point2d() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASKS / "point2d.yaml"))


@pytest.fixture(scope="module")
def fingers(tmp_path_factory: pytest.TempPathFactory) -> StratifiedSpace:
    folder = tmp_path_factory.mktemp("fingers")
    return StratifiedSpace(load_scene(write_task(folder, "fingers", FINGERS_XML, FINGERS_YAML)))


@pytest.fixture(scope="module")
def seam(tmp_path_factory: pytest.TempPathFactory) -> StratifiedSpace:
    folder = tmp_path_factory.mktemp("seam")
    return StratifiedSpace(load_scene(write_task(folder, "seam", SEAM_XML, SEAM_YAML)))


def active_at(space: StratifiedSpace, q: np.ndarray) -> tuple[int, ...]:
    phi = space.gaps(q)
    return tuple(int(i) for i in np.flatnonzero(phi <= space.contact_tol))


def stratum_dimension(
    space: StratifiedSpace, q: np.ndarray, anchors: tuple[Anchor, ...] = ()
) -> int:
    """n - rank J_A over every planned coordinate, A evaluated at q."""
    active = active_at(space, q)  # also places the geometry at q
    rows = stack_rows(space.geo, active, anchors, space.all_cols, space.offset)
    return space.n - licq_rank(rows.J)


# ------------------------------------------------------------------ Figure 2: dimensions
def test_point2d_names(point2d: StratifiedSpace) -> None:
    assert [p.name for p in point2d.pairs] == ["floor", "wall"]
    assert point2d.n == 2


@pytest.mark.parametrize(
    "where,xy,active,dim",
    [
        ("free", (0.3, 0.6), (), 2),
        ("floor", (0.3, 0.05), (0,), 1),
        ("wall", (0.95, 0.5), (1,), 1),
        ("corner", (0.95, 0.05), (0, 1), 0),
    ],
)
def test_point2d_stratum_dimensions(
    point2d: StratifiedSpace, where: str, xy: tuple[float, float], active: tuple[int, ...], dim: int
) -> None:
    """The four strata of Figure 2 have dimensions n - |A| = 2, 1, 1, 0."""
    off = point2d.offset  # the held gap, inside the contact tolerance
    x, y = xy
    q = np.array([x - off if where in ("wall", "corner") else x, y + off if y < 0.1 else y])
    assert active_at(point2d, q) == active
    assert point2d.state_at(q).active == active
    assert stratum_dimension(point2d, q) == dim == point2d.n - len(active)


def test_point2d_dimensions_along_each_stratum(point2d: StratifiedSpace) -> None:
    rng = np.random.default_rng(0)
    off = point2d.offset
    for _ in range(10):
        on_floor = np.array([rng.uniform(-0.2, 0.9), 0.05 + off])
        on_wall = np.array([0.95 - off, rng.uniform(0.1, 1.0)])
        free = np.array([rng.uniform(-0.2, 0.9), rng.uniform(0.06, 1.0)])
        assert stratum_dimension(point2d, on_floor) == 1
        assert stratum_dimension(point2d, on_wall) == 1
        if active_at(point2d, free) == ():
            assert stratum_dimension(point2d, free) == 2


# ---------------------------------------------------------------------- sticking leaves
def _touching(space: StratifiedSpace, rng: np.random.Generator) -> State:
    """Both fingers touching a randomly turned cube (a projection over the robot's columns)."""
    q = space.start_q.copy()
    # turn the cube a little, move the fingers over random points of its faces
    mujoco.mj_integratePos(space.model, q, np.r_[np.zeros(8), rng.uniform(-0.3, 0.3, 3)], 1.0)
    q[0:2] += rng.uniform(-0.02, 0.02, 2)  # finger 1 over the top face
    q[3] = rng.uniform(-0.5, 0.5)
    q[5:7] += rng.uniform(-0.02, 0.02, 2)  # finger 2 beside the +x face
    q[7] = rng.uniform(-0.5, 0.5)
    pr = space.proj.project(q, (0, 1), (), space.robot_cols, step_cap=0.01, max_iter=60)
    assert pr.converged, pr.reason
    assert pr.active == (0, 1)
    return State(pr.q, pr.active, pr.anchors)


def test_leaf_dimension_with_a_sticking_contact(fingers: StratifiedSpace) -> None:
    """dim leaf = n - |A| - 2 |A_s|: 11 - 2 - 2 = 7; the stratum itself has n - |A| = 9."""
    space = fingers
    assert space.n == 11  # 4 + 4 robot, 3 ball
    rng = np.random.default_rng(1)
    for _ in range(5):
        st = _touching(space, rng)
        # the projection recorded an anchor for the sticking pair only
        assert [a.pair for a in st.anchors] == [0]
        space.proj.evaluate(st.q)
        anchors = space.proj.record_anchors({0, 1}, ())
        assert [a.pair for a in anchors] == [0]
        assert stratum_dimension(space, st.q) == space.n - 2
        rows = stack_rows(space.geo, st.active, anchors, space.all_cols, space.offset)
        assert rows.J.shape == (1 + 3, space.n)  # phi row of the sliding pair, 3 pin rows
        np.testing.assert_allclose(rows.h, 0.0, atol=1e-7)  # the anchor holds where recorded
        kernel = space.n - licq_rank(rows.J)
        assert kernel == space.n - len(st.active) - 2 * len(anchors) == 7


def test_anchor_pins_one_material_point(fingers: StratifiedSpace) -> None:
    """Within the leaf the pins hold to second order; sliding along the face breaks them."""
    space = fingers
    st = _touching(space, np.random.default_rng(2))
    geo = space.geo
    cols = space.all_cols
    space.proj.evaluate(st.q)
    pin = stack_rows(geo, st.active, st.anchors, cols, space.offset)
    slide = stack_rows(geo, st.active, (), cols, space.offset)  # the stratum, no anchors
    winv = np.ones(len(cols))
    P_leaf = tangent_projector(pin.J, winv)
    P_stratum = tangent_projector(slide.J, winv)
    assert P_leaf is not None and P_stratum is not None
    rng = np.random.default_rng(3)
    eps = 1e-4
    slid = 0
    for _ in range(5):
        d = rng.normal(size=len(cols))
        for P, sticks in ((P_leaf, True), (P_stratum, False)):
            t = P @ d
            t /= np.linalg.norm(t)
            dq = np.zeros(space.nv)
            dq[cols] = eps * t
            q1 = geo.integrate(st.q, dq)
            space.proj.evaluate(q1)
            h = stack_rows(geo, st.active, st.anchors, cols, space.offset).h
            if sticks:
                assert np.max(np.abs(h)) < 50 * eps**2
            elif np.max(np.abs(h)) > 0.1 * eps:
                slid += 1  # a sliding direction moves the contact off the recorded point
    assert slid >= 3


def test_planar_pin_row_normal_to_the_plane_is_dropped(tmp_path: Path) -> None:
    """In a planar task a sticking contact removes one more dimension, and J stays full rank."""
    data = yaml.safe_load((TASKS / "planar_push.yaml").read_text())
    data["pairs"][0]["stick"] = True  # the pusher-block contact, whatever the file says
    (tmp_path / "planar_push.xml").write_text((TASKS / "planar_push.xml").read_text())
    path = tmp_path / "planar_stick.yaml"
    path.write_text(yaml.safe_dump(data))
    space = StratifiedSpace(load_scene(path))
    assert space.pairs[0].stick
    q = np.array([-0.0655, 0.005, 0.0, 0.0, 0.0])  # pusher at the block's -x face
    pr = space.proj.project(q, (0,), (), space.robot_cols)
    assert pr.converged and [a.pair for a in pr.anchors] == [0]
    space.proj.evaluate(pr.q)
    rows = stack_rows(space.geo, pr.active, pr.anchors, space.all_cols, space.offset)
    assert rows.J.shape == (2, space.n)  # x and y pins; z is constant
    assert licq_rank(rows.J) == 2
    assert tangent_projector(rows.J, 1.0 / space.weights[space.all_cols]) is not None


# ------------------------------------------------------------------------------- LICQ
def test_seam_rows_are_dependent(seam: StratifiedSpace) -> None:
    """At the seam of two coplanar floors both gradients are (0, 1): LICQ fails."""
    q = np.array([0.5, 0.05 + seam.offset])
    assert active_at(seam, q) == (0, 1)
    rows = stack_rows(seam.geo, (0, 1), (), seam.all_cols, seam.offset)
    assert rows.J.shape == (2, 2)
    assert licq_rank(rows.J) == 1 < rows.J.shape[0]
    assert tangent_projector(rows.J, np.ones(2)) is None
    # a projection onto the two floors there is reported, not silently made
    pr = seam.proj.project(np.array([0.5, 0.0503]), (0, 1), (), seam.all_cols)
    assert not pr.converged
    assert pr.reason == "licq"


def test_same_surface_listed_twice(point2d: StratifiedSpace) -> None:
    scene: Scene = point2d.scene
    floor = scene.pairs[0]
    geo = Geometry(scene.model, [floor, floor], cutoff=scene.planner.cutoff)
    proj = Projector(
        geo,
        [floor, floor],
        contact_tol=point2d.contact_tol,
        offset=point2d.offset,
        lower=point2d.lower,
        upper=point2d.upper,
        winv=np.ones(2),
    )
    cols = np.arange(2)
    q = np.array([0.3, 0.0503])
    proj.evaluate(q)
    rows = stack_rows(geo, (0, 1), (), cols, point2d.offset)
    np.testing.assert_array_equal(rows.J[0], rows.J[1])
    assert licq_rank(rows.J) == 1
    assert tangent_projector(rows.J, np.ones(2)) is None
    pr = proj.project(q, (0,), (), cols)  # the twin joins the set on the way: relabelled
    assert not pr.converged and pr.reason == "licq" and pr.active == (0, 1)


def test_tangent_projector_none_when_licq_rank_is_deficient() -> None:
    J = np.array([[2e-8, 1.0], [0.0, 1.0]])  # the seam just past x = 0.5 (see below)
    assert licq_rank(J) == 1
    assert tangent_projector(J, np.ones(2)) is None


def test_seam_just_past_the_edge_is_reported(seam: StratifiedSpace) -> None:
    q = np.array([0.5 + 1e-9, 0.05 + seam.offset])
    active_at(seam, q)
    rows = stack_rows(seam.geo, (0, 1), (), seam.all_cols, seam.offset)
    assert licq_rank(rows.J) < 2
    P = tangent_projector(rows.J, np.ones(2))
    assert P is None or np.allclose(P @ P, P, atol=1e-9)


# ------------------------------------------------------------------- tangent projector
def _check_projector(J: np.ndarray, winv: np.ndarray) -> None:
    P = tangent_projector(J, winv)
    assert P is not None
    c = J.shape[1]
    scale = max(1.0, float(np.abs(J).max()))
    np.testing.assert_allclose(J @ P, 0.0, atol=1e-10 * scale)
    np.testing.assert_allclose(P @ P, P, atol=1e-10)
    # W-orthogonal: P W^-1 is symmetric, so the correction is the least W-norm one
    PW = P * winv
    np.testing.assert_allclose(PW, PW.T, atol=1e-10)
    assert round(float(np.trace(P))) == c - licq_rank(J)
    # a vector already in ker J is left alone
    v = P @ np.random.default_rng(0).normal(size=c)
    np.testing.assert_allclose(P @ v, v, atol=1e-10)


def test_tangent_projector_random_full_rank() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        c = int(rng.integers(2, 9))
        k = int(rng.integers(1, c))
        _check_projector(rng.normal(size=(k, c)), rng.uniform(0.05, 1.0, c))


def test_tangent_projector_on_real_rows(fingers: StratifiedSpace) -> None:
    space = fingers
    st = _touching(space, np.random.default_rng(5))
    space.proj.evaluate(st.q)
    cols = space.all_cols
    winv = 1.0 / space.weights[cols]
    for anchors in ((), st.anchors):
        rows = stack_rows(space.geo, st.active, anchors, cols, space.offset)
        _check_projector(rows.J, winv)


def test_tangent_projector_without_rows_is_identity() -> None:
    P = tangent_projector(np.zeros((0, 3)), np.ones(3))
    np.testing.assert_array_equal(P, np.eye(3))
    assert licq_rank(np.zeros((0, 3))) == 0


def test_state_anchor_of() -> None:
    a = Anchor(2, np.zeros(3), np.ones(3))
    s = State(np.zeros(2), (0, 2), (a,))
    assert s.anchor_of(2) is a
    assert s.anchor_of(0) is None
