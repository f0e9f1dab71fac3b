"""Project-wide test settings."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
from collections.abc import Iterator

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

#: Whole flights of several processes, at a multiple of real time, in two groups: each group
#: runs one flight after another on one pytest-xdist worker (``--dist loadgroup``), so at most
#: two flights share the machine at a time (three, on 2 cores, made companions lag the mock's
#: clock by more steps than ``sitl-mock check`` allows). A flight mostly waits on its simulated
#: clock (about 0.4 of a core on average), so an extra worker per group
#: (``pytest_xdist_auto_num_workers``) carries them while one worker per core runs the rest of
#: the suite. The groups are balanced by duration (about 4 minutes each on 2 cores, with the
#: legacy MAVSDK examples that .ci/run's second venv enables).
FLIGHT_GROUPS: dict[str, tuple[str, ...]] = {
    "flights-a": (
        "tests/companion/test_live_flight.py",
        "tests/companion/test_live_frame.py",
        "tests/sitl_mock/test_harness_run.py",
        "tests/sitl_mock/test_netns.py",
        "tests/view/test_live_map.py",
    ),
    "flights-b": (
        "tests/companion/test_live_attacks.py",
        "tests/companion/test_live_spoofing.py",
        "tests/sitl_mock/test_bridge_run.py",
        "tests/sitl_mock/test_evasive_run.py",
        "tests/sitl_mock/test_intercept_run.py",
        "tests/sitl_mock/test_mock_mavsdk_examples.py",
        "tests/sitl_mock/test_mock_mavsdk_legacy.py",
    ),
}
#: Extra xdist workers for the flight groups, beyond one per core.
FLIGHT_WORKERS = len(FLIGHT_GROUPS)


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: a worker per core for the CPU-bound tests, plus one per flight group."""
    return (os.cpu_count() or 1) + FLIGHT_WORKERS


#: Folders whose tests share one session fixture (tests/replay/: a recorded flight): one group,
#: so the fixture is made once, not once per worker.
SHARED_FIXTURE_DIRS = ("tests/replay/",)


def _group(path: str) -> str:
    """The xdist group of a test file: its flight group, its folder's, else the file itself.

    A file is one group so that its module-scoped fixtures (a broker, a lockstep run, a demo
    mission) are made once on one worker; ``--dist loadgroup`` would otherwise hand a file's
    tests to every worker, and each would make them again.
    """
    for group, files in FLIGHT_GROUPS.items():
        if any(path.endswith(f) for f in files):
            return group
    for folder in SHARED_FIXTURE_DIRS:
        if f"/{folder}" in path:
            return folder
    return path.rsplit("/tests/", 1)[-1]


#: Files of independent flights with no module fixture, dealt out over the flight groups in turn:
#: in one group, the matrix's nine trials back to back were the run's longest stretch.
DEALT_FILES = ("tests/tools/test_reliability_live.py",)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    groups = list(FLIGHT_GROUPS)
    dealt = 0
    for item in items:
        path = item.path.as_posix()
        if any(path.endswith(f) for f in DEALT_FILES):
            group, dealt = groups[dealt % len(groups)], dealt + 1
        else:
            group = _group(path)
        item.add_marker(pytest.mark.xdist_group(group))


#: ``UAVTRACK_CPU_HOG=N``: the session runs beside ``stress-ng --cpu N`` (N busy workers), so
#: a test that needs an idle CPU shows up as red (``.ci/run`` runs a few live flights so).
CPU_HOG_ENV = "UAVTRACK_CPU_HOG"


@pytest.fixture(scope="session", autouse=True)
def cpu_hog() -> Iterator[int]:
    """The CPU hog's worker count (0: none), started once per session (per xdist worker)."""
    workers = int(os.environ.get(CPU_HOG_ENV, "0") or "0")
    if workers <= 0:
        yield 0
        return
    exe = shutil.which("stress-ng")
    if exe is None:
        pytest.skip(f"{CPU_HOG_ENV}={workers} asks for a CPU hog, but stress-ng is not installed")
    hog = subprocess.Popen(
        [exe, "--cpu", str(workers), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        yield workers
    finally:
        # stress-ng's workers are its children, in its own session: end them all with it
        with contextlib.suppress(ProcessLookupError):
            os.killpg(hog.pid, signal.SIGTERM)
        try:
            hog.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(hog.pid, signal.SIGKILL)
            hog.wait()
