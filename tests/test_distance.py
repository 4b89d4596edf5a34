"""Tests of signed distances and their gradients (stratcli.distance.Geometry).

Every gradient is checked against central finite differences taken with
`mujoco.mj_integratePos` (never by adding to qpos, so the ball joint is perturbed on its
manifold), on seeded random configurations, for hinge, slide and ball joints, in and out
of penetration.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from stratcli.distance import Geometry
from stratcli.faces import box_faces, face_mask
from stratcli.scene import PairSpec

TASKS = Path(__file__).resolve().parent.parent / "tasks"

# A table (box, top face at z = 0); a two-link hinge arm with a sphere tip; a slide pusher
# (x, z slides and a hinge about a tilted axis) carrying a tilted capsule; a cube on a
# ball joint whose box is offset from the joint. Only the tip, the capsule and the cube's
# box collide; the arm's first link is visual.
ARM_XML = """
<mujoco model="distance">
  <compiler angle="radian"/>
  <worldbody>
    <body name="table" pos="0 0 -0.05">
      <geom name="table" type="box" size="0.5 0.5 0.05"/>
    </body>
    <body name="link1" pos="-0.3 0 0.3">
      <joint name="h1" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" contype="0" conaffinity="0"/>
      <body name="link2" pos="0.2 0 0">
        <joint name="h2" type="hinge" axis="0 1 0"/>
        <geom name="tip" type="sphere" pos="0.15 0 0" size="0.02"/>
      </body>
    </body>
    <body name="pusher" pos="0.2 0.2 0.05">
      <joint name="px" type="slide" axis="1 0 0"/>
      <joint name="pz" type="slide" axis="0 0 1"/>
      <joint name="pyaw" type="hinge" axis="0 1 1"/>
      <geom name="cap" type="capsule" size="0.015 0.04" euler="0.3 0.5 0"/>
    </body>
    <body name="cube" pos="0.2 -0.2 0.07">
      <joint name="ball" type="ball"/>
      <geom name="cube" type="box" size="0.04 0.05 0.06" pos="0.01 0.02 0"/>
    </body>
  </worldbody>
</mujoco>
"""

# A small convex mesh (an irregular octahedron) on a slide + ball joint, beside a tilted
# box on a slide.
MESH_XML = """
<mujoco model="mesh_distance">
  <compiler angle="radian"/>
  <asset>
    <mesh name="gem" vertex="0.04 0 0  -0.04 0 0  0 0.03 0  0 -0.03 0  0 0 0.05  0 0 -0.05
                             0.02 0.02 0.02"/>
  </asset>
  <worldbody>
    <body name="post" pos="0.09 0 0">
      <joint name="post_y" type="slide" axis="0 1 0"/>
      <geom name="post" type="box" size="0.02 0.03 0.04" euler="0.2 0.3 0.4"/>
    </body>
    <body name="gem" pos="0 0 0">
      <joint name="gem_x" type="slide" axis="1 0 0"/>
      <joint name="gem_ball" type="ball"/>
      <geom name="gem" type="mesh" mesh="gem" pos="0.01 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""

# A point robot (sphere on x, y slides) above a large box whose top face is at y = 0, and
# a plane far away (planes have no bounding sphere: always queried).
POINT_XML = """
<mujoco model="point">
  <worldbody>
    <body name="floor" pos="0.5 -0.1 0">
      <geom name="floor" type="box" size="0.8 0.1 0.1"/>
    </body>
    <body name="far" pos="5 5 0">
      <geom name="far" type="box" size="0.1 0.1 0.1"/>
    </body>
    <body name="ground" pos="0 0 -3">
      <geom name="ground" type="plane" size="1 1 0.01"/>
    </body>
    <body name="robot">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="robot" type="sphere" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""

H = 1e-6  # finite-difference step in tangent coordinates [m or rad]
TOL = 1e-6  # primitives: |analytic - central difference| (observed ~1e-10)
# meshes (convex hulls, GJK): a looser tolerance (observed ~1e-10 here; the notes report
# differences up to ~1e-2 near mesh edges and vertices)
MESH_TOL = 1e-4


def pair_spec(model: mujoco.MjModel, body1: str, body2: str, **kw: object) -> PairSpec:
    """A contact PairSpec over the collision geoms of two bodies."""
    ids = []
    geoms = []
    for name in (body1, body2):
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        assert b >= 0, name
        ids.append(b)
        geoms.append(
            tuple(
                int(g)
                for g in np.flatnonzero(model.geom_bodyid == b)
                if model.geom_contype[g] or model.geom_conaffinity[g]
            )
        )
    names = tuple(
        tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in gs) for gs in geoms
    )
    return PairSpec(
        name=f"{body1}/{body2}",
        body1=body1,
        body2=body2,
        body1_id=ids[0],
        body2_id=ids[1],
        geoms1=names[0],
        geoms2=names[1],
        geom_ids1=geoms[0],
        geom_ids2=geoms[1],
        contact=kw.pop("contact", True),  # type: ignore[arg-type]
        **kw,  # type: ignore[arg-type]
    )


def phi_at(geo: Geometry, q: np.ndarray) -> np.ndarray:
    geo.set_qpos(q)
    return geo.evaluate().copy()


def central_difference(geo: Geometry, q: np.ndarray, h: float = H) -> np.ndarray:
    """(npairs, nv) central differences of phi, perturbing along each tangent direction."""
    m = geo.model
    out = np.zeros((geo.npairs, m.nv))
    for k in range(m.nv):
        e = np.zeros(m.nv)
        e[k] = h
        qp = q.copy()
        mujoco.mj_integratePos(m, qp, e, 1.0)
        qm = q.copy()
        mujoco.mj_integratePos(m, qm, -e, 1.0)
        out[:, k] = (phi_at(geo, qp) - phi_at(geo, qm)) / (2 * h)
    return out


def gradients_at(geo: Geometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    phi = phi_at(geo, q)
    G = np.array([geo.gradient(i) for i in range(geo.npairs)])
    return phi, G


def random_q(model: mujoco.MjModel, rng: np.random.Generator, scale: np.ndarray) -> np.ndarray:
    q = model.qpos0.copy()
    mujoco.mj_integratePos(model, q, rng.uniform(-1.0, 1.0, model.nv) * scale, 1.0)
    return q


# ------------------------------------------------------------------------------ fixtures
ARM_PAIRS = [
    ("link2", "table"),  # sphere-box, hinge arm
    ("pusher", "table"),  # capsule-box, slides + hinge
    ("cube", "table"),  # box-box, ball joint
    ("link2", "cube"),  # sphere-box, both moving (hinges against a ball)
    ("pusher", "cube"),  # capsule-box, both moving (slides against a ball)
]
# tangent scale of the random configurations: h1, h2 [rad], px, pz [m], pyaw [rad], ball [rad]
ARM_SCALE = np.array([1.0, 1.0, 0.1, 0.1, 1.0, 1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def arm() -> Geometry:
    m = mujoco.MjModel.from_xml_string(ARM_XML)
    return Geometry(m, [pair_spec(m, a, b) for a, b in ARM_PAIRS], cutoff=10.0)


@pytest.fixture(scope="module")
def point_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(POINT_XML)


# ------------------------------------------------------------------ gradients of primitives
@pytest.mark.parametrize("pair", range(len(ARM_PAIRS)), ids=[f"{a}-{b}" for a, b in ARM_PAIRS])
def test_gradient_matches_central_differences(arm: Geometry, pair: int) -> None:
    rng = np.random.default_rng(100 + pair)
    signs = set()
    for _ in range(25):
        q = random_q(arm.model, rng, ARM_SCALE)
        phi, G = gradients_at(arm, q)
        FD = central_difference(arm, q)
        signs.add(bool(phi[pair] > 0))
        np.testing.assert_allclose(G[pair], FD[pair], rtol=0, atol=TOL, err_msg=f"q={q}")
    assert True in signs  # at least apart configurations were sampled


def test_random_samples_cover_penetration(arm: Geometry) -> None:
    """The seeded samples above include penetrating configurations for the slide pusher."""
    rng = np.random.default_rng(101)
    phis = [phi_at(arm, random_q(arm.model, rng, ARM_SCALE))[1] for _ in range(25)]
    assert min(phis) < -0.01 and max(phis) > 0.01


def _lowest_point_gap(geo: Geometry, geom: int) -> float:
    """Signed height above the table top (z = 0) of a geom's lowest point [m]."""
    m, d = geo.model, geo.data
    t = m.geom_type[geom]
    c = d.geom_xpos[geom]
    R = d.geom_xmat[geom].reshape(3, 3)
    size = m.geom_size[geom]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(c[2] - size[0])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        ends = [c + s * size[1] * R[:, 2] for s in (-1.0, 1.0)]
        return float(min(e[2] for e in ends) - size[0])
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        corners = [
            c + R @ (np.array([sx, sy, sz]) * size)
            for sx in (-1, 1)
            for sy in (-1, 1)
            for sz in (-1, 1)
        ]
        return float(min(v[2] for v in corners))
    raise AssertionError(t)


# the coordinates that lower each body onto the table: the hinges, the z slide, the ball
LIFT = {0: [0, 1], 1: [3], 2: [5, 6, 7]}


@pytest.mark.parametrize("pair,depth", [(0, 0.01), (1, 0.008), (2, 0.012), (0, -0.03), (1, -0.02)])
def test_penetration_sign_and_normal(arm: Geometry, pair: int, depth: float) -> None:
    """phi = signed height of the lowest point, negative in penetration; normal -z."""
    m = arm.model
    geom = arm.g1[arm.starts[pair]]
    lift = np.zeros(m.nv, dtype=bool)
    lift[LIFT[pair]] = True
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = random_q(m, rng, ARM_SCALE)
        # move the moving body down (or up) until its lowest point sits at -depth
        for _ in range(50):
            arm.set_qpos(q)
            gap = _lowest_point_gap(arm, geom)
            if abs(gap + depth) < 1e-12:
                break
            arm.evaluate()
            g = np.where(lift, arm.gradient(pair), 0.0)
            q = arm.integrate(q, -(gap + depth) * g / (g @ g))
        arm.set_qpos(q)
        gap = _lowest_point_gap(arm, geom)
        phi = arm.evaluate()[pair]
        assert phi == pytest.approx(gap, abs=1e-9)
        assert np.sign(phi) == -np.sign(depth)
        p1, p2, n = arm.witness(pair)
        # from the moving body (body1) into the table (body2): straight down, both signs
        np.testing.assert_allclose(n, [0.0, 0.0, -1.0], atol=1e-9)
        assert abs(np.linalg.norm(p2 - p1)) == pytest.approx(abs(phi), abs=1e-9)
        np.testing.assert_allclose(arm.gradient(pair), central_difference(arm, q)[pair], atol=TOL)


def test_slide_gradient_is_the_normal(arm: Geometry) -> None:
    """Raising the pusher by its z slide opens its gap to the table at unit rate."""
    q = arm.model.qpos0.copy()
    for pz in (0.1, -0.04):  # apart, then penetrating
        q[3] = pz
        arm.set_qpos(q)
        arm.evaluate()
        g = arm.gradient(1)
        assert g[3] == pytest.approx(1.0, abs=1e-12)
        assert g[2] == pytest.approx(0.0, abs=1e-12)


def test_gradient_of_body2_side_enters_with_opposite_sign(arm: Geometry) -> None:
    """phi(b1, b2) and phi(b2, b1) agree and so do their gradients (n flips with the order)."""
    m = arm.model
    swapped = Geometry(m, [pair_spec(m, "cube", "link2")], cutoff=10.0)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = random_q(m, rng, ARM_SCALE)
        phi, G = gradients_at(arm, q)
        phi_s, G_s = gradients_at(swapped, q)
        assert phi_s[0] == pytest.approx(phi[3], abs=1e-12)
        np.testing.assert_allclose(G_s[0], G[3], atol=1e-9)


def test_distances_without_jacobians_are_the_same(arm: Geometry) -> None:
    # a geometry for distances only (the object's path alone) skips what Jacobians need
    m = arm.model
    bare = Geometry(m, [pair_spec(m, a, b) for a, b in ARM_PAIRS], cutoff=10.0, jacobians=False)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = random_q(m, rng, ARM_SCALE)
        arm.set_qpos(q)
        bare.set_qpos(q)
        assert np.array_equal(bare.evaluate(), arm.evaluate())
        assert bare.min_gap(q) == arm.min_gap(q)


# ------------------------------------------------------------------------------ mesh case
def test_mesh_gradient_matches_central_differences() -> None:
    m = mujoco.MjModel.from_xml_string(MESH_XML)
    assert m.geom_type[1] == mujoco.mjtGeom.mjGEOM_MESH
    geo = Geometry(m, [pair_spec(m, "gem", "post")], cutoff=10.0)
    rng = np.random.default_rng(11)
    scale = np.array([0.02, 0.04, 3.0, 3.0, 3.0])  # post_y, gem_x [m], gem_ball [rad]
    phis = []
    for _ in range(40):
        q = random_q(m, rng, scale)
        phi, G = gradients_at(geo, q)
        phis.append(phi[0])
        np.testing.assert_allclose(G[0], central_difference(geo, q)[0], atol=MESH_TOL)
    assert min(phis) < 0 < max(phis)


# ------------------------------------------------------------------------------- cut-off
def test_pairs_beyond_the_cutoff_are_not_queried(point_model: mujoco.MjModel) -> None:
    m = point_model
    geo = Geometry(m, [pair_spec(m, "robot", "far"), pair_spec(m, "robot", "floor")], cutoff=0.1)
    q = np.array([0.3, 0.08])  # floor gap 0.03, far box ~6.8 m away
    geo.set_qpos(q)
    before = geo.queries
    phi = geo.evaluate()
    assert geo.queries - before == 1  # the floor only
    assert phi[0] >= 0.1
    assert phi[1] == pytest.approx(0.03, abs=1e-9)
    # nothing near: no query at all
    geo.set_qpos(np.array([3.0, 3.0]))
    before = geo.queries
    phi = geo.evaluate()
    assert geo.queries == before
    assert np.all(phi >= 0.1)


def test_plane_pairs_are_always_queried(point_model: mujoco.MjModel) -> None:
    m = point_model
    geo = Geometry(m, [pair_spec(m, "robot", "ground")], cutoff=0.1)
    geo.set_qpos(np.array([0.0, 0.0]))
    before = geo.queries
    phi = geo.evaluate()
    assert geo.queries - before == 1
    assert phi[0] >= 0.1  # 3 m away: reported at the cut-off


def test_far_pair_reports_at_least_the_cutoff(point_model: mujoco.MjModel) -> None:
    """Bounding spheres overlap (the floor is long), but the gap is beyond the cut-off:
    the box bound (sphere to box) sees it without a query."""
    m = point_model
    geo = Geometry(m, [pair_spec(m, "robot", "floor")], cutoff=0.1)
    geo.set_qpos(np.array([0.3, 0.2]))  # true gap 0.15
    before = geo.queries
    phi = geo.evaluate()
    assert geo.queries - before == 0
    assert 0.1 <= phi[0] <= 0.15 + 1e-12
    geo.set_qpos(np.array([0.3, 0.12]))  # true gap 0.07: within the cut-off, queried
    phi = geo.evaluate()
    assert geo.queries - before == 1
    assert phi[0] == pytest.approx(0.07, abs=1e-9)


def test_box_bound_never_exceeds_the_distance(point_model: mujoco.MjModel) -> None:
    """Unqueried pairs report a lower bound: never above the true gap, wherever they are."""
    m = point_model
    pairs = [pair_spec(m, "robot", "floor"), pair_spec(m, "robot", "far")]
    geo = Geometry(m, pairs, cutoff=0.02)
    ref = Geometry(m, pairs, cutoff=100.0)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.uniform(-2.0, 2.0, size=m.nq)
        lb, true = phi_at(geo, q), phi_at(ref, q)
        assert np.all(lb <= true + 1e-12)


def test_cutoff_witness_of_unqueried_pair_is_queried_on_demand(point_model: mujoco.MjModel) -> None:
    m = point_model
    geo = Geometry(m, [pair_spec(m, "robot", "far")], cutoff=0.1)
    q = np.array([0.0, 0.0])
    geo.set_qpos(q)
    geo.evaluate()
    assert not geo.queried.any()
    p1, p2, n = geo.witness(0)
    ref = Geometry(m, [pair_spec(m, "robot", "far")], cutoff=100.0)
    true_phi = phi_at(ref, q)[0]
    assert np.linalg.norm(p2 - p1) == pytest.approx(true_phi, rel=1e-9)
    np.testing.assert_allclose(geo.gradient(0), central_difference(ref, q)[0], atol=TOL)


def test_gradient_beyond_cutoff_of_a_queried_pair(point_model: mujoco.MjModel) -> None:
    m = point_model
    geo = Geometry(m, [pair_spec(m, "robot", "floor")], cutoff=0.1)
    q = np.array([0.3, 0.2])  # gap 0.15 > cut-off, bounding spheres overlap
    geo.set_qpos(q)
    geo.evaluate()
    np.testing.assert_allclose(geo.gradient(0), [0.0, 1.0], atol=TOL)


def test_gradient_at_exact_touch_on_a_fresh_geometry(point_model: mujoco.MjModel) -> None:
    m = point_model
    geo = Geometry(m, [pair_spec(m, "robot", "floor")], cutoff=0.1)
    geo.set_qpos(np.array([0.3, 0.05]))  # sphere of radius 0.05 resting on y = 0
    assert abs(geo.evaluate()[0]) < 1e-12
    np.testing.assert_allclose(geo.gradient(0), [0.0, 1.0], atol=TOL)


# ----------------------------------------------------------------------- coordinates
def test_integrate_and_difference_are_inverse(arm: Geometry) -> None:
    rng = np.random.default_rng(5)
    for _ in range(10):
        q1 = random_q(arm.model, rng, ARM_SCALE)
        dq = rng.normal(size=arm.model.nv) * 0.3
        q2 = arm.integrate(q1, dq)
        np.testing.assert_allclose(arm.difference(q1, q2), dq, atol=1e-10)
        assert q2 is not q1


# ------------------------------------------------------------------------------- memo
def test_same_configuration_is_evaluated_once(point_model: mujoco.MjModel) -> None:
    m = point_model
    geo = Geometry(m, [pair_spec(m, "robot", "floor")], cutoff=0.1)
    geo.set_qpos(np.array([0.3, 0.08]))
    first = geo.evaluate().copy()
    before = geo.queries
    geo.set_qpos(np.array([0.3, 0.08]))  # the same configuration again: nothing to do
    assert np.array_equal(geo.evaluate(), first)
    assert geo.queries == before
    geo.set_qpos(np.array([0.3, 0.06]))  # a new one is placed and queried
    assert geo.evaluate()[0] == pytest.approx(0.01, abs=1e-9)
    assert geo.queries == before + 1


# Two "hands" of five boxes each on planar joints, and a plate: every body pair has many
# geom pairs, so `Geometry` bounds body pairs by a sphere before their geom pairs.
CLUSTER_XML = """
<mujoco model="clusters">
  <worldbody>
    <body name="plate" pos="0 0 -0.02">
      <geom type="box" size="0.3 0.3 0.01"/>
      <geom type="box" size="0.05 0.05 0.05" pos="0.2 0.2 0.05"/>
    </body>
    <body name="a">
      <joint name="ax" type="slide" axis="1 0 0"/>
      <joint name="ay" type="slide" axis="0 1 0"/>
      <joint name="ayaw" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.01 0.02 0.01" pos="0.03 0 0.02"/>
      <geom type="box" size="0.02 0.01 0.01" pos="-0.03 0.01 0.02" euler="0 0 0.4"/>
      <geom type="box" size="0.01 0.01 0.03" pos="0 0.03 0.04"/>
      <geom type="box" size="0.015 0.01 0.01" pos="0 -0.03 0.02"/>
      <geom type="capsule" size="0.01 0.02" pos="0.02 0.02 0.03"/>
    </body>
    <body name="b" pos="0.15 0 0">
      <joint name="bx" type="slide" axis="1 0 0"/>
      <joint name="byaw" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.02 0.02 0.01" pos="0.02 0 0.02"/>
      <geom type="box" size="0.01 0.03 0.01" pos="-0.02 0 0.02" euler="0 0 0.7"/>
      <geom type="sphere" size="0.015" pos="0 0.03 0.03"/>
      <geom type="box" size="0.01 0.01 0.02" pos="0 -0.03 0.03"/>
      <geom type="box" size="0.02 0.01 0.01" pos="0.01 0.01 0.05"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def clusters() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(CLUSTER_XML)


def _cluster_pairs(m: mujoco.MjModel) -> list[PairSpec]:
    return [
        pair_spec(m, "a", "b"),
        pair_spec(m, "a", "plate", contact=False),
        pair_spec(m, "b", "plate", contact=False),
    ]


def test_body_pair_bounds_never_exceed_the_distance(clusters: mujoco.MjModel) -> None:
    """With many geom pairs per body pair, body pairs are bounded first: every phi is
    still a lower bound, exact within the cut-off, and far body pairs are not queried."""
    m = clusters
    pairs = _cluster_pairs(m)
    geo = Geometry(m, pairs, cutoff=0.02, apart_cutoff=0.01)
    ref = Geometry(m, pairs, cutoff=100.0)
    assert geo._cull and ref._cull
    rng = np.random.default_rng(5)
    culled = 0
    for _ in range(300):
        q = rng.uniform([-0.3, -0.3, -3.0, -0.4, -3.0], [0.3, 0.3, 3.0, 0.3, 3.0])
        before = geo.queries
        lb, true = phi_at(geo, q), phi_at(ref, q)
        assert np.all(lb <= true + 1e-12)
        within = true < geo.pair_cutoff
        np.testing.assert_allclose(lb[within], true[within], atol=1e-12)
        culled += geo.queries - before < len(geo.g1)
    assert culled > 100  # most configurations query only some of the 35 geom pairs


def test_a_configuration_evaluated_before_is_answered_as_fresh(clusters: mujoco.MjModel) -> None:
    """The memo of past evaluations answers a configuration met again (not one of the last
    two) exactly as a fresh geometry evaluates it: phi, the lower bounds of the geom pairs
    not queried, witness points and gradients, and it does not count as an evaluation."""
    m = clusters
    pairs = _cluster_pairs(m)
    rng = np.random.default_rng(11)
    qs = []
    for _ in range(6):
        qs.append(rng.uniform([-0.1, -0.1, -1.0, -0.1, -1.0], [0.1, 0.1, 1.0, 0.1, 1.0]))
    geo = Geometry(m, pairs, cutoff=0.05, apart_cutoff=0.02)
    for q in qs:
        geo.set_qpos(q)
        geo.evaluate()
        geo.gradient(0)  # a witness query may fill in geom pairs beyond the cut-off
    counted = geo.evaluations
    for q in qs[:4]:  # each older than the two configurations the geometry keeps
        fresh = Geometry(m, pairs, cutoff=0.05, apart_cutoff=0.02)
        fresh.set_qpos(q)
        want = fresh.evaluate().copy()
        geo.set_qpos(q)
        assert np.array_equal(geo.evaluate(), want)
        assert np.array_equal(geo.phi_gp, fresh.phi_gp)
        assert np.array_equal(geo.queried, fresh.queried)
        for i in range(len(pairs)):
            for a, b in zip(geo.witness(i), fresh.witness(i), strict=True):
                assert np.array_equal(a, b)
            assert np.array_equal(geo.gradient(i), fresh.gradient(i))
    assert geo.evaluations == counted


def test_apart_pairs_are_queried_only_within_their_cutoff(clusters: mujoco.MjModel) -> None:
    m = clusters
    pairs = _cluster_pairs(m)
    geo = Geometry(m, pairs, cutoff=0.05, apart_cutoff=0.002)
    every = Geometry(m, pairs, cutoff=0.05)
    np.testing.assert_allclose(geo.pair_cutoff, [0.05, 0.002, 0.002])
    np.testing.assert_allclose(every.pair_cutoff, [0.05, 0.05, 0.05])
    q = np.array([-0.1, -0.1, 0.0, 0.1, 0.0])  # both hands 1-2 cm above the plate
    true = phi_at(Geometry(m, pairs, cutoff=100.0), q)
    for g in (geo, every):
        g.set_qpos(q)
        g.evaluate()
    # hand a against the plate (apart): every geom pair's bound is between 2 mm and 5 cm
    k = slice(int(geo.starts[1]), int(geo.ends[1]))
    assert every.queried[k].any()
    assert not geo.queried[k].any()
    assert 0.002 <= geo.phi[1] <= true[1]
    assert geo.phi[0] <= true[0]


def test_witness_beyond_the_cutoff_is_the_nearest_geom_pair(clusters: mujoco.MjModel) -> None:
    m = clusters
    pairs = _cluster_pairs(m)
    geo = Geometry(m, pairs, cutoff=0.005)
    ref = Geometry(m, pairs, cutoff=100.0)
    q = np.array([-0.2, 0.0, 0.5, 0.2, -0.3])  # the hands about 20 cm apart
    true = phi_at(ref, q)[0]
    geo.set_qpos(q)
    assert geo.evaluate()[0] < true - 0.01  # a body-sphere bound, far below the gap
    p1, p2, _n = geo.witness(0)
    assert np.linalg.norm(p2 - p1) == pytest.approx(true, rel=1e-9)
    assert geo.phi[0] == pytest.approx(true, rel=1e-9)


def test_min_gap_is_the_smallest_distance_capped_at_the_cutoff(clusters: mujoco.MjModel) -> None:
    """`min_gap` (the guide's clearance) queries every geom pair without bounds: the
    smallest true distance where it is below the cut-off, the cut-off itself above."""
    m = clusters
    pairs = _cluster_pairs(m)[:1]  # the two hands (against the plate they are always near)
    geo = Geometry(m, pairs, cutoff=0.02)
    ref = Geometry(m, pairs, cutoff=100.0)
    rng = np.random.default_rng(11)
    below = 0
    for _ in range(200):
        q = rng.uniform([-0.3, -0.3, -3.0, -0.4, -3.0], [0.3, 0.3, 3.0, 0.3, 3.0])
        true = float(np.min(phi_at(ref, q)))
        gap = geo.min_gap(q)
        assert gap == pytest.approx(min(true, 0.02), abs=1e-12)
        below += true < 0.02
    assert 10 < below < 190  # both sides of the cut-off were seen


def test_box_faces_of_a_t_share_the_planes_its_boxes_share() -> None:
    """The T-block's bar and stem: 12 faces, 10 planes (top and bottom are one each); a
    point on a face lies on its plane alone, on an edge on two, at a corner on three."""
    m = mujoco.MjModel.from_xml_path(str(TASKS / "tblock.xml"))
    body = m.body("tblock").id
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body]
    faces = box_faces(m, geoms)
    assert faces is not None and faces.planes == 10
    bits = lambda x, y, z: bin(face_mask(faces, np.array([x, y, z]), 1e-3)).count("1")  # noqa: E731
    # bar: 0.1 x 0.025 x 0.02 about (0, 0.05); stem: 0.025 x 0.075 x 0.02 about (0, -0.05)
    assert bits(0.0, 0.075, 0.0) == 1  # the bar's far face
    assert bits(0.1, 0.075, 0.0) == 2  # its far edge
    assert bits(0.1, 0.075, 0.02) == 3  # a corner
    assert bits(0.05, 0.025, 0.0) == 1  # the bar's underside, beside the stem
    # the inner corner: the underside, the stem's side and the stem's end under the bar
    # (a face inside the T, which a contact reaches only at its edges)
    assert bits(0.025, 0.025, 0.0) == 3
    assert bits(0.0, 0.0, 0.02) == 1  # the top, above the seam of the two boxes
    assert bits(0.0, 0.0, 0.0) == 0  # inside
    assert face_mask(faces, np.array([0.0, 0.075, 0.0]), 1e-3) != face_mask(
        faces, np.array([0.1, 0.05, 0.0]), 1e-3
    )
    assert box_faces(m, []) is None


def test_a_sweep_places_the_configurations_integrate_gives(
    arm: Geometry, point_model: mujoco.MjModel
) -> None:
    # hinges and slides go by q0 + t dq, a ball joint through mj_integratePos: both must
    # answer what a query at `integrate(q0, t dq)` answers, to the bit
    m = point_model
    point = Geometry(m, [pair_spec(m, "robot", "floor")], cutoff=10.0)
    rng = np.random.default_rng(3)
    for geo, scale in ((arm, ARM_SCALE), (point, np.array([0.3, 0.3]))):
        q0 = random_q(geo.model, rng, scale)
        dq = rng.uniform(-1.0, 1.0, geo.model.nv) * scale
        gps = list(range(len(geo.g1)))
        gaps = geo.sweeper(q0, dq)
        for t in (0.0, 0.25, 0.5, 0.875, 1.0):
            assert gaps(t, gps) == geo.geom_gaps_list(geo.integrate(q0, t * dq), gps)
    assert point._linear and not arm._linear
