"""Marks shared by the test modules."""

from __future__ import annotations

import os

import pytest

# a test that loads a Menagerie robot (the Franka, the LEAP hand) offline
needs_menagerie = pytest.mark.skipif(
    not os.environ.get("MENAGERIE_ROOT"),
    reason="MENAGERIE_ROOT is unset: point it at a local mujoco_menagerie copy",
)
