"""A companion-like MQTT client in its own process, for the will test: killed with SIGKILL.

Arguments: broker URL, mission, sysid, its private key file, the fleet roster file.
"""

from __future__ import annotations

import asyncio
import sys

from companion.adapters.fleet_keys import load_private_key, load_roster
from companion.adapters.mqtt_bus import MqttBus


async def _main(url: str, mission: str, sysid: int, key_file: str, roster_file: str) -> None:
    key, roster = load_private_key(key_file), load_roster(roster_file)
    async with MqttBus(url, mission, sysid, keepalive_s=2, private_key=key, roster=roster) as bus:
        await bus.wait_connected(10)
        print("ready", flush=True)
        await asyncio.Event().wait()


if __name__ == "__main__":
    asyncio.run(_main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5]))
