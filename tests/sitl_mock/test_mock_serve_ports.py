"""``sitl-mock serve``'s ports, as PX4 SITL has them: instance S's offboard API on 14540+S-1, and
with ``--gcs`` every instance to the one GCS port 14550 (a ground station tells them apart by
sysid). In process: the vehicles' links are recorded, not opened."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from pathlib import Path

import pytest

from sitl_mock.framing import Address, EndpointStats
from sitl_mock.serve import ServeConfig, Server
from tests.sitl_mock.sitl_mock_testkit import write_small_mission


class RecordedLink:
    """A vehicle's link that only records where it would send: no socket is opened."""

    local_port = 0

    def __init__(self, configured: list[Address]) -> None:
        self.peers = list(configured)
        self.sent: list[bytes] = []

    async def start(self) -> None:
        """Nothing to bind."""

    def close(self) -> None:
        """Nothing to close."""

    def learn(self, addr: Address) -> None:
        """The peers are the configured ones only."""

    def sendto_peers(self, buf: bytes) -> None:
        self.sent.append(buf)


def _peers_by_sysid(config: ServeConfig) -> dict[int, list[Address]]:
    configured: dict[int, list[Address]] = {}

    def factory(
        *,
        configured: list[Address],
        bind_port: int,
        on_datagram: Callable[[bytes, Address], None],
        stats: EndpointStats,
    ) -> RecordedLink:
        return RecordedLink(configured)

    async def scenario() -> None:
        async with Server(config, install_signal_handlers=False, link_factory=factory) as server:
            configured.update({ep.sysid: list(ep.peers) for ep in server.endpoints})

    asyncio.run(scenario())
    return configured


@pytest.mark.parametrize(
    ("gcs", "expected"),
    [
        pytest.param(
            True,
            {2: [("127.0.0.1", 14541), ("127.0.0.1", 14550)],
             3: [("127.0.0.1", 14542), ("127.0.0.1", 14550)],
             4: [("127.0.0.1", 14543), ("127.0.0.1", 14550)]},
            id="gcs-one-port-for-all",
        ),
        pytest.param(
            False,
            {2: [("127.0.0.1", 14541)], 3: [("127.0.0.1", 14542)], 4: [("127.0.0.1", 14543)]},
            id="no-gcs",
        ),
    ],
)  # fmt: skip
def test_every_vehicle_sends_to_the_one_gcs_port(
    tmp_path: Path, gcs: bool, expected: dict[int, list[Address]]
) -> None:
    mission = write_small_mission(tmp_path, count=3)
    config = ServeConfig(mission, gcs=gcs, out_dir=tmp_path / "run")
    assert _peers_by_sysid(config) == expected
