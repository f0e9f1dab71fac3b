"""The dependency rule of DESIGN §3, checked on the source with an AST walk.

- ``companion.core`` imports nothing that does I/O.
- ``companion`` never imports ``sitl_mock``.
- ``sitl_mock`` imports ``companion.core`` only, never ``companion.protocol``/``adapters``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROCESSES = ROOT / "companion" / "processes.py"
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


def test_sitl_mock_uses_only_the_pure_core_of_companion() -> None:
    forbidden = {"companion.protocol", "companion.adapters", "companion.app", "companion.cli"}
    assert _violations("sitl_mock", forbidden) == []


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
    imports = [("companion/processes.py", line, name) for line, name in _imports(PROCESSES)]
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
