"""The layout's limits (issue 34): no module over 600 lines, no class over 400."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("sizes", ROOT / "tools" / "sizes.py")
assert _spec is not None and _spec.loader is not None
sizes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sizes)


def test_no_module_over_600_lines_and_no_class_over_400() -> None:
    modules, classes = sizes.sizes()
    assert len(modules) > 40 and "space.py:StratifiedSpace" in classes  # it reads the package
    assert {m: n for m, n in modules.items() if n > sizes.MODULE_MAX} == {}
    assert {c: n for c, n in classes.items() if n > sizes.CLASS_MAX} == {}


def test_every_module_is_in_the_layout_document() -> None:
    layout = (ROOT / "docs" / "layout.md").read_text()
    missing = [m for m in sizes.sizes()[0] if m != "__init__.py" and f"`{m}`" not in layout]
    assert missing == []
