"""The `strat` commands that help write a task: `tasks` validates a folder of task files,
`inspect` lists a model's bodies, joints and geoms.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from stratcli.cli_shared import console, fail
from stratcli.errors import StratError


def tasks(
    folder: Annotated[Path, typer.Argument(help="folder of task YAML files")] = Path("tasks"),
) -> None:
    """List and validate every task in a folder (loads each model)."""
    from stratcli.scene import load_scene

    files = sorted(folder.glob("*.yaml")) + sorted(folder.glob("*.yml"))
    if not files:
        fail(StratError(f"no task files (*.yaml) in {folder}"))
    t = Table("task", "n", "|I|", "passive", "goal", "status")
    bad = 0
    for f in files:
        try:
            sc = load_scene(f)
        except StratError as exc:
            bad += 1
            t.add_row(f.name, "", "", "", "", f"[red]{escape(str(exc))}[/]")
            continue
        n = sc.model.nv - len(sc.locked_dofs)
        goal = []
        if sc.goal.se2:
            goal.append("SE(2) pose")
        if sc.goal.ball:
            goal.append("orientation")
        if sc.goal.joints:
            goal.append("joints")
        if sc.goal.active:
            goal.append("contacts " + ", ".join(sc.pairs[i].name for i in sc.goal.active))
        t.add_row(
            f.name,
            str(n),
            str(len(sc.pairs)),
            ", ".join(sc.passive_joints) or "-",
            "; ".join(goal),
            "[green]ok[/]",
        )
    console.print(t)
    raise typer.Exit(1 if bad else 0)


def inspect(
    model: Annotated[
        str,
        typer.Argument(
            help="an MJCF path, or a Menagerie robot[/entry] e.g. franka_emika_panda/panda"
        ),
    ],
) -> None:
    """List the bodies, joints and geoms of a model, to help write a task's pairs."""
    from stratcli.scene import inspect_model

    try:
        info = inspect_model(model)
    except StratError as exc:
        fail(exc)
        return
    console.print(f"[bold]{escape(str(info.source))}[/]: nq={info.nq} nv={info.nv}")
    jt = Table("joint", "type", "range", title="joints")
    for j in info.joints:
        jt.add_row(
            j.name, j.type, "-" if j.range is None else f"[{j.range[0]:.4g}, {j.range[1]:.4g}]"
        )
    console.print(jt)
    bt = Table("body", "parent", "collision geoms", title="bodies")
    for b in info.bodies:
        geoms = [g.name or f"({g.type})" for g in info.geoms if g.body == b.name and g.collision]
        bt.add_row(b.name, b.parent, ", ".join(geoms))
    console.print(bt)
    if info.keyframes:
        console.print("keyframes: " + ", ".join(info.keyframes))
