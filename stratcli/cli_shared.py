"""What every `strat` command shares: its consoles, the one-line error exit, and the checks
of option values made before any work.
"""

from __future__ import annotations

from typing import NoReturn

import typer
from rich.console import Console
from rich.markup import escape

from stratcli.errors import StratError

__all__ = ["console", "err", "fail", "require"]

console = Console()
err = Console(stderr=True)


def fail(exc: Exception) -> NoReturn:
    """Print `exc` as one `error:` line on stderr, without a traceback, and exit 2."""
    err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
    raise typer.Exit(2)


def require(
    option: str, value: float | None, *, least: float, strict: bool = False, unit: str = ""
) -> None:
    """Refuse an option value below `least` (or equal to it, when `strict`) before any work.

    Click's own range check prints a usage block; this prints one `error:` line (exit 2).
    """
    if value is None or value > least or (value == least and not strict):
        return
    bound = f"greater than {least:g}{unit}" if strict else f"at least {least:g}{unit}"
    fail(StratError(f"{option} must be {bound}, found {value:g}{unit}"))
