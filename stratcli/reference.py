"""A fixed reference workload that measures how fast this machine runs the planner's kind
of work right now, so that benches run at different times can be compared.

The machine's speed drifts: the same trees (same seeds, same node counts) planned 1.13 to
1.5 times longer in one bench than in another an hour or a day apart. Every trial of
`strat bench` therefore times this workload in its own worker just before it plans, and
records it (`reference_s`). A planning time over its trial's reference time is an index
that compares benches better than the time alone, not an exact correction: the workload
is small and brief, and a task whose distance queries touch much more memory (the LEAP
hand's) can slow down more than it does.

The workload is the planner's inner loop on a small fixed model, the same on every
machine and for every task: place a configuration, evaluate the signed distances, take
a gradient and a least-squares step. Its model is built here, so it needs no task file
and no Menagerie. It is the planner's code frozen as it was at 915f365 (`Geometry` then:
bounds by fancy indexing, one query per geom pair within the cut-off), written out here
and not imported: when `Geometry` became faster (a quarter of its numpy calls' cost went
with `take`), the workload that called it became 17 % faster with it, and the index
would have hidden the planner's gain. So it measures the machine, not this code.
"""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np

__all__ = ["reference_time"]

_XML = """
<mujoco model="reference">
  <worldbody>
    <body name="table" pos="0 0 -0.05"><geom type="box" size="0.5 0.5 0.05"/></body>
    <body name="block" pos="0.1 0 0.03">
      <geom type="box" size="0.05 0.02 0.03"/>
      <geom type="box" size="0.02 0.06 0.03" pos="0 0.06 0"/>
    </body>
    <body name="arm" pos="-0.3 0 0.2">
      <joint name="h1" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02"/>
      <body name="hand" pos="0.2 0 0">
        <joint name="h2" type="hinge" axis="0 1 0"/>
        <joint name="h3" type="hinge" axis="0 0 1"/>
        <geom type="box" size="0.03 0.02 0.02" pos="0.05 0 0"/>
        <geom type="sphere" size="0.015" pos="0.1 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _pairs(model: mujoco.MjModel) -> list[tuple[int, int, list[int], list[int], float]]:
    """(body1, body2, geoms1, geoms2, cut-off) of the workload's three pairs."""

    def body(name: str) -> tuple[int, list[int]]:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        return b, [int(g) for g in np.flatnonzero(model.geom_bodyid == b)]

    out = []
    for n1, n2 in (("hand", "block"), ("arm", "block"), ("hand", "table")):
        (b1, g1), (b2, g2) = body(n1), body(n2)
        out.append((b1, b2, g1, g2, 0.1))
    return out


class _Workload:
    """Signed distances and gradients of a few body pairs, as `Geometry` computed them at
    915f365 (frozen: the same calls, so the same cost on the same machine)."""

    def __init__(self, model: mujoco.MjModel):
        self.m, self.d = model, mujoco.MjData(model)
        pairs = _pairs(model)
        g1: list[int] = []
        g2: list[int] = []
        starts: list[int] = []
        for _b1, _b2, a, b, _cut in pairs:
            starts.append(len(g1))
            for x in a:
                for y in b:
                    g1.append(x)
                    g2.append(y)
        self.body1 = [p[0] for p in pairs]
        self.body2 = [p[1] for p in pairs]
        self.npairs = len(pairs)
        self.g1, self.g2 = np.array(g1), np.array(g2)
        self.g1_list, self.g2_list = g1, g2
        self.starts = np.array(starts)
        self.ends = np.append(self.starts[1:], len(g1))
        sizes = self.ends - self.starts
        self.cut_gp = np.repeat(np.array([p[4] for p in pairs]), sizes)
        self.cut_list = self.cut_gp.tolist()
        rb, gt = model.geom_rbound, model.geom_type
        self.rsum = rb[self.g1] + rb[self.g2]
        plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
        self.unbounded = (gt[self.g1] == plane) | (gt[self.g2] == plane)
        isbox = gt == int(mujoco.mjtGeom.mjGEOM_BOX)
        self.isbox = isbox[self.g1] | isbox[self.g2]
        self.box_of = np.where(isbox[self.g2], self.g2, self.g1)
        self.other_of = np.where(isbox[self.g2], self.g1, self.g2)
        ngp = len(g1)
        self.all = np.arange(ngp)
        self.phi_gp = np.full(ngp, np.inf)
        self.fromto = np.zeros((ngp, 6))
        self.rows = list(self.fromto)
        self.queried = np.zeros(ngp, dtype=bool)
        self.phi = np.full(self.npairs, np.inf)
        self.qpos: np.ndarray | None = None
        self.jac1 = np.zeros((3, model.nv))
        self.jac2 = np.zeros((3, model.nv))

    def place(self, q: np.ndarray) -> None:
        if self.qpos is not None and np.array_equal(q, self.qpos):
            return
        self.d.qpos[:] = q
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)
        self.qpos = self.d.qpos.copy()

    def evaluate(self) -> np.ndarray:
        m, d, phi_gp = self.m, self.d, self.phi_gp
        xpos = d.geom_xpos
        sub = self.all
        diff = xpos[self.g1[sub]] - xpos[self.g2[sub]]
        lb = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - self.rsum[sub]
        phi_gp[sub] = lb
        cand = sub[(lb < self.cut_gp[sub]) | self.unbounded[sub]]
        ks = cand[self.isbox[cand]]
        if len(ks):
            b, o = self.box_of[ks], self.other_of[ks]
            Rb = d.geom_xmat[b].reshape(-1, 3, 3)
            local = np.einsum("kji,kj->ki", Rb, xpos[o] - xpos[b])
            out = np.maximum(np.abs(local) - m.geom_size[b], 0.0)
            bound = np.sqrt(np.einsum("ij,ij->i", out, out)) - m.geom_rbound[o]
            phi_gp[ks] = np.maximum(phi_gp[ks], bound)
        near = cand[(phi_gp[cand] < self.cut_gp[cand]) | self.unbounded[cand]]
        self.queried[:] = False
        self.queried[near] = True
        idx = near.tolist()
        dist, g1, g2 = mujoco.mj_geomDistance, self.g1_list, self.g2_list
        cut, rows = self.cut_list, self.rows
        phi_gp[idx] = [dist(m, d, g1[k], g2[k], cut[k], rows[k]) for k in idx]
        self.phi[:] = np.minimum.reduceat(phi_gp, self.starts)
        return self.phi

    def gradient(self, i: int) -> np.ndarray:
        s, e = self.starts[i], self.ends[i]
        k = int(s + np.argmin(self.phi_gp[s:e]))
        if not self.queried[k] or self.phi_gp[k] >= self.cut_gp[k]:
            for j in range(int(s), int(e)):
                self.phi_gp[j] = mujoco.mj_geomDistance(
                    self.m, self.d, self.g1_list[j], self.g2_list[j], np.inf, self.rows[j]
                )
                self.queried[j] = True
            k = int(s + np.argmin(self.phi_gp[s:e]))
            self.phi[i] = self.phi_gp[k]
        p1, p2 = self.fromto[k, :3].copy(), self.fromto[k, 3:].copy()
        diff = p2 - p1
        nrm = float(np.sqrt(diff @ diff))
        n = (diff / nrm if self.phi_gp[k] >= 0 else -diff / nrm) if nrm > 1e-9 else diff
        mujoco.mj_jac(self.m, self.d, self.jac1, None, p1, self.body1[i])
        mujoco.mj_jac(self.m, self.d, self.jac2, None, p2, self.body2[i])
        return n @ (self.jac2 - self.jac1)


def reference_time(steps: int = 400, repeats: int = 3) -> float:
    """Median wall time [s] over `repeats` runs of the fixed workload (`steps` steps)."""
    model = mujoco.MjModel.from_xml_string(_XML)
    geo = _Workload(model)
    t = np.linspace(0.0, 1.0, steps)
    path = np.stack([0.4 - 0.8 * t, 0.6 * np.sin(6.0 * t), 0.3 * np.cos(4.0 * t)], axis=1)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for q in path:
            geo.place(q)
            geo.evaluate()
            J = np.array([geo.gradient(i) for i in range(geo.npairs)])
            np.linalg.lstsq(J @ J.T + 1e-9 * np.eye(len(J)), geo.phi, rcond=None)
        times.append(time.perf_counter() - t0)
        geo.place(np.zeros(model.nq))  # so the next repeat places every pose again
    return float(statistics.median(times))
