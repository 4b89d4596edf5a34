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
machine and for every task: place a configuration, evaluate the signed distances
(`Geometry.evaluate`), take a gradient and a least-squares step. Its model is built here,
so it needs no task file and no Menagerie.
"""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np

from stratcli.distance import Geometry
from stratcli.scene import PairSpec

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


def _pairs(model: mujoco.MjModel) -> list[PairSpec]:
    def body(name: str) -> tuple[int, tuple[int, ...]]:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        return b, tuple(int(g) for g in np.flatnonzero(model.geom_bodyid == b))

    out = []
    for n1, n2, contact in (
        ("hand", "block", True),
        ("arm", "block", True),
        ("hand", "table", False),
    ):
        (b1, g1), (b2, g2) = body(n1), body(n2)
        out.append(PairSpec(f"{n1}/{n2}", n1, n2, b1, b2, (), (), g1, g2, contact))
    return out


def reference_time(steps: int = 400, repeats: int = 3) -> float:
    """Median wall time [s] over `repeats` runs of the fixed workload (`steps` steps)."""
    model = mujoco.MjModel.from_xml_string(_XML)
    geo = Geometry(model, _pairs(model), cutoff=0.1)
    t = np.linspace(0.0, 1.0, steps)
    path = np.stack([0.4 - 0.8 * t, 0.6 * np.sin(6.0 * t), 0.3 * np.cos(4.0 * t)], axis=1)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for q in path:
            geo.set_qpos(q)
            geo.evaluate()
            J = np.array([geo.gradient(i) for i in range(geo.npairs)])
            np.linalg.lstsq(J @ J.T + 1e-9 * np.eye(len(J)), geo.phi, rcond=None)
        times.append(time.perf_counter() - t0)
        geo.set_qpos(np.zeros(model.nq))  # so the next repeat places every pose again
    return float(statistics.median(times))
