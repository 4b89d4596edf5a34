"""G of `stratcli.turn_growth` for saved plans: how far their one-point pushes can amplify
an error in the object's turn (`strat simulate` reports it too, after a replay).

    python tools/turn_growth.py PLAN [PLAN ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from stratcli.plan import load_plan, plan_model_path
from stratcli.simulate import _Replay, physics_of
from stratcli.turn_growth import turn_growth

if __name__ == "__main__":
    for arg in sys.argv[1:]:
        plan = load_plan(arg)
        runner = _Replay(plan, plan_model_path(plan, Path(arg)), physics_of(plan, Path(arg)))
        pairs = {r.name: runner._pair_geoms(runner.dyn.m0, r) for r in plan.pairs if r.contact}
        g = turn_growth(plan, runner.dyn, pairs)
        print(f"{arg}: G = {g:.2f}, e^G = {np.exp(g):.3g}")
