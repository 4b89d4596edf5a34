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

if __name__ == "__main__":
    for arg in sys.argv[1:]:
        plan = load_plan(arg)
        runner = _Replay(plan, plan_model_path(plan, Path(arg)), physics_of(plan, Path(arg)))
        g = runner._turn_growth()
        if g is None:
            print(f"{arg}: its object is on a pivot, so it has no G")
        else:
            print(f"{arg}: G = {g:.2f}, e^G = {np.exp(g):.3g}")
