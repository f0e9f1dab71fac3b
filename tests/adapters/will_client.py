"""A companion-like MQTT client in its own process, for the will test: killed with SIGKILL."""

from __future__ import annotations

import asyncio
import sys

from companion.adapters.mqtt_bus import MqttBus


async def _main(url: str, mission: str, sysid: int) -> None:
    async with MqttBus(url, mission, sysid, keepalive_s=2) as bus:
        await bus.wait_connected(10)
        print("ready", flush=True)
        await asyncio.Event().wait()


if __name__ == "__main__":
    asyncio.run(_main(sys.argv[1], sys.argv[2], int(sys.argv[3])))
