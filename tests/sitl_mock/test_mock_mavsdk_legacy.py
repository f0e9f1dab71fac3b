"""MAVSDK's own examples against the mock on the legacy gRPC API (mavsdk<4), as users still run them.

mavsdk 3.x (``System()``, which starts the bundled ``mavsdk_server``) and the native 4.x binding
cannot share a virtualenv, so each example runs as ``mavsdk_legacy_examples.py`` in the
interpreter named by ``UAVTRACK_MAVSDK3_PYTHON`` (``.ci/run`` makes one), against a mock started
here as test_mock_mavsdk_examples.py starts it for 4.x: the bundled mission ``single`` (sysid 1)
at ``LEGACY_SPEED``, with the local origin at home. The script exits 0 when the example
did what it does on PX4 SITL, 1 with a one-line reason on stderr when not.

The examples mostly sleep, so ``LANES`` of them fly at once, each with its own mock, interpreter
and mavsdk_server: the module's fixture flies every selected case once, and each test checks
its own outcome.
"""

from __future__ import annotations

import asyncio
import dataclasses
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from sitl_mock_testkit import (
    MAVSDK_ARDUPILOT_EXAMPLES,
    MAVSDK_EXAMPLES,
    MAVSDK_EXAMPLES_SPEED,
    free_udp_port,
    mavsdk_example_config,
    running_server,
)

from companion.mavlink_facts import Flavour
from companion.processes import free_tcp_port
from sitl_mock.decoys import DEFAULT_TARGET_ICAO as TARGET_ICAO

PYTHON_VAR = "UAVTRACK_MAVSDK3_PYTHON"
PYTHON = os.environ.get(PYTHON_VAR, "")
if not PYTHON:
    pytest.skip(
        f"{PYTHON_VAR} is unset: point it at a python with 'mavsdk>=3.17,<4' (.ci/run makes one)",
        allow_module_level=True,
    )

pytestmark = pytest.mark.integration

#: The legacy examples sleep in wall time (as MAVSDK's own examples do against a real-time SITL),
#: so they judge distances against the nominal speed; a mock that falls behind on a loaded box
#: slips simulated time (sitl_mock/serve.py) and they see less motion. Half the mavsdk 4
#: examples' speed leaves the mock twice the wall time per simulated second.
LEGACY_SPEED = MAVSDK_EXAMPLES_SPEED / 2

SCRIPT = Path(__file__).with_name("mavsdk_legacy_examples.py")
SYSID = 1
#: Examples flown at once. Each lane costs about a quarter of a core (the mock in this process,
#: an interpreter, a mavsdk_server); more lanes would slow the mocks' clocks on a 2-core box.
LANES = 6
#: Wall seconds the script gives an example; the test kills it (and its mavsdk_server) later.
EXAMPLE_TIMEOUT_S = 60.0
KILL_AFTER_S = EXAMPLE_TIMEOUT_S + 15.0
#: mavsdk_server streams offboard setpoints at 20 Hz of wall time, and PX4's 1 s COM_OF_LOSS_T
#: is 0.1 wall s at 10x: one 0.1 s scheduling hiccup among the lanes would be an offboard loss
#: (ArduCopter's GUID_TIMEOUT stops a velocity flight likewise). The examples never stop the
#: stream, so looser timeouts change nothing they check.
AUTOPILOT_PARAMS = {
    Flavour.PX4: (("COM_OF_LOSS_T", 5.0),),
    Flavour.ARDUPILOT: (("GUID_TIMEOUT", 10.0),),
}

FLIGHTS: list[tuple[Flavour, str]] = [(Flavour.PX4, name) for name in MAVSDK_EXAMPLES] + [
    (Flavour.ARDUPILOT, name) for name in MAVSDK_ARDUPILOT_EXAMPLES
]
#: The longest examples (10 to 15 s each) start first, so the short ones fill the lanes at the end.
LONGEST = ("do_orbit", "offboard_position_ned", "offboard_velocity_body", "mission")
CASES = [pytest.param(flavour, name, id=f"{flavour}-{name}") for flavour, name in FLIGHTS]


@dataclass(frozen=True)
class Outcome:
    """How one example's legacy process ended, and what the mock saw."""

    returncode: int | None  # None: killed after KILL_AFTER_S
    stderr: str
    stdout_tail: str
    seconds: float
    effective_speed: float
    handler_errors: int
    bad_datagrams: int

    def report(self) -> str:
        status = "killed" if self.returncode is None else f"exit status {self.returncode}"
        return (
            f"{status} after {self.seconds:.1f} s (mock at {self.effective_speed:.1f}x)\n"
            f"stderr:\n{self.stderr}\nlast of stdout:\n{self.stdout_tail}"
        )


async def _fly(flavour: Flavour, example: str, out_dir: Path, lanes: asyncio.Semaphore) -> Outcome:
    async with lanes:
        port = free_udp_port()
        config = mavsdk_example_config(out_dir, flavour, port)
        config = dataclasses.replace(
            config, autopilot_params=AUTOPILOT_PARAMS[flavour], speed=LEGACY_SPEED
        )
        async with running_server(config) as server:
            start_s = time.monotonic()
            # A session of its own, so a kill reaches the mavsdk_server the script started.
            proc = await asyncio.create_subprocess_exec(
                PYTHON,
                str(SCRIPT),
                "--flavour",
                flavour.value,
                "--speed",
                str(LEGACY_SPEED),
                "--target-icao",
                str(TARGET_ICAO),
                "--timeout-s",
                str(EXAMPLE_TIMEOUT_S),
                # Drawn below the kernel's ephemeral range, where nothing else lands by chance
                # (mavsdk_server's gRPC shares a port silently: SO_REUSEPORT).
                "--grpc-port",
                str(free_tcp_port()),
                example,
                str(port),
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
                start_new_session=True,
            )
            try:
                async with asyncio.timeout(KILL_AFTER_S):
                    stdout, stderr = await proc.communicate()
            except TimeoutError:
                os.killpg(proc.pid, signal.SIGKILL)
                stdout, stderr = await proc.communicate()
            seconds = time.monotonic() - start_s
            effective_speed = float(server.stats_record(final=False)["effective_speed"])
        stats = server.endpoint(SYSID).stats
        return Outcome(
            returncode=None if proc.returncode == -signal.SIGKILL else proc.returncode,
            stderr=stderr.decode(errors="replace").strip(),
            stdout_tail="\n".join(stdout.decode(errors="replace").splitlines()[-15:]),
            seconds=seconds,
            effective_speed=effective_speed,
            handler_errors=stats.handler_errors,
            bad_datagrams=stats.bad_datagrams,
        )


async def _fly_all(cases: list[tuple[Flavour, str]], out_dir: Path) -> dict[str, Outcome]:
    lanes = asyncio.Semaphore(LANES)
    cases = sorted(cases, key=lambda case: case[1] not in LONGEST)
    async with asyncio.TaskGroup() as tg:
        tasks = {
            f"{flavour}-{example}": tg.create_task(
                _fly(flavour, example, out_dir / f"{flavour}-{example}", lanes)
            )
            for flavour, example in cases
        }
    return {case: task.result() for case, task in tasks.items()}


@pytest.fixture(scope="module")
def outcomes(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, Outcome]:
    """Every selected case of this module, flown once, ``LANES`` at a time."""
    selected = {
        item.callspec.id
        for item in request.session.items
        if isinstance(item, pytest.Function)
        and item.module is request.module
        and hasattr(item, "callspec")
    }
    flights = [(flavour, name) for flavour, name in FLIGHTS if f"{flavour}-{name}" in selected]
    return asyncio.run(_fly_all(flights, tmp_path_factory.mktemp("mavsdk-legacy")))


@pytest.mark.parametrize(("flavour", "example"), CASES)
def test_mavsdk_legacy_example(
    outcomes: dict[str, Outcome], flavour: Flavour, example: str
) -> None:
    outcome = outcomes[f"{flavour}-{example}"]
    assert outcome.returncode == 0, outcome.report()
    assert (outcome.handler_errors, outcome.bad_datagrams) == (0, 0), outcome.report()
