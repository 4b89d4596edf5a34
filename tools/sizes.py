"""Module and class sizes of stratcli/ (issue 34: no module over 600 lines, no class over 400).

python tools/sizes.py          # every module over 300 lines and class over 200
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODULE_MAX, CLASS_MAX = 600, 400


def sizes() -> tuple[dict[str, int], dict[str, int]]:
    """Lines per module and per class (its first line to its last)."""
    modules, classes = {}, {}
    for path in sorted((ROOT / "stratcli").glob("*.py")):
        text = path.read_text()
        modules[path.name] = len(text.splitlines())
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef) and node.end_lineno is not None:
                classes[f"{path.name}:{node.name}"] = node.end_lineno - node.lineno + 1
    return modules, classes


if __name__ == "__main__":
    modules, classes = sizes()
    for name, n in sorted(modules.items(), key=lambda kv: -kv[1]):
        if n > 300:
            print(f"module {name:28s} {n:5d}{'  OVER' if n > MODULE_MAX else ''}")
    for name, n in sorted(classes.items(), key=lambda kv: -kv[1]):
        if n > 200:
            print(f"class  {name:40s} {n:5d}{'  OVER' if n > CLASS_MAX else ''}")
    over = [n for n in modules.values() if n > MODULE_MAX] + [
        n for n in classes.values() if n > CLASS_MAX
    ]
    sys.exit(1 if over else 0)
