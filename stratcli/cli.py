"""The `strat` command: the typer app and its console entry point, `main`.

The commands are thin typer functions that each call one library function, kept by what
they work on: `stratcli.cli_plan` (plan, check, simulate), `stratcli.cli_tasks` (tasks,
inspect), `stratcli.cli_bench` (bench, report) and `stratcli.cli_draw` (walk, render,
view); this module registers them on `app` in the order `strat --help` lists them.
"""

from __future__ import annotations

import sys

import typer
from rich.markup import escape

from stratcli.cli_bench import bench, report
from stratcli.cli_draw import render, view, walk
from stratcli.cli_plan import check, plan, simulate
from stratcli.cli_shared import err
from stratcli.cli_tasks import inspect, tasks
from stratcli.errors import StratError

app = typer.Typer(
    help=(
        "Plan contact-rich manipulation as a walk over strata. A task YAML names a MuJoCo "
        "model, the passive (object) joints, the body pairs that may touch and a goal; "
        "`strat plan` returns a hybrid path that makes and breaks contacts by itself."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # help texts are plain text: "robot[/entry]" and "[s]" are not rich markup
    rich_markup_mode=None,
)

# in the order `strat --help` lists them
for _command in (plan, check, simulate, tasks, inspect, bench, report, walk, render, view):
    app.command()(_command)


def main() -> None:
    """Entry point that never shows a traceback for a user error."""
    try:
        app()
    except StratError as exc:  # pragma: no cover - commands catch their own
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        sys.exit(2)
    except OSError as exc:  # pragma: no cover - a last resort: a file that cannot be written
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        sys.exit(2)


if __name__ == "__main__":
    main()
