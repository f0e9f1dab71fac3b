"""What authenticating the peer bus costs per message: encode, sign, verify, the receive path.

    python tools/bench_peer_auth.py [--messages 5000]

Times, per message (best of five runs): encoding a state payload, signing it, verifying it,
decoding it, and the whole receive path of a ``MemoryBus`` (topic, signature, schema, replay
filter, queue) for a genuine message and for a forgery with a bad signature; then the same
path for an unsigned (``insecure``) bus, for comparison.
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.adapters.memory_bus import MemoryBus, MemoryHub
from companion.protocol.peer_auth import Roster, sign, verify
from companion.protocol.peer_wire import NedModel, UavStateMsg, VelocityModel, decode, encode

TOPIC = "uavtrack/bench/uav/4/state"


def _state(seq: int) -> UavStateMsg:
    return UavStateMsg(
        sysid=4,
        epoch=1,
        seq=seq,
        t=1000.0,
        position_ned=NedModel(north_m=10.0, east_m=20.0, down_m=-20.0),
        position_cells=(4.0, 2.0),
        cell=(4, 2),
        velocity_ned=VelocityModel(north_m_s=1.0, east_m_s=0.5, down_m_s=0.0),
        role="support",
        planner="mtdstar",
        status="tracking",
    )


def _per_message_us(run: Callable[[], object], messages: int) -> float:
    return min(timeit.repeat(run, number=messages, repeat=5)) / messages * 1e6


def measure(messages: int) -> list[tuple[str, float]]:
    """(operation, microseconds per message) rows."""
    key = Ed25519PrivateKey.generate()
    roster = Roster.of_private({3: Ed25519PrivateKey.generate(), 4: key})
    body = encode(_state(1))
    signed = sign(key, TOPIC, body)
    forged = sign(Ed25519PrivateKey.generate(), TOPIC, body)
    hub = MemoryHub()
    secure = MemoryBus(
        hub, "bench", 3, roster=roster, clock=lambda: 1000.0, steady_clock=lambda: 1000.0
    )
    secure._verify_budget.rate_hz = float("inf")  # measure the checks, not the rate limit
    insecure = MemoryBus(
        hub, "bench", 3, insecure=True, clock=lambda: 1000.0, steady_clock=lambda: 1000.0
    )
    seqs = iter(range(2, 10**9))
    fresh = [sign(key, TOPIC, encode(_state(seq))) for seq in range(2, messages * 6 + 2)]
    plain = [encode(_state(seq)) for seq in range(2, messages * 6 + 2)]
    fresh_it, plain_it = iter(fresh), iter(plain)

    def drain(bus: MemoryBus) -> None:
        while len(bus._inbound):
            bus._inbound.get_nowait()

    def receive_signed() -> None:
        secure.receive(TOPIC, next(fresh_it))
        drain(secure)

    def receive_plain() -> None:
        insecure.receive(TOPIC, next(plain_it))
        drain(insecure)

    return [
        ("encode (pydantic)", _per_message_us(lambda: encode(_state(next(seqs))), messages)),
        ("sign (Ed25519)", _per_message_us(lambda: sign(key, TOPIC, body), messages)),
        ("verify (Ed25519)", _per_message_us(lambda: verify(roster, TOPIC, signed), messages)),
        ("decode (pydantic)", _per_message_us(lambda: decode(body), messages)),
        ("receive, signed", _per_message_us(receive_signed, messages)),
        ("receive, forged sig", _per_message_us(lambda: secure.receive(TOPIC, forged), messages)),
        ("receive, insecure", _per_message_us(receive_plain, messages)),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=5_000)
    args = parser.parse_args(argv)
    rows = measure(args.messages)
    print(f"{'operation':<22} {'us/message':>10}")
    print("-" * 33)
    for name, micros in rows:
        print(f"{name:<22} {micros:>10.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
