"""The dependency rule of docs/architecture.md §3, checked on the source with an AST walk.

- ``companion.core`` imports nothing that does I/O and reads no clock.
- ``companion.protocol`` imports no asyncio, sockets or MQTT client; ``companion.adapters`` never
  imports the flight; ``companion.mavlink_facts`` imports nothing of the project.
- ``companion`` never imports ``sitl_mock``; ``sitl_mock`` imports only ``companion.core``,
  ``companion.mavlink_facts`` and ``companion.processes``.
- ``replay`` reads logs with the companion's own code (core, protocol, the log adapters, the
  peer exchange) but never flies (no tracking loop, sequences, app or cli) and draws with ``sitl_mock.plot`` only; neither
  ``companion`` nor ``sitl_mock`` imports ``replay``.
- ``tools`` and ``tests`` never import each other (the tools' own tests aside).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROCESSES = ROOT / "companion" / "processes"
CORE_FORBIDDEN = {
    "asyncio",
    "socket",
    "threading",
    "multiprocessing",
    "subprocess",
    "selectors",
    "pymavlink",
    "aiomqtt",
    "amqtt",
    "paho",
    "mavsdk",
    "companion.protocol",
    "companion.adapters",
    "companion.app",
    "companion.cli",
    "sitl_mock",
}


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
            found.extend((node.lineno, f"{node.module}.{a.name}") for a in node.names)
    return found


def _calls_time_sleep(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    lines = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and node.attr in {"sleep", "time", "monotonic", "perf_counter"}
            and isinstance(node.value, ast.Name)
            and node.value.id == "time"
        ):
            lines.append(node.lineno)
    return lines


def _violations(package: str, forbidden: set[str]) -> list[str]:
    out = []
    for path in sorted((ROOT / package.replace(".", "/")).rglob("*.py")):
        for line, name in _imports(path):
            for bad in forbidden:
                if name == bad or name.startswith(bad + "."):
                    out.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    return out


def test_core_imports_no_io() -> None:
    assert _violations("companion.core", CORE_FORBIDDEN) == []


def test_core_reads_no_clock_and_never_sleeps() -> None:
    offenders = {
        str(p.relative_to(ROOT)): lines
        for p in (ROOT / "companion/core").rglob("*.py")
        if (lines := _calls_time_sleep(p))
    }
    assert offenders == {}


def test_companion_never_imports_sitl_mock() -> None:
    assert _violations("companion", {"sitl_mock"}) == []


#: What sitl_mock may use of companion: the brain under test and the mission schema, the pure
#: MAVLink facts (mode tables, numbers) and the process helpers its harness launches with.
SITL_MOCK_MAY_IMPORT = ("companion.core", "companion.mavlink_facts", "companion.processes")


def _companion_imports_outside(package: str, allowed: tuple[str, ...]) -> list[str]:
    out = []
    for path in sorted((ROOT / package.replace(".", "/")).rglob("*.py")):
        for line, name in _imports(path):
            ours = name == "companion" or name.startswith("companion.")
            if ours and not any(name == a or name.startswith(a + ".") for a in allowed):
                out.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    return out


def test_sitl_mock_uses_only_the_core_the_mavlink_facts_and_the_process_helpers() -> None:
    # the mock speaks MAVLink with its own code, so the wire between them is really tested
    assert _companion_imports_outside("sitl_mock", SITL_MOCK_MAY_IMPORT) == []


#: What replay may use: the companion's pure and sans-I/O layers, its log readers and its peer
#: exchange, so a log is decoded and fused exactly as the live flight did it, and the mock's
#: drawing for the plot; never the flight itself (tracking, sequences, app, cli).
REPLAY_MAY_IMPORT = (
    "companion.core",
    "companion.protocol",
    "companion.mavlink_facts",
    "companion.adapters.tlog",
    "companion.adapters.traffic_log",
    "companion.adapters.run_manifest",
    "companion.adapters.bus_api",
    "companion.flight.peer_exchange",
)


def test_replay_uses_the_companions_readers_but_never_its_flight() -> None:
    assert _companion_imports_outside("replay", REPLAY_MAY_IMPORT) == []
    drawing = [v for v in _violations("replay", {"sitl_mock"}) if "sitl_mock.plot" not in v]
    assert drawing == []


def test_nothing_of_the_product_imports_replay() -> None:
    assert _violations("companion", {"replay"}) == []
    assert _violations("sitl_mock", {"replay"}) == []


def test_the_protocol_layer_does_no_io() -> None:
    forbidden = {"asyncio", "socket", "aiomqtt", "amqtt", "threading", "subprocess"}
    forbidden |= {"companion.adapters", "companion.flight", "companion.app", "companion.cli"}
    assert _violations("companion.protocol", forbidden) == []


def test_adapters_never_import_the_flight() -> None:
    forbidden = {"companion.flight", "companion.app", "companion.cli"}
    assert _violations("companion.adapters", forbidden) == []


def test_the_mavlink_facts_import_nothing_of_the_project() -> None:
    names = [name for _, name in _imports(ROOT / "companion/mavlink_facts.py")]
    assert [n for n in names if n.startswith(("companion", "pymavlink", "sitl_mock"))] == []


def test_the_allow_list_catches_a_violation(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "bad.py").write_text("from companion.protocol.topics import Topics\n")
    (pkg / "good.py").write_text("from companion.core.grid import Grid\n")
    found = {
        path.name
        for path in pkg.glob("*.py")
        for _, name in _imports(path)
        if not any(name.startswith(a) for a in SITL_MOCK_MAY_IMPORT)
    }
    assert found == {"bad.py"}


@pytest.mark.parametrize(
    "source",
    [
        pytest.param("import asyncio\n", id="import"),
        pytest.param("from pymavlink import mavutil\n", id="from-import"),
        pytest.param("from companion.adapters.mavlink_link import MavlinkLink\n", id="adapter"),
    ],
)
def test_the_checker_catches_a_violation(tmp_path: Path, source: str) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(source)
    names = [name for _, name in _imports(bad)]
    assert any(n == f or n.startswith(f + ".") for n in names for f in CORE_FORBIDDEN)


def test_behaviour_trees_never_import_the_pursuer() -> None:
    """The pursuer builds the trees; the trees reach it only through the decision protocols."""
    assert _violations("companion.core.behaviour", {"companion.core.pursuer"}) == []


def test_only_the_behaviour_package_imports_py_trees() -> None:
    behaviour = ROOT / "companion/core/behaviour"
    offenders = [
        f"{path.relative_to(ROOT)}:{line}"
        for path in sorted((ROOT / "companion/core").rglob("*.py"))
        if behaviour not in path.parents
        for line, name in _imports(path)
        if name == "py_trees" or name.startswith("py_trees.")
    ]
    assert offenders == []


def _imports_under(folder: str, *, skip: str | None = None) -> list[tuple[str, int, str]]:
    """(file, line, module) of every absolute import in the ``.py`` files under ``folder``."""
    found = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        rel = path.relative_to(ROOT)
        if skip is None or not rel.is_relative_to(skip):
            found += [(str(rel), line, name) for line, name in _imports(path)]
    return found


def _offenders(imports: list[tuple[str, int, str]], forbidden: str) -> list[str]:
    return [
        f"{f}:{line} imports {name}"
        for f, line, name in imports
        if name == forbidden or name.startswith(forbidden + ".")
    ]


def test_the_process_helpers_import_nothing_else_of_companion() -> None:
    # sitl_mock's harness and every launcher use them: they must not drag the app along
    imports = [
        (path.relative_to(ROOT).as_posix(), line, name)
        for path in sorted(PROCESSES.glob("*.py"))
        for line, name in _imports(path)
        if not name.startswith("companion.processes")
    ]
    assert len(list(PROCESSES.glob("*.py"))) > 1
    assert _offenders(imports, "companion") == []


def test_tools_never_import_the_tests() -> None:
    assert _offenders(_imports_under("tools"), "tests") == []


def test_tests_import_tools_only_to_test_them() -> None:
    # tests/tools/ holds the tools' own tests; every other test needs only the packages
    assert _offenders(_imports_under("tests", skip="tests/tools"), "tools") == []


@pytest.mark.parametrize(
    ("source", "forbidden"),
    [
        pytest.param("from tests.companion.live import serve\n", "tests", id="tool-imports-tests"),
        pytest.param("import tools.bench_fuzz\n", "tools", id="test-imports-tools"),
        pytest.param("from companion.core import grid\n", "companion", id="helpers-import-core"),
    ],
)
def test_the_new_rules_catch_a_violation(tmp_path: Path, source: str, forbidden: str) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(source)
    imports = [("bad.py", line, name) for line, name in _imports(bad)]
    assert _offenders(imports, forbidden)[0] == f"bad.py:1 imports {imports[0][2]}"
    assert _offenders(imports, forbidden + "x") == []
