"""The ``companion`` command's small decisions: which demo mission, which exit code, which line."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from companion.cli import default_mock_mission, explain
from companion.errors import FrameRefused, LinkTimeout, WrongSysid
from companion.exit_codes import ExitCode, help_text

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.parametrize(
    ("sysid", "mission"),
    [
        pytest.param(1, "single.toml", id="sysid-1-one-vehicle-as-one-px4-sitl"),
        pytest.param(2, "open_field.toml", id="sysid-2-the-demo"),
        pytest.param(9, "open_field.toml", id="no-bundled-mission-has-it"),
    ],
)
def test_mock_without_a_mission_flies_a_bundled_one_with_that_sysid(
    sysid: int, mission: str
) -> None:
    assert default_mock_mission(sysid).name == mission


@pytest.mark.parametrize(
    ("error", "code", "line"),
    [
        pytest.param(
            FrameRefused("origin_unknown", "the vehicle's local origin is unknown: no X"),
            ExitCode.FRAME,
            "error: refusing to fly: the vehicle's local origin is unknown: no X",
            id="frame",
        ),
        pytest.param(
            WrongSysid(2, [1], "udpin:127.0.0.1:14541", 15.0),
            ExitCode.NO_AUTOPILOT,
            "error: no autopilot with sysid 2 on udpin:127.0.0.1:14541; heard sysid 1"
            " — wrong --sysid?",
            id="wrong-sysid",
        ),
        pytest.param(
            LinkTimeout("HEARTBEAT", 15.0),
            ExitCode.NO_AUTOPILOT,
            "error: autopilot unreachable: HEARTBEAT: no answer within 15 s",
            id="silence",
        ),
    ],
)
def test_errors_end_in_their_code_and_one_line(error: Exception, code: ExitCode, line: str) -> None:
    assert explain(error) == (code, line)


def test_the_readme_table_lists_every_exit_code() -> None:
    text = README.read_text(encoding="utf-8")
    start = text.index("### Exit codes of `companion`")
    table = text[start : text.index("\n## ", start)]
    listed = {int(m) for m in re.findall(r"^\| (\d+) \|", table, flags=re.MULTILINE)}
    assert listed == {int(code) for code in ExitCode}
    assert "6 frame unknown/not at start" in help_text()
