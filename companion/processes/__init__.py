"""Child processes on loopback: free ports, readiness, stopping, and the embedded MQTT broker.

Every command that starts children (``companion --mock``, ``sitl-mock run``, the benchmarks,
the multi-process tests) uses these, so a child is always stopped by the pid we started (SIGTERM,
then SIGKILL after a grace period) and "ready" means the same thing everywhere: the child printed
its start line (a port squatter that merely accepts TCP connections cannot fake that), or, for
programs that print none (mosquitto), a TCP connect succeeds.

This module imports nothing else of ``companion``: the harness in ``sitl_mock`` uses it too, and
it starts the broker as a command (``python -m companion.adapters.broker``), not as an import.
"""

from __future__ import annotations

from companion.processes.children import (
    SERVE_READY_PREFIX,
    STOP_GRACE_S,
    ChildFailed,
    kill_pids,
    last_line,
    read_ready_line,
    read_ready_line_async,
    stop,
    stop_async,
)
from companion.processes.commands import (
    BROKER_MODULE,
    BROKER_READY_PREFIX,
    VIEW_MODULE,
    VIEW_READY_PREFIX,
    BrokerChild,
    broker_command,
    view_command,
)
from companion.processes.ports import (
    LOCALHOST,
    bind_udp_range,
    free_tcp_port,
    free_udp_port,
    free_udp_range,
    tcp_accepts,
    wait_accepting,
    wait_accepting_async,
)

__all__ = [
    "BROKER_MODULE",
    "BROKER_READY_PREFIX",
    "LOCALHOST",
    "SERVE_READY_PREFIX",
    "STOP_GRACE_S",
    "VIEW_MODULE",
    "VIEW_READY_PREFIX",
    "BrokerChild",
    "ChildFailed",
    "bind_udp_range",
    "broker_command",
    "free_tcp_port",
    "free_udp_port",
    "free_udp_range",
    "kill_pids",
    "last_line",
    "read_ready_line",
    "read_ready_line_async",
    "stop",
    "stop_async",
    "tcp_accepts",
    "view_command",
    "wait_accepting",
    "wait_accepting_async",
]
