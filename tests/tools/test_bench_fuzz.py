"""tools/bench_fuzz.py runs end to end on a small dose and prints its table."""

from __future__ import annotations

import pytest

from tools.bench_fuzz import main


@pytest.mark.integration
def test_bench_fuzz_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--datagrams", "3000", "--payloads", "120"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "lag p50/p99/max ms" in lines[0]
    rows = {line[:18].strip(): line[18:].split() for line in lines[2:]}
    # inputs, taken in, dropped, errors, ...: all taken in, all dropped, no handler error
    assert rows["mavlink datagrams"][:1] == ["3000"]
    assert int(rows["mavlink datagrams"][1]) >= 3000
    assert rows["mqtt payloads"][:4] == ["120", "121", "120", "0"]
    assert rows["mavlink datagrams"][-1] == "0"  # no bad setpoint
