"""The search trees' fingerprint: what a refactor must leave exactly as it was.

For each shipped task and seeds 0-3: the status, node, evaluation, extension and restart
counts, the segments tried by move and end, and a hash of the returned path. Planned
without a time limit, so nothing in it depends on the machine's speed.

    python tools/trees.py            # print the fingerprint as JSON
    python tools/trees.py --write    # store it as tests/data/trees.json (tests/test_trees.py)
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from stratcli.scene import load_scene
from stratcli.solve import plan_scene

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("point2d", "planar_push", "tblock", "cube")
SEEDS = (0, 1, 2, 3)
STORE = ROOT / "tests" / "data" / "trees.json"


def fingerprint(task: str, seed: int) -> dict[str, object]:
    """One seed's tree, as counts and a hash of its path."""
    scene = load_scene(ROOT / "tasks" / f"{task}.yaml")
    result = plan_scene(scene, seed=seed, time_limit=1e9)
    st = result.stats
    h = hashlib.sha1()
    for wp in result.path:
        h.update(np.round(wp.state.q, 9).tobytes())
        h.update(repr((wp.state.active, wp.move, wp.state.faces)).encode())
        for a in wp.state.anchors:
            h.update(np.round(np.concatenate([a.local1, a.local2]), 9).tobytes())
    return {
        "status": result.status.value,
        "nodes": st.nodes,
        "evaluations": st.evaluations,
        "extensions": st.extensions,
        "restarts": st.restarts,
        "rejected_projections": st.rejected_projections,
        "moves": dict(sorted(st.moves.items())),
        "waypoints": len(result.path),
        "path": h.hexdigest(),
    }


def all_fingerprints() -> dict[str, dict[str, object]]:
    return {f"{t}/{s}": fingerprint(t, s) for t in TASKS for s in SEEDS}


if __name__ == "__main__":
    prints = all_fingerprints()
    text = json.dumps(prints, indent=1, sort_keys=True) + "\n"
    if "--write" in sys.argv[1:]:
        STORE.write_text(text)
        print(f"wrote {STORE}")
    else:
        sys.stdout.write(text)
