"""Behaviour-tree test fixtures."""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
import pytest


@pytest.fixture(autouse=True)
def clear_blackboard() -> Iterator[None]:
    """Every test starts and ends with an empty process-wide blackboard."""
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()
