"""tools/bench_fuzz.py runs end to end on a small dose and prints its table."""

from __future__ import annotations

import pytest

from tools import bench_flood
from tools.bench_fuzz import main


@pytest.mark.integration
def test_bench_fuzz_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--datagrams", "3000", "--payloads", "120", "--flood-seconds", "0"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "lag p50/p99/max ms" in lines[0]
    rows = {line[:18].strip(): line[18:].split() for line in lines[2:]}
    # inputs, taken in, dropped, errors, ...: all taken in, all dropped, no handler error
    assert rows["mavlink datagrams"][:1] == ["3000"]
    assert int(rows["mavlink datagrams"][1]) >= 3000
    assert rows["mqtt payloads"][:4] == ["120", "121", "120", "0"]
    assert rows["mavlink datagrams"][-1] == "0"  # no bad setpoint


@pytest.mark.integration
def test_bench_flood_flies_a_companion_under_a_flood_and_prints_its_table(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # the figures are the benchmark's business; here: it flies, floods, measures and counts
    bench_flood.main(["--seconds", "1", "--rate", "300", "--kinds", "unsigned"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("flood during flight")
    kind, sent, setpoint_hz, *_ = lines[2].split()
    assert kind == "unsigned"
    assert int(sent) >= 250
    assert float(setpoint_hz) > 0
    assert "missing_signature" in lines[2]
