"""Project-wide test settings."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

# CI runs derandomised so a red build is reproducible; locally hypothesis explores freely.
settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

#: Whole flights of several processes, at a multiple of real time: they run one after another on
#: one pytest-xdist worker (``--dist loadgroup``), so two of them never share the two cores,
#: while the other worker takes the rest of the suite.
FLIGHTS = (
    "tests/companion/",
    "tests/sitl_mock/test_harness_run.py",
    "tests/sitl_mock/test_netns.py",
    "tests/sitl_mock/test_bridge_run.py",
    "tests/sitl_mock/test_mock_mavsdk_examples.py",
    "tests/sitl_mock/test_mock_mavsdk_legacy.py",
    "tests/view/test_live_map.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        path = item.path.as_posix()
        if any(f"/{prefix}" in path or path.endswith(prefix) for prefix in FLIGHTS):
            item.add_marker(pytest.mark.xdist_group("flights"))
